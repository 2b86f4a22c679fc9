"""numba kernels of the engine: neighbours, contact forces, integration. No I/O, no classes.

Data layout (struct of arrays, SI units, per metre of thickness), passed in the numba structrefs
of :mod:`cdem_engine.state` (``e`` the elements, ``c`` the contacts; their fields are declared there):

- elements: ``x, y, vx, vy`` (m, m/s), ``radius`` (m), ``inv_mass`` (1/kg; 0 for walls and
  absent elements), ``wall`` (bool), ``active`` (bool: takes part in contacts), ``group``
  (int32, a wall's motion group; -1 for free elements), ``mu_scale``/``strength_scale`` (per
  element multipliers of friction / cohesion or breaking strain, 1 by default), ``fx_ext, fy_ext``
  (external forces, N/m);
- contacts: a Verlet list ``nb`` (n, K) int32 (-1 pads) with counts ``nbn``, per slot the tangential
  spring displacement ``xs`` (m) and ``flags`` (bit 0: cohesion intact, bit 1: bond intact). The
  elements are cut into *Newton blocks* of consecutive indices (``newton_block_size``: 8 blocks,
  more beyond 65,536 elements; a function of n only, so results do not depend on the thread
  count). A pair inside one block is listed once, in the row of its lower index, which computes
  it and gives j the opposite force (Newton's third law; one thread owns the block, so no
  atomics). A pair across two blocks, and a free element's pair with a wall, is listed in the
  free elements' rows, from both sides when both are free: each side writes only its own forces.
  Walls list nothing. ``listed_twice`` finds a list that breaks this rule (one made before it:
  the force kernel would count such a pair twice). Each row is in the order of its partners' rows,
  and a listed pair out of reach adds nothing, so an element's forces are summed over its touching
  pairs in one order whenever the list was built and however wide its skin: the skin and the
  moments of the rebuilds change no result (``tests/engine/test_engine.py`` runs three skins to the
  same bits). The list is rebuilt when the two largest displacements since its build together pass
  the skin (:func:`closing`), less twice the slack that partial rebuilds leave: where few elements
  moved, only the rows near them are rebuilt (:func:`_rebuild` says why that is safe), and a run is the
  same to the bit as one that rebuilds the whole list every time.

Contact laws (BRIEF §3), d the centre distance, R = ri + rj, n the unit vector from i to j:

- bonded (``model == 1``): while the bond is intact, ``Fn = Kn (d − R)`` along n (attractive in
  tension, repulsive in compression); the bond breaks for good when ``d − R >= r0 R``; a broken
  pair only repels, ``Kn (R − d)``, when d < R.
- frictional–cohesive (``model == 0``): ``Fn = Kn (R − d)`` for d < R (no tension); a tangential
  spring ``Fs = Ks Xs`` with Xs the accumulated relative tangential displacement, limited by the
  Coulomb limit. Cohesion C0 acts *with the normal force* (Eq. 2's cohesive term "in parallel with
  that used to calculate the normal force"): while the contact's cohesion is intact the limit is
  ``μ (Fn + C0)``, after it ``μ Fn`` (``law == LAW_NORMAL``, the engine's model; docs/VALIDATION.md
  has the evidence). An element–element contact's C0 goes with its size (``cohesion_size =
  contact``): ``C0 (ri + rj) / (2 R_ref)``, R_ref the default radii's mean radius, so the bulk
  cohesion does not depend on the radii (VALIDATION.md §3). At the limit the contact slips (Xs is
  capped) and, with ``first_slip``, loses its cohesion. When d >= R the contact is lost: Xs and the cohesion are reset (cohesion is never
  regained). The other readings of Eq. 2 that VALIDATION.md compares are kept selectable
  (``cohesion_law``): ``LAW_ADDITIVE`` limit ``μ Fn + C0``; ``LAW_LITERAL`` ``Fs = Ks Xs + C0``
  limited to ``μ Fn``; ``LAW_TENSILE_BOND`` and ``LAW_TENSILE_NORMAL``, where intact cohesion
  also holds the contact in tension up to ``Kn (d − R) = C0``, with limits ``μ Fn + C0`` and
  ``μ (Fn + C0)`` (Fn signed, negative in tension).

The viscous interval (``e.viscous``; a pair with an element in it is marked ``FLAG_VISCOUS`` by the
list's build, whatever the model): a frictionless elastic core ``Fn = Kn (d − R)`` for d < R and a
central dashpot ``c w(d) (v_j − v_i)·n`` along n, of weight ``w = 1`` while the pair touches, falling
linearly to 0 at ``d = VISCOUS_REACH × R`` (1.5 R; the force is continuous as pairs come and go), no
tangential spring and no Coulomb limit. A central force of the relative velocity only, so a rigid
rotation costs nothing (elements do not spin) and the stress is symmetric; the interval's shear stress
grows with the shear rate (``c`` from the viscosity: :mod:`cdem_engine.constants`). Its elements
carry no drag (``ν = 0``): their dashpots dissipate, and a drag on the absolute velocity would resist
the flow itself. A viscous element's pairs with the cover and with walls have the same law (no slip).

Walls (``walls``, a :class:`cdem_engine.records.Walls`: per group its friction, cohesion, velocity and
row shape, and the accumulators of the force on it): an element–wall contact has the group's friction
and cohesion. A group is a row of disks (cdem's: an element between two of them sits in the groove
and must climb out to slide) or a *smooth row* (``e.wall_row`` codes ``ROW_PIECE``, ``ROW_FIRST``,
``ROW_LAST``; the list's build marks its pairs ``FLAG_LINE``): the row acts as its line, the segment
through its elements' centres thickened by their radius and rounded at the row's ends. Each row
element owns the line within half the row's spacing of its centre (``walls.half``, along the row's
direction ``walls.ux, uy``); a free element over that stretch touches the line with the line's
normal, at its distance from it (:func:`_row_separation`); the first and last elements act as disks
beyond their centres (the rounded ends). The spring history is the slot's, so it starts anew when an
element slides on to the next row element's stretch (as it does on a row of disks). The list reaches
one wall radius further for smooth rows, and the force kernel tests its pairs within
``R + r_wall``. With the stress, the force of the free elements on each group is summed per Newton
block into ``walls.fx, walls.fy`` (block by block: no atomics, the same sum for any thread count).

Motion: ``m a = Σ contact forces − ν v + m g``, velocity Verlet (half kick, drift, force, half
kick; damping uses the half-step velocity). In ``run_steps`` a step is one pass over the
Newton blocks (:func:`forces_kick_drift`): a block's forces, then, as they are complete, its
elements' closing half kick and the next step's opening kick and drift, written into the other half
of a double buffer of x, y, vx, vy (the other blocks still read the old values). Walls move with
their prescribed velocities. Elements do not rotate (translational degrees of freedom only, as in
the brief's force sum).

Why the loops look as they do (pairs computed once per Newton block, unsigned indices, one pass per
step, the law of a plain material compiled alone: :func:`plain_material`) is told in docs/benchmarks.md,
with the measurements: the roofline of the step.
"""

