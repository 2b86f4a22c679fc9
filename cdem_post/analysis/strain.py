"""Strain at element centres by least squares over neighbours (BRIEF §4).

For element i, its neighbours are the elements whose centres lie *strictly* within
``2 × max radius`` of it (the element itself included); with at least 3 of them, the
displacement gradient ``e_kj = ∂u_k/∂x_j`` and a free translation ``t_k`` are fitted to
``u_k = t_k + e_kj x_j`` by least squares. Positions are those of the current increment
(Eulerian, default) or of the reference (Lagrangian); u is current minus reference.

From e (2 × 2, plane strain; the out-of-plane components are zero):

- finite strain: Eulerian (Almansi) ``E = ½(e + eᵀ) − ½ eᵀe``; Lagrangian (Green)
  ``E = ½(e + eᵀ) + ½ eᵀe``;
- principal strains λ1 ≥ λ2 of E and principal elongations: Eulerian ``s = sqrt(1/(1 − 2λ)) − 1``,
  Lagrangian ``s = sqrt(1 + 2λ) − 1``; the out-of-plane elongation s3 = 0;
- their axes: angle of the s1 axis from +x, counter-clockwise, degrees in (−90, 90] (directions in
  the deformed state for Eulerian, in the reference state for Lagrangian);
- dilatation ``(1+s1)(1+s2)(1+s3) − 1``;
- ``gamma_max = (Λmax − Λmin) / (2 sqrt(Λmax Λmin))`` with Λ = (1+s)² over the three principal
  directions, the out-of-plane one (Λ = 1) included — the convention of Allmendinger et al. (2012)
  FinStrain used by cdem's authors; ``gamma_max_inplane`` the same over s1 and s2 only;
- rotation: the angle of the rotation of the polar decomposition of the deformation gradient F
  (Lagrangian ``F = I + e``; Eulerian ``F = (I − e)⁻¹``), degrees, counter-clockwise positive.

- ``jacobian = det F``, the area ratio (current / reference) of the fitted deformation.

Each fit reports its neighbour count and the condition number of the neighbour-position
covariance (its largest over its smallest eigenvalue). Fewer than 3 neighbours or collinear
neighbours (condition number > 1e12) give NaN and ``valid = False``. ``well_conditioned`` is False
as well where the condition number exceeds ``max_condition`` (default 50: near-collinear
neighbours) or where ``det F <= 0`` (the fitted deformation turns the neighbourhood inside out,
as across a thrust whose neighbours came from far apart): values there can be absurd and are best
masked. On cdem2D's FTB.txt (42,409 elements) about 580 fits have det F <= 0.

Wall elements (layer <= 0) are neither fitted nor used as neighbours unless ``include_walls``.
The neighbour search is a cell list (cells of one cutoff) in a parallel numba kernel: each element
sums over the 3 × 3 cells around it into its own output row, so there are no write races and the
result does not depend on the thread count.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numba import njit, prange

from cdem_post.analysis.displacement import (element_columns, paired_displacements, resolve_index,
                                             resolve_reference)
from cdem_post.shared.cells import cell_list, masked_bounds
from cdem_post.shared.scratch import scratch
from cdem_post.errors import CdemInputError
from cdem_post.shared.defaults import DEFAULT_LAG, DEFAULT_MAX_CONDITION
from cdem_post.run import Run

FRAMES = ("eulerian", "lagrangian")
MIN_NEIGHBOURS = 3


#: fast-math flags that keep NaN and inf semantics (no 'nnan', no 'ninf')
_FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}

#: columns of the kernel's output, in order
QUANTITIES = ("dudx", "dudy", "dvdx", "dvdy", "exx", "exy", "eyy", "e1", "e2", "s1", "s2", "s1_angle_deg",
              "s2_angle_deg", "dilatation", "gamma_max", "gamma_max_inplane", "rotation_deg", "jacobian",
              "neighbours", "condition_number")
#: what the light kernel computes (the quantities of a picture: γmax, the dilatation) and the fit's
#: own figures that decide whether it is well conditioned
LIGHT = ("gamma_max", "dilatation", "jacobian", "condition_number", "neighbours")
#: the rows of the kernel's output (the first 18 of QUANTITIES; neighbours go to their own array,
#: the condition number is the last row), and of the light kernel's
(_DUDX, _DUDY, _DVDX, _DVDY, _EXX, _EXY, _EYY, _E1, _E2, _S1, _S2, _S1_ANGLE, _S2_ANGLE, _DILATATION, _GAMMA_MAX,
 _GAMMA_INPLANE, _ROTATION, _JACOBIAN) = range(18)
assert QUANTITIES[_JACOBIAN] == "jacobian" and QUANTITIES[_S1_ANGLE] == "s1_angle_deg"
_LIGHT_GAMMA_MAX, _LIGHT_DILATATION, _LIGHT_JACOBIAN = range(3)
#: candidates a cell's 3 x 3 block may hold to be gathered into the kernel's local buffer
_GATHER_MAX = 128


@njit(cache=True, inline="always")
def _axis_deg(a):
    """An axis angle (degrees) in [-90, 270) into (-90, 90]."""
    if a > 90.0:
        a -= 180.0
    return 90.0 if a <= -90.0 else a


@njit(cache=True, inline="always", fastmath=_FAST)
def _principal(a, b, c, d, eulerian):
    """(exx, exy, eyy, λ1, λ2, s1, s2) of gradient [[a, b], [c, d]]: the finite strain tensor, its
    principal strains and elongations (module docstring)."""
    sign = -1.0 if eulerian else 1.0
    exx = a + sign * 0.5 * (a * a + c * c)
    eyy = d + sign * 0.5 * (b * b + d * d)
    exy = 0.5 * (b + c) + sign * 0.5 * (a * b + c * d)
    mean = 0.5 * (exx + eyy)
    rad = np.sqrt(0.25 * (exx - eyy) ** 2 + exy * exy)
    l1 = mean + rad
    l2 = mean - rad
    if eulerian:
        s1 = 1.0 / np.sqrt(1.0 - 2.0 * l1) - 1.0
        s2 = 1.0 / np.sqrt(1.0 - 2.0 * l2) - 1.0
    else:
        s1 = np.sqrt(1.0 + 2.0 * l1) - 1.0
        s2 = np.sqrt(1.0 + 2.0 * l2) - 1.0
    return exx, exy, eyy, l1, l2, s1, s2


@njit(cache=True, inline="always", fastmath=_FAST)
def _deformation(a, b, c, d, eulerian):
    """The deformation gradient F (f11, f12, f21, f22): Lagrangian I + e, Eulerian (I − e)⁻¹."""
    if eulerian:
        g11, g12, g21, g22 = 1.0 - a, -b, -c, 1.0 - d  # F^-1 = I - e
        det = g11 * g22 - g12 * g21
        return g22 / det, -g12 / det, -g21 / det, g11 / det
    return 1.0 + a, b, c, 1.0 + d


@njit(cache=True, inline="always", fastmath=_FAST)
def _gamma_max(s1, s2):
    """(γmax over the three principal directions, in-plane γmax) from the in-plane elongations.
    Quadratic elongations Λ = (1+s)²; sqrt(Λa Λb) = (1+sa)(1+sb), so no square roots are needed."""
    t1 = 1.0 + s1
    t2 = 1.0 + s2
    tmax = max(t1, 1.0)
    tmin = min(t2, 1.0)
    return (tmax * tmax - tmin * tmin) / (2.0 * tmax * tmin), (t1 * t1 - t2 * t2) / (2.0 * t1 * t2)


@njit(cache=True, inline="always", fastmath=_FAST)
def _finite_strain(a, b, c, d, eulerian, out, i, rot_x):
    """Write the strain quantities of gradient [[a, b], [c, d]] into out[:18, i], the two angles as
    the arguments of their arctangents (the axes: 2 exy, exx − eyy in the rows of the s1 and s2
    angles; the rotation: f21 − f12 in its row and f11 + f22 in rot_x[i]), which :func:`_angles`
    turns into degrees after the kernel."""
    exx, exy, eyy, l1, l2, s1, s2 = _principal(a, b, c, d, eulerian)
    f11, f12, f21, f22 = _deformation(a, b, c, d, eulerian)
    gmax, ginplane = _gamma_max(s1, s2)
    out[_DUDX, i] = a
    out[_DUDY, i] = b
    out[_DVDX, i] = c
    out[_DVDY, i] = d
    out[_EXX, i] = exx
    out[_EXY, i] = exy
    out[_EYY, i] = eyy
    out[_E1, i] = l1
    out[_E2, i] = l2
    out[_S1, i] = s1
    out[_S2, i] = s2
    out[_S1_ANGLE, i] = 2.0 * exy
    out[_S2_ANGLE, i] = exx - eyy
    out[_DILATATION, i] = (1.0 + s1) * (1.0 + s2) - 1.0
    out[_GAMMA_MAX, i] = gmax
    out[_GAMMA_INPLANE, i] = ginplane
    out[_ROTATION, i] = f21 - f12
    rot_x[i] = f11 + f22
    out[_JACOBIAN, i] = f11 * f22 - f12 * f21


@njit(cache=True, inline="always", fastmath=_FAST)
def _shear_and_dilatation(a, b, c, d, eulerian, out, i):
    """Write γmax, the dilatation and det F of gradient [[a, b], [c, d]] into the light output's rows
    (the same arithmetic as :func:`_finite_strain`, so the same numbers)."""
    _, _, _, _, _, s1, s2 = _principal(a, b, c, d, eulerian)
    f11, f12, f21, f22 = _deformation(a, b, c, d, eulerian)
    out[_LIGHT_GAMMA_MAX, i] = _gamma_max(s1, s2)[0]
    out[_LIGHT_DILATATION, i] = (1.0 + s1) * (1.0 + s2) - 1.0
    out[_LIGHT_JACOBIAN, i] = f11 * f22 - f12 * f21


@njit(cache=True, inline="always", fastmath=_FAST)
def _range_sums(ax, ay, au, av, lo, hi, xi, yi, ui, vi, r2, acc):
    """Add the candidates ``lo:hi`` of arrays ``ax, ay, au, av`` strictly within ``sqrt(r2)`` of
    (xi, yi) to the fit's sums ``acc`` (count, then moments of dx, dy, du, dv relative to element i).

    Branch-free: a candidate outside the cutoff adds zeros (weight 0), so the loop vectorises
    instead of mispredicting the distance test on every other candidate."""
    s, mx, my, mxx, mxy, myy, mu, mv, mux, muy, mvx, mvy = acc
    for kk in range(lo, hi):
        dx = ax[kk] - xi
        dy = ay[kk] - yi
        w = 1.0 if dx * dx + dy * dy < r2 else 0.0
        wx = w * dx
        wy = w * dy
        du = w * (au[kk] - ui)
        dv = w * (av[kk] - vi)
        s += w
        mx += wx
        my += wy
        mxx += wx * dx
        mxy += wx * dy
        myy += wy * dy
        mu += du
        mv += dv
        mux += du * dx
        muy += du * dy
        mvx += dv * dx
        mvy += dv * dy
    return s, mx, my, mxx, mxy, myy, mu, mv, mux, muy, mvx, mvy


@njit(cache=True, parallel=True, fastmath=_FAST)
def _strain_kernel(cells, min_count, eulerian, light, out, count, sorted_, rot_x):
    """Fit every element of the cell list and derive its strain into ``out``; its last row is the
    fit's condition number, its other rows either every quantity of :data:`QUANTITIES` but
    ``neighbours`` and ``condition_number`` (the angles as their arctangents' arguments, see
    :func:`_finite_strain`), or with ``light`` only :data:`LIGHT` (γmax, dilatation, det F). The
    neighbour counts go to ``count`` (int32).

    ``cells`` = (start, order, cutoff, nx, ny): the cell list of the elements fitted and used as
    neighbours (read only; the outputs are arguments of their own); ``sorted_``: their positions and
    displacements (x, y, ux, uy) in the cell list's order. The caller copies those and fills the
    unfitted elements' columns (NaN, count 0) with numpy: as loops of this kernel they doubled the
    time numba's parallel passes take to compile it.

    Elements are visited cell by cell (in parallel over rows of cells); the candidates of a cell's
    3 x 3 block are gathered once into a small buffer that its elements scan without a branch (a
    crowded block of more than ``_GATHER_MAX`` is scanned in place).
    Sums are taken relative to the element itself so that large coordinates and uniform
    translations cost no precision. Each element writes only its own output column; every entry
    of ``out`` is written exactly once. (The caller allocates the arrays with numpy, whose large
    allocations ask the kernel for huge pages: half the page-fault time of allocating them here;
    the scratch is reused from call to call.)
    """
    start, order, cutoff, nx, ny = cells
    rows = out.shape[0]  # the condition number is the last
    sx = sorted_[0]
    sy = sorted_[1]
    su = sorted_[2]
    sv = sorted_[3]
    r2 = cutoff * cutoff
    for cy in prange(ny):
        # the candidates of a cell (its 3 x 3 block) are copied once into a small contiguous buffer
        # shared by the cell's elements; the loop over it has no branch and vectorises
        lx = np.empty(_GATHER_MAX)
        ly = np.empty(_GATHER_MAX)
        lu = np.empty(_GATHER_MAX)
        lv = np.empty(_GATHER_MAX)
        for cx in range(nx):
            cell = cy * nx + cx
            if start[cell] == start[cell + 1]:
                continue
            gx0 = max(cx - 1, 0)
            gx1 = min(cx + 1, nx - 1)
            m = 0
            for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
                m += start[gy * nx + gx1 + 1] - start[gy * nx + gx0]
            direct = m > _GATHER_MAX
            if not direct:
                m = 0
                for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
                    for kk in range(start[gy * nx + gx0], start[gy * nx + gx1 + 1]):
                        lx[m] = sx[kk]
                        ly[m] = sy[kk]
                        lu[m] = su[kk]
                        lv[m] = sv[kk]
                        m += 1
            for k in range(start[cell], start[cell + 1]):
                xi = sx[k]
                yi = sy[k]
                ui = su[k]
                vi = sv[k]
                acc = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
                if direct:  # a crowded block: read the candidates where they are
                    for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
                        acc = _range_sums(sx, sy, su, sv, start[gy * nx + gx0], start[gy * nx + gx1 + 1],
                                          xi, yi, ui, vi, r2, acc)
                else:
                    acc = _range_sums(lx, ly, lu, lv, 0, m, xi, yi, ui, vi, r2, acc)
                s, mx, my, mxx, mxy, myy, mu, mv, mux, muy, mvx, mvy = acc
                i = order[k]
                count[i] = np.int32(s)
                if s < min_count:
                    for q in range(rows):
                        out[q, i] = np.nan
                    continue
                mx /= s
                my /= s
                mu /= s
                mv /= s
                cxx = mxx / s - mx * mx
                cxy = mxy / s - mx * my
                cyy = myy / s - my * my
                half_tr = 0.5 * (cxx + cyy)
                rad = np.sqrt(0.25 * (cxx - cyy) ** 2 + cxy * cxy)
                lmax = half_tr + rad
                lmin = half_tr - rad
                if lmin <= lmax / 1e12 or lmax <= 0.0:
                    for q in range(rows - 1):
                        out[q, i] = np.nan
                    out[rows - 1, i] = np.inf
                    continue
                out[rows - 1, i] = lmax / lmin
                det = cxx * cyy - cxy * cxy
                ixx = cyy / det
                ixy = -cxy / det
                iyy = cxx / det
                cux = mux / s - mu * mx
                cuy = muy / s - mu * my
                cvx = mvx / s - mv * mx
                cvy = mvy / s - mv * my
                a, b = cux * ixx + cuy * ixy, cux * ixy + cuy * iyy
                c, d = cvx * ixx + cvy * ixy, cvx * ixy + cvy * iyy
                if light:
                    _shear_and_dilatation(a, b, c, d, eulerian, out, i)
                else:
                    _finite_strain(a, b, c, d, eulerian, out, i, rot_x)


def _angles(out, rot_x):
    """The s1 and s2 axes and the rotation (degrees) from their arctangents' arguments in ``out``.

    numpy's arctan2 runs in SIMD (about 8 times a numba loop of libm's on 2 threads here) and
    agrees with libm's to 1 ulp; elements left NaN by the kernel stay NaN."""
    with np.errstate(invalid="ignore"):  # rot_x is not written for unfitted elements (their rotation NaN)
        np.arctan2(out[_S1_ANGLE], out[_S2_ANGLE], out=out[_S1_ANGLE])
        np.arctan2(out[_ROTATION], rot_x, out=out[_ROTATION])
    _angles_in_degrees(out)


