"""Two-element cases of each force law against hand-computed forces."""

from __future__ import annotations

import numpy as np
import pytest

from cdem_engine import kernels
from cdem_engine.records import material, walls as walls_record
from cdem_engine.state import ELEMENT_FIELDS, KERNEL_ELEMENTS, Contacts, Elements

KN = 1.0e9
KS = 0.8e9


def pair(x2=1.9, y2=0.0, r=1.0, wall2=False, model=kernels.MODEL_FRICTIONAL, mu=0.5, c0=0.0, first_slip=True,
         r0=0.01, group_mu=0.3, group_c=0.0, flexural=False, layers=(1, 1), law=kernels.LAW_NORMAL):
    """Two elements of radius r at (0, 0) and (x2, y2); returns a dict of the kernel's arrays."""
    s = {"x": np.array([0.0, x2]), "y": np.array([0.0, y2]), "vx": np.zeros(2), "vy": np.zeros(2),
         "radius": np.full(2, r), "active": np.ones(2, bool), "wall": np.array([False, wall2]),
         "group": np.array([-1, 0 if wall2 else -1], np.int32), "mu_scale": np.ones(2), "strength_scale": np.ones(2),
         "nb": np.array([[1, -1], [0, -1]], np.int32), "nbn": np.array([1, 1], np.int32), "xs": np.zeros((2, 2)),
         "flags": np.zeros((2, 2), np.int8), "fx": np.zeros(2), "fy": np.zeros(2), "sxx": np.zeros(2),
         "syy": np.zeros(2), "sxy": np.zeros(2)}
    s["material"] = dict(kn=KN, ks=KS, friction=mu, cohesion=c0, model=model, breaking_strain=r0,
                         first_slip=first_slip, flexural_slip=flexural, law=law)
    s["layer"] = np.array(layers, np.int64)
    s["group_mu"] = np.array([group_mu])
    s["group_c"] = np.array([group_c])
    return s


def elements(s):
    """The kernels' element arrays from a dict of them (the ones it lacks zero)."""
    n = s["x"].size
    return Elements(*(s[name] if name in s else np.zeros(n, ELEMENT_FIELDS[name].dtype) for name in KERNEL_ELEMENTS))


def forces(s, dt=0.0, stress=False):
    walls = walls_record(s["group_mu"], s["group_c"])
    kernels.contact_forces(elements(s), Contacts(s["nb"], s["nbn"], s["xs"], s["flags"]), material(**s["material"]),
                           walls, dt, stress)
    return s["fx"].copy(), s["fy"].copy()


def test_normal_repulsion_from_overlap():
    s = pair(x2=1.9)  # overlap 0.1 m
    fx, fy = forces(s)
    assert fx[0] == pytest.approx(-KN * 0.1) and fx[1] == pytest.approx(KN * 0.1)
    assert fy.tolist() == [0.0, 0.0]


def test_no_force_when_apart():
    s = pair(x2=2.05)
    fx, _ = forces(s)
    assert fx.tolist() == [0.0, 0.0]


def test_tangential_spring_from_relative_velocity():
    s = pair(x2=1.9, mu=10.0)  # a high friction: no slip
    s["vy"][1] = 2.0  # element 1 moves up past element 0
    dt = 1e-3
    fx, fy = forces(s, dt)
    # t = (-ny, nx) = (0, 1): Xs = 2 m/s * 1 ms; the spring pulls 0 up and 1 down
    assert fy[0] == pytest.approx(KS * 2e-3) and fy[1] == pytest.approx(-KS * 2e-3)
    assert s["xs"][0, 0] == pytest.approx(2e-3) and s["xs"][1, 0] == pytest.approx(2e-3)
    forces(s, dt)  # history accumulates
    assert s["xs"][0, 0] == pytest.approx(4e-3)


def slide(s, dt=1.0, v=100.0):
    """Element 1 slides up past element 0 far beyond any limit; returns the tangential force on 0."""
    s["vy"][1] = v
    _, fy = forces(s, dt)
    return fy[0]


