"""Engine runs on tiny assemblies: constants, walls, damping, stress, resume, determinism, errors."""

from __future__ import annotations

import copy as copy_module
import filecmp
import json
import math
import os

import numba
import numpy as np
import pytest

import cdem_post
from cdem_engine import kernels, simulation
from cdem_engine.cli import main as engine_main
from cdem_engine.constants import KN_TABLE1, derive
from cdem_engine.records import LAW_CODES, MODEL_CODES, material, walls as walls_record
from cdem_engine.runtime import read_runtime
from cdem_engine.scenarios import scenario_parameters
from cdem_engine.simulation import Simulation
from cdem_engine.state import State
from cdem_post.cli import main as post_main
from cdem_post.errors import CdemInputError
from tests.engine.resume import assert_same_files, kill_and_resume

TINY = ["width=3", "height=1.5", "unit_scaling=100", "total_time=45", "equilibration_time=15",
        "display_interval=2", "cohesion=2e7"]


def tiny(*extra):
    return read_runtime(None, TINY + list(extra))


def test_table1_constants_at_1000m():
    d = derive(scenario_parameters("default"))
    assert d.kn_n_per_m == KN_TABLE1 and d.ks_n_per_m == KN_TABLE1
    m_min = 2500 * math.pi * 50.0 ** 2
    assert d.min_mass_kg == pytest.approx(m_min)
    assert d.dt_s == pytest.approx(0.25 * math.sqrt(m_min / KN_TABLE1))
    assert d.damping_ns_per_m == pytest.approx(d.dt_s * 3.0e9)
    assert d.boundary_velocity_m_per_s == pytest.approx(25 * d.dt_s)
    assert d.radii_m == (50.0, 75.0, 100.0, 125.0)


def test_eq5_constants_below_1000m_and_opt_out():
    d = derive(read_runtime(None, ["unit_scaling=200"]))
    r_avg = np.mean([10.0, 15.0, 20.0, 25.0])
    assert d.kn_n_per_m == pytest.approx(r_avg * 19944125.80)
    assert d.damping_ns_per_m == pytest.approx(r_avg * 1091596.58)
    assert d.dt_s == pytest.approx(0.25 * math.sqrt(2500 * math.pi * 10.0 ** 2 / d.kn_n_per_m))
    d2 = derive(read_runtime(None, ["unit_scaling=200", "modify_constants_by_unit_scaling=false"]))
    assert d2.kn_n_per_m == KN_TABLE1 and d2.damping_ns_per_m == pytest.approx(d2.dt_s * 3.0e9)
    half = derive(read_runtime(None, ["half_radii=true"]))
    assert half.radii_m == (25.0, 37.5, 50.0, 62.5)


def test_contact_cohesion_goes_with_contact_size_and_not_with_the_radii_option():
    # R_ref = the number-mean default radius (fractions 34.1/36.9/13.0/16.0 % of 50/75/100/125 m)
    r_ref = 0.341 * 50 + 0.369 * 75 + 0.130 * 100 + 0.160 * 125
    for over in ([], ["half_radii=true"], ["unit_scaling=200"]):
        d = derive(read_runtime(None, over))
        scale = 0.2 if over == ["unit_scaling=200"] else 1.0
        assert d.cohesion_per_size_per_m == pytest.approx(0.5 / (r_ref * scale))
    assert derive(read_runtime(None, ["cohesion_size=fixed"])).cohesion_per_size_per_m == 0.0


def test_the_verlet_skin_covers_the_tensile_reach_of_the_largest_contact(tmp_path):
    # tensile cohesion holds a pair apart up to Kn (d - R) = its C0; with cohesion_size = contact the
    # largest pair (two 125 m elements) holds C0 x 250 / (2 x 77.7): the skin must reach that far
    p = read_runtime(None, ["cohesion_law=tensile-normal", "cohesion=5e10", "total_time=100",
                            "equilibration_time=5", "display_interval=10"])
    d = derive(p)
    sim = Simulation(p, tmp_path / "run")
    sim.initialise(write=False, progress=False)
    assert sim.state.margin >= 5e10 * 250.0 * d.cohesion_per_size_per_m / d.kn_n_per_m


def test_paper_runtimes_give_the_paper_displacements():
    # biaxial at 1000 m: 2220 - 800 s reach axial strain 0.2 of the 5 km sample
    p = scenario_parameters("biaxial")
    d = derive(p)
    assert d.boundary_velocity_m_per_s * (p.total_time - p.equilibration_time) / d.height_m == pytest.approx(0.2, rel=2e-3)
    # the fold-and-thrust belt: 7.5 km of shortening in 21,290 s
    p = scenario_parameters("fold-thrust-belt")
    d = derive(p)
    assert d.boundary_velocity_m_per_s * (p.total_time - p.equilibration_time) == pytest.approx(7500, rel=2e-3)


