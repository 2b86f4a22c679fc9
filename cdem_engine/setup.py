"""The runtime file → validated, frozen parameters, and every derived constant (BRIEF §3, §3b).

Runtime file: ``key = value`` lines, ``#`` comments, blank lines; keys of :data:`KEYS`. Every
value is checked against its type and range; an unknown key, a bad value or an inconsistent
combination is a :class:`~cdem_post.errors.CdemInputError` naming the key, the value, the allowed
range and the line.

Derived constants (Table 1, Eq. 5 of Cardozo & Hardy 2023):

- radii: 0.05, 0.075, 0.1, 0.125 units (halved with ``half_radii``) × ``unit_scaling`` metres;
- masses per metre of thickness ``m = ρ π r²``;
- ``Kn = Ks = 1.544871985e9 N/m``; with ``modify_constants_by_unit_scaling`` and a unit scaling
  below 1000 m, ``Kn = Ks = R_avg · 19944125.80`` and damping ``ν = R_avg · 1091596.58 N·s/m``
  (R_avg the average of the radii in use); otherwise ``ν = dt · 3.0e9``;
- ``dt = 0.25 sqrt(min mass / Kn)``;
- boundary velocity ``v = 25 m/s² × dt`` (BRIEF §3: it reproduces the paper's runtimes).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import asdict, dataclass, fields

from cdem_post.errors import CdemInputError

RADII_UNITS = (0.05, 0.075, 0.1, 0.125)
#: Number fractions of the four radius classes (smallest first). Not given in the paper; these are
#: the fractions of the one public cdem2D result (nfcd/structuralGeology data/FTB.txt, 42,409
#: elements: 14,459 / 15,657 / 5,504 / 6,789), which also fix its density: 86.5 % of the box
#: covered by nominal disk area. Equal fractions would give the paper's 2,121 elements in 10 x 5
#: units only at 112 % coverage (docs/VALIDATION.md).
RADIUS_FRACTIONS = (0.341, 0.369, 0.130, 0.160)
KN_TABLE1 = 1.544871985e9  # N/m
KN_PER_RADIUS = 19944125.80  # N/m per m of average radius (Eq. 5)
DAMPING_PER_RADIUS = 1091596.58  # N s/m per m of average radius (Eq. 5)
DAMPING_PER_DT = 3.0e9  # N s/m per s of time step (Table 1)
BOUNDARY_ACCELERATION = 25.0  # m/s^2: v = 25 dt

MATERIALS = ("frictional-cohesive", "bonded")
COHESION_LAWS = ("additive", "normal", "literal", "tensile-bond", "tensile-normal")
BOUNDARIES = ("normal-fault", "reverse-fault", "caldera", "piston", "detachment", "repose-collapse", "biaxial")
SIDES = ("left", "right", "both")


@dataclass(frozen=True)
class Key:
    default: object
    kind: type
    low: float | None = None
    high: float | None = None
    choices: tuple | None = None
    doc: str = ""
    unit: str = ""


KEYS: dict[str, Key] = {
    "width": Key(10.0, float, 2.0, 100.0, doc="assembly width, model units (10-100 in cdem)"),
    "height": Key(5.0, float, 1.0, 7.5, doc="assembly height, model units (2.5-7.5 in cdem)"),
    "unit_scaling": Key(1000.0, float, 100.0, 1000.0, doc="metres per model unit", unit="m"),
    "half_radii": Key(False, bool, doc="halve the radii (4x as many elements)"),
    "total_time": Key(8000.0, float, 0.0, 1e9, doc="model time of the whole run, equilibration included", unit="s"),
    "equilibration_time": Key(1600.0, float, 0.0, 1e9, doc="settling before any boundary moves", unit="s"),
    "display_interval": Key(50.0, float, 0.0, 1e9, doc="boundary displacement per increment (m); axial strain "
                            "for biaxial; model time (s) for repose-collapse"),
    "gravity": Key(9.81, float, 0.0, 100.0, doc="gravitational acceleration (0 for biaxial)", unit="m/s^2"),
    "density": Key(2500.0, float, 100.0, 10000.0, doc="element density", unit="kg/m^3"),
    "modify_constants_by_unit_scaling": Key(True, bool, doc="Eq. 5 constants below 1000 m unit scaling"),
    "material": Key("frictional-cohesive", str, choices=MATERIALS, doc="contact model"),
    "friction": Key(0.25, float, 0.0, 2.0, doc="element-element friction coefficient"),
    "cohesion": Key(5e9, float, 0.0, 1e13, doc="element-element cohesion C0", unit="N"),
    "cohesion_law": Key("normal", str, choices=COHESION_LAWS, doc="how C0 enters the frictional-cohesive "
                        "contact: normal = the Coulomb limit mu (Fn + C0), cohesion acting with the normal force "
                        "(the engine's model; the others are the readings docs/VALIDATION.md tested)"),
    "first_slip": Key(True, bool, doc="cohesion lost at first slip (true) or at first separation (false)"),
    "breaking_strain": Key(0.01, float, 1e-6, 1.0, doc="bond breaking strain r0 (bonded model)"),
    "wall_friction": Key(0.25, float, 0.0, 2.0, doc="element-wall friction coefficient"),
    "wall_cohesion": Key(0.0, float, 0.0, 1e13, doc="element-wall cohesion", unit="N"),
    "base_friction": Key(None, float, 0.0, 2.0, doc="element-base friction (default: wall_friction)"),
    "base_cohesion": Key(None, float, 0.0, 1e13, doc="element-base cohesion (default: wall_cohesion)", unit="N"),
    "boundary": Key("normal-fault", str, choices=BOUNDARIES, doc="boundary condition"),
    "fault_dip": Key(60.0, float, 1.0, 89.0, doc="dip of a planar fault through the base", unit="degrees"),
    "fault_position": Key(0.5, float, 0.05, 0.95, doc="where the fault cuts the base, fraction of the width "
                          "(hanging wall to the right)"),
    "caldera_width": Key(0.33, float, 0.05, 0.9, doc="width of the caldera/piston block, fraction of the width"),
    "inversion_at": Key(None, float, 0.0, 1.0, doc="fraction of the deformation time after which a fault's "
                        "motion is reversed (none: never)"),
    "moving_walls": Key("right", str, choices=SIDES, doc="detachment: wall(s) moving in"),
    "removed_walls": Key("right", str, choices=SIDES, doc="repose-collapse: wall(s) removed after equilibration"),
    "confining_pressure": Key(0.0, float, 0.0, 1e9, doc="biaxial confining pressure", unit="Pa"),
    "calculate_stress": Key(False, bool, doc="write sxx syy sxy (Pa, compression positive)"),
    "seed": Key(1, int, 0, 2**31 - 1, doc="random seed of the assembly"),
    "assembly_file": Key(None, str, doc="use this assembly (x y radius per line, metres) instead of packing one"),
    "flexural_slip": Key(False, bool, doc="contacts between different layers frictionless (granular) or "
                         "unbonded (bonded)"),
    "weak_interval": Key("none", str, choices=("none", "lower", "upper"), doc="a weak (and light) interval of "
                         "whole pre-growth layers"),
    "weak_portion": Key(50.0, float, 0.0, 100.0, doc="thickness of the weak interval, % of the 24 layers", unit="%"),
    "weak_strength": Key(50.0, float, 0.0, 100.0, doc="friction (granular) or breaking strain (bonded) of the weak "
                         "interval, % of the set value", unit="%"),
    "weak_density": Key(100.0, float, 50.0, 100.0, doc="density of the weak interval, % of the set value", unit="%"),
    "layered_friction": Key(None, float, 0.0, 2.0, doc="friction coefficient of layers 5-8, 13-16 and 21-24 "
                            "(granular only; none: as the others)"),
    "overburden_pressure": Key(0.0, float, 0.0, 1e9, doc="pressure on the top surface (ramped up over the first "
                               "half of equilibration)", unit="Pa"),
    "erosion_base_level": Key(None, float, -1e6, 1e6, doc="after equilibration, elements whose centre rises above "
                              "this height are eroded (none: no erosion)", unit="m"),
    "tall_walls": Key(False, bool, doc="lateral walls twice the assembly's height (for contraction)"),
    "listric": Key("none", str, choices=("none", "constant-heave", "constant-displacement"),
                   doc="a non-planar (listric, or fault_file) normal fault and its kinematics"),
    "fault_file": Key(None, str, doc="vertices x y (m) of an irregular fault, top down (with listric kinematics)"),
    "sedimentation": Key(False, bool, doc="syn-tectonic sedimentation every 30 display intervals of displacement"),
    "sea_level_rise": Key("static", str, choices=("static", "low", "mid", "high"),
                          doc="sea level rise: 0, 0.25, 0.5 or 0.75 times the boundary displacement"),
    "lower_growth_layers": Key(10, int, 0, 1000, doc="growth layers in the lower sequence (drawn in blue; the "
                               "upper ones green)"),
}
_UNSUPPORTED: set[str] = set()

_LINE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*?)\s*$")


@dataclass(frozen=True)
class Parameters:
    """Validated runtime parameters (SI units; geometry in model units × unit_scaling)."""

    width: float
    height: float
    unit_scaling: float
    half_radii: bool
    total_time: float
    equilibration_time: float
    display_interval: float
    gravity: float
    density: float
    modify_constants_by_unit_scaling: bool
    material: str
    friction: float
    cohesion: float
    cohesion_law: str
    first_slip: bool
    breaking_strain: float
    wall_friction: float
    wall_cohesion: float
    base_friction: float | None
    base_cohesion: float | None
    boundary: str
    fault_dip: float
    fault_position: float
    caldera_width: float
    inversion_at: float | None
    moving_walls: str
    removed_walls: str
    confining_pressure: float
    calculate_stress: bool
    seed: int
    assembly_file: str | None
    flexural_slip: bool
    weak_interval: str
    weak_portion: float
    weak_strength: float
    weak_density: float
    layered_friction: float | None
    overburden_pressure: float
    erosion_base_level: float | None
    tall_walls: bool
    listric: str
    fault_file: str | None
    sedimentation: bool
    sea_level_rise: str
    lower_growth_layers: int

    def as_dict(self) -> dict:
        return asdict(self)


def _convert(key: str, spec: Key, text: str, where: "_Where"):
    low = text.strip().lower()
    if spec.kind is bool:
        if low in ("true", "yes", "on", "1"):
            return True
        if low in ("false", "no", "off", "0"):
            return False
        raise where.error(f"{key} = {text!r}: expected true or false")
    if low in ("none", "null", "") and spec.default is None:
        return None
    if spec.kind is str:
        return text.strip()
    try:
        value = spec.kind(float(text)) if spec.kind is int and float(text).is_integer() else spec.kind(text)
    except ValueError:
        raise where.error(f"{key} = {text!r}: expected a {'whole ' if spec.kind is int else ''}number"
                             + (f" in {spec.unit}" if spec.unit else "")) from None
    return value


def _check(key: str, spec: Key, value, where: "_Where"):
    if value is None:
        return
    if spec.choices is not None and value not in spec.choices:
        if key in _UNSUPPORTED:
            raise where.error(f"{key} = {value!r}: {spec.doc} (this engine does not provide it yet; "
                                 f"remove the line or set it to {spec.default!r})")
        raise where.error(f"{key} = {value!r}: expected one of {', '.join(map(str, spec.choices))}")
    if spec.kind in (int, float):
        if not math.isfinite(value) or (spec.low is not None and value < spec.low) or \
                (spec.high is not None and value > spec.high):
            if key in _UNSUPPORTED:
                raise where.error(f"{key} = {value!r}: {spec.doc} (remove the line or set it to "
                                     f"{spec.default!r})")
            unit = f" {spec.unit}" if spec.unit else ""
            raise where.error(f"{key} = {value!r}: allowed range {spec.low:g} to {spec.high:g}{unit}")
    if spec.kind is bool and key in _UNSUPPORTED and value:
        raise where.error(f"{key} = true: {spec.doc} (remove the line or set it to false)")


def read_runtime(path: str | os.PathLike | None, overrides: list[str] | None = None) -> Parameters:
    """Parse and validate a runtime file plus ``key=value`` overrides (which win)."""
    values: dict = {}
    lines: dict[str, str] = {}
    if path is not None:
        try:
            text = open(path, encoding="utf-8").read()
        except FileNotFoundError:
            raise CdemInputError("no such runtime file", path) from None
        for no, raw in enumerate(text.splitlines(), 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            m = _LINE.match(line)
            where = _Where(path, no)
            if not m:
                raise CdemInputError(f"expected 'key = value', found {raw.strip()!r}", path, no)
            key, text_value = m.group(1).lower(), m.group(2)
            if key not in KEYS:
                raise CdemInputError(f"unknown key {key!r}; known keys: {', '.join(KEYS)} "
                                     "(cdem-engine init prints a commented runtime file)", path, no)
            if key in values:
                raise CdemInputError(f"{key} is set twice (first on line {lines[key]})", path, no)
            values[key] = _convert(key, KEYS[key], text_value, where)
            _check(key, KEYS[key], values[key], where)
            lines[key] = str(no)
    for item in overrides or []:
        if "=" not in item:
            raise CdemInputError(f"--set {item!r}: expected key=value")
        key, text_value = (s.strip() for s in item.split("=", 1))
        key = key.lower()
        if key not in KEYS:
            raise CdemInputError(f"--set {key}: unknown key; known keys: {', '.join(KEYS)}")
        values[key] = _convert(key, KEYS[key], text_value, _Where(None, None, "--set "))
        _check(key, KEYS[key], values[key], _Where(None, None, "--set "))
    full = {k: values.get(k, spec.default) for k, spec in KEYS.items()}
    try:
        _check_consistency(full)
    except CdemInputError as exc:
        if path is None:
            raise
        raise CdemInputError(exc.reason + (" (with the --set values)" if overrides else ""), path) from None
    return Parameters(**full)


@dataclass(frozen=True)
class _Where:
    """Where a value came from, for error messages: a file and line, or a prefix like '--set '."""

    path: str | os.PathLike | None
    line: int | None
    prefix: str = ""

    def error(self, message: str) -> CdemInputError:
        return CdemInputError(self.prefix + message, self.path, self.line)


def _check_consistency(p: dict) -> None:
    if p["equilibration_time"] >= p["total_time"]:
        raise CdemInputError(f"equilibration_time = {p['equilibration_time']} s must be shorter than total_time = "
                             f"{p['total_time']} s")
    if p["display_interval"] <= 0:
        raise CdemInputError(f"display_interval = {p['display_interval']}: expected > 0")
    if p["boundary"] == "biaxial":
        if p["gravity"] != 0:
            raise CdemInputError(f"gravity = {p['gravity']}: a biaxial test runs without gravity; set gravity = 0")
        if p["display_interval"] >= 1:
            raise CdemInputError(f"display_interval = {p['display_interval']}: for a biaxial test it is axial "
                                 "strain per increment, e.g. 0.01")
    if p["layered_friction"] is not None:
        if p["material"] == "bonded":
            raise CdemInputError(f"layered_friction = {p['layered_friction']}: layered friction is for the "
                                 "frictional-cohesive (granular) material only")
        if p["weak_interval"] != "none":
            raise CdemInputError(f"layered_friction = {p['layered_friction']} and weak_interval = "
                                 f"{p['weak_interval']} exclude each other: choose one")
        if p["friction"] <= 0:
            raise CdemInputError("layered_friction needs friction > 0 for the other layers")
    if p["weak_interval"] != "none" and p["weak_portion"] <= 0:
        raise CdemInputError(f"weak_interval = {p['weak_interval']} needs weak_portion > 0 %")
    if p["listric"] != "none" and p["boundary"] != "normal-fault":
        raise CdemInputError(f"listric = {p['listric']}: a listric or irregular fault is a normal fault; set "
                             "boundary = normal-fault (inversion_at reverses it)")
    if p["fault_file"] is not None and p["listric"] == "none":
        raise CdemInputError(f"fault_file = {p['fault_file']}: give the kinematics with listric = constant-heave "
                             "or constant-displacement")
    if p["inversion_at"] is not None and p["boundary"] not in ("normal-fault", "reverse-fault"):
        raise CdemInputError(f"inversion_at = {p['inversion_at']}: inversion applies to normal-fault and "
                             f"reverse-fault boundaries, not {p['boundary']}")


@dataclass(frozen=True)
class Derived:
    """Everything derived from the parameters at initialisation (SI units)."""

    radii_m: tuple[float, ...]
    average_radius_m: float
    max_radius_m: float
    min_mass_kg: float
    kn_n_per_m: float
    ks_n_per_m: float
    damping_ns_per_m: float
    dt_s: float
    steps_total: int
    steps_equilibration: int
    boundary_velocity_m_per_s: float
    width_m: float
    height_m: float
    eq5_constants: bool


def derive(p: Parameters) -> Derived:
    """Derived constants (module docstring)."""
    scale = p.unit_scaling * (0.5 if p.half_radii else 1.0)
    radii = tuple(r * scale for r in RADII_UNITS)
    r_avg = sum(radii) / len(radii)
    min_mass = p.density * math.pi * radii[0] ** 2
    eq5 = p.modify_constants_by_unit_scaling and p.unit_scaling < 1000.0
    kn = r_avg * KN_PER_RADIUS if eq5 else KN_TABLE1
    dt = 0.25 * math.sqrt(min_mass / kn)
    damping = r_avg * DAMPING_PER_RADIUS if eq5 else dt * DAMPING_PER_DT
    return Derived(radii_m=radii, average_radius_m=r_avg, max_radius_m=radii[-1], min_mass_kg=min_mass,
                   kn_n_per_m=kn, ks_n_per_m=kn, damping_ns_per_m=damping, dt_s=dt,
                   steps_total=int(round(p.total_time / dt)), steps_equilibration=int(round(p.equilibration_time / dt)),
                   boundary_velocity_m_per_s=BOUNDARY_ACCELERATION * dt, width_m=p.width * p.unit_scaling,
                   height_m=p.height * p.unit_scaling, eq5_constants=eq5)


def format_runtime(p: Parameters, title: str) -> str:
    """A fully commented runtime file for these parameters."""
    lines = [f"# {t}" for t in title.splitlines()]
    lines.append("# key = value; '#' starts a comment. SI units unless said otherwise.")
    for f in fields(Parameters):
        spec = KEYS[f.name]
        value = getattr(p, f.name)
        if f.name in _UNSUPPORTED:
            continue
        text = "none" if value is None else ("true" if value is True else "false" if value is False else value)
        note = spec.doc
        if spec.choices:
            note += f" [{' | '.join(str(c) for c in spec.choices)}]"
        elif spec.low is not None:
            note += f" [{spec.low:g} to {spec.high:g}{(' ' + spec.unit) if spec.unit else ''}]"
        lines.append(f"{f.name} = {text}  # {note}")
    return "\n".join(lines) + "\n"


#: scenarios of BRIEF §3 that this engine provides, as overrides of the defaults
SCENARIOS: dict[str, tuple[str, dict]] = {
    "default": ("cdem's default set-up: 10 x 5 units at 1000 m, frictional-cohesive mu 0.25, C0 5e9 N, "
                "60-degree normal fault", {}),
    "normal-fault": ("Fig. 7A: 30-degree normal fault, 10 x 5 units, half radii, first slip off (extension)",
                     {"half_radii": True, "fault_dip": 30.0, "first_slip": False, "total_time": 8000.0,
                      "equilibration_time": 1600.0, "display_interval": 25.0}),
    "reverse-fault": ("Fig. 7: 50-degree reverse fault, 10 x 5 units, half radii, first slip on (contraction); the "
                      "fault cuts the base at 0.7 of the width, so it would reach the surface mid-model; tall walls",
                      {"half_radii": True, "boundary": "reverse-fault", "fault_dip": 50.0, "first_slip": True,
                       "fault_position": 0.7, "tall_walls": True,
                       "total_time": 8000.0, "equilibration_time": 1600.0, "display_interval": 25.0}),
    "caldera": ("Fig. 7: caldera, the central base block down between two vertical faults, 10 x 5 units, half "
                "radii, first slip off (extension)",
                {"half_radii": True, "boundary": "caldera", "first_slip": False, "total_time": 8000.0,
                 "equilibration_time": 1600.0, "display_interval": 25.0}),
    "piston": ("piston: the central base block up between two vertical faults, 10 x 5 units, half radii, first "
               "slip off (the cover over the piston is stretched)",
               {"half_radii": True, "boundary": "piston", "first_slip": False, "total_time": 8000.0,
                "equilibration_time": 1600.0, "display_interval": 25.0}),
    "detachment": ("Fig. 7: detachment, the right wall moves in over a base without friction or cohesion, "
                   "15 x 3 units, half radii, first slip on (contraction), tall walls",
                   {"width": 15.0, "height": 3.0, "half_radii": True, "boundary": "detachment", "first_slip": True,
                    "base_friction": 0.0, "base_cohesion": 0.0, "tall_walls": True, "total_time": 8000.0,
                    "equilibration_time": 1600.0, "display_interval": 25.0}),
    "repose-collapse": ("repose test: the right wall is removed after equilibration (paper: 6000 s)",
                        {"boundary": "repose-collapse", "total_time": 6000.0, "equilibration_time": 1600.0,
                         "display_interval": 200.0}),
    "biaxial": ("Fig. 4A: biaxial test of the 10 x 5 sample, shortened along its length by both lateral walls, "
                "5 MPa confining pressure on its top and base, to axial strain 0.2 (paper: 800 / 2220 s)",
                {"boundary": "biaxial", "gravity": 0.0, "total_time": 2220.0, "equilibration_time": 800.0,
                 "display_interval": 0.01, "confining_pressure": 5e6, "calculate_stress": True,
                 "wall_friction": 0.0}),
    "flexural-slip": ("50-degree reverse fault with flexural slip between layers, 10 x 5 units, half radii, first "
                      "slip on",
                      {"half_radii": True, "boundary": "reverse-fault", "fault_dip": 50.0, "flexural_slip": True,
                       "first_slip": True, "fault_position": 0.7, "tall_walls": True, "total_time": 8000.0, "equilibration_time": 1600.0,
                       "display_interval": 25.0}),
    "weak-substrate": ("detachment over a weak, light lower half (friction and density reduced), 15 x 3 units, "
                       "half radii",
                       {"width": 15.0, "height": 3.0, "half_radii": True, "boundary": "detachment",
                        "weak_interval": "lower", "weak_portion": 50.0, "weak_strength": 20.0, "weak_density": 80.0,
                        "total_time": 8000.0, "equilibration_time": 1600.0, "display_interval": 25.0}),
    "listric": ("listric normal fault (lowermost dip 30 degrees, 90 at the top), constant heave, 15 x 5 units",
                {"width": 15.0, "height": 5.0, "listric": "constant-heave", "fault_dip": 30.0,
                 "fault_position": 0.2, "friction": 0.3, "first_slip": False, "wall_friction": 0.0,
                 "wall_cohesion": 0.0, "total_time": 10000.0, "equilibration_time": 1600.0,
                 "display_interval": 100.0}),
    "irregular-fault": ("irregular normal fault from a file of vertices (fault_file: x y in metres, top down), "
                        "constant displacement, 15 x 5 units",
                        {"width": 15.0, "height": 5.0, "listric": "constant-displacement", "fault_dip": 30.0,
                         "fault_position": 0.2, "friction": 0.3, "first_slip": False, "wall_friction": 0.3,
                         "total_time": 10000.0, "equilibration_time": 1600.0, "display_interval": 100.0}),
    "growth-normal-fault": ("60-degree normal fault with syn-tectonic sedimentation, sea level static, first slip "
                            "off", {"fault_dip": 60.0, "first_slip": False, "sedimentation": True,
                                    "sea_level_rise": "static", "total_time": 8000.0, "equilibration_time": 1600.0,
                                    "display_interval": 20.0}),
    "growth-fold-thrust-belt": ("fold-and-thrust belt with sedimentation, low sea-level rise, 25 x 2.5 units, "
                                "half radii, flexural slip",
                                {"width": 25.0, "height": 2.5, "half_radii": True, "boundary": "detachment",
                                 "flexural_slip": True, "tall_walls": True, "sedimentation": True, "sea_level_rise": "low",
                                 "total_time": 22890.0, "equilibration_time": 1600.0, "display_interval": 25.0}),
    "fold-thrust-belt": ("fold-and-thrust belt: 25 x 2.5 units with flexural slip shortened 30 % by the right wall "
                         "over a detachment, tall walls (paper: 7.5 km shortening 21,290 s after equilibration)",
                         {"width": 25.0, "height": 2.5, "half_radii": True, "boundary": "detachment",
                          "flexural_slip": True, "first_slip": True, "tall_walls": True, "total_time": 22890.0,
                          "equilibration_time": 1600.0, "display_interval": 100.0}),
}


#: the bundled example trace of the irregular-fault scenario
EXAMPLE_FAULT_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "irregular_fault.txt")


def scenario_parameters(name: str) -> Parameters:
    if name not in SCENARIOS:
        raise CdemInputError(f"unknown scenario {name!r}; this engine provides: {', '.join(SCENARIOS)}")
    base = {k: spec.default for k, spec in KEYS.items()}
    base.update(SCENARIOS[name][1])
    if name == "irregular-fault":
        base["fault_file"] = EXAMPLE_FAULT_FILE
    _check_consistency(base)
    return Parameters(**base)
