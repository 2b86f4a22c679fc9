"""Listric and irregular faults: the trace, the footwall, and both kinematics."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cdem_post
from cdem_engine.boundaries import NonPlanarFault, Polyline, listric_trace, read_fault_file
from cdem_engine.runtime import read_runtime
from cdem_engine.simulation import Simulation
from cdem_post.errors import CdemInputError

TINY = ["width=3", "height=1.5", "unit_scaling=100", "total_time=45", "equilibration_time=15", "display_interval=2",
        "fault_dip=30", "fault_position=0.2", "wall_friction=0"]


def test_listric_trace_dips():
    x, y = listric_trace(1000.0, 5000.0, 30.0)
    assert y[0] == 5000.0 and y[-1] == 0.0 and np.all(np.diff(y) < 0) and np.all(np.diff(x) > 0)
    dips = np.degrees(np.arctan2(-np.diff(y), np.diff(x)))
    assert dips[0] == pytest.approx(90.0, abs=1.0) and dips[-1] == pytest.approx(30.0, abs=1.0)
    assert np.all(np.diff(dips) < 0)  # flattening with depth


@pytest.mark.parametrize("kin", ["constant-heave", "constant-displacement"])
def test_wall_follows_the_trace_and_the_footwall_is_gone(tmp_path, kin):
    sim = Simulation(read_runtime(None, TINY + [f"listric={kin}"]), tmp_path / kin)
    sim.initialise()
    b = sim.boundary
    assert isinstance(b, NonPlanarFault)
    fault = np.isin(sim.state.group, [k for k, n in enumerate(sim.group_names) if n.startswith("fault")]) & sim.state.wall
    on = (sim.state.y[fault] >= 0) & (sim.state.y[fault] <= sim.derived.height_m)
    np.testing.assert_allclose(b.trace.distance(sim.state.x[fault][on], sim.state.y[fault][on]), 0.0, atol=1e-6)
    free = ~sim.state.wall
    trace_x = b.trace.x_at_height(np.clip(sim.state.y[free], 0, sim.derived.height_m))
    assert (sim.state.x[free] > trace_x).all()  # nothing left in the footwall
    assert (b.trace.distance(sim.state.x[free], sim.state.y[free]) >= sim.state.radius[free] + b.rw - 1e-9).all()


def test_constant_heave_kinematics(tmp_path):
    sim = Simulation(read_runtime(None, TINY + ["listric=constant-heave"]), tmp_path / "h")
    sim.run(progress=False)
    run = cdem_post.open(tmp_path / "h", use_store=False)
    heave = sim.derived.boundary_velocity_m_per_s * sim.derived.dt_s * (sim.steps_run - sim.derived.steps_equilibration)
    fault = sim.state.ident[sim.state.group == sim.group_names.index("fault")]
    base = sim.state.ident[sim.state.group == sim.group_names.index("base")]
    np.testing.assert_allclose(run[-1].x[fault] - run[1].x[fault], -heave, atol=2e-6)
    np.testing.assert_allclose(run[-1].y[fault] - run[1].y[fault], 0.0, atol=1e-9)
    drop = heave * math.tan(sim.boundary.lowermost_dip)
    np.testing.assert_allclose(run[-1].y[base] - run[1].y[base], -drop, atol=2e-6)
    assert run[-1].displacement == pytest.approx(heave, rel=1e-6)


def test_constant_displacement_kinematics(tmp_path):
    sim = Simulation(read_runtime(None, TINY + ["listric=constant-displacement", "wall_friction=0.3"]), tmp_path / "d")
    sim.run(progress=False)
    run = cdem_post.open(tmp_path / "d", use_store=False)
    b = sim.boundary
    D = run[-1].displacement
    rows = np.array([sim.state.ident[sim.state.group == k][0] for k in b.fault_groups])
    tx, ty = b.sheet.at(np.clip(b.fault_s0 + D, 0, b.sheet.length))
    np.testing.assert_allclose(run[-1].x[rows], tx, atol=1e-3)  # slid along the trace by D
    np.testing.assert_allclose(run[-1].y[rows], ty, atol=1e-3)
    base = sim.state.ident[sim.state.group == sim.group_names.index("base")]
    low = b.lowermost_dip
    np.testing.assert_allclose(run[-1].x[base] - run[1].x[base], D * math.cos(low), atol=2e-6)
    np.testing.assert_allclose(run[-1].y[base] - run[1].y[base], -D * math.sin(low), atol=2e-6)


def test_inverted_listric_fault_returns(tmp_path):
    sim = Simulation(read_runtime(None, TINY + ["listric=constant-heave", "inversion_at=0.5", "display_interval=1"]),
                     tmp_path / "i")
    sim.run(progress=False)
    run = cdem_post.open(tmp_path / "i", use_store=False)
    fault = sim.state.ident[sim.state.group == sim.group_names.index("fault")]
    v_dt = sim.derived.boundary_velocity_m_per_s * sim.derived.dt_s
    net = v_dt * ((sim.inversion_step - sim.derived.steps_equilibration) - (sim.steps_run - sim.inversion_step))
    np.testing.assert_allclose(run[-1].x[fault] - run[1].x[fault], -net, atol=2e-6)


def test_irregular_fault_file(tmp_path):
    f = tmp_path / "fault.txt"
    f.write_text("# x y (m)\n100 150\n120 100\n180 50\n260 0\n")
    x, y = read_fault_file(f, 300.0, 150.0)
    assert y[0] == 150.0 and y[-1] == 0.0
    sim = Simulation(read_runtime(None, TINY + ["listric=constant-heave", f"fault_file={f}"]), tmp_path / "irr")
    sim.initialise()
    fault = sim.state.group == sim.group_names.index("fault")
    on = fault & (sim.state.y >= 0) & (sim.state.y <= 150)
    np.testing.assert_allclose(Polyline(x, y).distance(sim.state.x[on], sim.state.y[on]), 0.0, atol=1e-6)


@pytest.mark.parametrize("text, words", [
    ("100 150\n400 50\n", "outside"),
    ("100 150\n120 100\n140 110\n200 0\n", "ordered from the top down"),
    ("100 150\n200 50\n200 100\n100 50\n150 0\n", "crosses itself"),
    ("100 150 3\n", "two columns"),
    ("100 150\n", "at least two"),
])
def test_bad_fault_files(tmp_path, text, words):
    f = tmp_path / "bad.txt"
    f.write_text(text)
    with pytest.raises(CdemInputError, match=words):
        read_fault_file(f, 300.0, 150.0)


def test_listric_key_rules():
    with pytest.raises(CdemInputError, match="normal fault"):
        read_runtime(None, TINY + ["listric=constant-heave", "boundary=detachment"])
    with pytest.raises(CdemInputError, match="give the kinematics"):
        read_runtime(None, TINY + ["fault_file=x.txt"])