@pytest.mark.parametrize("text, words", [
    ("widht = 3\n", "unknown key 'widht'"),
    ("width = 300\n", "allowed range 2 to 100"),
    ("friction = lots\n", "expected a number"),
    ("half_radii = maybe\n", "expected true or false"),
    ("width = 3\nwidth = 4\n", "set twice"),
    ("boundary = rift\n", "expected one of"),
    ("total_time = 10\nequilibration_time = 20\n", "must be shorter"),
    ("listric = ramp\n", "expected one of"),
    ("this is not a key value line\n", "expected 'key = value'"),
    ("boundary = biaxial\n", "without gravity"),
])
def test_bad_runtime_files(tmp_path, text, words):
    path = tmp_path / "runtime.txt"
    path.write_text("# a runtime file\n" + text)
    with pytest.raises(CdemInputError, match=words) as err:
        read_runtime(path)
    assert err.value.path == str(path) or "line" in str(err.value)


def test_cli_errors_exit_2(tmp_path, capsys):
    assert engine_main(["run", "--out", str(tmp_path / "x"), "--set", "width=1"]) == 2
    assert "allowed range" in capsys.readouterr().err


def test_init_prints_a_runtime_that_reads_back(tmp_path, capsys):
    from cdem_engine.scenarios import SCENARIOS

    brief_names = {"default", "normal-fault", "reverse-fault", "caldera", "piston", "detachment", "repose-collapse",
                   "biaxial", "listric", "irregular-fault", "flexural-slip", "weak-substrate", "growth-normal-fault",
                   "fold-thrust-belt", "growth-fold-thrust-belt"}
    assert brief_names <= set(SCENARIOS)  # every set-up of BRIEF §3b
    for name in sorted(SCENARIOS):
        assert engine_main(["init", "--scenario", name]) == 0
        text = capsys.readouterr().out
        path = tmp_path / f"{name}.txt"
        path.write_text(text)
        assert read_runtime(path) == scenario_parameters(name)


def test_damping_decays_a_free_element_exactly():
    # one free element, no contacts: v' = -nu v / m, integrated by the damped half kicks
    n = 1
    x, y = np.zeros(n), np.zeros(n)
    vx, vy = np.array([1.0]), np.zeros(n)
    m, nu, dt = 2.0e6, 1.0e6, 0.01
    state = State(dict(x=x, y=y, vx=vx, vy=vy, radius=np.ones(n), inv_mass=np.array([1.0 / m]), layer=np.ones(n)),
                  K=1, margin=0.0)
    e, walls, motion = state.elements(), walls_record(np.zeros(1), np.zeros(1)), (nu, 0.0, 0.0, dt)
    for _ in range(1000):
        kernels.kick_drift(e, walls, motion, 1, True)
        kernels.kick_drift(e, walls, motion, 1, False)
    vx = state.vx
    # each half kick divides v by (1 + nu dt / 2m): stable for any step, and within 1 % of exp(-nu t / m)
    assert vx[0] == pytest.approx((1 + nu * dt / (2 * m)) ** -2000, rel=1e-12)
    assert vx[0] == pytest.approx(math.exp(-nu * 10.0 / m), rel=1e-2)


def test_kinetic_energy_decays_in_a_packed_box(tmp_path):
    sim = Simulation(tiny("gravity=0"), tmp_path / "ke")
    sim.initialise()
    rng = np.random.default_rng(0)
    free = ~sim.state.wall
    sim.state.vx[free] = rng.normal(0, 1.0, free.sum())
    sim.state.vy[free] = rng.normal(0, 1.0, free.sum())
    mass = 1 / sim.state.inv_mass[free]

    def ke():
        return 0.5 * np.sum(mass * (sim.state.vx[free] ** 2 + sim.state.vy[free] ** 2))

    energies = [ke()]
    for _ in range(6):
        sim.advance(200, False)
        energies.append(ke())
    assert all(b < a for a, b in zip(energies, energies[1:]))
    assert energies[-1] < 0.05 * energies[0]


def test_settled_layer_stress_grows_like_rho_g_depth(tmp_path):
    p = read_runtime(None, ["width=5", "height=2.5", "unit_scaling=100", "total_time=95", "equilibration_time=90",
                            "display_interval=1", "calculate_stress=true", "cohesion=0", "friction=0.3"])
    sim = Simulation(p, tmp_path / "settle")
    sim.initialise()
    sim.advance(sim.derived.steps_equilibration, stress_at_end=True)
    free = ~sim.state.wall
    top = np.percentile(sim.state.y[free] + sim.state.radius[free], 99)
    depth = top - sim.state.y[free]
    deep = depth > 40  # below the loose top layers
    slope = np.polyfit(depth[deep], sim.state.syy[free][deep], 1)[0]
    assert slope == pytest.approx(p.density * p.gravity, rel=0.25)