@pytest.mark.parametrize("c0", [0.0, 3e7])
def test_coulomb_limit_with_cohesion_acting_with_the_normal_force(c0):
    # the engine's law: |Fs| <= mu (Fn + C0) while the cohesion is intact
    s = pair(x2=1.9, mu=0.5, c0=c0)
    s["flags"][:, 0] = kernels.FLAG_COHESION
    fn = KN * 0.1
    assert slide(s) == pytest.approx(0.5 * (fn + c0))
    assert s["xs"][0, 0] == pytest.approx(0.5 * (fn + c0) / KS)  # the spring is capped at the limit


@pytest.mark.parametrize("r", [1.0, 0.5])
def test_cohesion_scaled_with_the_contact_size(r):
    # cohesion_size = contact: C0 x (ri + rj) x c_per_size; c_per_size = 1 / (2 R_ref), here R_ref = 1 m
    s = pair(x2=2 * r - 0.1, r=r, mu=0.5, c0=3e7)
    s["material"]["cohesion_per_size"] = 0.5
    s["flags"][:, 0] = kernels.FLAG_COHESION
    assert slide(s) == pytest.approx(0.5 * (KN * 0.1 + 3e7 * r))


@pytest.mark.parametrize("law, limit", [
    (kernels.LAW_ADDITIVE, 0.5 * KN * 0.1 + 3e7),      # mu Fn + C0
    (kernels.LAW_NORMAL, 0.5 * (KN * 0.1 + 3e7)),      # mu (Fn + C0)
    (kernels.LAW_LITERAL, 0.5 * KN * 0.1),             # Fs = Ks Xs + C0 capped at mu Fn
    (kernels.LAW_TENSILE_BOND, 0.5 * KN * 0.1 + 3e7),
    (kernels.LAW_TENSILE_NORMAL, 0.5 * (KN * 0.1 + 3e7)),
])
def test_each_candidate_law_limits_shear_as_written(law, limit):
    s = pair(x2=1.9, mu=0.5, c0=3e7, law=law, first_slip=False)
    s["flags"][:, 0] = kernels.FLAG_COHESION
    assert slide(s) == pytest.approx(limit)


def test_literal_law_adds_c0_to_the_elastic_tangential_force():
    s = pair(x2=1.9, mu=10.0, c0=3e7, law=kernels.LAW_LITERAL)  # a high limit: no slip
    s["flags"][:, 0] = kernels.FLAG_COHESION
    assert slide(s, dt=1e-3, v=2.0) == pytest.approx(KS * 2e-3 + 3e7)


@pytest.mark.parametrize("law", [kernels.LAW_TENSILE_BOND, kernels.LAW_TENSILE_NORMAL])
def test_tensile_laws_hold_in_tension_up_to_c0_and_no_other_law_does(law):
    c0 = 3e7  # holds up to d - R = C0 / Kn = 0.03 m
    s = pair(x2=2.02, c0=c0, law=law)
    s["flags"][:, 0] = kernels.FLAG_COHESION
    fx, _ = forces(s)
    assert fx[0] == pytest.approx(KN * 0.02)  # pulled towards element 1
    s["x"][1] = 2.04  # beyond the tensile strength: cohesion lost, the pair separates
    fx, _ = forces(s)
    assert fx.tolist() == [0.0, 0.0] and not s["flags"][0, 0] & kernels.FLAG_COHESION
    s["x"][1] = 2.02
    assert forces(s)[0].tolist() == [0.0, 0.0]
    for other in (kernels.LAW_NORMAL, kernels.LAW_ADDITIVE, kernels.LAW_LITERAL):
        s = pair(x2=2.02, c0=c0, law=other)
        s["flags"][:, 0] = kernels.FLAG_COHESION
        assert forces(s)[0].tolist() == [0.0, 0.0]


def test_cohesion_lost_at_first_slip():
    s = pair(x2=1.9, mu=0.5, c0=3e7, first_slip=True)
    s["flags"][:, 0] = kernels.FLAG_COHESION
    s["vy"][1] = 1e-6
    forces(s, dt=1e-3)
    assert s["flags"][0, 0] & kernels.FLAG_COHESION  # elastic: intact
    s["vy"][1] = 100.0
    forces(s, dt=1.0)
    assert not s["flags"][0, 0] & kernels.FLAG_COHESION and not s["flags"][1, 0] & kernels.FLAG_COHESION
    s["vy"][1] = 100.0
    _, fy = forces(s, dt=1.0)
    assert abs(fy[0]) == pytest.approx(0.5 * KN * 0.1)  # friction only from now on


