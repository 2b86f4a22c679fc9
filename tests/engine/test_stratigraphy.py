"""Mechanical stratigraphy, overburden, erosion and tall walls."""

from __future__ import annotations

import numpy as np
import pytest

import cdem_post
from cdem_engine.processes import Overburden
from cdem_engine.runtime import read_runtime
from cdem_engine.simulation import Simulation
from cdem_post.errors import CdemInputError
from cdem_post.render.elements import weak_mask

TINY = ["width=3", "height=1.5", "unit_scaling=100", "total_time=45", "equilibration_time=15", "display_interval=2"]


def sim_of(*extra, folder):
    s = Simulation(read_runtime(None, TINY + list(extra)), folder)
    s.initialise()
    return s


def test_weak_lower_interval_has_reduced_friction_and_density(tmp_path):
    s = sim_of("weak_interval=lower", "weak_portion=25", "weak_strength=40", "weak_density=80", folder=tmp_path / "w")
    free = ~s.state.wall
    weak = s.state.weak
    assert set(np.unique(s.state.layer[weak])) == set(range(1, 7))  # 25 % of 24 layers
    np.testing.assert_allclose(s.state.mu_scale[weak], 0.4)
    np.testing.assert_allclose(s.state.mu_scale[free & ~weak], 1.0)
    mass = 1 / s.state.inv_mass[free]
    expect = 2500 * np.pi * s.state.radius[free] ** 2 * np.where(weak[free], 0.8, 1.0)
    np.testing.assert_allclose(mass, expect)
    params = cdem_post.open(tmp_path / "w", use_store=False).parameters
    assert params["weak_interval"] == "lower" and params["weak_portion"] == 25 and params["weak_elements"] == weak.sum()
    # the post-processor draws exactly these elements semi-transparent
    inc = cdem_post.open(tmp_path / "w", use_store=False)[0]
    np.testing.assert_array_equal(weak_mask(inc, params), s.state.by_identity(weak))


def test_weak_bonded_interval_scales_the_breaking_strain(tmp_path):
    s = sim_of("material=bonded", "weak_interval=upper", "weak_portion=50", "weak_strength=30", folder=tmp_path / "b")
    assert set(np.unique(s.state.layer[s.state.weak])) == set(range(13, 25))
    np.testing.assert_allclose(s.state.strength_scale[s.state.weak], 0.3)
    np.testing.assert_allclose(s.state.mu_scale, 1.0)


def test_layered_friction(tmp_path):
    s = sim_of("friction=0.5", "layered_friction=0.1", folder=tmp_path / "l")
    layered = np.isin(s.state.layer, [5, 6, 7, 8, 13, 14, 15, 16, 21, 22, 23, 24]) & ~s.state.wall
    np.testing.assert_allclose(s.state.mu_scale[layered], 0.2)
    np.testing.assert_allclose(s.state.mu_scale[~layered], 1.0)


@pytest.mark.parametrize("extra, words", [
    (["layered_friction=0.1", "weak_interval=lower"], "exclude each other"),
    (["layered_friction=0.1", "material=bonded"], "granular"),
    (["layered_friction=0.1", "friction=0"], "friction > 0"),
    (["weak_interval=lower", "weak_portion=0"], "weak_portion > 0"),
    (["weak_density=30"], "allowed range 50 to 100"),
])
def test_exclusivity_and_range_errors(extra, words):
    with pytest.raises(CdemInputError, match=words):
        read_runtime(None, TINY + extra)