@pytest.fixture(scope="module")
def normal_fault_run(tmp_path_factory):
    os.environ.setdefault("CDEM_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "assembly-cache"))
    folder = tmp_path_factory.mktemp("nf") / "run"
    sim = Simulation(tiny("calculate_stress=true"), folder)
    sim.run(progress=False)
    return sim, folder


def test_run_folder_contents(normal_fault_run):
    sim, folder = normal_fault_run
    names = set(os.listdir(folder))
    assert {"runtime.txt", "model_parameters.txt", "assembly.txt", "run_complete.txt", "modelresults0.txt"} <= names
    run = cdem_post.open(folder, use_store=False)
    assert len(run) == sim.increments_after + 2 == sim.summary()["increments"]
    assert run.equilibration_increment == 1
    assert run[0].columns == ("x", "y", "radius", "layer", "sxx", "syy", "sxy")
    first = open(folder / "modelresults3.txt").readline().split()
    assert first[:3] == ["#", "increment", "3"] and int(first[-1]) == len(run[3])
    for k in range(2, len(run)):
        assert run[k].displacement == pytest.approx((k - 1) * 2.0, rel=2e-3)  # display interval 2 m
        assert run[k].step == sim.derived.steps_equilibration + (k - 1) * sim.steps_per_increment
    assert (run[-1].layer[run[-1].is_wall] == 0).all() and set(run[-1].layer[~run[-1].is_wall]) <= set(range(1, 25))


def test_walls_move_exactly_by_the_velocity_rule(normal_fault_run):
    sim, folder = normal_fault_run
    k = sim.group_names.index("base_hanging_wall")
    run = cdem_post.open(folder, use_store=False)
    rows = sim.state.ident[sim.state.group == k]  # identities: the rows of the files
    v = sim.derived.boundary_velocity_m_per_s
    dip = math.radians(sim.params.fault_dip)
    steps = sim.steps_run - sim.derived.steps_equilibration
    ux = run[-1].x[rows] - run[1].x[rows]
    uy = run[-1].y[rows] - run[1].y[rows]
    np.testing.assert_allclose(ux, v * sim.derived.dt_s * steps * math.cos(dip), atol=2e-6)
    np.testing.assert_allclose(uy, -v * sim.derived.dt_s * steps * math.sin(dip), atol=2e-6)
    foot = sim.state.ident[sim.state.group == sim.group_names.index("base_footwall")]
    np.testing.assert_array_equal(run[-1].x[foot], run[0].x[foot])


def test_engine_folder_imports(normal_fault_run, capsys):
    _, folder = normal_fault_run
    assert post_main(["import", str(folder), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["equilibration_increment"] == 1 and doc["columns"][-1] == "sxy"


def test_resume_equals_uninterrupted(normal_fault_run, tmp_path):
    sim_full, full = normal_fault_run
    folder = tmp_path / "killed"
    kill_and_resume(TINY + ["calculate_stress=true"], folder, 3)
    assert_same_files(full, folder, [f"modelresults{k}.txt" for k in range(sim_full.increments_after + 2)])


@pytest.mark.parametrize("rebuilds, material, stress", [(False, (), False), (True, (), False),
                                                       (False, ("flexural_slip=true", "first_slip=false"), True)])
def test_run_steps_is_the_velocity_verlet_sequence_of_the_kernels(tmp_path, rebuilds, material, stress):
    # run_steps makes each step one pass (a Newton block's forces, then its kicks and drift into the
    # other half of a double buffer): the result must be that of the plain sequence kick+drift,
    # rebuild when two elements can have closed by the skin, forces, half kick, bit for bit; an absent element
    # stays where it was through the double buffer (7 steps: the result comes back from its other half).
    # run_steps compiles the law of a plain material alone (kernels.plain_material), contact_forces the
    # general one: the same arithmetic, so the same bits. With the stress, the last step's
    # forces carry it (run_steps computes them with contact_forces, in place)
    sim = Simulation(tiny(*material), tmp_path / "vv")
    assert kernels.plain_material(sim.material) == kernels.PLAIN
    sim.initialise()
    rng = np.random.default_rng(1)
    free = ~sim.state.wall
    sim.state.vx[free] = rng.normal(0, 0.05, free.sum())
    sim.state.vy[free] = rng.normal(0, 0.05, free.sum())
    gone = np.flatnonzero(free)[[3, 40]]
    sim.state.remove(np.isin(np.arange(sim.state.n), gone))
    sim._forces_now()
    d = sim.derived
    margin = sim.state.margin
    if rebuilds:  # one element fast enough to move more than the skin in a step: rebuilds inside the steps
        sim.state.vx[np.flatnonzero(free)[7]] = 5.0 * margin / d.dt_s
    else:
        margin = 100.0 * margin  # a skin wide enough that no rebuild falls inside the steps
    gvx, gvy = sim.group_velocities(rest=True)
    walls = sim.walls(gvx, gvy)
    motion = (d.damping_ns_per_m, 0.0, -sim.params.gravity, d.dt_s)
    copy = copy_module.deepcopy(sim.state)
    x0, y0 = sim.state.x.copy(), sim.state.y.copy()
    # the whole list at every rebuild, as below (partial rebuilds: the next test)
    done, most, _ = kernels.run_steps(7, False, copy.elements(), copy.other_elements(), copy.contacts(), copy.spare(),
                                      sim.material, walls, motion, margin, copy.slack, stress, partial=False)
    assert (done, most) == (7, 0)
    s = sim.state
    e, c = s.elements(), s.contacts()
    built = 0
    for k in range(7):
        if kernels.kick_drift(e, walls, motion, 1, True) > margin:
            assert kernels.rebuild_list(e, c, s.spare(), margin, s.slack) <= s.K
            built += 1
        kernels.contact_forces(e, c, sim.material, walls, d.dt_s, stress and k == 6)
        kernels.kick_drift(e, walls, motion, 1, False)
    # run_steps builds each new list into the spare and swaps the two: an odd count of rebuilds (5 here)
    # leaves the list in the spare, and it must come back into the caller's arrays
    assert (built >= 2 and built % 2 == 1) if rebuilds else (built == 0)
    assert not stress or np.abs(s.sxx).max() > 0.0
    for name in ("x", "y", "vx", "vy", "fx", "fy", "xs", "flags", "nb", "nbn", "x_ref") + ("sxx", "syy", "sxy") * stress:
        assert getattr(copy, name).tobytes() == getattr(s, name).tobytes(), name
    assert np.abs(s.x - x0).max() > 0.0 and np.abs(s.fx).max() > 0.0  # the elements moved and touch
    assert np.array_equal(copy.x[gone], x0[gone]) and np.array_equal(copy.y[gone], y0[gone])


def shaken(folder, sd: float, seed: int, *extra):
    """The tiny model set up, its free elements given random velocities (normal, ``sd`` m/s); (the run, the free
    elements' rows)."""
    sim = Simulation(tiny(*extra), folder)
    sim.initialise()
    free = np.flatnonzero(~sim.state.wall)
    rng = np.random.default_rng(seed)
    sim.state.vx[free] = rng.normal(0, sd, free.size)
    sim.state.vy[free] = rng.normal(0, sd, free.size)
    return sim, free


def test_partial_rebuilds_of_the_list_give_the_same_bits_as_whole_ones(tmp_path):
    """kernels._rebuild: where few elements moved, only the rows near them are rebuilt (and the step loop rebuilds
    sooner, the margin less the slack); the forces see the same touching pairs in the same order, so the run is
    the same to the bit as one that rebuilds the whole list every time, while its list differs."""
    sim, free = shaken(tmp_path / "partial", 0.02, 5)
    s0 = sim.state
    left = free[s0.x[free] < s0.x[free].min() + 40.0]  # a few fast elements at one end of the box
    s0.vx[left[:6]] = 40.0
    s0.vy[left[:6]] = 30.0
    sim._forces_now()
    d = sim.derived
    walls = sim.walls(*sim.group_velocities(rest=True))
    motion = (0.0, 0.0, -sim.params.gravity, d.dt_s)
    runs = []
    for partial in (True, False):
        s = copy_module.deepcopy(s0)
        slacks, builds = [], 0
        for _ in range(80):
            done, most, built = kernels.run_steps(5, False, s.elements(), s.other_elements(), s.contacts(),
                                                  s.spare(), sim.material, walls, motion, s.margin, s.slack, True,
                                                  partial=partial)
            assert (done, most) == (5, 0)
            slacks.append(float(s.slack[0]))
            builds += built
        runs.append((s, slacks, builds))
    (a, slack_a, built_a), (b, slack_b, built_b) = runs
    assert max(slack_a) == kernels.PARTIAL_SLACK * a.margin and max(slack_b) == 0.0  # partial rebuilds were made
    assert min(slack_a) == 0.0  # and whole ones (where the rows near the moved elements were too many)
    assert built_a > built_b > 0  # (sooner, so more of them)
    assert not np.array_equal(a.x_ref, b.x_ref)  # the lists were built at other moments
    for name in ("x", "y", "vx", "vy", "fx", "fy", "sxx", "syy", "sxy"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert np.abs(a.x - s0.x).max() > 3 * a.margin  # the fast elements went several margins


def test_the_steps_skip_unit_factors_and_zero_external_forces_to_the_bit(tmp_path):
    """Where every friction and strength factor is 1 and no element has an external force, the kernels read
    neither array (kernels.any_scaled, any_external): a product with 1 and a sum with 0 change no bit, so the
    run is the one that reads them (made to by an absent element's factors and force, which act on nothing)."""
    sim, free = shaken(tmp_path / "unit", 0.5, 2, "calculate_stress=true")
    s0 = sim.state
    gone = free[10]
    s0.remove(np.arange(s0.n) == gone)
    s0.rebuild(renumber=False)
    s0.flags[np.arange(s0.K)[None, :] < s0.nbn[:, None]] |= kernels.FLAG_COHESION  # cohesion acts (the factor on it)
    sim._forces_now()
    d = sim.derived
    walls = sim.walls(*sim.group_velocities(rest=True))
    motion = (d.damping_ns_per_m, 0.0, -sim.params.gravity, d.dt_s)
    plain, reading = copy_module.deepcopy(s0), copy_module.deepcopy(s0)
    reading.mu_scale[gone], reading.strength_scale[gone], reading.fy_ext[gone] = 0.5, 2.0, -1e9
    assert not kernels.any_scaled(plain.elements()) and not kernels.any_external(plain.elements())
    assert kernels.any_scaled(reading.elements()) and kernels.any_external(reading.elements())
    for s in (plain, reading):
        done, most, _ = kernels.run_steps(300, False, s.elements(), s.other_elements(), s.contacts(), s.spare(),
                                          sim.material, walls, motion, s.margin, s.slack, True)
        assert (done, most) == (300, 0)
    for name in ("x", "y", "vx", "vy", "fx", "fy", "sxx", "syy", "sxy", "xs", "flags"):
        assert getattr(plain, name).tobytes() == getattr(reading, name).tobytes(), name
    assert np.abs(plain.x - s0.x).max() > 0.1 and np.abs(plain.sxx).max() > 0.0


def test_a_run_does_not_depend_on_the_verlet_skin(tmp_path):
    """The list's rows are in the order of their partners' rows, and a listed pair out of reach adds nothing:
    the forces' sums take the touching pairs in the same order whenever the list was built and however wide
    its margin, so runs with three skins (rebuilt at different steps, listing different pairs) are the same
    to the bit."""
    sim, _ = shaken(tmp_path / "skin", 2.0, 3)
    sim._forces_now()
    d = sim.derived
    walls = sim.walls(*sim.group_velocities(rest=True))
    motion = (0.0, 0.0, -sim.params.gravity, d.dt_s)  # no damping: the elements keep moving
    runs = []
    for times in (1.0, 2.0, 3.0):
        s = copy_module.deepcopy(sim.state)
        margin = times * s.margin
        s.grow(16)  # (the set-up fitted the slots to its rows)
        assert kernels.rebuild_list(s.elements(), s.contacts(), s.spare(), margin, s.slack) <= s.K
        listed, built_at = int(s.nbn.sum()), s.x_ref.copy()
        done, most, _ = kernels.run_steps(400, False, s.elements(), s.other_elements(), s.contacts(), s.spare(),
                                       sim.material, walls, motion, margin, s.slack, True)
        assert (done, most) == (400, 0)
        assert not np.array_equal(s.x_ref, built_at)  # the list was rebuilt in the steps
        runs.append((s, listed))
    (a, listed_a), *others = runs
    for b, listed_b in others:
        assert listed_b > listed_a and not np.array_equal(b.x_ref, a.x_ref)  # other pairs, other rebuilds
        for name in ("x", "y", "vx", "vy", "fx", "fy", "sxx", "syy", "sxy"):
            assert getattr(b, name).tobytes() == getattr(a, name).tobytes(), name


def test_a_whole_run_writes_the_same_increments_with_any_skin(tmp_path, monkeypatch):
    """As a user runs it (the stress on, renumbering, a sample shaken loose): the skin is a speed setting only."""
    folders = []
    for skin in (0.2, 1.5):
        monkeypatch.setattr(simulation, "SKIN_PER_RADIUS", skin)
        sim = Simulation(tiny("calculate_stress=true", "boundary=normal-fault"), tmp_path / f"skin{skin}")
        sim.run(progress=False)
        assert sim.state.margin == pytest.approx(skin * sim.derived.radii_m[0])
        folders.append(tmp_path / f"skin{skin}")
    assert_same_files(*folders)


def test_only_a_plain_material_has_the_plain_law_compiled_alone():
    """kernels.plain_material: frictional-cohesive with the normal law and no dashpots, with or without first
    slip and flexural slip, is PLAIN; any other model, law or a dashpot is 0 (the general kernel)."""
    code = lambda **m: kernels.plain_material(material(kn=1e9, ks=1e9, **m))  # noqa: E731
    assert code() == kernels.PLAIN
    assert code(first_slip=True, flexural_slip=True) == kernels.PLAIN
    assert code(model=MODEL_CODES["bonded"]) == 0
    assert all(code(law=LAW_CODES[name]) == 0 for name in LAW_CODES if name != "normal")
    assert code(dashpot=1.0) == 0


def test_same_result_for_one_and_two_threads(tmp_path):
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("this machine has one core: one and two threads cannot be compared")
    before = numba.get_num_threads()
    outs = []
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            folder = tmp_path / f"t{threads}"
            Simulation(tiny("total_time=30"), folder).run(progress=False)
            outs.append(folder)
    finally:
        numba.set_num_threads(before)
    for name in os.listdir(outs[0]):
        if name.startswith("modelresults"):
            assert filecmp.cmp(outs[0] / name, outs[1] / name, shallow=False), name


def test_repose_walls_are_removed_after_equilibration(tmp_path):
    sim = Simulation(tiny("boundary=repose-collapse", "removed_walls=both", "display_interval=10"), tmp_path / "rep")
    sim.run(progress=False)
    run = cdem_post.open(tmp_path / "rep", use_store=False)
    left = sim.state.ident[sim.state.group == sim.group_names.index("left")]
    assert (run[0].radius[left] > 0).all() and (run[-1].radius[left] == 0).all()
    assert not run[-1].present[left].any()
    assert all(inc.displacement == 0.0 for inc in run)


def test_biaxial_run_writes_its_table(tmp_path):
    sim = Simulation(tiny("boundary=biaxial", "gravity=0", "display_interval=0.02", "confining_pressure=2e6",
                          "wall_friction=0"), tmp_path / "bx")
    sim.run(progress=False)
    import pandas as pd

    table = pd.read_csv(tmp_path / "bx" / "biaxial.csv")
    assert list(table["increment"]) == list(range(len(table)))
    np.testing.assert_allclose(np.diff(table["axial_strain"].iloc[1:]), 0.02, rtol=2e-2)
    assert table["confining_pressure_pa"].iloc[-1] == 2e6
    # the sample's lateral stress (across its length, the walls' axis x) is about the confining pressure
    assert (table["lateral_stress_pa"] == table["syy_pa"]).all() and (table["axial_stress_pa"] == table["sxx_pa"]).all()
    # (less than P by the ratio of the edge elements' centre-to-centre height to the sample's: a few rows here)
    assert 0.6 * 2e6 < table["lateral_stress_pa"].iloc[1] < 1.1 * 2e6
    # the walls move in: the sample gets shorter by the axial strain and carries a growing axial load
    np.testing.assert_allclose(table["sample_length_m"].iloc[-1],
                               table["sample_length_m"].iloc[1] * (1 - table["axial_strain"].iloc[-1]), rtol=1e-6)
    assert table["axial_stress_pa"].iloc[-1] > table["lateral_stress_pa"].iloc[-1]
    np.testing.assert_allclose(table["axial_load_n_per_m"], table["axial_stress_pa"] * table["sample_height_m"], rtol=1e-5)
    run = cdem_post.open(tmp_path / "bx", use_store=False)
    assert run[-1].has_stress and run[-1].displacement == pytest.approx(table["axial_strain"].iloc[-1], rel=1e-6)


def test_biaxial_edges_carry_exactly_the_confining_pressure(tmp_path):
    sim = Simulation(tiny("boundary=biaxial", "gravity=0", "display_interval=0.02", "confining_pressure=3e6",
                          "wall_friction=0"), tmp_path / "bx")
    sim.initialise()
    sim.apply_operations(sim.derived.steps_equilibration)  # the ramp is complete at the end of equilibration
    free = ~sim.state.wall & sim.state.active
    length = (sim.state.x + sim.state.radius)[free].max() - (sim.state.x - sim.state.radius)[free].min()
    assert sim.state.fy_ext[sim.state.fy_ext > 0].sum() == pytest.approx(3e6 * length, rel=1e-12)  # the base, pushed up
    assert -sim.state.fy_ext[sim.state.fy_ext < 0].sum() == pytest.approx(3e6 * length, rel=1e-12)  # the top, pushed down
    assert (sim.state.fx_ext == 0).all() and (sim.state.fy_ext[sim.state.wall] == 0).all()
    sim.apply_operations(int(0.5 * sim.derived.steps_equilibration))  # mid-equilibration: the ramp starts
    assert (sim.state.fy_ext == 0).all()
    # the lateral walls are the loading platens: they move inwards at v each
    sim.step = sim.derived.steps_equilibration
    gvx, gvy = sim.group_velocities()
    v = sim.derived.boundary_velocity_m_per_s
    assert gvx[sim.group_names.index("left")] == v and gvx[sim.group_names.index("right")] == -v
    assert (gvy == 0).all()


def test_summary_only(tmp_path, capsys):
    out = tmp_path / "s"
    assert engine_main(["run", "--out", str(out), "--summary-only", *sum((["--set", s] for s in TINY), [])]) == 0
    text = capsys.readouterr().out
    assert "dt_s" in text and "kn_n_per_m" in text and "boundary_velocity_m_per_s" in text
    assert sorted(f for f in os.listdir(out) if f.startswith("modelresults")) == ["modelresults0.txt"]


def _group_shift(sim, run, name):
    rows = sim.state.ident[sim.state.group == sim.group_names.index(name)]
    return run[-1].x[rows] - run[1].x[rows], run[-1].y[rows] - run[1].y[rows]


@pytest.mark.parametrize("boundary, sign", [("caldera", -1.0), ("piston", 1.0)])
def test_caldera_and_piston_move_the_central_block(tmp_path, boundary, sign):
    sim = Simulation(tiny(f"boundary={boundary}"), tmp_path / boundary)
    sim.run(progress=False)
    run = cdem_post.open(tmp_path / boundary, use_store=False)
    travel = sim.derived.boundary_velocity_m_per_s * sim.derived.dt_s * (sim.steps_run - sim.derived.steps_equilibration)
    ux, uy = _group_shift(sim, run, "base_block")
    np.testing.assert_allclose(ux, 0.0, atol=1e-9)
    np.testing.assert_allclose(uy, sign * travel, atol=2e-6)
    for side in ("base_left", "base_right"):
        np.testing.assert_allclose(_group_shift(sim, run, side)[1], 0.0, atol=1e-9)
    assert run[-1].displacement == pytest.approx(travel, rel=1e-6)


@pytest.mark.parametrize("walls, rate", [("right", 1), ("both", 2)])
def test_detachment_walls_move_in(tmp_path, walls, rate):
    sim = Simulation(tiny("boundary=detachment", f"moving_walls={walls}", "base_friction=0"), tmp_path / walls)
    sim.run(progress=False)
    run = cdem_post.open(tmp_path / walls, use_store=False)
    travel = sim.derived.boundary_velocity_m_per_s * sim.derived.dt_s * (sim.steps_run - sim.derived.steps_equilibration)
    np.testing.assert_allclose(_group_shift(sim, run, "right")[0], -travel, atol=2e-6)
    np.testing.assert_allclose(_group_shift(sim, run, "left")[0], travel if walls == "both" else 0.0, atol=2e-6)
    assert run[-1].displacement == pytest.approx(rate * travel, rel=1e-6)
    assert sim.group_mu[sim.group_names.index("base")] == 0.0 and sim.group_mu[sim.group_names.index("left")] == 0.25


def test_detachment_walls_leave_no_pocket_at_their_foot():
    """Wherever a lateral wall stands over the base (one base spacing sampled), every point of its
    line from the base elements' centres up to its top lies inside a wall element (its own or the
    base's). An element crossing that line would have its centre inside another element there,
    so none can be squeezed under the wall through a groove of the base (as one was in the
    fold-and-thrust belt while the walls stood on the base's top)."""
    from cdem_engine.boundaries import make_boundary

    p = tiny("boundary=detachment", "moving_walls=both")
    b = make_boundary(p, derive(p))
    groups = {g.name: g for g in b.groups}
    base, rw = groups["base"], b.rw
    for name in ("left", "right"):
        wall = groups[name]
        ys = np.linspace(base.y[0], wall.y.max(), 3000)
        for shift in np.linspace(0.0, 2 * rw, 21):  # the wall's positions over one base spacing
            line = wall.x[0] + shift
            inside = ((wall.x[:, None] + shift - line) ** 2 + (ys - wall.y[:, None]) ** 2 <= rw ** 2).any(axis=0)
            inside |= ((base.x[:, None] - line) ** 2 + (ys - base.y[:, None]) ** 2 <= rw ** 2).any(axis=0)
            assert inside.all(), (name, shift, ys[~inside][:3])


def test_inversion_reverses_the_fault(tmp_path):
    sim = Simulation(tiny("inversion_at=0.5", "display_interval=1"), tmp_path / "inv")
    sim.run(progress=False)
    run = cdem_post.open(tmp_path / "inv", use_store=False)
    # forward for half of the deformation steps, then back by the same amount: net displacement ~0
    rows = sim.state.ident[sim.state.group == sim.group_names.index("base_hanging_wall")]
    disp = [inc.displacement for inc in run]
    peak = int(np.argmax(disp))
    assert 0 < peak < len(run) - 1 and disp[-1] < disp[peak]
    ux = run[-1].x[rows] - run[1].x[rows]
    forward = sim.inversion_step - sim.derived.steps_equilibration
    back = sim.steps_run - sim.inversion_step
    v_dt = sim.derived.boundary_velocity_m_per_s * sim.derived.dt_s
    np.testing.assert_allclose(ux, v_dt * (forward - back) * math.cos(math.radians(60)), atol=2e-6)


def test_sigkilled_run_resumes_to_the_same_increments(normal_fault_run, tmp_path):
    import signal
    import subprocess
    import sys
    import time

    _, full = normal_fault_run
    folder = tmp_path / "sigkill"
    sets = sum((["--set", s] for s in TINY + ["calculate_stress=true"]), [])
    cmd = [sys.executable, "-m", "cdem_engine.cli", "run", "--out", str(folder), "--no-progress", *sets]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not (folder / "modelresults3.txt").exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    if (folder / "run_complete.txt").exists():
        pytest.skip("the run finished before it could be killed")
    written = sorted(f for f in os.listdir(folder) if f.startswith("modelresults"))
    for name in written:  # everything it had written is whole
        assert filecmp.cmp(full / name, folder / name, shallow=False), name
    assert subprocess.run(cmd + ["--resume"], capture_output=True).returncode == 0
    for name in sorted(f for f in os.listdir(full) if f.startswith("modelresults")):
        assert filecmp.cmp(full / name, folder / name, shallow=False), name


def test_first_and_later_runs_of_a_setup_start_from_the_same_assembly(tmp_path, monkeypatch):
    monkeypatch.setenv("CDEM_CACHE_DIR", str(tmp_path / "fresh-cache"))
    first = Simulation(tiny("seed=77"), tmp_path / "a")
    first.initialise()  # packs and caches
    again = Simulation(tiny("seed=77"), tmp_path / "b")
    again.initialise()  # reads the cache
    np.testing.assert_array_equal(first.state.x, again.state.x)
    np.testing.assert_array_equal(first.state.y, again.state.y)
    np.testing.assert_array_equal(first.state.radius, again.state.radius)


def test_stop_request_then_resume_finishes_like_an_uninterrupted_run(tmp_path, capsys):
    p = tiny("display_interval=1")
    Simulation(p, tmp_path / "ref").run(progress=False)
    folder = tmp_path / "s"
    sim = Simulation(p, folder)

    def on_increment(path):
        if sim.number == 3:
            assert engine_main(["stop", str(folder)]) == 0  # as from another machine: a file in the folder

    sim.run(progress=False, on_increment=on_increment)
    assert sim.stopped and (folder / "run_stopped.txt").exists() and not (folder / "run_complete.txt").exists()
    assert not (folder / "stop_requested.txt").exists()
    assert "--resume" in (folder / "run_stopped.txt").read_text()
    written = sorted(int(f[12:-4]) for f in os.listdir(folder) if f.startswith("modelresults"))
    assert written == [0, 1, 2, 3, 4]  # the stop increment is the last one
    assert engine_main(["stop", str(folder)]) == 2  # already stopped
    resumed = Simulation(p, folder)
    resumed.run(resume=True, progress=False)
    assert (folder / "run_complete.txt").exists() and not (folder / "run_stopped.txt").exists()
    ref_last = sorted((f for f in os.listdir(tmp_path / "ref") if f.startswith("modelresults")),
                      key=lambda f: int(f[12:-4]))[-1]
    mine_last = sorted((f for f in os.listdir(folder) if f.startswith("modelresults")), key=lambda f: int(f[12:-4]))[-1]
    ref_text = (tmp_path / "ref" / ref_last).read_text().split("\n", 1)
    mine_text = (folder / mine_last).read_text().split("\n", 1)
    assert int(mine_last[12:-4]) == int(ref_last[12:-4]) + 1  # one more increment: the stop one
    assert ref_text[1] == mine_text[1]  # the same final state, bit for bit
    assert ref_text[0].split(" step ")[1] == mine_text[0].split(" step ")[1]
    assert engine_main(["stop", str(folder)]) == 2  # complete: nothing to stop
    assert "complete" in capsys.readouterr().err


def test_an_element_that_falls_out_of_the_model_is_removed(tmp_path):
    sim = Simulation(tiny("boundary=repose-collapse", "removed_walls=both", "display_interval=5"), tmp_path / "out")
    sim.initialise()
    k = int(np.flatnonzero(~sim.state.wall)[0])
    sim.state.x[k] = sim.state.x[~sim.state.wall].max() + 3 * sim.derived.width_m  # beyond the end of the base: nothing under it
    sim.state.y[k] = sim.state.y[sim.state.wall].min() - sim.derived.height_m + 1.0  # falling (damped: ~1 m/s), a metre above the limit
    ident = sim.state.ident[k]  # its row in the files (in memory the rows are renumbered)
    sim.state.rebuild()
    sim._loop(False, None)
    k = sim.state.rows_of(ident)
    assert not sim.state.active[k] and sim.state.radius[k] == 0.0
    assert (sim.state.active & ~sim.state.wall).sum() == sim.n_free - 1  # only that one
    run = cdem_post.open(tmp_path / "out", use_store=False)
    assert not run[-1].present[ident]
    assert sim.state.y[k] > sim.state.y[sim.state.wall].min() - 2 * sim.derived.height_m  # it did not fall for ever


def test_renumbering_changes_only_the_rounding_and_keeps_the_rows_identities(tmp_path, monkeypatch):
    # rows renumbered in Morton order at the set-up's rebuilds and every STOP_CHECK steps here (the
    # chunks' starts): the files' rows are the same elements as in a run that never renumbers
    monkeypatch.setattr(simulation, "RENUMBER_STEPS", simulation.STOP_CHECK)
    runs = {}
    for renumber in (False, True):
        sim = Simulation(tiny("calculate_stress=true"), tmp_path / f"r{renumber}")
        sim.renumber = renumber
        sim.run(progress=False)
        runs[renumber] = (sim, cdem_post.open(tmp_path / f"r{renumber}", use_store=False))
    sim, run = runs[True]
    assert sim.steps_run > 2 * simulation.STOP_CHECK and not np.array_equal(sim.state.ident, np.arange(sim.state.n))
    plain = runs[False][1]
    assert len(run) == len(plain)
    for a, b in zip(run, plain):
        np.testing.assert_array_equal(a.layer, b.layer)
        np.testing.assert_array_equal(a.radius, b.radius)
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-6 * sim.derived.max_radius_m)
        np.testing.assert_allclose(a.y, b.y, rtol=0, atol=1e-6 * sim.derived.max_radius_m)
    assert (tmp_path / "rTrue" / "assembly.txt").read_bytes() == (tmp_path / "rFalse" / "assembly.txt").read_bytes()
    # and a run killed after renumberings resumes to the same bytes (the checkpoint keeps the rows' order)
    folder = tmp_path / "killed"
    kill_and_resume(TINY + ["calculate_stress=true"], folder, 3)
    assert_same_files(tmp_path / "rTrue", folder, [f"modelresults{k}.txt" for k in range(len(run))])


def test_a_run_in_a_job_log_writes_plain_progress_lines(tmp_path, capsys):
    # stderr not a terminal (as in a SLURM or PBS job): one line per 5 % or 30 s, with phase, rate and ETA
    Simulation(tiny(), tmp_path / "log").run()
    err = capsys.readouterr().err
    assert "\r" not in err
    lines = [line for line in err.splitlines() if line.startswith("cdem-engine ")]
    assert 3 <= len(lines) <= 25  # the tiny run's chunks of steps are a third of it each
    assert any(line.startswith("cdem-engine equilibration: ") and "ETA" in line for line in lines)
    assert any(line.startswith("cdem-engine deformation: ") and "M element-steps/s" in line for line in lines)
    assert "100%" in lines[-1] and "done in" in lines[-1]


def test_a_relaxed_packing_is_kept_in_the_cache_exactly(monkeypatch, tmp_path):
    """Kinematic and synthetic models' packings: packed once per box and seed, read back bit for bit."""
    from cdem_engine import assembly

    monkeypatch.setenv("CDEM_CACHE_DIR", str(tmp_path))
    radii = np.array([50.0, 75.0, 100.0, 125.0])
    direct = assembly.relaxed_packing(2000.0, 1000.0, radii, 0.8, np.random.default_rng(7))
    first = assembly.cached_relaxed_packing(2000.0, 1000.0, radii, 0.8, 7)
    other = assembly.cached_relaxed_packing(2000.0, 1000.0, radii, 0.8, 8)
    assert all(np.array_equal(a, b) for a, b in zip(first, direct)) and not np.array_equal(first[0], other[0])
    assert len(os.listdir(tmp_path)) == 2
    monkeypatch.setattr(assembly, "relaxed_packing", lambda *a, **k: pytest.fail("packed again"))
    again = assembly.cached_relaxed_packing(2000.0, 1000.0, radii, 0.8, 7)
    assert all(np.array_equal(a, b) for a, b in zip(again, direct))
