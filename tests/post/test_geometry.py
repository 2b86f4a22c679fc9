"""Outline of a pile of disks: envelopes, exact edge loads, bulk area, scarps and voids."""

from __future__ import annotations

import numpy as np
import pytest

import cdem_post
from cdem_post.analysis.outline import critical_height, scarps, through_walls, voids
from cdem_post.shared.geometry import bulk_area, edge_load, envelope, surface_elements


def grid_pile(nx=40, ny=10, r=10.0, jitter=0.0, seed=0):
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(nx) * 2 * r + r, np.arange(ny) * 2 * r + r)
    x, y = gx.ravel(), gy.ravel()
    return x + rng.uniform(-jitter, jitter, x.size), y + rng.uniform(-jitter, jitter, x.size), np.full(x.size, r)


def test_envelope_of_one_disk_is_its_upper_half_circle():
    xs, top, owner, ds = envelope([0.0], [5.0], [2.0], side="top", spacing_m=0.01, bridge_m=0.0)
    assert xs[0] == pytest.approx(-2 + 0.5 * ds) and xs[-1] == pytest.approx(2 - 0.5 * ds)
    np.testing.assert_allclose(top, 5 + np.sqrt(4 - xs ** 2))
    assert (owner == 0).all()
    _, bottom, _, _ = envelope([0.0], [5.0], [2.0], side="bottom", spacing_m=0.01, bridge_m=0.0)
    np.testing.assert_allclose(bottom, 5 - np.sqrt(4 - xs ** 2))


@pytest.mark.parametrize("side", ["top", "bottom"])
def test_edge_load_is_exactly_pressure_times_edge_length(side):
    x, y, r = grid_pile(jitter=3.0)
    f = edge_load(x, y, r, np.ones(x.size, bool), 5e6, side)
    length = (x + r).max() - (x - r).min()
    assert abs(f.sum()) == pytest.approx(5e6 * length, rel=1e-12)
    loaded = np.flatnonzero(f)
    # only edge disks carry it, pushing inwards
    if side == "top":
        assert (f <= 0).all() and y[loaded].min() > y.max() - 4 * r[0]
    else:
        assert (f >= 0).all() and y[loaded].max() < y.min() + 4 * r[0]


def test_bulk_area_of_a_rectangle_of_touching_disks():
    x, y, r = grid_pile(nx=40, ny=10, r=10.0)
    area, length = bulk_area(x, y, r, spacing_m=0.05, bridge_m=0.0)
    assert length == pytest.approx(800.0)
    # the outline runs over the top and under the bottom row of half circles: 800 x 200 minus the
    # scallops between them (two rows of 40 × (2r·r − π r²/2))
    scallops = 2 * 40 * (2 * 10 * 10 - np.pi * 100 / 2)
    assert area == pytest.approx(800 * 200 - scallops, rel=1e-5)
    # bridging the scallops (the default) fills part of them, never more than all
    bridged, _ = bulk_area(x, y, r)
    assert 800 * 200 - scallops < bridged < 800 * 200


def test_surface_elements_are_the_highest_of_their_columns():
    rng = np.random.default_rng(0)
    x, y, r = rng.uniform(0, 1000, 400), rng.uniform(0, 300, 400), np.full(400, 10.0)
    top = surface_elements(x, y, r, np.ones(400, bool), 25.0)
    cols = np.floor((x - x.min()) / 25.0)
    assert top.size == np.unique(cols).size
    for t in top:
        assert y[t] + r[t] == pytest.approx((y + r)[cols == cols[t]].max())


def test_critical_height_of_the_papers_material():
    # C = 4 MPa, phi = 34 degrees, 2500 kg/m3: 4C/(rho g) tan(62) = 1227 m
    assert critical_height(4e6, 34.0) == pytest.approx(4 * 4e6 / (2500 * 9.81) * np.tan(np.radians(62)))
    assert 1200 < critical_height(4e6, 34.0) < 1250


def _run(x, y, r):
    return cdem_post.from_arrays([dict(x=x, y=y, radius=r, layer=np.ones(x.size, int))])