@njit(cache=True, parallel=True, fastmath=_FAST)
def _angles_in_degrees(out):
    for i in prange(out.shape[1]):
        a1 = _axis_deg(np.degrees(0.5 * out[_S1_ANGLE, i]))
        out[_S1_ANGLE, i] = a1
        out[_S2_ANGLE, i] = _axis_deg(a1 + 90.0)
        out[_ROTATION, i] = np.degrees(out[_ROTATION, i])


def fit_strain(px, py, ux, uy, use, cutoff: float, frame: str = "eulerian",
               min_count: int = MIN_NEIGHBOURS, fields=None) -> dict[str, np.ndarray]:
    """Least-squares strain of the ``use`` elements over each other (module docstring).

    Parameters
    ----------
    px, py : (n,) float
        Positions of the fit's frame (m): current for Eulerian, reference for Lagrangian.
    ux, uy : (n,) float
        Displacements (m).
    use : (n,) bool
        Elements that are fitted and count as neighbours.
    cutoff : float
        Neighbour distance (m), strict.
    frame : "eulerian" or "lagrangian"
        Which finite-strain formulas apply.
    fields : iterable of str, optional
        The quantities wanted. When they are all in :data:`LIGHT`, a kernel that computes and writes
        only those (a fifth of the output, no angles) gives them — the same numbers.

    Returns
    -------
    dict of (n,) arrays named by :data:`QUANTITIES` (all of them, or :data:`LIGHT`; NaN where not
    fitted; ``neighbours`` counts the element itself, ``condition_number`` is inf for collinear
    neighbours).
    """
    light = fields is not None and set(fields) <= set(LIGHT)
    names = LIGHT if light else QUANTITIES
    if frame not in FRAMES:
        raise CdemInputError(f"frame {frame!r}: expected 'eulerian' or 'lagrangian'")
    px, py, ux, uy = (np.ascontiguousarray(a, dtype=np.float64) for a in (px, py, ux, uy))
    use = np.ascontiguousarray(use, dtype=np.bool_)
    if not np.isfinite(cutoff) or cutoff <= 0:
        raise CdemInputError(f"strain cutoff {cutoff!r} m: expected a positive distance")
    n = px.size
    x0, y0, x1, y1, nuse = masked_bounds(px, py, use)
    out = np.empty((len(names) - 1, n))
    count = np.empty(n, np.int32)
    if nuse == 0:
        out.fill(np.nan)
        count.fill(0)
    else:
        span_x = x1 - x0
        span_y = y1 - y0
        nx = max(int(span_x / cutoff) + 1, 1)
        ny = max(int(span_y / cutoff) + 1, 1)
        if nx * ny > 4 * n + 1_000_000:
            raise CdemInputError(f"strain cutoff {cutoff} m is tiny for a {span_x:.0f} x {span_y:.0f} m "
                                 "assembly; give the cutoff in metres (2 x the maximum radius)")
        start, order = cell_list(px, py, use, x0, y0, float(cutoff), nx, ny)
        m = order.size
        work = scratch(4 * m + n)  # the cell-sorted copies (4, m), then the rotation's arctangent x (n)
        rot_x = work[4 * m:]
        sorted_ = work[:4 * m].reshape(4, m)
        for row, a in zip(sorted_, (px, py, ux, uy)):
            np.take(a, order, out=row)
        out[:, ~use] = np.nan
        count[~use] = 0
        _strain_kernel((start, order, float(cutoff), nx, ny), int(min_count), frame == "eulerian", light, out, count,
                       sorted_, rot_x)
        if not light:
            _angles(out, rot_x)
    rows = iter(out)
    return {name: count if name == "neighbours" else next(rows) for name in names}


