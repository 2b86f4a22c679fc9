"""The elastic properties the seismic image is made of: P-wave velocity (m/s) and density (kg/m³)
per layer, and the fault-zone damage that lowers them where the model deformed.

**The table** is a CSV ``layer,vp_m_s,density_kg_m3``: one row per layer number (an integer), per
range of layers (``25-40``), or for the two media around the model, ``water`` (the space above the
surface, and the voids open to it: a marine survey) and ``basement`` (below the model's base). Every
layer of the run's free elements must be covered.

**The default table** (:func:`default_table`), two lithologies alternating layer by layer, so that
each layer's top is a reflector the structure analysis also follows as a horizon:

============================  ===============  =========================
layers                        Vp (m/s)         density (kg/m³)
============================  ===============  =========================
odd pre-growth (1, 3, … 23)   2,700 (shale)    Gardner: 310 Vp^¼ = 2,235
even pre-growth (2, 4, … 24)  3,200 (sand)     2,332
odd growth (25, 27, …)        2,300 (shale)    2,147
even growth (26, 28, …)       2,700 (sand)     2,235
weak interval (if any)        2,400            2,170
water                         1,500            1,025
basement                      5,500            2,700
============================  ===============  =========================

Shale and sandstone at 2–4 km depth and the shallower, less compacted growth strata have velocities
of this order (e.g. Mavko, Mukerji & Dvorkin, *The Rock Physics Handbook*), and the density follows
from Vp by Gardner, Gardner & Gregory (1974), ``ρ = 310 Vp^0.25``; the normal-incidence reflection
coefficient between the two pre-growth lithologies is then ±0.10, a typical sand–shale contrast. The
weak interval (a detachment level) is a slower shale. The DEM's pores are an artefact of disks, not a
rock property: voids inside the model take the properties of the nearest element.

**Damage** (optional) lowers the velocity of deformed elements:

- ``dilatation`` (εv, areal, positive in extension): ``Vp' = Vp (1 − R εv)`` with the strain
  sensitivity R (default 5), the relation Hatchell & Bourne (2005) measured for rocks under strain
  (R ≈ 4–6 in extension), and ``ρ' = ρ / (1 + εv)`` (mass conserved). Botter et al. (2014) likewise
  lowered the velocity of their DEM faults' dilated elements.
- ``gamma_max`` (γmax): ``Vp' = Vp (1 − D (1 − exp(−γmax)))``, the velocity drop saturating at D
  (default 0.3) in the fault core: low-velocity fault zones are 20–50 % slower than their walls
  (Ben-Zion & Sammis 2003).

Velocities are kept at or above half their undamaged value.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass

import numpy as np

from cdem_post.errors import CdemInputError
from cdem_post.shared.model import PREGROWTH_LAYERS, weak_of

DAMAGES = ("none", "dilatation", "gamma_max")
#: the damage factor each damage takes unless told (R for dilatation, D for gamma_max)
DEFAULT_DAMAGE_FACTOR = {"dilatation": 5.0, "gamma_max": 0.3}
WATER = (1500.0, 1025.0)
BASEMENT = (5500.0, 2700.0)


def gardner_density(vp_m_s):
    """Density (kg/m³) from the P velocity (m/s), Gardner et al. (1974): 310 Vp^0.25."""
    return 310.0 * np.asarray(vp_m_s, dtype=np.float64) ** 0.25


@dataclass(frozen=True)
class PropertyTable:
    """Velocity and density per layer (module docstring); ``layers`` maps a layer number to
    (vp_m_s, density_kg_m3); ``source`` is the file read, or "default"."""

    layers: dict
    water: tuple[float, float] = WATER
    basement: tuple[float, float] = BASEMENT
    source: str = "default"

    def element_values(self, layer, where: str = "the run") -> tuple[np.ndarray, np.ndarray]:
        """(vp, density) of elements by their layer numbers; a clear error naming a missing layer."""
        layer = np.asarray(layer).astype(np.int64)
        numbers = np.unique(layer)
        missing = [int(n) for n in numbers if int(n) not in self.layers]
        if missing:
            raise CdemInputError(f"layer {missing[0]} of {where} has no velocity and density in {self.source} "
                                 f"(missing layers: {', '.join(map(str, missing[:10]))}); add a row "
                                 f"'{missing[0]},VP_M_S,DENSITY_KG_M3' or a range such as '{missing[0]}-{missing[-1]}'")
        keys = np.array(sorted(self.layers))
        vp = np.array([self.layers[k][0] for k in keys])
        rho = np.array([self.layers[k][1] for k in keys])
        pos = np.searchsorted(keys, layer)
        return vp[pos], rho[pos]

    def rows(self) -> list[tuple[str, float, float]]:
        """The table as (layer, vp, density) rows, the way :func:`read_table` reads them."""
        out = [(str(k), *self.layers[k]) for k in sorted(self.layers)]
        return out + [("water", *self.water), ("basement", *self.basement)]

    def to_csv(self) -> str:
        return "layer,vp_m_s,density_kg_m3\n" + "".join(f"{k},{v:g},{d:g}\n" for k, v, d in self.rows())


def default_table(layers, parameters: dict | None = None) -> PropertyTable:
    """The default table (module docstring) for the layer numbers ``layers`` of a run with ``parameters``."""
    numbers = np.unique(np.asarray(layers).astype(np.int64))
    numbers = numbers[numbers > 0]
    weak = weak_of(numbers, parameters or {})
    table = {}
    for n, is_weak in zip(numbers.tolist(), weak.tolist()):
        if is_weak:
            vp = 2400.0
        elif n <= PREGROWTH_LAYERS:
            vp = 2700.0 if n % 2 else 3200.0
        else:
            vp = 2300.0 if n % 2 else 2700.0
        table[n] = (vp, round(float(gardner_density(vp)), 1))
    return PropertyTable(table)


def read_table(path) -> PropertyTable:
    """A :class:`PropertyTable` from a CSV file (module docstring); errors name the file and line."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            lines = fh.read().splitlines()
    except OSError as exc:
        raise CdemInputError(f"cannot read the properties table: {exc.strerror}", path) from None
    body = [(no, ln) for no, ln in enumerate(lines, 1) if ln.strip() and not ln.lstrip().startswith("#")]
    header = [c.strip().lower() for c in body[0][1].split(",")] if body else []
    if header != ["layer", "vp_m_s", "density_kg_m3"]:
        raise CdemInputError("expected the header 'layer,vp_m_s,density_kg_m3' on its first line"
                             + (f", found {body[0][1]!r}" if body else " (the file is empty)"), path)
    layers, water, basement = {}, WATER, BASEMENT
    for no, ln in body[1:]:
        cells = [c.strip() for c in ln.split(",")]
        if len(cells) != 3:
            raise CdemInputError(f"line {no}: expected 3 values 'layer,vp_m_s,density_kg_m3', found {len(cells)}: "
                                 f"{ln!r}", path)
        try:
            vp, rho = float(cells[1]), float(cells[2])
        except ValueError:
            raise CdemInputError(f"line {no}: velocity and density must be numbers (m/s, kg/m³), found "
                                 f"{cells[1]!r}, {cells[2]!r}", path) from None
        if not (math.isfinite(vp) and vp > 0 and math.isfinite(rho) and rho > 0):
            raise CdemInputError(f"line {no}: velocity and density must be above 0, found {vp:g} m/s, "
                                 f"{rho:g} kg/m³", path)
        key = cells[0].lower()
        if key == "water":
            water = (vp, rho)
            continue
        if key == "basement":
            basement = (vp, rho)
            continue
        m = re.fullmatch(r"(-?\d+)(?:\s*-\s*(-?\d+))?", key)
        if m is None:
            raise CdemInputError(f"line {no}: layer {cells[0]!r}: expected a layer number, a range such as 25-40, "
                                 "'water' or 'basement'", path)
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) is not None else lo
        if hi < lo:
            raise CdemInputError(f"line {no}: the range {cells[0]!r} runs backwards; write {hi}-{lo}", path)
        for n in range(lo, hi + 1):
            layers[n] = (vp, rho)
    return PropertyTable(layers, water, basement, os.path.abspath(path))


def damaged(vp, rho, damage: str, factor: float | None, dilatation=None, gamma_max=None):
    """(vp, density) after the fault-zone damage (module docstring); NaN strain means undamaged."""
    if damage not in DAMAGES:
        raise CdemInputError(f"--damage {damage!r}: expected one of {', '.join(DAMAGES)}")
    if damage == "none":
        return vp, rho
    factor = DEFAULT_DAMAGE_FACTOR[damage] if factor is None else float(factor)
    if not (math.isfinite(factor) and factor >= 0):
        raise CdemInputError(f"--damage-factor {factor}: expected a number at or above 0")
    if damage == "dilatation":
        ev = np.nan_to_num(np.asarray(dilatation, dtype=np.float64))
        out_vp = vp * (1.0 - factor * ev)
        out_rho = rho / np.maximum(1.0 + ev, 0.5)
    else:
        g = np.nan_to_num(np.asarray(gamma_max, dtype=np.float64))
        out_vp = vp * (1.0 - factor * (1.0 - np.exp(-np.maximum(g, 0.0))))
        out_rho = rho
    return np.maximum(out_vp, 0.5 * vp), out_rho
