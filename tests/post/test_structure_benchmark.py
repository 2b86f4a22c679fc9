"""Faults found from the displacement jump, sub-vertical senses, spreads, and a seeded subset of the
randomized benchmark of known answers (bench/structure_benchmark.py; docs/STRUCTURE.md §4)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import cdem_post
from cdem_engine import kinematic as km
from cdem_post.analysis.slip import neighbour_slip, pair_slip
from cdem_post.analysis.structures import structure
from cdem_post.analysis.structures.rules import FaultRules, StructureRules

R = 62.5  # the assemblies' maximum radius (m)
BOX = dict(width_r=100.0, height_r=50.0, radius_m=R)


def _run(m: km.Model):
    return cdem_post.from_arrays(*km.increments(m))


def _single(fault: km.Fault, kind="lattice", walls=False, increments=3):
    return km.Model(km.Assembly(kind, walls=walls, **BOX), (fault,), increments=increments, label="one")


def test_the_neighbour_slip_of_a_rigid_offset_is_the_offset():
    """Blocks either side of a sharp vertical cut, one lowered by 200 m: pairs that straddle the cut
    slip by 200 m (across the pair's line when it is horizontal), every other pair by nothing."""
    m = _single(km.Fault(3000.0, 89.9, 1, 200.0), increments=1)
    run = _run(m)
    m0 = km.model_elements(m)[0]
    p = pair_slip(run, 1, 0)
    straddle = (m0[p["i"]] < 3000.0) != (m0[p["j"]] < 3000.0)
    jump = np.hypot(p["along_m"], p["across_m"])
    noise = 8 * m.noise_r * R  # the jitter of two elements
    assert straddle.sum() > 20
    assert np.all(np.abs(jump[straddle] - 200.0) < noise) and np.all(jump[~straddle] < noise)
    level = np.abs(np.diff(np.column_stack([m0[p["i"]], m0[p["j"]]]), axis=1)).ravel() > 1.5 * R  # side by side
    assert np.all(np.abs(np.abs(p["across_m"][straddle & level]) - 200.0) < noise)
    slip = neighbour_slip(run, 1, 0)["neighbour_slip_m"]
    near = np.abs(m0 - 3000.0) < 0.6 * R
    assert np.all(np.abs(slip[:m0.size][near] - 200.0) < noise)


@pytest.mark.parametrize("slip_d", [1.0, 4.0, 12.0])
def test_a_sharp_fault_is_found_whatever_its_slip(slip_d):
    """Rigid blocks on one sharp planar fault, disks of nearly one size, no walls (issue 32's first
    case, lost beyond about two element diameters before the neighbour slip): found, with its dip,
    throw and heave."""
    dip = 60.0
    m = _single(km.Fault(4000.0, dip, 1, slip_d * 2 * R))
    res = structure(_run(m), "last", progress=False)
    (e,) = km.expected_faults(m)
    pairs, _ = km.match_faults([np.asarray(g.coords) for g in res.faults["geometry"]], [e], R)
    assert len(pairs) == 1 and len(res.faults) == 1
    f = res.faults.iloc[0]
    assert f["sense"] == "normal" and f["dips_towards"] == "+x" and f["down_to"] == "+x"
    assert abs(f["dip_deg"] - dip) <= 3.0
    assert abs(f["throw_m"] - e["throw_m"]) <= 0.10 * e["throw_m"]
    if e["heave_m"] >= 4 * R:
        assert abs(f["heave_m"] - e["heave_m"]) <= 0.15 * e["heave_m"]
    assert np.hypot(f["x_top_m"] - e["x_top_m"], f["y_top_m"] - e["y_top_m"]) <= 4 * R


def test_a_keystone_graben_between_sharp_faults_is_found():
    """Footwalls moving apart with the keystone dropping between two sharp faults: both found, normal,
    dipping towards each other, and the graben's width between their tops."""
    s = 6 * 2 * R
    left, right = km.Fault(2000.0, 70.0, 1, s), km.Fault(2000.0 + 2 * 3125.0 / np.tan(np.radians(70.0)) + 600, 70.0, -1, s)
    m = km.Model(km.Assembly("lattice", walls=False, **BOX), (left, right), increments=3, label="graben")
    res = structure(_run(m), "last", progress=False)
    ex = km.expected_faults(m)
    pairs, _ = km.match_faults([np.asarray(g.coords) for g in res.faults["geometry"]], ex, R)
    assert len(pairs) == 2 == len(res.faults)
    assert set(res.faults["dips_towards"]) == {"+x", "-x"} and set(res.faults["sense"]) == {"normal"}
    width = abs(ex[1]["x_top_m"] - ex[0]["x_top_m"])
    assert res.structure.iloc[-1]["graben_width_m"] == pytest.approx(width, abs=4 * R)


@pytest.mark.parametrize("towards", [1, -1])
@pytest.mark.parametrize("sense", [1, -1])
def test_a_subvertical_fault_reports_the_side_that_went_down(towards, sense):
    """Within 10° of vertical the sense is 'subvertical' and ``down_to`` is the side that went down,
    for either dip direction and either sense (near vertical a degree of dip flipped it between normal
    and reverse)."""
    m = _single(km.Fault(3000.0, 86.0, towards, sense * 4 * 2 * R), kind="cdem", walls=True)
    res = structure(_run(m), "last", progress=False)
    (e,) = km.expected_faults(m)
    assert len(res.faults) == 1
    f = res.faults.iloc[0]
    assert f["sense"] == "subvertical" == e["sense"]
    assert f["down_to"] == e["down_to"] == ("+x" if towards * sense > 0 else "-x")


def test_every_measure_has_its_spread():
    """A planar fault: the dip's spread along it is small, the throw's and heave's over its horizons
    are finite and small beside the throw, in faults.csv's columns."""
    m = _single(km.Fault(3500.0, 55.0, 1, 5 * 2 * R), kind="cdem", walls=True)
    f = structure(_run(m), "last", progress=False).faults.iloc[0]
    assert 0 <= f["dip_sd_deg"] <= 6.0
    assert np.isfinite(f["throw_sd_m"]) and 0 <= f["throw_sd_m"] <= 0.15 * f["throw_m"]
    assert np.isfinite(f["heave_sd_m"]) and 0 <= f["heave_sd_m"] <= 0.25 * f["heave_m"]
    assert f["horizons_cut"] >= 5 and f["throw_from"] == "horizons"


def test_the_answers_of_a_crossing_pair():
    """The kinematic answers themselves: a fault cut by a later one is two pieces offset by its slip;
    a planar fault's throw and heave are its slip's parts."""
    a = km.Fault(2000.0, 60.0, 1, 300.0)
    b = km.Fault(4500.0, 60.0, -1, 500.0)
    m = km.Model(km.Assembly("cdem", walls=True, **BOX), (a, b), increments=2)
    ex = km.expected_faults(m)
    first = [e for e in ex if e["fault"] == 0]
    assert len(first) == 2  # cut by the second
    assert all(e["throw_m"] == pytest.approx(300 * np.sin(np.radians(60))) for e in first)
    gap = min(np.hypot(*(p - q)) for p in first[0]["trace"][[0, -1]] for q in first[1]["trace"][[0, -1]])
    assert gap == pytest.approx(500.0, abs=3 * R)


def test_an_answer_is_cut_where_a_later_fault_offsets_it_sideways():
    """A 60° fault crossed by a later 80° one: the later slip carries the lower piece mostly along the
    first fault's line (sideways by 0.64 of it). 2.5 r of slip (1.6 r sideways) leaves one line, seen as
    one fault; 3.5 r (2.2 r sideways) offsets it into two."""
    def pieces(slip_r):
        m = km.Model(km.Assembly("cdem", walls=True, **BOX),
                     (km.Fault(2000.0, 60.0, 1, 400.0), km.Fault(3500.0, 80.0, -1, slip_r * R)), increments=2)
        return [e for e in km.expected_faults(m) if e["fault"] == 0]

    (one,) = pieces(2.5)
    assert one["length_m"] >= 50 * R
    assert len(pieces(3.5)) == 2


def test_the_answers_run_on_across_a_short_gap_in_one_wall_and_start_where_the_walls_face():
    """A zoned listric fault of 1.2 km slip in a lattice: where the rotated hanging wall stands a little off
    the arc, one wall is missing for a few radii; the answer is one trace (it was four pieces, the longest
    21 r), because only a later fault's offset or a wall missing along more than MISSING_R r cuts it. It
    starts where the hanging wall's top meets the zone: above, on the exposed scarp, the zone's smear
    lies against the air, and the trace there was no fault (its walls do not face each other)."""
    f = km.Fault(2000.0, 62.37, 1, 1200.0, 235.66, 34.37)
    m = km.Model(km.Assembly("lattice", 100.0, 50.0, R, walls=False, seed=0), (f,), increments=2)
    (e,) = km.expected_faults(m)
    assert e["length_m"] >= 40 * R and e["scored"]
    x0, y0, _ = km.model_elements(m)
    x, y = km.positions(m, x0, y0, 1.0)
    _, _, dist = km.fault_motion(f, m.assembly.height_m, x, y, 1.0)
    wall = (dist > 0.5 * f.zone_m) & (dist < 0.5 * f.zone_m + 4 * R)  # the hanging wall along the zone
    hanging_top = y[wall].max()
    assert hanging_top - 3 * R <= e["y_top_m"] <= hanging_top + 2 * R


def test_a_trace_on_an_unscored_fault_cut_in_two_is_no_false_positive():
    """A fault of small throw (unscored) that a later one has cut in two: a measured trace along both
    pieces is neither right nor wrong, though neither piece alone holds 60 % of it."""
    a = km.Fault(2000.0, 60.0, 1, 60.0)  # throw 52 m: under 2 element diameters
    b = km.Fault(3800.0, 60.0, -1, 500.0)  # cuts it about halfway down
    m = km.Model(km.Assembly("cdem", walls=True, **BOX), (a, b), increments=2)
    pieces = [e["trace"] for e in km.expected_faults(m) if e["fault"] == 0]
    assert len(pieces) == 2
    along = np.vstack(pieces)
    share = [km._share_near(km._dense(along, 0.5 * R), km._dense(p, 0.5 * R), 3 * R) for p in pieces]
    assert max(share) < 0.6
    from shapely.geometry import LineString

    s = km.score_model(m, pd.DataFrame({"geometry": [LineString(along)]}))
    assert s["fp"] == 0 and s["tp"] == 0 and s["fn"] == s["expected"] >= 1


def test_one_trace_along_both_pieces_of_an_offset_fault_matches_one():
    """A scored fault that a later one cut in two, measured as one trace along both pieces: the trace lies
    on the fault (its pieces together), so it matches one piece and the other is a miss, not a false
    positive as well."""
    from shapely.geometry import LineString

    a = km.Fault(2000.0, 60.0, 1, 300.0)  # throw 260 m: scored
    b = km.Fault(3800.0, 60.0, -1, 500.0)
    m = km.Model(km.Assembly("cdem", walls=True, **BOX), (a, b), increments=2)
    ex = km.expected_faults(m)
    pieces = [e for e in ex if e["fault"] == 0]
    assert len(pieces) == 2 and all(e["scored"] for e in pieces)
    along = np.vstack([e["trace"] for e in pieces])
    rows = [{"geometry": LineString(t), "dip_deg": e["dip_deg"], "down_to": e["down_to"], "sense": e["sense"],
             "throw_m": e["throw_m"], "heave_m": e["heave_m"], "x_top_m": t[0, 0], "y_top_m": t[0, 1]}
            for t, e in ((along, pieces[0]), *((e["trace"], e) for e in ex if e["fault"] == 1))]
    s = km.score_model(m, pd.DataFrame(rows))
    assert (s["tp"], s["fp"], s["fn"]) == (1 + sum(e["fault"] == 1 and e["scored"] for e in ex), 0, 1)


def test_a_kinematic_wedge_is_measured_at_every_increment():
    """An imbricate wedge of known surface slope: at every increment after the frontal thrust has
    slipped two diameters, the surface slope within 1° and the front within 5 r, increment after
    increment."""
    checked = 0
    rng = np.random.default_rng(3)
    for _ in range(2):
        m = km.wedge_model(rng, small=True)
        res = structure(_run(m), "all", progress=False)
        for _, row in res.structure.iterrows():
            e = km.expected_wedge(m, row["increment"] / m.increments)
            if e["frontal_slip_d"] < 2.0:
                continue
            checked += 1
            assert abs(row["wedge_surface_slope_deg"] - e["surface_slope_deg"]) <= 1.0
            assert abs(row["front_x_m"] - e["front_x_m"]) <= 5 * m.assembly.radius_m
    assert checked >= 2


def test_a_broad_zone_between_rigid_walls_is_found_where_its_ridge_lies_off_its_middle():
    """Seed 7's model 51 of the benchmark: a reverse zone 9.7 diameters wide with 4.3 of slip, a normal
    fault beside it. Its ridge lies off the middle of its plateau, so one flank sample falls in the zone
    and its contrast reads 2.9, under ``broad_contrast`` (3); its walls are rigid (their offset grows by
    under 6 % 2 r farther out), so it is found, with the answer's dip. Without the rigid walls' rule
    (``rigid_contrast`` = ``broad_contrast``) it is not."""
    rng = np.random.default_rng(7)
    m = [km.random_model(rng) for _ in range(52)][51]
    r = m.assembly.radius_m
    broad = [e for e in km.expected_faults(m) if m.faults[e["fault"]].zone_m > 15 * r]
    assert len(broad) == 1 and broad[0]["sense"] == "reverse"
    run = _run(m)

    def matched(rules=None):
        faults = structure(run, "last", rules=rules, progress=False).faults
        pairs, _ = km.match_faults([np.asarray(g.coords) for g in faults["geometry"]], broad, r)
        return faults.iloc[pairs[0][0]] if pairs else None

    f = matched()
    assert f is not None and f["sense"] == "reverse" and abs(f["dip_deg"] - broad[0]["dip_deg"]) < 4.0
    assert matched(StructureRules(faults=FaultRules(rigid_contrast=3.0))) is None


def test_walls_are_rigid_where_they_carry_none_of_a_zone_s_slip():
    """A 20 m band across a 200 x 100 m grid (r = 1 m), its walls sampled 12 m either side of its middle and
    2 m farther out: slip confined to the band (with or without a faint strain of its walls, 0.4 %) is
    between rigid walls; the same band in a layer that shears throughout (its walls add 17 % over 2 m) is not."""
    from cdem_post.analysis.structures.faults import _walls_rigid
    from cdem_post.analysis.structures.image import ElementGrid

    grid = ElementGrid(0.0, 0.0, 1.0, np.zeros((100, 200), np.int32))
    y = grid.to_xy(np.arange(100), 0)[1][:, None] * np.ones((1, 200))
    band = 10.0 * np.clip((y - 40.0) / 20.0, 0.0, 1.0)  # 10 m of slip across y = 40-60 m
    points = np.column_stack([np.linspace(20.0, 180.0, 50), np.full(50, 50.0)])
    normals = np.tile([0.0, 1.0], (50, 1))
    fr = FaultRules()
    for ux, rigid in ((band, True), (band + 0.01 * y, True), (0.5 * y, False)):
        fields = {"ux": ux, "uy": np.zeros_like(ux)}
        assert _walls_rigid(fields, grid, points, normals, 12.0, 1.0, fr) is rigid


def test_a_seeded_subset_of_the_benchmark():
    """30 small random models of the benchmark (bench/structure_benchmark.py --small): recall and
    precision over the faults of throw >= 2 element diameters, and the errors' 95th percentiles, at
    what the analysis reaches today (docs/STRUCTURE.md §4; issue 32 asks 0.95, 0.95, 4°, 15 %, 20 %)."""
    rng = np.random.default_rng(11)
    tp = fn = fp = 0
    matches = []
    for _ in range(30):
        m = km.random_model(rng, small=True)
        s = km.score_model(m, structure(_run(m), "last", progress=False).faults)
        tp, fn, fp = tp + s["tp"], fn + s["fn"], fp + s["fp"]
        matches += s["matches"]
    recall, precision = tp / (tp + fn), tp / (tp + fp)
    assert tp + fn >= 25
    # today: recall 0.88 (38 of 43), precision 0.97, dip error median 0.6° (95th percentile 4.8°), throw
    # error median 2 % (12 %), heave error median 8 % (22 %), sense right 37 of 38
    assert recall >= 0.88 and precision >= 0.95
    dip = np.array([r["dip_error_deg"] for r in matches])
    throw = np.array([r["throw_error"] for r in matches])
    heave = np.array([r["heave_error"] for r in matches if np.isfinite(r["heave_error"])])
    assert np.median(dip) <= 1.0 and np.percentile(dip, 95) <= 5.0
    assert np.median(throw) <= 0.03 and np.percentile(throw, 95) <= 0.15
    assert np.median(heave) <= 0.08 and np.percentile(heave, 95) <= 0.25
    assert np.mean([r["sense_ok"] for r in matches]) >= 0.95