from __future__ import annotations

import functools

import numpy as np
from numba import literally, njit, prange

from cdem_engine.records import (LAW_ADDITIVE, LAW_LITERAL, LAW_TENSILE_BOND, MODEL_BONDED,  # noqa: F401
                                 LAW_NORMAL, LAW_TENSILE_NORMAL, MODEL_FRICTIONAL, VISCOUS_REACH)
from cdem_post.shared.cells import cell_list, masked_bounds

FLAG_COHESION = np.int8(1)
FLAG_BOND = np.int8(2)
FLAG_LINE = np.int8(4)  # the pair's j is an element of a smooth wall row (set by the list's build)
FLAG_VISCOUS = np.int8(8)  # either element is in the viscous interval: the viscous law (set by the list's build)
ROW_PIECE = np.int8(1)  # e.wall_row: an element of a smooth row
ROW_FIRST = np.int8(2)  # ... its first element (the row's rounded start)
ROW_LAST = np.int8(4)  # ... its last element (the row's rounded end)
PLAIN = 1  # plain_material's code of a plain material
_THREAD_BLOCKS = 64  # the parallel loops' share-out: chunks of consecutive elements
_NEWTON_BLOCKS = 8  # at least; doubled while each block would still hold >= _NEWTON_MIN_SIZE elements
_NEWTON_MIN_SIZE = 4096


