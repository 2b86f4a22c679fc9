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