def test_cohesion_kept_through_slip_until_separation():
    s = pair(x2=1.9, mu=0.5, c0=3e7, first_slip=False)
    s["flags"][:, 0] = kernels.FLAG_COHESION
    s["vy"][1] = 100.0
    _, fy = forces(s, dt=1.0)
    assert s["flags"][0, 0] & kernels.FLAG_COHESION
    assert abs(fy[0]) == pytest.approx(0.5 * (KN * 0.1 + 3e7))
    s["x"][1] = 2.1  # separation: contact lost, history and cohesion reset
    s["vy"][1] = 0.0
    fx, fy = forces(s, dt=1.0)
    assert fx.tolist() == [0.0, 0.0] and s["xs"][0, 0] == 0.0
    assert not s["flags"][0, 0] & kernels.FLAG_COHESION
    s["x"][1] = 1.9  # touching again: friction only, the cohesion is not regained
    assert abs(slide(s)) == pytest.approx(0.5 * KN * 0.1)


def test_bond_pulls_in_tension_then_breaks():
    s = pair(x2=2.01, model=kernels.MODEL_BONDED, r0=0.01)  # stretched by 0.01 m; R = 2, limit 0.02 m
    s["flags"][:, 0] = kernels.FLAG_BOND
    fx, _ = forces(s)
    assert fx[0] == pytest.approx(KN * 0.01) and fx[1] == pytest.approx(-KN * 0.01)  # attraction
    s["x"][1] = 2.03  # d - R = 0.03 >= 0.01 * 2: breaks
    fx, _ = forces(s)
    assert fx.tolist() == [0.0, 0.0] and not s["flags"][0, 0] & kernels.FLAG_BOND
    s["x"][1] = 2.01
    fx, _ = forces(s)
    assert fx.tolist() == [0.0, 0.0]  # broken for good: no attraction
    s["x"][1] = 1.95
    fx, _ = forces(s)
    assert fx[0] == pytest.approx(-KN * 0.05)  # still repels when overlapping


def test_wall_contact_uses_the_wall_friction():
    s = pair(x2=1.9, wall2=True, mu=0.9, group_mu=0.2)
    s["vy"][1] = 100.0
    fx, fy = forces(s, dt=1.0)
    assert abs(fy[0]) == pytest.approx(0.2 * KN * 0.1)
    assert fx[1] == 0.0 and fy[1] == 0.0  # no forces are computed on walls


def test_element_stress_from_contact_force():
    s = pair(x2=1.9)
    forces(s, stress=True)
    # compression along x: sxx = Fn * r / (pi r^2), compression positive
    assert s["sxx"][0] == pytest.approx(KN * 0.1 * 1.0 / np.pi)
    assert s["syy"][0] == pytest.approx(0.0, abs=1e-6) and s["sxy"][0] == pytest.approx(0.0, abs=1e-6)


def test_flexural_slip_contacts_carry_no_tangential_force():
    s = pair(x2=1.9, mu=0.5, c0=3e7, flexural=True, layers=(3, 4))
    s["flags"][:, 0] = kernels.FLAG_COHESION
    s["vy"][1] = 1.0
    fx, fy = forces(s, dt=1e-3)
    assert fy.tolist() == [0.0, 0.0] and fx[0] == pytest.approx(-KN * 0.1)  # normal force only
    same = pair(x2=1.9, mu=0.5, flexural=True, layers=(4, 4))  # within a layer: friction as usual
    same["vy"][1] = 1.0
    _, fy = forces(same, dt=1e-3)
    assert fy[0] == pytest.approx(KS * 1e-3)


