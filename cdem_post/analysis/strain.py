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

from cdem_post.analysis.displacement import displacement_arrays, element_columns
from cdem_post.errors import CdemInputError
from cdem_post.run import Run

FRAMES = ("eulerian", "lagrangian")
MIN_NEIGHBOURS = 3
SINGULAR_CONDITION = 1e12
DEFAULT_MAX_CONDITION = 50.0


@njit(cache=True)
def _cell_list(px, py, use, x0, y0, cell, nx, ny):
    """Counting sort of the used elements into cells; returns (cell_start, order)."""
    n = px.shape[0]
    ncell = nx * ny
    counts = np.zeros(ncell + 1, np.int64)
    cid = np.full(n, -1, np.int64)
    for i in range(n):
        if use[i]:
            cx = min(max(int((px[i] - x0) / cell), 0), nx - 1)
            cy = min(max(int((py[i] - y0) / cell), 0), ny - 1)
            c = cy * nx + cx
            cid[i] = c
            counts[c + 1] += 1
    start = np.cumsum(counts)
    fill = start[:-1].copy()
    order = np.empty(start[ncell], np.int64)
    for i in range(n):
        c = cid[i]
        if c >= 0:
            order[fill[c]] = i
            fill[c] += 1
    return start, order


@njit(cache=True, parallel=True)
def _fit_gradients(px, py, ux, uy, use, target, cutoff, start, order, x0, y0, cell, nx, ny, min_count):
    """Least-squares displacement gradient of each target element over its neighbours.

    Returns grad (n, 4) = (dux/dx, dux/dy, duy/dx, duy/dy), count (n,), condition (n,).
    Sums are taken relative to the element itself so that large coordinates and uniform
    translations do not cost precision.
    """
    n = px.shape[0]
    grad = np.full((n, 4), np.nan)
    count = np.zeros(n, np.int32)
    cond = np.full(n, np.nan)
    r2 = cutoff * cutoff
    for i in prange(n):
        if not target[i]:
            continue
        xi = px[i]
        yi = py[i]
        cx = min(max(int((xi - x0) / cell), 0), nx - 1)
        cy = min(max(int((yi - y0) / cell), 0), ny - 1)
        s = 0.0
        sx = 0.0
        sy = 0.0
        sxx = 0.0
        sxy = 0.0
        syy = 0.0
        su = 0.0
        sv = 0.0
        sux = 0.0
        suy = 0.0
        svx = 0.0
        svy = 0.0
        for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
            for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                c = gy * nx + gx
                for k in range(start[c], start[c + 1]):
                    j = order[k]
                    dx = px[j] - xi
                    dy = py[j] - yi
                    if dx * dx + dy * dy < r2:
                        du = ux[j] - ux[i]
                        dv = uy[j] - uy[i]
                        s += 1.0
                        sx += dx
                        sy += dy
                        sxx += dx * dx
                        sxy += dx * dy
                        syy += dy * dy
                        su += du
                        sv += dv
                        sux += du * dx
                        suy += du * dy
                        svx += dv * dx
                        svy += dv * dy
        count[i] = int(s)
        if s < min_count:
            continue
        mx = sx / s
        my = sy / s
        mu = su / s
        mv = sv / s
        cxx = sxx / s - mx * mx
        cxy = sxy / s - mx * my
        cyy = syy / s - my * my
        half_tr = 0.5 * (cxx + cyy)
        rad = np.sqrt(0.25 * (cxx - cyy) ** 2 + cxy * cxy)
        lmax = half_tr + rad
        lmin = half_tr - rad
        if lmin <= lmax / 1e12 or lmax <= 0.0:
            cond[i] = np.inf
            continue
        cond[i] = lmax / lmin
        det = cxx * cyy - cxy * cxy
        ixx = cyy / det
        ixy = -cxy / det
        iyy = cxx / det
        cux = sux / s - mu * mx
        cuy = suy / s - mu * my
        cvx = svx / s - mv * mx
        cvy = svy / s - mv * my
        grad[i, 0] = cux * ixx + cuy * ixy
        grad[i, 1] = cux * ixy + cuy * iyy
        grad[i, 2] = cvx * ixx + cvy * ixy
        grad[i, 3] = cvx * ixy + cvy * iyy
    return grad, count, cond


def fit_gradients(px, py, ux, uy, use, target, cutoff: float, min_count: int = MIN_NEIGHBOURS):
    """Displacement gradients of the ``target`` elements over the ``use`` elements.

    Parameters
    ----------
    px, py : (n,) float
        Positions of the fit's frame (m).
    ux, uy : (n,) float
        Displacements (m).
    use, target : (n,) bool
        Elements that count as neighbours; elements to fit.
    cutoff : float
        Neighbour distance (m), strict.

    Returns
    -------
    grad : (n, 4) float — (∂ux/∂x, ∂ux/∂y, ∂uy/∂x, ∂uy/∂y), NaN where not fitted.
    count : (n,) int — neighbours (the element included).
    condition : (n,) float — condition number of the neighbour positions (inf when collinear).
    """
    px, py, ux, uy = (np.ascontiguousarray(a, dtype=np.float64) for a in (px, py, ux, uy))
    use = np.ascontiguousarray(use, dtype=np.bool_)
    target = np.ascontiguousarray(target, dtype=np.bool_) & use
    if not np.isfinite(cutoff) or cutoff <= 0:
        raise CdemInputError(f"strain cutoff {cutoff!r} m: expected a positive distance")
    if not use.any():
        n = px.size
        return np.full((n, 4), np.nan), np.zeros(n, np.int32), np.full(n, np.nan)
    x0, y0 = float(px[use].min()), float(py[use].min())
    span_x = float(px[use].max()) - x0
    span_y = float(py[use].max()) - y0
    nx = max(int(span_x / cutoff) + 1, 1)
    ny = max(int(span_y / cutoff) + 1, 1)
    if nx * ny > 4 * px.size + 1_000_000:
        raise CdemInputError(f"strain cutoff {cutoff} m is tiny for a {span_x:.0f} x {span_y:.0f} m "
                             "assembly; give the cutoff in metres (2 x the maximum radius)")
    start, order = _cell_list(px, py, use, x0, y0, cutoff, nx, ny)
    return _fit_gradients(px, py, ux, uy, use, target, float(cutoff), start, order, x0, y0, float(cutoff),
                          nx, ny, int(min_count))


