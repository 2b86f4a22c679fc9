"""The per-element quantities, decided once: what each is, what it needs, how it is computed, its
columns and SI units, how it is shown (the display unit, the colour map, whether it diverges at 0).

Every face looks them up here — the figures and animations (``--color``), the report, the browser
page and the notebook viewer, the VTK and dump exports (``--quantities``) — so that σ1 is in Pa in
every table and in MPa on every colour bar, and a caller that wants γmax gets γmax alone (the light
strain kernel, :data:`cdem_post.analysis.strain.LIGHT`). Strain results are remembered by the run
(:meth:`cdem_post.run.Run.remembered`), so a quantity drawn twice is computed once.

>>> from cdem_post.analysis.quantities import QUANTITIES, values
>>> QUANTITIES["sigma_1"].label                 # doctest: +SKIP
'σ1 (MPa, compression positive)'
>>> values(run, -1, "gamma_max")                # doctest: +SKIP  (SI values, one per element)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cdem_post.errors import CdemInputError
from cdem_post.shared.defaults import DEFAULT_LAG
from cdem_post.run import Run


@dataclass(frozen=True)
class Quantity:
    """One per-element quantity (module docstring).

    Attributes
    ----------
    name : str
        What ``--color`` and ``--quantities`` call it.
    label : str
        Its name with the display unit, for colour bars.
    columns : tuple of str
        The columns it gives, in the order the exports write them (names carry the SI unit, as in the
        analysis tables).
    color_column : str
        The column that colours.
    display_divisor : float
        Display value = SI value / this (1e6: Pa shown in MPa).
    cmap : str
        Its matplotlib colour map.
    diverging : bool
        Colour limits centred at 0.
    robust : bool
        Colour limits at the 1st and 99th percentiles (a few near-degenerate fits give absurd values).
    needs_reference, needs_stress : bool
        It is a change since a reference increment; it needs the stress columns.
    compute : callable
        ``compute(run, current, reference, lag) -> {column: SI array}``, NaN where undefined.
    doc : str
        One line for ``--help``.
    """

    name: str
    label: str
    columns: tuple[str, ...]
    color_column: str
    display_divisor: float
    cmap: str
    diverging: bool
    robust: bool
    needs_reference: bool
    needs_stress: bool
    compute: Callable
    doc: str


def _displacement(run, i, reference, lag):
    from cdem_post.analysis.displacement import displacement_arrays

    _, _, ux, uy, _ = displacement_arrays(run, i, reference, lag)
    return {"ux_m": ux, "uy_m": uy, "u_m": np.hypot(ux, uy)}


def _uplift(run, i, reference, lag):
    from cdem_post.analysis.displacement import displacement_arrays

    return {"uplift_m": displacement_arrays(run, i, reference, lag)[3]}


def _strain_column(column: str):
    """γmax and the dilatation come from the light kernel; the other columns from the full one."""

    def compute(run, i, reference, lag):
        from cdem_post.analysis.strain import strain_values

        return {column: strain_values(run, i, column, reference, lag)}

    return compute


def _neighbour_slip(run, i, reference, lag):
    from cdem_post.analysis.slip import neighbour_slip

    return dict(neighbour_slip(run, i, reference, lag))


def _stress_column(column: str):
    def compute(run, i, reference, lag):
        from cdem_post.analysis.stress import stress

        return {column: stress(run, i)[column].to_numpy()}

    return compute


def _seismic(run, i, reference, lag):
    from cdem_post.analysis.seismic import section

    def compute():
        inc = run[i]
        amp = section(run, i).sample(inc.x, inc.y)
        return {"seismic_amplitude": np.where(inc.is_wall | ~inc.present, np.nan, amp)}

    return dict(run.remembered(("seismic", i, i), compute))


def _q(name, label, columns, compute, doc, cmap="viridis", diverging=False, divisor=1.0, reference=True,
       stress=False, color_column=None, robust=False) -> Quantity:
    return Quantity(name, label, tuple(columns), color_column or columns[0], divisor, cmap, diverging, robust, reference,
                    stress, compute, doc)


#: every quantity, by name
QUANTITIES: dict[str, Quantity] = {q.name: q for q in (
    _q("displacement", "displacement magnitude (m)", ("ux_m", "uy_m", "u_m"), _displacement,
       "ux_m, uy_m, u_m: displacement since the reference (m)", color_column="u_m"),
    _q("uplift", "uplift (+) / subsidence (−) (m)", ("uplift_m",), _uplift,
       "uplift_m: vertical displacement since the reference (m, up positive)", cmap="RdBu_r", diverging=True),
    _q("gamma_max", "maximum shear strain γmax", ("gamma_max",), _strain_column("gamma_max"),
       "maximum shear strain (cdem's convention), NaN where the fit is ill-conditioned", cmap="magma", robust=True),
    _q("neighbour_slip", "slip past reference neighbours (m)", ("neighbour_slip_m", "neighbour_strain"),
       _neighbour_slip, "neighbour_slip_m: the largest displacement jump to a reference neighbour (m); "
       "neighbour_strain: that jump over the pair's distance", cmap="magma",
       robust=True),
    _q("gamma_max_inplane", "in-plane maximum shear strain", ("gamma_max_inplane",),
       _strain_column("gamma_max_inplane"), "in-plane maximum shear strain", cmap="magma"),
    _q("dilatation", "dilatation", ("dilatation",), _strain_column("dilatation"), "areal dilatation",
       cmap="RdBu_r", diverging=True),
    _q("rotation", "rotation (degrees, counter-clockwise +)", ("rotation_deg",), _strain_column("rotation_deg"),
       "rotation_deg (counter-clockwise positive)", cmap="RdBu_r", diverging=True),
    _q("sigma_1", "σ1 (MPa, compression positive)", ("sigma_1_pa",), _stress_column("sigma_1_pa"),
       "sigma_1_pa (most compressive principal stress, Pa; needs stress columns)", cmap="plasma", divisor=1e6,
       reference=False, stress=True),
    _q("sigma_3", "σ3 (MPa, compression positive)", ("sigma_3_pa",), _stress_column("sigma_3_pa"),
       "sigma_3_pa (Pa; needs stress columns)", cmap="plasma", divisor=1e6, reference=False, stress=True),
    _q("mean_stress", "mean stress (MPa)", ("mean_stress_pa",), _stress_column("mean_stress_pa"),
       "mean_stress_pa (Pa; needs stress columns)", cmap="plasma", divisor=1e6, reference=False, stress=True),
    _q("differential_stress", "differential stress σ1 − σ3 (MPa)", ("differential_stress_pa",),
       _stress_column("differential_stress_pa"), "differential_stress_pa (Pa; needs stress columns)",
       cmap="plasma", divisor=1e6, reference=False, stress=True),
    _q("seismic", "seismic amplitude (Ricker 25 Hz)", ("seismic_amplitude",), _seismic,
       "seismic_amplitude: the synthetic seismic section's amplitude at the element's centre (the default "
       "section of cdem-post seismic: Ricker 25 Hz, 1-D convolution; docs/SEISMIC.md)", cmap="gray", diverging=True,
       reference=False),
)}
#: what the figures, the page and the viewer can colour by besides "layer"
COLOR_QUANTITIES = ("displacement", "gamma_max", "neighbour_slip", "sigma_1", "uplift", "dilatation", "rotation",
                    "seismic")


def quantity(name: str, choices=None) -> Quantity:
    """The :class:`Quantity` called ``name`` (an error that lists the choices otherwise)."""
    choices = tuple(QUANTITIES) if choices is None else tuple(choices)
    if name not in choices:
        raise CdemInputError(f"unknown quantity {name!r}; expected any of {', '.join(choices)}")
    return QUANTITIES[name]


def check_stress(run: Run, names) -> None:
    """A clear error when one of the quantities ``names`` needs stress columns the run has not."""
    needing = [n for n in names if QUANTITIES[n].needs_stress]
    if needing and len(run) and not all(inc.has_stress for inc in (run[0], run[-1])):
        raise CdemInputError(f"quantity {needing[0]!r} needs the stress columns sxx syy sxy, which this run's "
                             "increments do not have (run the model with calculate_stress = true, or give "
                             "--columns)", run.path)


def columns(run: Run, current: int, name: str, reference="total", lag: int = DEFAULT_LAG) -> dict[str, np.ndarray]:
    """The SI columns of quantity ``name`` for every element of increment ``current``."""
    return quantity(name).compute(run, current, reference, lag)


def values(run: Run, current: int, name: str, reference="total", lag: int = DEFAULT_LAG) -> np.ndarray:
    """The quantity's colouring column, SI, one value per element."""
    q = quantity(name)
    return q.compute(run, current, reference, lag)[q.color_column]


def label(name: str) -> str:
    """A quantity's label for a colour bar (the name itself for anything else, e.g. "layer")."""
    return QUANTITIES[name].label if name in QUANTITIES else name


def display_values(run: Run, current: int, name: str, reference="total", lag: int = DEFAULT_LAG) -> np.ndarray:
    """:func:`values` in the display unit (MPa for stresses)."""
    q = quantity(name)
    v = values(run, current, name, reference, lag)
    return v / q.display_divisor if q.display_divisor != 1.0 else v