def test_weak_elements_use_the_reduced_friction():
    s = pair(x2=1.9, mu=0.5)
    s["mu_scale"][:] = [0.2, 1.0]  # element 0 is in the weak interval: 20 % of the friction
    s["vy"][1] = 100.0
    _, fy = forces(s, dt=1.0)
    assert abs(fy[0]) == pytest.approx(0.2 * 0.5 * KN * 0.1)


def test_lost_contacts_between_engaged_ones_are_reset_and_the_rest_kept():
    # element 0 lists four neighbours in the order apart, touching, apart, touching: the two lost
    # ones are reset (spring 0, cohesion gone), the engaged ones keep their history and give the
    # same force as when they are listed alone
    x = np.array([0.0, 2.5, 1.9, 0.0, 0.0])
    y = np.array([0.0, 0.0, 0.0, -2.5, 1.95])
    n = x.size

    def run(listed):
        s = pair()
        s.update(x=x.copy(), y=y.copy(), vx=np.zeros(n), vy=np.zeros(n), radius=np.ones(n), active=np.ones(n, bool),
                 wall=np.zeros(n, bool), group=np.full(n, -1, np.int32), mu_scale=np.ones(n),
                 strength_scale=np.ones(n), layer=np.ones(n, np.int64), fx=np.zeros(n), fy=np.zeros(n),
                 sxx=np.zeros(n), syy=np.zeros(n), sxy=np.zeros(n))
        s["material"].update(friction=0.5, cohesion=3e7)
        s["nb"] = np.full((n, 4), -1, np.int32)
        s["nb"][0, :len(listed)] = listed
        s["nbn"] = np.array([len(listed), 0, 0, 0, 0], np.int32)
        s["xs"] = np.zeros((n, 4))
        s["xs"][0, :len(listed)] = 1e-4
        s["flags"] = np.zeros((n, 4), np.int8)
        s["flags"][0, :len(listed)] = kernels.FLAG_COHESION
        forces(s, dt=1e-3)
        return s

    mixed = run([1, 2, 3, 4])
    alone = run([2, 4])
    assert mixed["fx"][0] == alone["fx"][0] and mixed["fy"][0] == alone["fy"][0]
    assert mixed["fx"][0] != 0.0 and mixed["fy"][0] != 0.0
    assert mixed["xs"][0].tolist() == [0.0, 1e-4, 0.0, 1e-4]
    assert mixed["flags"][0].tolist() == [0, kernels.FLAG_COHESION, 0, kernels.FLAG_COHESION]


