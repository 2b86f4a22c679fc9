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
    min_contrast: float = 1.0
    narrow_width_r: float = 10.0
    broad_contrast: float = 3.0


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
    extrapolation_r: float = 16.0
    cutoff_search_r: float = 6.0
    flat_dip_deg: float = 15.0
    limb_r: float = 8.0
    track_r: float = 4.0
    min_overlap: float = 0.3
    memory: int = 3
    subvertical_deg: float = 80.0


@dataclass
class MeasuredFault:
    """A fault of one increment: its trace (m, top to base), the field it was found in, its measures."""

    xy: np.ndarray  # the smoothed trace, top to base (m)
    found_in: str
    row: dict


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