def _sym_eig(p, q, r):
    """Eigenvalues (l1 >= l2) and the angle (rad) of the l1 axis of [[p, q], [q, r]]."""
    mean = 0.5 * (p + r)
    rad = np.sqrt(0.25 * (p - r) ** 2 + q * q)
    return mean + rad, mean - rad, 0.5 * np.arctan2(2 * q, p - r)


def _wrap_deg(a):
    """Angles (degrees) of axes into (-90, 90]."""
    a = np.mod(a + 90.0, 180.0) - 90.0
    return np.where(a == -90.0, 90.0, a)


def strain_from_gradient(grad: np.ndarray, frame: str = "eulerian") -> dict[str, np.ndarray]:
    """Finite-strain quantities from displacement gradients (module docstring), vectorised."""
    if frame not in FRAMES:
        raise CdemInputError(f"frame {frame!r}: expected 'eulerian' or 'lagrangian'")
    a, b, c, d = grad.T
    sign = -1.0 if frame == "eulerian" else 1.0
    exx = a + sign * 0.5 * (a * a + c * c)
    eyy = d + sign * 0.5 * (b * b + d * d)
    exy = 0.5 * (b + c) + sign * 0.5 * (a * b + c * d)
    l1, l2, theta = _sym_eig(exx, exy, eyy)
    with np.errstate(invalid="ignore", divide="ignore"):
        if frame == "eulerian":
            s1 = np.sqrt(1.0 / (1.0 - 2.0 * l1)) - 1.0
            s2 = np.sqrt(1.0 / (1.0 - 2.0 * l2)) - 1.0
            f11, f12, f21, f22 = 1 - a, -b, -c, 1 - d  # F^-1 = I - e
            det = f11 * f22 - f12 * f21
            f11, f12, f21, f22 = f22 / det, -f12 / det, -f21 / det, f11 / det
        else:
            s1 = np.sqrt(1.0 + 2.0 * l1) - 1.0
            s2 = np.sqrt(1.0 + 2.0 * l2) - 1.0
            f11, f12, f21, f22 = 1 + a, b, c, 1 + d
        q1, q2 = (1 + s1) ** 2, (1 + s2) ** 2
        qmax = np.maximum(q1, 1.0)
        qmin = np.minimum(q2, 1.0)
        gamma_max = (qmax - qmin) / (2 * np.sqrt(qmax * qmin))
        gamma_in = (q1 - q2) / (2 * np.sqrt(q1 * q2))
    rotation = np.degrees(np.arctan2(f21 - f12, f11 + f22))
    jacobian = f11 * f22 - f12 * f21
    angle1 = _wrap_deg(np.degrees(theta))
    return {"dudx": a, "dudy": b, "dvdx": c, "dvdy": d, "exx": exx, "exy": exy, "eyy": eyy,
            "e1": l1, "e2": l2, "s1": s1, "s2": s2, "s1_angle_deg": angle1,
            "s2_angle_deg": _wrap_deg(angle1 + 90.0), "dilatation": (1 + s1) * (1 + s2) - 1.0,
            "gamma_max": gamma_max, "gamma_max_inplane": gamma_in, "rotation_deg": rotation,
            "jacobian": jacobian}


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
                  max_condition: float = DEFAULT_MAX_CONDITION, lag: int = 5):
    """Strain of increment ``current`` against a reference, as a dict of arrays.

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
    """
    if frame not in FRAMES:
        raise CdemInputError(f"frame {frame!r}: expected 'eulerian' or 'lagrangian'")
    cur, ref, ux, uy, valid = displacement_arrays(run, current, reference, lag)
    if cutoff_m is None:
        cutoff_m = 2.0 * max_radius_of(run, cur, ref)
    use = valid if include_walls else valid & ~cur.is_wall
    if frame == "eulerian":
        px, py = cur.x, cur.y
    else:
        px, py = cur.x - ux, cur.y - uy
    grad, count, cond = fit_gradients(px, py, ux, uy, use, use, cutoff_m)
    out = strain_from_gradient(grad, frame)
    ok = np.isfinite(grad[:, 0])
    out["neighbours"] = count
    out["condition_number"] = cond
    out["valid"] = ok
    out["well_conditioned"] = ok & (cond <= max_condition) & (out["jacobian"] > 0)
    return cur, ref, out


def strain(run: Run, current=-1, reference="total", frame: str = "eulerian", cutoff_m: float | None = None,
           include_walls: bool = False, max_condition: float = DEFAULT_MAX_CONDITION, lag: int = 5) -> pd.DataFrame:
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