def test_a_vertical_cliff_is_a_scarp_of_its_height_and_a_slope_is_not():
    # a 400 m tall step in a pile of 10 m disks: columns 0..19 are 60 rows high, the rest 20 rows
    xs, ys = [], []
    for i in range(60):
        rows = 60 if i < 20 else 20
        xs += [i * 20.0 + 10] * rows
        ys += list(np.arange(rows) * 20.0 + 10)
    x, y = np.array(xs), np.array(ys)
    df = scarps(_run(x, y, np.full(x.size, 10.0)))
    # the free left side (1200 m), the step (800 m) and the free right side (400 m)
    np.testing.assert_allclose(df["height_m"], [1200.0, 800.0, 400.0], atol=40.0)
    assert (df["mean_dip_deg"] > 80).all()
    np.testing.assert_allclose(df.sort_values("x_start_m")["x_start_m"].iloc[1], 400.0, atol=40.0)
    # a wall holding the right side: that end is not a cliff
    wx, wy = np.full(20, 1210.0), np.arange(20) * 20.0 + 10
    run = cdem_post.from_arrays([dict(x=np.r_[x, wx], y=np.r_[y, wy], radius=np.full(x.size + 20, 10.0),
                                      layer=np.r_[np.ones(x.size, int), np.zeros(20, int)])])
    np.testing.assert_allclose(scarps(run)["height_m"], [1200.0, 800.0], atol=40.0)
    # a 30-degree ramp has no scarp
    xs, ys = [], []
    for i in range(100):
        top = 200 + i * 20.0 * np.tan(np.radians(30))
        col = np.arange(10.0, top, 20.0)
        xs += [i * 20.0 + 10] * col.size
        ys += list(col)
    x, y = np.array(xs), np.array(ys)
    ramp = scarps(_run(x, y, np.full(x.size, 10.0)))
    # the free ends of the ramp (200 m and 1350 m high) are cliffs; the 30-degree slope between has none
    assert len(ramp) == 2 and ((ramp["x_start_m"] < 0) | (ramp["x_start_m"] > 1900)).all()


def test_an_enclosed_gap_is_a_void_and_pores_are_not():
    x, y, r = grid_pile(nx=40, ny=20, r=10.0)
    assert voids(_run(x, y, r)).empty  # the pores between touching disks are not voids
    hole = (np.hypot(x - 400, y - 200) < 80)
    df = voids(_run(x[~hole], y[~hole], r[~hole]))
    assert len(df) == 1
    assert df["x_m"].iloc[0] == pytest.approx(400, abs=15) and df["y_m"].iloc[0] == pytest.approx(200, abs=15)
    assert 150 < df["diameter_m"].iloc[0] < 220


def test_an_element_behind_a_lateral_wall_is_found_and_the_base_is_not_a_wall():
    """A box (base row, two columns of wall elements) around a pile: nothing is through a wall until
    one element is moved behind the right wall at its foot; a base row reaching far beyond the
    walls (a detachment's) is no column."""
    x, y, r = grid_pile(nx=20, ny=8, r=10.0)
    bx = np.arange(-30, 80) * 20.0 - 400.0  # the base, 1.6 km beyond each side
    by = np.full(bx.size, -10.0)
    lx, rx = np.full(12, -10.0), np.full(12, 410.0)
    ly = np.arange(12) * 20.0 - 10.0
    wx, wy = np.r_[bx, lx, rx], np.r_[by, ly, ly]

    def run_of(fx, fy):
        n, m = fx.size, wx.size
        return cdem_post.from_arrays([dict(x=np.r_[fx, wx], y=np.r_[fy, wy], radius=np.full(n + m, 10.0),
                                           layer=np.r_[np.ones(n, int), np.zeros(m, int)])])

    assert through_walls(run_of(x, y)).empty
    x2 = x.copy()
    x2[3] = 430.0  # behind the right wall, in its lowest rows
    df = through_walls(run_of(x2, y))
    assert df["element"].tolist() == [3] and df["side"].tolist() == ["right"]
    x2[5] = -60.0
    assert sorted(through_walls(run_of(x2, y))["side"]) == ["left", "right"]
    assert through_walls(_run(x, y, r)).empty  # no walls at all
    keep = np.r_[np.ones(x.size + bx.size + 12, bool), np.zeros(12, bool)]  # the right wall removed
    one = run_of(x2, y)[0]
    only_left = cdem_post.from_arrays([dict(x=one.x[keep], y=one.y[keep], radius=one.radius[keep],
                                            layer=one.layer[keep])])
    assert through_walls(only_left)["side"].tolist() == ["left"]
