"""The parameters of the structure analysis and the records its steps pass on (docs/STRUCTURE.md)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class FaultRules:
    """Parameters of the fault rule (module docstring); lengths in maximum element radii."""

    smoothing_r: float = 2.0
    gamma_cap: float = 10.0
    background_factor: float = 2.0
    min_gamma: float = 0.1
    peak_factor: float = 1.5
    edge_r: float = 1.0
    twig_r: float = 4.0
    join_angle_deg: float = 35.0
    bridge_r: float = 2.0
    min_length_r: float = 10.0
    min_straightness: float = 0.7
    side_r: float = 3.0
    min_offset_r: float = 0.5
    contrast_r: float = 4.0
    max_width_r: float = 24.0
    broad_r: float = 6.0
    kink_deg: float = 50.0
    kink_wide_deg: float = 55.0
    min_contrast: float = 1.0
    narrow_width_r: float = 10.0
    broad_contrast: float = 3.0
    rigid_contrast: float = 2.0
    rigid_r: float = 2.0
    rigid_slip: float = 0.06
    join_gap_r: float = 40.0
    join_dip_deg: float = 20.0
    join_chord_deg: float = 30.0
    join_across_width_r: float = 8.0
    join_collinear_r: float = 3.0


@dataclass(frozen=True)
class StructureRules:
    """Every parameter of the structure analysis (module docstring); lengths in maximum element radii r.

    ``faults`` holds the fault rule's (:class:`cdem_post.analysis.faults.FaultRules`).
    """

    faults: FaultRules = field(default_factory=FaultRules)
    pixel_r: float = 0.5
    dilate_r: float = 0.5
    horizon_smoothing_r: float = 1.0
    min_piece_r: float = 4.0
    cut_r: float = 3.0
    surface_r: float = 5.0
    end_fraction: float = 0.2
    dip_middle: float = 0.6
    extrapolation_r: float = 16.0
    cutoff_search_r: float = 6.0
    throw_agreement: float = 0.15
    heave_agreement: float = 0.2
    agreement_window_r: float = 10.0
    agreement_window_share: float = 0.2
    flat_dip_deg: float = 15.0
    limb_r: float = 8.0
    track_r: float = 4.0
    min_overlap: float = 0.3
    memory: int = 3
    subvertical_deg: float = 80.0
    wedge_relief_r: float = 2.0
    wedge_smoothing_r: float = 8.0
    front_thrust_share: float = 0.25


@dataclass
class MeasuredFault:
    """A fault of one increment: its trace (m, top to base), the field it was found in, its measures."""

    xy: np.ndarray  # the smoothed trace, top to base (m)
    found_in: str
    row: dict
    #: (points, offsets): the walls' relative displacement beyond the zone (m) along the trace
    walls_offset: tuple = (np.zeros((0, 2)), np.zeros((0, 2)))


@dataclass
class Snapshot:
    """The structures of one increment, before they are given identities and tables."""

    index: int
    faults: list[MeasuredFault]
    offsets: list[dict]
    horizons: list[tuple[int, np.ndarray]]  # (horizon, polyline)
    surface: np.ndarray  # (m, 2)
    folds: list[dict]
    summary: dict
    localised: "Localised | None" = None


@dataclass(frozen=True)
class Localised:
    """Where the total localisation field stands above its localised level (rule 2): a boolean image
    whose pixel (0, 0) has its lower-left corner at (x0_m, y0_m), rows going up in y."""

    mask: np.ndarray
    x0_m: float
    y0_m: float
    pixel_m: float

    def at(self, x, y) -> np.ndarray:
        """True where the points (m) fall on a localised pixel."""
        j = np.floor((np.asarray(x) - self.x0_m) / self.pixel_m).astype(int)
        i = np.floor((np.asarray(y) - self.y0_m) / self.pixel_m).astype(int)
        ok = (i >= 0) & (i < self.mask.shape[0]) & (j >= 0) & (j < self.mask.shape[1])
        out = np.zeros(np.shape(j), bool)
        out[ok] = self.mask[i[ok], j[ok]]
        return out