def max_radius_of(run: Run, *increments) -> float:
    """The assembly's maximum radius (m): ``max_radius_m`` of the parameters, else measured."""
    p = run.parameters.get("max_radius_m")
    if isinstance(p, (int, float)) and not isinstance(p, bool) and p > 0:
        return float(p)
    radii = np.concatenate([inc.radius[inc.present] for inc in increments])
    if radii.size == 0 or not np.isfinite(radii).any():
        raise CdemInputError("this run has no element radii (a points table?): give the neighbour "
                             "cutoff in metres (cutoff_m= / --cutoff)")
    return float(np.nanmax(radii))


def strain_arrays(run: Run, current=-1, reference="total", frame: str = "eulerian",
                  cutoff_m: float | None = None, include_walls: bool = False,
                  max_condition: float = DEFAULT_MAX_CONDITION, lag: int = DEFAULT_LAG, fields=None):
    """Strain of increment ``current`` against a reference: (current, reference, dict of arrays).

    The dict holds :data:`QUANTITIES` (or, when ``fields`` are all in :data:`LIGHT`, only those) and
    the flags ``valid`` (a finite fit) and ``well_conditioned``. The run keeps the result (its arrays
    read-only) for the next call with the same increments and options.

    Parameters
    ----------
    run : Run
    current : int or "last"
    reference : "total", "incremental" or an index (see :func:`resolve_reference`)
    frame : "eulerian" (current positions) or "lagrangian" (reference positions)
    cutoff_m : float, optional
        Neighbour distance (m); default 2 × the assembly's maximum radius.
    include_walls : bool
        Fit and use wall elements too.
    max_condition : float
        Fits with a larger condition number are flagged ``well_conditioned = False``.
    fields : iterable of str, optional
        The quantities wanted (default all); see :func:`fit_strain`.
    """
    if frame not in FRAMES:
        raise CdemInputError(f"frame {frame!r}: expected 'eulerian' or 'lagrangian'")
    i = resolve_index(run, current)
    k = resolve_reference(run, i, reference, lag)
    light = fields is not None and set(fields) <= set(LIGHT)
    key = ("strain", i, k, frame, cutoff_m, bool(include_walls), float(max_condition), light)

    def compute():
        cur, ref, x0, y0, ux, uy, _, use = paired_displacements(run, i, k, include_walls)
        cutoff = 2.0 * max_radius_of(run, cur, ref) if cutoff_m is None else cutoff_m
        px, py = (cur.x, cur.y) if frame == "eulerian" else (x0, y0)
        out = fit_strain(px, py, ux, uy, use, cutoff, frame, fields=LIGHT if light else None)
        out["valid"], out["well_conditioned"] = _fit_flags(out["condition_number"], out["jacobian"],
                                                           float(max_condition))
        return out

    return run[i], run[k], run.remembered(key, compute)