def test_bonded_flexural_slip_bonds_only_within_layers(tmp_path):
    s = sim_of("material=bonded", "flexural_slip=true", folder=tmp_path / "f")
    s.advance(s.derived.steps_equilibration, False)
    s.step = s.derived.steps_equilibration
    s.end_of_equilibration()
    slots = np.arange(s.state.K)[None, :] < s.state.nbn[:, None]
    bonded = slots & ((s.state.flags & 2) != 0)
    i, k = np.nonzero(bonded)
    j = s.state.nb[i, k]
    assert i.size > 20
    assert (s.state.layer[i] == s.state.layer[j]).all()
    # exactly the free pairs touching (within 0.1 %) inside a layer are bonded, none across layers
    st = s.state
    jj = np.where(slots, st.nb, 0)
    d = np.hypot(st.x[jj] - st.x[:, None], st.y[jj] - st.y[:, None])
    touching = slots & (d <= (st.radius[:, None] + st.radius[jj]) * (1 + 1e-3)) & ~st.wall[:, None] & ~st.wall[jj]
    np.testing.assert_array_equal(bonded, touching & (st.layer[jj] == st.layer[:, None]))
    assert (touching & (st.layer[jj] != st.layer[:, None])).sum() > 5  # there were pairs across layers to leave


def test_overburden_forces_sum_to_pressure_times_surface_length():
    rng = np.random.default_rng(0)
    gx, gy = np.meshgrid(np.arange(50) * 20.0 + 10, np.arange(15) * 20.0 + 10)
    x, y = gx.ravel() + rng.uniform(-3, 3, gx.size), gy.ravel() + rng.uniform(-3, 3, gx.size)
    r = np.full(x.size, 10.0)
    elements = type("Elements", (), dict(x=x, y=y, radius=r))
    ey = Overburden(2e6, 0).load(elements, 0, np.ones(x.size, bool))
    assert (ey <= 0).all()
    assert -ey.sum() == pytest.approx(2e6 * ((x + r).max() - (x - r).min()), rel=1e-12)
    # only elements of the top row carry it
    loaded = np.flatnonzero(ey)
    assert y[loaded].min() > 14 * 20.0 - 10


def test_overburden_loads_the_surface_in_a_run(tmp_path):
    s = sim_of("overburden_pressure=5e6", folder=tmp_path / "o")
    s.apply_operations(s.derived.steps_equilibration)  # full pressure
    load = -s.state.fy_ext.sum()
    free = ~s.state.wall & s.state.active
    assert load == pytest.approx(5e6 * ((s.state.x + s.state.radius)[free].max() - (s.state.x - s.state.radius)[free].min()), rel=1e-12)
    overburden = Overburden(5e6, s.derived.steps_equilibration)
    assert overburden.pressure(0) == 0.0 and overburden.pressure(s.derived.steps_equilibration) == 5e6


def test_eroded_elements_are_above_the_base_level_and_stay_absent(tmp_path):
    base = 110.0
    sim = Simulation(read_runtime(None, TINY + [f"erosion_base_level={base}", "boundary=reverse-fault",
                                                "fault_dip=45"]), tmp_path / "e")
    sim.run(progress=False)
    run = cdem_post.open(tmp_path / "e", use_store=False)
    gone_at = {}
    for inc in run:
        absent = ~inc.present & ~inc.is_wall
        for k in np.flatnonzero(absent):
            gone_at.setdefault(k, inc.index)
        if inc.index >= 2:
            assert (inc.y[inc.present & ~inc.is_wall] <= base + 1.0).all()  # nothing stays up there
    assert gone_at, "the reverse fault lifted nothing above the base level"
    for k, first in gone_at.items():  # once eroded, absent in every later increment
        assert all(not run[i].present[k] for i in range(first, len(run)))
        assert run[first].radius[k] == 0.0
        prev = run[first - 1]
        assert prev.y[k] > base - 2 * sim.derived.max_radius_m  # it was near or above the base level


def test_tall_walls(tmp_path):
    short = sim_of(folder=tmp_path / "s")
    tall = sim_of("tall_walls=true", folder=tmp_path / "t")
    for s, factor in ((short, 1), (tall, 2)):
        left = s.state.group == s.group_names.index("left")
        assert s.state.y[left].max() == pytest.approx(factor * s.derived.height_m + 2 * s.derived.max_radius_m, abs=2 * s.boundary.rw)
