"""Exact box-constrained QPs of dimension 1 and 2, the control subproblems of the DDP backward pass.

minimize 1/2 d^T H d + g^T d  subject to  lo <= d <= hi, with H symmetric positive definite.

In two dimensions the minimizer is either the unconstrained one (if feasible) or lies on the boundary; on
an edge d_i = bound the best d_other is the clamped one-dimensional minimizer, so comparing the unconstrained
point with the four edge candidates is exact. ``free`` flags tell which coordinates are not at a bound,
which is what the DDP feedback gains need (gains of clamped coordinates are zero).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from solver.model import NUMBA_OPTIONS


@njit(**NUMBA_OPTIONS)
def _clamp(value: float, lo: float, hi: float) -> float:
    return min(max(value, lo), hi)


@njit(**NUMBA_OPTIONS)
def box_qp1(h: float, g: float, lo: float, hi: float) -> tuple[bool, float, bool]:
    """Solve the 1-D box QP. Returns (ok, d, free); ok is False when h <= 0 (not convex)."""
    if not h > 0.0:
        return False, 0.0, False
    d = -g / h
    if d < lo:
        return True, lo, False
    if d > hi:
        return True, hi, False
    return True, d, True


@njit(**NUMBA_OPTIONS)
def _objective2(h: np.ndarray, g: np.ndarray, d0: float, d1: float) -> float:
    return 0.5 * (h[0, 0] * d0 * d0 + 2.0 * h[0, 1] * d0 * d1 + h[1, 1] * d1 * d1) + g[0] * d0 + g[1] * d1


@njit(**NUMBA_OPTIONS)
def box_qp2(h: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray, d: np.ndarray, free: np.ndarray) -> bool:
    """Solve the 2-D box QP into ``d`` (2,) and ``free`` (2,) booleans. Returns False if H is not PD."""
    det = h[0, 0] * h[1, 1] - h[0, 1] * h[1, 0]
    if not (h[0, 0] > 0.0 and h[1, 1] > 0.0 and det > 0.0):
        return False
    u0 = (-h[1, 1] * g[0] + h[0, 1] * g[1]) / det
    u1 = (h[1, 0] * g[0] - h[0, 0] * g[1]) / det
    if lo[0] <= u0 <= hi[0] and lo[1] <= u1 <= hi[1]:
        d[0] = u0
        d[1] = u1
        free[0] = True
        free[1] = True
        return True
    best = np.inf
    for fixed in range(2):
        other = 1 - fixed
        for side in range(2):
            d_fixed = lo[fixed] if side == 0 else hi[fixed]
            raw = -(g[other] + h[other, fixed] * d_fixed) / h[other, other]
            d_other = _clamp(raw, lo[other], hi[other])
            if fixed == 0:
                value = _objective2(h, g, d_fixed, d_other)
            else:
                value = _objective2(h, g, d_other, d_fixed)
            if value < best:
                best = value
                d[fixed] = d_fixed
                d[other] = d_other
                free[fixed] = False
                free[other] = lo[other] < raw < hi[other]
    return True
