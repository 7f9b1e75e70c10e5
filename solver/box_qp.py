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
def _objective2(h00: float, h01: float, h11: float, g0: float, g1: float, d0: float, d1: float) -> float:
    return 0.5 * (h00 * d0 * d0 + 2.0 * h01 * d0 * d1 + h11 * d1 * d1) + g0 * d0 + g1 * d1


@njit(**NUMBA_OPTIONS)
def box_qp2(
    h00: float, h01: float, h11: float, g0: float, g1: float, lo0: float, hi0: float, lo1: float, hi1: float
) -> tuple[bool, float, float, bool, bool]:
    """Solve the 2-D box QP with H = [[h00, h01], [h01, h11]], g = (g0, g1), lo_i <= d_i <= hi_i.

    Returns (ok, d0, d1, free0, free1); ok is False if H is not positive definite. Scalars in and out, so
    that the DDP backward pass calls it without allocating.
    """
    det = h00 * h11 - h01 * h01
    if not (h00 > 0.0 and h11 > 0.0 and det > 0.0):
        return False, 0.0, 0.0, False, False
    u0 = (-h11 * g0 + h01 * g1) / det
    u1 = (h01 * g0 - h00 * g1) / det
    if lo0 <= u0 <= hi0 and lo1 <= u1 <= hi1:
        return True, u0, u1, True, True
    best = np.inf
    best_d0 = best_d1 = 0.0
    best_free0 = best_free1 = False
    # Edges d0 = bound: the best d1 is the clamped 1-D minimizer.
    for d0 in (lo0, hi0):
        raw = -(g1 + h01 * d0) / h11
        d1 = _clamp(raw, lo1, hi1)
        value = _objective2(h00, h01, h11, g0, g1, d0, d1)
        if value < best:
            best, best_d0, best_d1, best_free0, best_free1 = value, d0, d1, False, lo1 < raw < hi1
    # Edges d1 = bound.
    for d1 in (lo1, hi1):
        raw = -(g0 + h01 * d1) / h00
        d0 = _clamp(raw, lo0, hi0)
        value = _objective2(h00, h01, h11, g0, g1, d0, d1)
        if value < best:
            best, best_d0, best_d1, best_free0, best_free1 = value, d0, d1, lo0 < raw < hi0, False
    return True, best_d0, best_d1, best_free0, best_free1
