"""The engine's State: one declaration of the fields, rows appended and removed, slots widened,
checkpoint arrays round-tripped, and the structrefs the kernels take keep their writes."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from numba import njit, prange

from cdem_engine.state import CONTACT_FIELDS, ELEMENT_FIELDS, KERNEL_ELEMENTS, State


def small_state(n=40, K=4):
    rng = np.random.default_rng(5)
    wall = np.arange(n) >= n - 5
    return State(dict(x=rng.uniform(0, 10, n), y=rng.uniform(0, 10, n), radius=np.full(n, 0.6), wall=wall,
                      layer=np.where(wall, 0, 3), inv_mass=np.where(wall, 0.0, 1.0)), K=K, margin=0.1)


@njit(parallel=True)
def _write_through(e, c):
    """Writes in prange loops, both ways the kernels make them (over elements, over blocks)."""
    n = e.x.shape[0]
    vx, fy_ext = e.vx, e.fy_ext
    for i in prange(n):
        vx[i] = i + 0.5
        e.sxy[i] = -1.0 * i
        c.nbn[i] = i % 3
    for b in prange(4):
        for i in range(b * ((n + 3) // 4), min((b + 1) * ((n + 3) // 4), n)):
            fy_ext[i] = 2.0 * i
            c.xs[i, 0] = 3.0


def test_kernel_structrefs_keep_the_writes_of_parallel_loops():
    # (arrays unpacked from a tuple argument lose such writes in numba 0.68: why the kernels take structrefs)
    s = small_state()
    _write_through(s.elements(), s.contacts())
    n = s.n
    np.testing.assert_array_equal(s.vx, np.arange(n) + 0.5)
    np.testing.assert_array_equal(s.sxy, -1.0 * np.arange(n))
    np.testing.assert_array_equal(s.nbn, np.arange(n) % 3)
    np.testing.assert_array_equal(s.fy_ext, 2.0 * np.arange(n))
    assert (s.xs[:, 0] == 3.0).all()


def test_fields_have_their_declared_types_and_new_row_values():
    s = small_state()
    for name, f in ELEMENT_FIELDS.items():
        assert getattr(s, name).dtype == f.dtype and getattr(s, name).shape == (s.n,), name
    assert s.vx.sum() == 0 and (s.active).all() and (s.mu_scale == 1.0).all() and (s.group == -1).all()
    np.testing.assert_array_equal(s.x_ref, s.x)
    assert set(KERNEL_ELEMENTS) == set(ELEMENT_FIELDS) - {"weak", "ident"}
    np.testing.assert_array_equal(s.ident, np.arange(s.n))
    with pytest.raises(ValueError, match="radius"):
        State(dict(x=np.zeros(2), y=np.zeros(2)), K=2, margin=0.0)


def test_rebuild_grows_the_slots_and_append_keeps_rows_and_contacts():
    s = small_state(K=1)
    s.rebuild()
    assert s.K > 1 and s.nbn.max() <= s.K and s.nb.shape == (s.n, s.K)
    before = {name: getattr(s, name).copy() for name in CONTACT_FIELDS}
    x_old = s.x.copy()
    s.append(x=np.array([20.0, 21.0]), y=np.array([1.0, 1.0]), radius=np.array([0.5, 0.5]),
             layer=np.array([25, 25]), inv_mass=np.array([2.0, 2.0]))
    assert s.n == 42 and (s.layer[-2:] == 25).all() and not s.wall[-2:].any() and (s.group[-2:] == -1).all()
    np.testing.assert_array_equal(s.x[:40], x_old)
    for name, old in before.items():
        np.testing.assert_array_equal(getattr(s, name)[:40], old)
        assert getattr(s, name + "2").shape == getattr(s, name).shape
    assert (s.nbn[40:] == 0).all() and (s.nb[40:] == -1).all()
    s.grow(s.K + 3)
    for name, old in before.items():
        kept = getattr(s, name)[:40]
        np.testing.assert_array_equal(kept[:, :old.shape[1]] if old.ndim == 2 else kept, old)


def test_remove_makes_elements_absent_and_keeps_their_rows():
    s = small_state()
    s.vx[:] = 1.0
    mask = np.zeros(s.n, bool)
    mask[[3, 7]] = True
    assert s.remove(mask) == 2
    assert not s.active[[3, 7]].any() and (s.radius[[3, 7]] == 0).all() and (s.vx[[3, 7]] == 0).all()
    assert s.active.sum() == s.n - 2 and s.n == 40 and (s.vx[~mask] == 1.0).all()
    assert not s.free[[3, 7]].any() and not s.free[s.wall].any()


def test_checkpoint_arrays_round_trip(tmp_path):
    s = small_state()
    s.rebuild()
    s.xs[s.nb >= 0] = 0.25
    np.savez(tmp_path / "ck.npz", **s.arrays())
    t = small_state()
    t.x[:] = 0.0
    with np.load(tmp_path / "ck.npz") as ck:
        t.load(ck)
    for name in (*ELEMENT_FIELDS, *CONTACT_FIELDS):
        assert getattr(t, name).tobytes() == getattr(s, name).tobytes(), name
    assert t.K == s.K and t.nb2.shape == s.nb.shape and (t.nb2 == -1).all()


def test_renumbering_puts_neighbours_close_and_keeps_identities_and_contacts():
    rng = np.random.default_rng(3)
    n = 600
    gx, gy = np.meshgrid(np.arange(30) * 1.15, np.arange(20) * 1.15)
    order = rng.permutation(n)  # a packing's random row order
    cols = dict(x=gx.ravel()[order] + rng.uniform(-0.03, 0.03, n), y=gy.ravel()[order], radius=np.full(n, 0.6),
                wall=np.zeros(n, bool), layer=np.arange(n) % 24 + 1, inv_mass=np.ones(n))
    plain = State(cols, K=8, margin=0.1, renumber=False)
    plain.rebuild()
    i = np.repeat(np.arange(n)[:, None], plain.K, axis=1)  # (the slots fitted to the longest row)
    lo, hi = np.minimum(i, plain.nb), np.maximum(i, plain.nb)
    plain.xs[:] = np.where(plain.nb >= 0, lo * 1e-3 + hi * 1e-6, 0.0)  # a history (one per pair) to carry over
    plain.flags[:] = 1
    s = copy.deepcopy(plain)
    s.renumbering = True
    s.rebuild()
    assert sorted(s.ident) == list(range(n)) and not np.array_equal(s.ident, np.arange(n))
    for name in ("x", "y", "layer", "radius"):
        np.testing.assert_array_equal(s.by_identity(getattr(s, name)), cols[name].astype(getattr(s, name).dtype))
    np.testing.assert_array_equal(s.rows_of(s.ident), np.arange(n))

    def pairs(state):  # {(identity i, identity j): history} of every listed pair
        out = {}
        for i in range(state.n):
            for k in range(state.nbn[i]):
                j = state.nb[i, k]
                out[tuple(sorted((state.ident[i], state.ident[j])))] = (state.xs[i, k], state.flags[i, k])
        return out

    assert pairs(s) == pairs(plain)  # the same pairs with the same history, whichever row holds them

    def spread(state):  # the mean index distance of listed neighbours
        i = np.repeat(np.arange(state.n), state.nbn)
        j = np.concatenate([state.nb[k, :state.nbn[k]] for k in range(state.n)])
        return np.abs(i - j).mean()

    assert spread(s) < 0.15 * spread(plain)
    s.rebuild()  # in order already: nothing moves
    assert pairs(s) == pairs(plain)
