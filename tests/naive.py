"""Slow, obviously-correct references for the fast kernels."""

from __future__ import annotations

import numpy as np


def naive_gradients(px, py, ux, uy, use, cutoff):
    """Per element: np.linalg.lstsq of u = t + e x over neighbours strictly within cutoff."""
    n = len(px)
    grad = np.full((n, 4), np.nan)
    count = np.zeros(n, int)
    pts = np.column_stack([px, py])
    for i in range(n):
        if not use[i]:
            continue
        d = np.hypot(px - px[i], py - py[i])
        nb = np.flatnonzero(use & (d < cutoff))
        count[i] = nb.size
        if nb.size < 3:
            continue
        A = np.column_stack([np.ones(nb.size), pts[nb] - pts[i]])
        if np.linalg.matrix_rank(A, tol=1e-9 * np.abs(A).max()) < 3:
            continue
        cu, *_ = np.linalg.lstsq(A, ux[nb], rcond=None)
        cv, *_ = np.linalg.lstsq(A, uy[nb], rcond=None)
        grad[i] = [cu[1], cu[2], cv[1], cv[2]]
    return grad, count


def naive_strain(grad, frame):
    """Per element with numpy.linalg: finite strain quantities of displacement gradients (n, 4)."""
    from scipy.linalg import polar

    out = {k: np.full(len(grad), np.nan) for k in ("exx", "exy", "eyy", "e1", "e2", "s1", "s2", "s1_angle_deg",
                                                   "dilatation", "gamma_max", "gamma_max_inplane", "rotation_deg",
                                                   "jacobian")}
    for i, g in enumerate(grad):
        if not np.isfinite(g).all():
            continue
        e = g.reshape(2, 2)
        if frame == "lagrangian":
            F = np.eye(2) + e
            E = 0.5 * (e + e.T + e.T @ e)
        else:
            F = np.linalg.inv(np.eye(2) - e)
            E = 0.5 * (e + e.T - e.T @ e)
        w, v = np.linalg.eigh(E)  # ascending
        l2, l1 = w
        if frame == "lagrangian":
            s1, s2 = np.sqrt(1 + 2 * l1) - 1, np.sqrt(1 + 2 * l2) - 1
        else:
            s1, s2 = np.sqrt(1 / (1 - 2 * l1)) - 1, np.sqrt(1 / (1 - 2 * l2)) - 1
        lam = np.array([(1 + s1) ** 2, (1 + s2) ** 2, 1.0])
        angle = np.degrees(np.arctan2(v[1, 1], v[0, 1]))
        angle = (angle + 90) % 180 - 90
        if np.linalg.det(F) > 0:
            R, _ = polar(F)
            rot = np.degrees(np.arctan2(R[1, 0], R[0, 0]))
        else:  # no proper rotation: the 2-D formula atan2(F21 - F12, F11 + F22) still defines one
            rot = np.degrees(np.arctan2(F[1, 0] - F[0, 1], F[0, 0] + F[1, 1]))
        vals = dict(exx=E[0, 0], exy=E[0, 1], eyy=E[1, 1], e1=l1, e2=l2, s1=s1, s2=s2, s1_angle_deg=angle,
                    dilatation=(1 + s1) * (1 + s2) - 1,
                    gamma_max=(lam.max() - lam.min()) / (2 * np.sqrt(lam.max() * lam.min())),
                    gamma_max_inplane=(lam[0] - lam[1]) / (2 * np.sqrt(lam[0] * lam[1])),
                    rotation_deg=rot, jacobian=np.linalg.det(F))
        for k, v_ in vals.items():
            out[k][i] = v_
    return out