@njit(cache=True)
def newton_block_size(n):
    """Elements per Newton block for n elements: 8 blocks, doubled while blocks keep >= 4,096 elements.

    A power-of-two count of blocks shares out evenly over 2, 4 or 8 threads; the size depends
    on n only, so which pairs are computed once (and so every result) is the same for any
    number of threads.
    """
    blocks = _NEWTON_BLOCKS
    while n // (2 * blocks) >= _NEWTON_MIN_SIZE:
        blocks *= 2
    return max((n + blocks - 1) // blocks, 1)


def newton_blocks(n: int) -> int:
    """How many Newton blocks n elements make (the rows of the wall-force accumulators, records.walls)."""
    size = newton_block_size(n)
    return (n + size - 1) // size


def listed_twice(nb, nbn, wall) -> bool:
    """Whether a list holds a pair inside a Newton block in the higher element's row too (an old full list)."""
    n, K = nb.shape
    i = np.arange(n)[:, None]
    j = np.where(np.arange(K)[None, :] < nbn[:, None], nb, n)
    size = newton_block_size(n)
    inside = (j < i) & (j // size == i // size)
    return bool(np.any(inside & ~wall[np.minimum(j, n - 1)]))


@njit(cache=True)
def build_neighbours(e, margin, new, old):
    """Rebuild the Verlet list into ``new``: pairs with d < ri + rj + margin, in the rows the module
    docstring says.

    History (xs, flags) of pairs listed in ``old``, in either element's row, is carried over (the
    two slots of a pair hold the same values). Returns the largest neighbour count found (> K means
    the arrays were too small: nothing beyond K was stored).
    """
    return _build_rows(e, margin, new, old, np.zeros(0, np.bool_), _grid(e, margin))


@njit(cache=True)
def _grid(e, margin):
    """The search's square cells: (x0, y0, cell, nx, ny, any viscous element); nx = 0 when no element is
    active. A cell is at least the reach of the widest pair plus the margin, so a listed pair's elements
    are in the same or neighbouring cells."""
    x, y, radius, active = e.x, e.y, e.radius, e.active
    n = x.shape[0]
    x0, y0, x1, y1, _ = masked_bounds(x, y, active)
    if not np.isfinite(x0):  # no active element (with a position)
        return x0, y0, 1.0, 0, 0, False
    rmax = 0.0
    rrow = 0.0  # the largest element of a smooth row: a row's line reaches one radius beyond its disks
    row = e.wall_row
    viscous = e.viscous
    any_viscous = False
    for i in range(n):
        if active[i]:
            rmax = max(rmax, radius[i])
            if row[i] != 0:
                rrow = max(rrow, radius[i])
            any_viscous = any_viscous or viscous[i]
    cell = 2.0 * rmax + margin
    if rrow > 0.0:
        cell = max(2.0 * rmax, rmax + 2.0 * rrow) + margin
    if any_viscous:  # a viscous pair interacts up to VISCOUS_REACH x (ri + rj) apart
        cell = max(cell, 2.0 * VISCOUS_REACH * rmax + margin + rrow)
    nx = max(int((x1 - x0) / cell) + 1, 1)
    ny = max(int((y1 - y0) / cell) + 1, 1)
    return x0, y0, cell, nx, ny, any_viscous


@njit(cache=True, parallel=True)
def _build_rows(e, margin, new, old, only, grid):
    """:func:`build_neighbours` of every row (``only`` empty) or of the rows ``only`` marks (n bools; the
    other rows of ``new`` are left as they were: :func:`_partial_build`), in the cells ``grid`` (:func:`_grid`
    of ``e`` and ``margin``)."""
    x, y, radius, active, wall = e.x, e.y, e.radius, e.active, e.wall
    row = e.wall_row
    viscous = e.viscous
    nb, nbn, xs, flags = new.nb, new.nbn, new.xs, new.flags
    old_nb, old_nbn, old_xs, old_flags = old.nb, old.nbn, old.xs, old.flags
    n = x.shape[0]
    K = nb.shape[1]
    partial = only.shape[0] > 0
    x0, y0, cell, nx, ny, any_viscous = grid
    if nx == 0:
        if not partial:
            nbn[:] = 0
        return 0
    start, order = cell_list(x, y, active, x0, y0, cell, nx, ny)
    # what the search reads of each candidate, in the cells' order: contiguous loads, not gathers
    px, py, pr, pwall, pline = _in_cell_order(x, y, radius, wall, row, order)
    most = np.zeros(_THREAD_BLOCKS, np.int64)
    size = (n + _THREAD_BLOCKS - 1) // _THREAD_BLOCKS
    own = newton_block_size(n)
    for b in prange(_THREAD_BLOCKS):
        for i in range(b * size, min((b + 1) * size, n)):
            if partial and not only[i]:
                continue
            nbn[i] = 0
            if not active[i] or wall[i]:
                nb[i, :] = -1
                xs[i, :] = 0.0
                flags[i, :] = 0
                continue
            xi, yi, ri = x[i], y[i], radius[i]
            cx = min(max(int((xi - x0) / cell), 0), nx - 1)
            cy = min(max(int((yi - y0) / cell), 0), ny - 1)
            first = (i // own) * own  # the first element of i's Newton block
            count = 0
            m = old_nbn[i]
            for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
                # the three cells of a row of cells are consecutive in the cells' order
                for k in range(start[gy * nx + max(cx - 1, 0)], start[gy * nx + min(cx + 2, nx)]):
                    j = order[k]
                    dx = px[k] - xi
                    dy = py[k] - yi
                    rj = pr[k]
                    reach = ri + rj + margin
                    line = pline[k]
                    if line:
                        reach += rj
                    visc = any_viscous and (viscous[i] or viscous[j])  # no load of viscous[j] in other models
                    if visc:
                        reach += (VISCOUS_REACH - 1.0) * (ri + rj)
                    # near, and neither itself nor a pair that j's row holds: one branch, on the test as a
                    # whole (its parts follow no pattern a branch predictor can learn)
                    if (dx * dx + dy * dy < reach * reach) & (j != i) & ~((first <= j) & (j < i) & ~pwall[k]):
                        if count < K:
                            nb[i, count] = j
                            flags[i, count] = (FLAG_LINE if line else 0) | (FLAG_VISCOUS if visc else 0)
                        count += 1
            listed = min(count, K)
            nbn[i] = listed
            most[b] = max(most[b], count)
            # the row in the order of its partners' rows: the forces' sums then take the touching pairs in an
            # order that does not depend on when the list was built, nor on the margin or the cells
            for s in range(1, listed):
                j = nb[i, s]
                fl = flags[i, s]
                t = s
                while t > 0 and nb[i, t - 1] > j:
                    nb[i, t] = nb[i, t - 1]
                    flags[i, t] = flags[i, t - 1]
                    t -= 1
                nb[i, t] = j
                flags[i, t] = fl
            # each pair's history from the old list: in i's row, from the slot after the last pair found
            # there (rows in the same order: most often the first one looked at), else in j's row
            hint = 0
            for s in range(listed):
                j = nb[i, s]
                xs[i, s] = 0.0
                found = False
                t = hint
                for _ in range(m):
                    if t >= m:
                        t = 0
                    if old_nb[i, t] == j:
                        xs[i, s] = old_xs[i, t]
                        flags[i, s] |= old_flags[i, t]
                        found = True
                        hint = t + 1
                        break
                    t += 1
                if not found:  # held in j's row before (the blocks moved as n changed)
                    for t in range(old_nbn[j]):
                        if old_nb[j, t] == i:
                            xs[i, s] = old_xs[j, t]
                            flags[i, s] |= old_flags[j, t]
                            break
            for s in range(listed, K):  # the empty slots hold nothing (the list and its spare alike)
                nb[i, s] = -1
                xs[i, s] = 0.0
                flags[i, s] = 0
    return most.max()


@njit(cache=True, parallel=True)
def _in_cell_order(x, y, radius, wall, row, order):
    """x, y, radius, the wall flag and whether it is an element of a smooth row, of the elements ``order``
    lists (the cell list's order)."""
    m = order.shape[0]
    px, py, pr = np.empty(m), np.empty(m), np.empty(m)
    pwall, pline = np.empty(m, np.bool_), np.empty(m, np.bool_)
    for k in prange(m):
        j = order[k]
        px[k] = x[j]
        py[k] = y[j]
        pr[k] = radius[j]
        pwall[k] = wall[j]
        pline[k] = wall[j] and row[j] != 0
    return px, py, pr, pwall, pline


@njit(cache=True, inline="always")
def _row_separation(code, ux, uy, half, dx, dy, d, nx, ny):
    """A free element's separation from a smooth row through one of its elements (module docstring).

    ``code`` the row element's ``wall_row``, (ux, uy) the row's direction, ``half`` half its spacing,
    (dx, dy) the row element's centre minus the free element's, (d, nx, ny) their distance and unit
    vector as disks. Returns (d, nx, ny) of the contact: the disks' at a rounded end of the row, the
    line's (its distance, the unit vector from the free element to it) over the row element's
    stretch, d = inf where another element of the row owns the free element (or none does).
    """
    t = -(dx * ux + dy * uy)  # along the row, from the row element's centre to the free element
    if (t < 0.0 and (code & ROW_FIRST) != 0) or (t >= 0.0 and (code & ROW_LAST) != 0):
        return d, nx, ny
    if t < -half or t >= half:
        return np.inf, nx, ny
    h = dx * uy - dy * ux  # across it, along the row's normal (-uy, ux)
    if h >= 0.0:
        return h, uy, -ux
    return -h, -uy, ux


@njit(cache=True, parallel=True)
def contact_forces(e, c, material, walls, dt, want_stress):
    """Contact forces (``e.fx, e.fy``) on every active non-wall element of ``e`` over the list ``c``
    (and its average stress ``e.sxx, e.syy, e.sxy`` when asked).

    ``material``, a :class:`cdem_engine.records.Material`: spring constants (N/m), the element–element
    friction coefficient and cohesion (N), the model code, breaking strain r0, flexural slip (contacts
    between elements of different layers carry no tangential force), the cohesion law (module
    docstring) and, when > 0, the cohesion's scaling with the contact's size: an element–element
    contact's cohesion is ``c0 × (ri + rj) × cohesion_per_size`` (1 / (2 R_ref), 1/m; 0: every
    contact has c0).
    Element–wall contacts take the friction and cohesion of the wall's group (``walls``, a
    :class:`cdem_engine.records.Walls`); an element of a smooth row is a piece of the row's line
    (:func:`_row_separation`). Stress (Pa, compression positive): ``σ = −(1/πr²) Σ f ⊗ l`` with
    l = r n; with it, the force of the free elements on each wall group (``walls.fx, walls.fy``, a
    row per Newton block, when the accumulators have the rows).
    """
    size = newton_block_size(e.x.shape[0])
    blocks = (e.x.shape[0] + size - 1) // size
    scaled = any_scaled(e)
    if want_stress:  # (the force kernel takes it as a literal)
        for b in prange(blocks):
            _block_forces(e, c, material, walls, dt, True, b, size, 0, scaled)
    else:
        for b in prange(blocks):
            _block_forces(e, c, material, walls, dt, False, b, size, 0, scaled)


@njit(cache=True)
def any_external(e):
    """Whether any element has an external force (``fx_ext``, ``fy_ext``): else the kicks read neither."""
    for i in range(e.x.shape[0]):
        if e.fx_ext[i] != 0.0 or e.fy_ext[i] != 0.0:
            return True
    return False


@njit(cache=True)
def any_scaled(e):
    """Whether any element's friction or strength factor (``mu_scale``, ``strength_scale``) is not 1: else the
    force kernel reads neither (a factor of 1 changes no bit of a product)."""
    for i in range(e.x.shape[0]):
        if e.mu_scale[i] != 1.0 or e.strength_scale[i] != 1.0:
            return True
    return False


@njit(cache=True)
def _block_forces(e, c, material, walls, dt, want_stress, b, size, plain, scaled):
    """:func:`contact_forces` of the rows of Newton block ``b`` (``size`` elements each): the forces
    on its elements are complete when it returns (a pair across blocks is computed from both sides).
    ``plain`` and ``want_stress`` are literals (compiled once for each value): ``plain``, :func:`plain_material`'s
    code, PLAIN compiles the law of a plain material alone, without the other models' and laws' branches
    (the same arithmetic)."""
    literally(plain)
    literally(want_stress)
    kn, ks, mu_ee, c_ee = material.kn, material.ks, material.friction, material.cohesion
    r0, c_per_size, dashpot = material.breaking_strain, material.cohesion_per_size, material.dashpot
    first_slip, flexural = material.first_slip, material.flexural_slip
    model = MODEL_FRICTIONAL if plain else material.model
    law = LAW_NORMAL if plain else material.law
    has_dashpots = False if plain else dashpot > 0.0
    group_mu, group_c, row_ux, row_uy, row_half = walls.friction, walls.cohesion, walls.ux, walls.uy, walls.half
    group_fx, group_fy = walls.fx, walls.fy
    x, y, vx, vy, radius, active, wall = e.x, e.y, e.vx, e.vy, e.radius, e.active, e.wall
    group, layer, mu_scale, strength_scale, row = e.group, e.layer, e.mu_scale, e.strength_scale, e.wall_row
    fx, fy, sxx, syy, sxy = e.fx, e.fy, e.sxx, e.syy, e.sxy
    nb, nbn, xs, flags = c.nb, c.nbn, c.xs, c.flags
    n = x.shape[0]
    tensile_law = model != MODEL_BONDED and law >= LAW_TENSILE_BOND
    on_walls = want_stress and b < group_fx.shape[0]
    if on_walls:
        group_fx[b, :] = 0.0
        group_fy[b, :] = 0.0
    lo = np.uint64(b * size)
    hi = np.uint64(min((b + 1) * size, n))
    fx[lo:hi] = 0.0
    fy[lo:hi] = 0.0
    if want_stress:
        sxx[lo:hi] = 0.0
        syy[lo:hi] = 0.0
        sxy[lo:hi] = 0.0
    for i in range(lo, hi):
        fxi = 0.0
        fyi = 0.0
        s_xx = 0.0
        s_yy = 0.0
        s_xy = 0.0
        if active[i] and not wall[i]:
            ri = radius[i]
            for s in range(nbn[i]):
                j = np.uint32(nb[i, s])  # listed slots hold j >= 0: unsigned, so no negative-index fix-up
                dx = x[j] - x[i]
                dy = y[j] - y[i]
                d2 = dx * dx + dy * dy
                R = ri + radius[j]
                fl = flags[i, s]
                held = tensile_law & ((fl & FLAG_COHESION) != 0)
                # a smooth row's line may touch beyond the disk (within one more radius of its centre)
                reach = R + radius[j] * np.float64((fl & FLAG_LINE) != 0)
                visc = has_dashpots and (fl & FLAG_VISCOUS) != 0  # loop-invariant first: other models skip it
                if visc:
                    reach += (VISCOUS_REACH - 1.0) * R
                if not (model == MODEL_BONDED or d2 < reach * reach or held or visc):  # not engaged: reset
                    xs[i, s] = 0.0
                    flags[i, s] = fl & ~FLAG_COHESION
                    continue
                d = np.sqrt(d2)
                if d <= 0.0:
                    continue
                nx_ = dx / d
                ny_ = dy / d
                if fl & FLAG_LINE:
                    g = group[j]
                    d, nx_, ny_ = _row_separation(row[j], row_ux[g], row_uy[g], row_half[g], dx, dy, d, nx_, ny_)
                fn = 0.0  # along n: > 0 pulls i towards j
                ft = 0.0  # along t = (-ny, nx)
                if visc:  # a frictionless elastic core and a central dashpot of weight w(d)
                    if d < R:
                        fn = kn * (d - R)
                    w = (VISCOUS_REACH * R - d) / ((VISCOUS_REACH - 1.0) * R)
                    if w > 0.0:
                        vn = (vx[j] - vx[i]) * nx_ + (vy[j] - vy[i]) * ny_
                        fn += dashpot * min(w, 1.0) * vn
                elif model == MODEL_BONDED:
                    if fl & FLAG_BOND:
                        r0ij = r0 * min(strength_scale[i], strength_scale[j]) if scaled else r0
                        if d - R >= r0ij * R:
                            flags[i, s] = fl & ~FLAG_BOND
                            if d < R:
                                fn = kn * (d - R)
                        else:
                            fn = kn * (d - R)
                    elif d < R:
                        fn = kn * (d - R)
                else:
                    coh = (fl & FLAG_COHESION) != 0
                    if wall[j]:
                        mu = group_mu[group[j]] * mu_scale[i] if scaled else group_mu[group[j]]
                        c0 = group_c[group[j]]
                    elif flexural and layer[i] != layer[j]:
                        mu = 0.0
                        c0 = 0.0
                    else:
                        if scaled:
                            mu = mu_ee * min(mu_scale[i], mu_scale[j])
                            c0 = c_ee * min(strength_scale[i], strength_scale[j])
                        else:
                            mu = mu_ee
                            c0 = c_ee
                        if c_per_size > 0.0:
                            c0 *= R * c_per_size
                    if d < R or (tensile_law and coh and kn * (d - R) < c0):
                        fn = kn * (d - R)
                        tx = -ny_
                        ty = nx_
                        vt = (vx[j] - vx[i]) * tx + (vy[j] - vy[i]) * ty
                        xsi = xs[i, s] + vt * dt
                        trial = ks * xsi
                        press = -fn  # compression positive
                        cc = c0 if coh else 0.0
                        if law == LAW_ADDITIVE or law == LAW_TENSILE_BOND:
                            limit = mu * press + cc
                        elif law == LAW_LITERAL:
                            limit = mu * press
                            if coh:
                                trial += cc if xsi >= 0 else -cc
                        else:  # LAW_NORMAL, LAW_TENSILE_NORMAL
                            limit = mu * (press + cc)
                        if limit < 0.0:
                            limit = 0.0
                        if abs(trial) > limit:
                            trial = limit if trial > 0 else -limit
                            xsi = trial / ks
                            if law == LAW_LITERAL and coh:
                                xsi = (trial - (cc if trial >= 0 else -cc)) / ks
                            if first_slip:
                                fl = fl & ~FLAG_COHESION
                        xs[i, s] = xsi
                        flags[i, s] = fl
                        ft = trial
                    else:
                        xs[i, s] = 0.0
                        flags[i, s] = fl & ~FLAG_COHESION
                if fn == 0.0 and ft == 0.0:
                    continue
                cfx = fn * nx_ - ft * ny_
                cfy = fn * ny_ + ft * nx_
                fxi += cfx
                fyi += cfy
                if on_walls and wall[j]:
                    group_fx[b, group[j]] -= cfx
                    group_fy[b, group[j]] -= cfy
                newton = j >= lo and j < hi and not wall[j]  # j > i in the block: its share of the pair
                if newton:
                    fx[j] -= cfx
                    fy[j] -= cfy
                if want_stress:
                    lx = ri * nx_
                    ly = ri * ny_
                    s_xx -= cfx * lx
                    s_yy -= cfy * ly
                    s_xy -= 0.5 * (cfx * ly + cfy * lx)
                    if newton:  # f_j = −f, l_j = −rj n
                        lx = radius[j] * nx_
                        ly = radius[j] * ny_
                        sxx[j] -= cfx * lx
                        syy[j] -= cfy * ly
                        sxy[j] -= 0.5 * (cfx * ly + cfy * lx)
        fx[i] += fxi
        fy[i] += fyi
        if want_stress:
            area = np.pi * radius[i] * radius[i]
            if area > 0.0 and active[i] and not wall[i]:
                sxx[i] = (sxx[i] + s_xx) / area
                syy[i] = (syy[i] + s_yy) / area
                sxy[i] = (sxy[i] + s_xy) / area
            else:
                sxx[i] = 0.0
                syy[i] = 0.0
                sxy[i] = 0.0


@njit(cache=True)
def touching_walls(e, c, walls):
    """(n, K) bool: the slots of free elements' contacts with the elements of wall groups of cohesion > 0
    that touch now, a smooth row's line as :func:`contact_forces` sees it."""
    x, y, radius, active, wall, group, row = e.x, e.y, e.radius, e.active, e.wall, e.group, e.wall_row
    n, K = c.nb.shape
    out = np.zeros((n, K), np.bool_)
    for i in range(n):
        if wall[i] or not active[i]:
            continue
        for s in range(c.nbn[i]):
            j = c.nb[i, s]
            if not wall[j] or not active[j] or walls.cohesion[group[j]] <= 0.0:
                continue
            dx = x[j] - x[i]
            dy = y[j] - y[i]
            R = radius[i] + radius[j]
            d = np.sqrt(dx * dx + dy * dy)
            if c.flags[i, s] & FLAG_LINE:
                g = group[j]
                d, _, _ = _row_separation(row[j], walls.ux[g], walls.uy[g], walls.half[g], dx, dy, d, 0.0, 0.0)
            out[i, s] = d < R
    return out


@njit(cache=True, parallel=True)
def kick_drift(e, walls, motion, kicks, drift):
    """``kicks`` half kicks (v += a dt/2, each) and, if ``drift``, the drift (x += v dt) of every element.

    ``a = f/m + g − ν v / m`` with ``f`` the contact force plus the external force (fx_ext, fy_ext),
    ``motion`` = (damping ν, gx, gy, dt). Two kicks are the closing half kick of one step and the
    opening one of the next (the force does not change between them): one pass over the elements
    instead of two, the same arithmetic. Walls take their group's velocity (``walls.vx, walls.vy``), plus,
    for a group turning at ``walls.spin``, the velocity that turns them by ``spin × dt`` about its hinge
    in the step (a chord of the circle: distances from the hinge are kept).
    Returns :func:`closing` of the displacements since (x_ref, y_ref), for the Verlet-skin rebuild test.
    """
    n = e.x.shape[0]
    size = (n + _THREAD_BLOCKS - 1) // _THREAD_BLOCKS
    most = np.zeros((_THREAD_BLOCKS, 2))
    external = any_external(e)
    for b in prange(_THREAD_BLOCKS):
        _kick_range(e, e, walls, motion, kicks, drift, b * size, min((b + 1) * size, n), most[b], external)
    return closing(most)


@njit(cache=True)
def closing(most):
    """The most any pair's distance can have shrunk since the list's build: the sum of the two largest
    displacements since (x_ref, y_ref), from ``most``, the two largest squared displacements of each part
    of the elements (one part per row). A pair that was not listed was at least the margin beyond reach;
    it can reach only once this exceeds the margin (each of two elements moved by its displacement at
    most), so :func:`run_steps` rebuilds the list then. (The test of the largest displacement against half
    the margin rebuilds it up to twice as often, when one element moves much faster than the rest.)"""
    a = 0.0
    b = 0.0
    for k in range(most.shape[0]):
        for v in (most[k, 0], most[k, 1]):
            if v > b:
                if v > a:
                    b = a
                    a = v
                else:
                    b = v
    return np.sqrt(a) + np.sqrt(b)


@njit(cache=True)
def _kick_range(e, out, walls, motion, kicks, drift, start, stop, most, external):
    """:func:`kick_drift` of the rows ``start`` to ``stop``, the new velocities and positions written into
    ``out`` (``e`` itself, or the other half of a double buffer: an absent element's are copied); the two
    largest squared displacements since (x_ref, y_ref) among them go into ``most`` (0 without the drift)."""
    damping, gx, gy, dt = motion
    group_vx, group_vy, spin, hinge_x, hinge_y = walls.vx, walls.vy, walls.spin, walls.hinge_x, walls.hinge_y
    x, y, vx, vy, fx, fy, fx_ext, fy_ext = e.x, e.y, e.vx, e.vy, e.fx, e.fy, e.fx_ext, e.fy_ext
    inv_mass, wall, active, group, x_ref, y_ref = e.inv_mass, e.wall, e.active, e.group, e.x_ref, e.y_ref
    viscous = e.viscous
    x2, y2, vx2, vy2 = out.x, out.y, out.vx, out.vy
    a = 0.0  # the largest squared displacement, and the second
    b = 0.0
    # unsigned bounds: array accesses with i need no negative-index fix-up
    for i in range(np.uint64(start), np.uint64(stop)):
        if not active[i]:
            x2[i] = x[i]
            y2[i] = y[i]
            vx2[i] = vx[i]
            vy2[i] = vy[i]
            continue
        if wall[i]:
            g = group[i]
            ux = group_vx[g]
            uy = group_vy[g]
            w = spin[g]
            if w != 0.0:  # a rotating group: the velocity that turns it by spin x dt about its hinge in this step
                px = x[i] - hinge_x[g]  # (exactly: a rigid turn, not the tangent, which would spiral out)
                py = y[i] - hinge_y[g]
                cs = np.cos(w * dt) - 1.0
                sn = np.sin(w * dt)
                ux += (cs * px - sn * py) / dt
                uy += (sn * px + cs * py) / dt
        else:
            im = inv_mass[i]
            h = 0.5 * dt
            # (without external forces, + 0.0 is what adding the zero fx_ext did, to the bit: -0.0 + 0.0 = 0.0)
            ax = (fx[i] + (fx_ext[i] if external else 0.0)) * im + gx
            ay = (fy[i] + (fy_ext[i] if external else 0.0)) * im + gy
            shrink = 1.0 if viscous[i] else 1.0 + h * damping * im  # the viscous interval: no drag
            ux = vx[i]
            uy = vy[i]
            for _ in range(kicks):
                # implicit in the damping term: stable for any ν dt / m
                ux = (ux + h * ax) / shrink
                uy = (uy + h * ay) / shrink
        vx2[i] = ux
        vy2[i] = uy
        if drift:
            xi = x[i] + ux * dt
            yi = y[i] + uy * dt
            x2[i] = xi
            y2[i] = yi
            ddx = xi - x_ref[i]
            ddy = yi - y_ref[i]
            dd = ddx * ddx + ddy * ddy
            if dd > b:
                if dd > a:
                    b = a
                    a = dd
                else:
                    b = dd
        else:
            x2[i] = x[i]
            y2[i] = y[i]
    most[0] = a
    most[1] = b


@njit(cache=True, parallel=True)
def forces_kick_drift(e, out, c, material, walls, motion, kicks, drift, plain, scaled, external):
    """One pass of a step: :func:`contact_forces` on the positions and velocities of ``e``, then, block by
    block as its forces are complete, :func:`kick_drift` into ``out`` (the other half of a double buffer
    of x, y, vx, vy: the other blocks still read this block's old values). The same arithmetic as the
    two kernels one after the other; one pass over the elements and one parallel region instead of two.
    No stress (:func:`run_steps` computes the last step's with :func:`contact_forces`). ``plain``
    (:func:`plain_material`'s code) is a literal: compiled for each value. ``scaled``: :func:`any_scaled`,
    ``external``: :func:`any_external` of ``e`` (else those arrays are not read).
    Returns :func:`closing` of the displacements since (x_ref, y_ref)."""
    literally(plain)
    n = e.x.shape[0]
    size = newton_block_size(n)
    blocks = (n + size - 1) // size
    most = np.zeros((blocks, 2))
    for b in prange(blocks):
        _block_forces(e, c, material, walls, motion[3], False, b, size, plain, scaled)
        _kick_range(e, out, walls, motion, kicks, drift, b * size, min((b + 1) * size, n), most[b], external)
    return closing(most)


@njit(cache=True)
def plain_material(material) -> int:
    """PLAIN for a plain material (frictional-cohesive, the normal cohesion law, no dashpots: the engine's
    default and every paper set-up), else 0. The force kernel is compiled for each code (docs/benchmarks.md,
    the roofline of the step): a plain material's has no branches of the other models and laws. (First
    slip and flexural slip as constants too gained 1.30-1.34 against 1.28, for four times the compiled
    variants.)"""
    if material.model != MODEL_FRICTIONAL or material.law != LAW_NORMAL or material.dashpot != 0.0:
        return 0
    return PLAIN


def run_steps(nsteps, start_mid_step, e, other, c, spare, material, walls, motion, margin, slack, stress_at_end,
              partial=True):
    """Advance ``nsteps`` velocity-Verlet steps; returns (steps completed, largest neighbour count, rebuilds of
    the list made).

    ``e`` the elements, ``other`` the same records with the other half of the double buffer of x, y,
    vx, vy (:meth:`cdem_engine.state.State.other_elements`); the result is in ``e`` when it returns.
    ``c`` is the contact list, ``spare`` the arrays a rebuild writes into; ``walls`` the wall groups
    (:class:`cdem_engine.records.Walls`), ``motion`` = (damping, gx, gy, dt); ``slack`` (one float, kept by
    the caller between calls: :attr:`cdem_engine.state.State.slack`) what the partial rebuilds hold back of
    the margin (:func:`_rebuild`); the stress is computed in the last step when ``stress_at_end``. Each step
    after the first opening kick and drift is one :func:`forces_kick_drift`: its forces, its closing half
    kick and the next step's opening kick and drift. A neighbour count above K means a rebuild overflowed:
    the step is left after its drift and rebuild attempt, and the caller grows K, rebuilds and calls again
    with ``start_mid_step``. ``partial=False`` rebuilds the whole list every time (the same result: a test
    and the benches' comparison).
    """
    steps = _steps_for(plain_material(material))
    return steps(nsteps, start_mid_step, e, other, c, spare, material, walls, motion, margin, slack, stress_at_end,
                 bool(partial))


@functools.cache
def _steps_for(code: int):
    """:func:`_run_steps` with ``plain`` the constant ``code``: a function of its own for each code, so that
    a call from Python is dispatched on its types alone (a literal argument from Python is typed anew at
    every call: 20 ms)."""

    @njit(cache=True)
    def steps(nsteps, start_mid_step, e, other, c, spare, material, walls, motion, margin, slack, stress_at_end,
              partial):
        return _run_steps(nsteps, start_mid_step, e, other, c, spare, material, walls, motion, margin, slack,
                          stress_at_end, partial, code)

    return steps


@njit(cache=True)
def _run_steps(nsteps, start_mid_step, e, other, c, spare, material, walls, motion, margin, slack, stress_at_end,
               partial, plain):
    """:func:`run_steps` with ``plain`` (:func:`plain_material`'s code) a literal."""
    literally(plain)
    K = c.nb.shape[1]
    # run-time values, not literals: numba would compile the kernels once for each literal call
    yes, no, one = nsteps >= 0, nsteps < 0, np.int64(1)
    # partial rebuilds where no pair acts beyond the list's reach (a bond or a tensile cohesion may)
    partial = partial and material.model == MODEL_FRICTIONAL and material.law < LAW_TENSILE_BOND
    scaled, external = any_scaled(e), any_external(e)  # (what the steps do not change)
    now, nxt = e, other
    # the list and the spare swap at each full rebuild (the new list is built into the spare, which then is the
    # list): no copy of the list per rebuild, one at the end when the list is in the spare
    cur, spr = c, spare
    done, most, flipped, swapped, builds = 0, 0, False, False, 0
    if nsteps > 0 and not start_mid_step:
        moved = kick_drift(now, walls, motion, one, yes)  # the first step's opening kick and drift
        if moved > margin - 2.0 * slack[0]:
            most, full = _rebuild(now, cur, spr, margin, slack, partial)
            if most <= K:
                builds += 1
                if full:
                    cur, spr, swapped = spr, cur, not swapped
    while most <= K and done < nsteps:
        last = done == nsteps - 1
        if last and stress_at_end:
            # the last step's forces with the stress and its closing half kick, in place: the general kernel,
            # compiled once for every material (the same arithmetic as the one pass)
            contact_forces(now, cur, material, walls, motion[3], yes)
            kick_drift(now, walls, motion, one, no)
            done += 1
            break
        moved = forces_kick_drift(now, nxt, cur, material, walls, motion, one if last else 2 * one,
                                  no if last else yes, plain, scaled, external)
        now, nxt = nxt, now
        flipped = not flipped
        done += 1
        if not last and moved > margin - 2.0 * slack[0]:
            most, full = _rebuild(now, cur, spr, margin, slack, partial)
            if most <= K:
                builds += 1
                if full:
                    cur, spr, swapped = spr, cur, not swapped
    if flipped:  # the result is in the other half of the buffer
        e.x[:] = now.x
        e.y[:] = now.y
        e.vx[:] = now.vx
        e.vy[:] = now.vy
    if swapped:  # the list is in the spare
        _copy_list(cur, c)
    return (done, most, builds) if most > K else (nsteps, 0, builds)


#: a partial rebuild (:func:`_rebuild`) rebuilds the rows near the elements moved by more than this fraction of
#: the margin since their last build ...
PARTIAL_SLACK = 0.125
#: ... while those rows are at most this fraction of all (else the whole list is rebuilt)
PARTIAL_MOST = 0.5


@njit(cache=True)
def _rebuild(e, cur, spr, margin, slack, partial):
    """Rebuild the list ``cur`` at the positions of ``e``: partly where allowed (``partial``) and the rows near
    the moved elements are few, else wholly into ``spr``. Returns (largest neighbour count, whether the list
    was rebuilt wholly: then it is in ``spr``); a count > K: overflowed, nothing changed.

    Why a partial rebuild is safe. Every element keeps the position of its last build (x_ref), and ``d`` is
    how far it is from it now. Every decision of a row, listing a pair or not, was taken at a moment when
    each of the pair's elements was within ``slack`` of its x_ref: a pair left out was at least the margin
    beyond reach then, and its distance has shrunk since by at most ``d_i + d_j + 2 slack``. The step loop
    rebuilds when the two largest ``d`` pass ``margin - 2 slack`` (:func:`closing`), so no pair that is not
    listed can touch. A whole rebuild takes every decision anew with every x_ref reset: slack 0. A partial
    one (:func:`_partial_build`) resets the x_ref of the elements moved by more than ``PARTIAL_SLACK x
    margin`` and rebuilds the rows of every free element within one cell of them, so every row that could
    hold a decision about a moved element (a pair within a cell) is taken anew; the elements not moved are
    within ``PARTIAL_SLACK x margin`` of their x_ref: slack that. As every row is in the order of its
    partners' rows and a listed pair out of reach adds nothing, the forces do not depend on which rows were
    rebuilt when: a run with partial rebuilds is the same to the bit (tests/engine/test_engine.py)."""
    K = cur.nb.shape[1]
    if partial:
        most = _partial_build(e, cur, spr, margin, PARTIAL_SLACK * margin)
        if most >= 0:
            if most <= K:
                slack[0] = PARTIAL_SLACK * margin
            return most, False
    most = _build_into(e, spr, cur, margin)
    if most <= K:
        slack[0] = 0.0
    return most, True


@njit(cache=True)
def _partial_build(e, c, spare, margin, moved_by):
    """The rows of the list ``c`` near the elements moved by more than ``moved_by`` since their last build,
    rebuilt (into ``spare``, then copied into ``c``), and those elements' x_ref reset (:func:`_rebuild`).
    Returns the largest neighbour count of the rows rebuilt (> K: overflowed, ``c`` unchanged), or -1 where
    the rows near the moved elements are more than PARTIAL_MOST of all (nothing done)."""
    n = e.x.shape[0]
    grid = _grid(e, margin)
    moved, near, count = _near_moved(e, moved_by, grid)
    if count > PARTIAL_MOST * n:
        return -1
    most = _build_rows(e, margin, spare, c, near, grid)
    if most <= c.nb.shape[1]:
        _copy_rows(spare, c, near)
        for i in range(n):
            if moved[i]:
                e.x_ref[i] = e.x[i]
                e.y_ref[i] = e.y[i]
    return most


@njit(cache=True)
def _near_moved(e, moved_by, grid):
    """(moved, near, count): the active elements moved by more than ``moved_by`` since their x_ref; the free
    elements in the search's cells ``grid`` (:func:`_grid`) within one cell of a moved one's, and how many."""
    x, y, x_ref, y_ref, active, wall = e.x, e.y, e.x_ref, e.y_ref, e.active, e.wall
    n = x.shape[0]
    moved = np.zeros(n, np.bool_)
    near = np.zeros(n, np.bool_)
    x0, y0, cell, nx, ny, _ = grid
    if nx == 0:
        return moved, near, 0
    marked = np.zeros(nx * ny, np.bool_)
    limit = moved_by * moved_by
    for i in range(n):
        if active[i]:
            dx = x[i] - x_ref[i]
            dy = y[i] - y_ref[i]
            if dx * dx + dy * dy > limit:
                moved[i] = True
                cx = min(max(int((x[i] - x0) / cell), 0), nx - 1)
                cy = min(max(int((y[i] - y0) / cell), 0), ny - 1)
                marked[cy * nx + cx] = True
    close = np.zeros(nx * ny, np.bool_)
    for cy in range(ny):
        for cx in range(nx):
            if marked[cy * nx + cx]:
                for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
                    for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                        close[gy * nx + gx] = True
    count = 0
    for i in range(n):
        if active[i] and not wall[i]:
            cx = min(max(int((x[i] - x0) / cell), 0), nx - 1)
            cy = min(max(int((y[i] - y0) / cell), 0), ny - 1)
            if close[cy * nx + cx]:
                near[i] = True
                count += 1
    return moved, near, count


@njit(cache=True, parallel=True)
def _copy_rows(src, dst, rows):
    """The rows ``rows`` marks of the list ``src`` copied into ``dst``."""
    for i in prange(rows.shape[0]):
        if rows[i]:
            dst.nb[i, :] = src.nb[i, :]
            dst.nbn[i] = src.nbn[i]
            dst.xs[i, :] = src.xs[i, :]
            dst.flags[i, :] = src.flags[i, :]


@njit(cache=True)
def _build_into(e, new, old, margin):
    """The Verlet list rebuilt into ``new`` at the positions of ``e``, the history carried over from
    ``old``, and the positions of the build kept (x_ref, y_ref) unless it overflowed K; returns the
    largest neighbour count (> K: overflowed, ``new`` not a list)."""
    most = build_neighbours(e, margin, new, old)
    if most <= new.nb.shape[1]:
        e.x_ref[:] = e.x
        e.y_ref[:] = e.y
    return most


@njit(cache=True)
def _copy_list(src, dst):
    dst.nb[:] = src.nb
    dst.nbn[:] = src.nbn
    dst.xs[:] = src.xs
    dst.flags[:] = src.flags


@njit(cache=True)
def rebuild_list(e, c, spare, margin, slack):
    """The Verlet list rebuilt wholly at the positions of ``e`` (copied into ``c`` and ``slack`` set to 0 unless
    it overflowed K); returns the largest neighbour count (> K: overflowed, ``c`` unchanged)."""
    most = _build_into(e, spare, c, margin)
    if most <= c.nb.shape[1]:
        _copy_list(spare, c)
        slack[0] = 0.0
    return most