@njit(cache=True)
def _fit_flags(condition, jacobian, max_condition):
    """valid (a finite fit: the kernel writes a finite condition number exactly then) and well_conditioned
    (valid, condition <= max_condition, jacobian > 0)."""
    n = condition.shape[0]
    valid = np.empty(n, np.bool_)
    well = np.empty(n, np.bool_)
    for i in range(n):
        ok = np.isfinite(condition[i])
        valid[i] = ok
        well[i] = ok and condition[i] <= max_condition and jacobian[i] > 0.0
    return valid, well


def strain_values(run: Run, current: int, column: str, reference="total", lag: int = DEFAULT_LAG) -> np.ndarray:
    """One strain column (γmax, the dilatation, the rotation, ...) of every element of increment
    ``current``, NaN where its fit is ill-conditioned (the light kernel for :data:`LIGHT` columns)."""
    _, _, out = strain_arrays(run, current, reference, lag=lag, fields=(column,) if column in LIGHT else None)
    return np.where(out["well_conditioned"], out[column], np.nan)


def strain(run: Run, current=-1, reference="total", frame: str = "eulerian", cutoff_m: float | None = None,
           include_walls: bool = False, max_condition: float = DEFAULT_MAX_CONDITION, lag: int = DEFAULT_LAG) -> pd.DataFrame:
    """Strain of every element of increment ``current`` (see :func:`strain_arrays` and the module doc).

    Returns
    -------
    DataFrame
        ``element, x_m, y_m, radius_m, layer``, the gradient ``dudx dudy dvdx dvdy``, the strain
        tensor ``exx exy eyy`` and principal strains ``e1 e2``, elongations ``s1 s2`` and their
        axes ``s1_angle_deg s2_angle_deg``, ``dilatation``, ``gamma_max``, ``gamma_max_inplane``,
        ``rotation_deg``, ``jacobian``, ``neighbours``, ``condition_number``, ``valid``,
        ``well_conditioned``.
        All strains dimensionless.
    """
    cur, ref, out = strain_arrays(run, current, reference, frame, cutoff_m, include_walls, max_condition, lag)
    df = pd.DataFrame({**element_columns(cur), **out})
    df.attrs.update(current=cur.index, reference=ref.index, frame=frame)
    return df