def packed_bed(n=2000, seed=3):
    """n disks of radius 0.4-0.6 m jittered on a 1 m grid (many overlaps), the last row walls."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    k = np.arange(n)
    x = (k % side) + rng.uniform(-0.1, 0.1, n)
    y = (k // side) + rng.uniform(-0.1, 0.1, n)
    r = rng.uniform(0.4, 0.6, n)
    wall = k >= n - side
    return x, y, r, wall


def empty_lists(n, K=16):
    """(nb, nbn, xs, flags) with nothing listed."""
    return np.full((n, K), -1, np.int32), np.zeros(n, np.int32), np.zeros((n, K)), np.zeros((n, K), np.int8)


def built(x, y, r, wall, K=16):
    c = empty_lists(x.size, K)
    e = elements(dict(x=x, y=y, radius=r, active=np.ones(x.size, bool), wall=wall))
    assert kernels.build_neighbours(e, 0.05, Contacts(*c), Contacts(*empty_lists(x.size, K))) <= K
    return c


def test_newton_blocks_list_a_pair_once_inside_a_block_and_give_the_pair_forces():
    from scipy.spatial import cKDTree

    x, y, r, wall = packed_bed()
    n = x.size
    nb, nbn, xs, flags = built(x, y, r, wall)
    size = kernels.newton_block_size(n)
    assert size == 250  # 8 blocks
    rows = np.repeat(np.arange(n), nbn)
    cols = nb[nb >= 0]
    listed = {}
    for i, j in zip(rows.tolist(), cols.tolist()):
        listed.setdefault((min(i, j), max(i, j)), []).append(i)
    pairs = cKDTree(np.column_stack([x, y])).query_pairs(1.25, output_type="ndarray")
    d = np.hypot(*(np.column_stack([x, y])[pairs[:, 1]] - np.column_stack([x, y])[pairs[:, 0]]).T)
    near = pairs[(d < r[pairs[:, 0]] + r[pairs[:, 1]] + 0.05) & ~(wall[pairs[:, 0]] & wall[pairs[:, 1]])]
    assert set(listed) == set(map(tuple, near.tolist()))
    for (i, j), where in listed.items():
        if wall[j]:
            assert where == [i]  # in the free element's row only
        elif i // size == j // size:
            assert where == [i]  # once, in the lower element's row
        else:
            assert sorted(where) == [i, j]  # across two blocks: from both sides
    # forces and stress on the first call (springs at zero, dt = 0: normal forces only) against numpy
    s = pair()
    s.update(x=x, y=y, vx=np.zeros(n), vy=np.zeros(n), radius=r, active=np.ones(n, bool), wall=wall,
             group=np.where(wall, 0, -1).astype(np.int32), mu_scale=np.ones(n), strength_scale=np.ones(n),
             layer=np.ones(n, np.int64), nb=nb, nbn=nbn, xs=xs, flags=flags, fx=np.full(n, 7.0), fy=np.full(n, 7.0),
             sxx=np.full(n, 7.0), syy=np.full(n, 7.0), sxy=np.full(n, 7.0))
    fx, fy = forces(s, stress=True)
    i, j = near.T
    dx, dy = x[j] - x[i], y[j] - y[i]
    dist = np.hypot(dx, dy)
    f = np.where(dist < r[i] + r[j], KN * (dist - r[i] - r[j]), 0.0)  # along n, > 0 pulls i to j
    want = {"fx": np.zeros(n), "fy": np.zeros(n), "sxx": np.zeros(n), "syy": np.zeros(n), "sxy": np.zeros(n)}
    for e, sign, rad in ((i, 1.0, r[i]), (j, -1.0, r[j])):
        cfx, cfy = sign * f * dx / dist, sign * f * dy / dist
        lx, ly = sign * rad * dx / dist, sign * rad * dy / dist
        np.add.at(want["fx"], e, cfx)
        np.add.at(want["fy"], e, cfy)
        np.add.at(want["sxx"], e, -cfx * lx)
        np.add.at(want["syy"], e, -cfy * ly)
        np.add.at(want["sxy"], e, -0.5 * (cfx * ly + cfy * lx))
    free = ~wall
    scale = KN * 0.2
    np.testing.assert_allclose(fx[free], want["fx"][free], rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(fy[free], want["fy"][free], rtol=0, atol=1e-12 * scale)
    assert np.all(fx[wall] == 0.0) and np.all(s["sxx"][wall] == 0.0)
    area = np.pi * r ** 2
    for k in ("sxx", "syy", "sxy"):
        np.testing.assert_allclose(s[k][free], want[k][free] / area[free], rtol=0, atol=1e-12 * scale)
    assert np.abs(fx).max() > 0.01 * scale and (np.diff(rows) >= 0).all()


def test_history_follows_its_pair_when_the_newton_blocks_move():
    # one more element shifts every block boundary: pairs change rows, their springs and flags go with them
    x, y, r, wall = packed_bed(2000)
    n = x.size
    nb, nbn, xs, flags = built(x, y, r, wall)
    rows = np.repeat(np.arange(n), nbn)
    cols = nb[nb >= 0]
    key = np.minimum(rows, cols) * n + np.maximum(rows, cols)
    xs[nb >= 0] = 1e-9 * key  # each pair's own value
    flags[nb >= 0] = np.where(key % 2 == 0, kernels.FLAG_COHESION, kernels.FLAG_BOND)
    x2, y2, r2, wall2 = np.append(x, -50.0), np.append(y, -50.0), np.append(r, 0.5), np.append(wall, False)
    K = nb.shape[1]
    grow = lambda a, v: np.concatenate([a, np.full((1,) + a.shape[1:], v, a.dtype)])  # noqa: E731
    old = (grow(nb, -1), grow(nbn, 0), grow(xs, 0.0), grow(flags, 0))
    new = empty_lists(n + 1, K)
    e = elements(dict(x=x2, y=y2, radius=r2, active=np.ones(n + 1, bool), wall=wall2))
    kernels.build_neighbours(e, 0.05, Contacts(*new), Contacts(*old))
    assert kernels.newton_block_size(n + 1) != kernels.newton_block_size(n)
    nb2, nbn2, xs2, flags2 = new
    rows2 = np.repeat(np.arange(n + 1), nbn2)
    cols2 = nb2[nb2 >= 0]
    key2 = np.minimum(rows2, cols2) * n + np.maximum(rows2, cols2)
    assert set(key2.tolist()) == set(key.tolist()) and not np.array_equal(rows2, rows)  # same pairs, moved rows
    np.testing.assert_array_equal(xs2[nb2 >= 0], 1e-9 * key2)
    np.testing.assert_array_equal(flags2[nb2 >= 0], np.where(key2 % 2 == 0, kernels.FLAG_COHESION, kernels.FLAG_BOND))


def test_a_full_list_is_found_listed_twice():
    x, y, r, wall = packed_bed()
    nb, nbn, xs, flags = built(x, y, r, wall)
    assert not kernels.listed_twice(nb, nbn, wall)
    i, s = np.nonzero(nb >= 0)
    j = nb[i, s]
    size = kernels.newton_block_size(x.size)
    inside = (~wall[j]) & (j // size == i // size)
    k = np.flatnonzero(inside)[0]
    full = nb.copy()
    full[j[k], nbn[j[k]]] = i[k]  # the pair's second slot, in the higher element's row
    more = nbn.copy()
    more[j[k]] += 1
    assert kernels.listed_twice(full, more, wall)


def test_the_owner_of_a_pair_gives_both_elements_what_each_would_compute():
    # the same moving bed (relative velocities, springs, cohesion, layers with flexural slip, walls) in
    # two numberings: the pairs fall into other rows and blocks, and every force, stress, spring and
    # flag comes out the same as the element's own sum would give it
    x, y, r, wall = packed_bed(1500, seed=5)
    n = x.size
    rng = np.random.default_rng(7)
    vx, vy = rng.normal(0, 1.0, n), rng.normal(0, 1.0, n)
    vx[wall] = vy[wall] = 0.0
    layer = (y // 7).astype(np.int64)
    perm = rng.permutation(n)
    out = []
    for order in (np.arange(n), perm):
        nb, nbn, xs, flags = built(x[order], y[order], r[order], wall[order])
        s = pair(c0=3e7, mu=0.5, first_slip=False, flexural=True)
        s.update(x=x[order], y=y[order], vx=vx[order], vy=vy[order], radius=r[order], active=np.ones(n, bool),
                 wall=wall[order], group=np.where(wall[order], 0, -1).astype(np.int32), mu_scale=np.ones(n),
                 strength_scale=np.ones(n), layer=layer[order], nb=nb, nbn=nbn, xs=xs, flags=flags,
                 fx=np.zeros(n), fy=np.zeros(n), sxx=np.zeros(n), syy=np.zeros(n), sxy=np.zeros(n))
        s["flags"][nb >= 0] = kernels.FLAG_COHESION
        for _ in range(3):  # springs build up and some contacts slip
            forces(s, dt=2e-3, stress=True)
        back = np.argsort(order)
        pairs = {}
        for i, k in zip(*np.nonzero(nb >= 0)):
            a, b = order[i], order[nb[i, k]]
            pairs[(min(a, b), max(a, b))] = (xs[i, k], flags[i, k])
        out.append(([s[k][back] for k in ("fx", "fy", "sxx", "syy", "sxy")], pairs))
    (f0, p0), (f1, p1) = out
    scale = np.abs(f0[0]).max()
    assert scale > 0.0
    for a, b in zip(f0, f1):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.abs(a).max())
    assert p0.keys() == p1.keys()
    assert all(p0[k][1] == p1[k][1] and abs(p0[k][0] - p1[k][0]) <= 1e-12 for k in p0)
    apart = sum(1 for v in p0.values() if v[1] == 0)  # listed within the skin but not touching: reset
    assert 0 < apart < len(p0) and any(v[0] != 0.0 for v in p0.values())
