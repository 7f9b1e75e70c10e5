"""The Douglas-Peucker survival kernel, numba-compiled (``cache=True``): imported by ``decimation`` on first use,
so that only commands that convert a plan load numba's machinery for it."""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def survival(points: np.ndarray, starts: np.ndarray, ends: np.ndarray, tolerance_m: float) -> np.ndarray:
    """See ``decimation.douglas_peucker_thresholds``: per row of ``points`` (M, 2), the largest tolerance up to
    which Douglas-Peucker keeps it (inf at each path's ends, -inf where not kept at ``tolerance_m``)."""
    count = points.shape[0]
    survives = np.full(count, -np.inf)
    stack_lo = np.empty(count + 1, np.int64)
    stack_hi = np.empty(count + 1, np.int64)
    stack_alive = np.empty(count + 1)
    for k in range(starts.size):
        survives[starts[k]] = np.inf
        survives[ends[k]] = np.inf
        top = 0
        stack_lo[0], stack_hi[0], stack_alive[0] = starts[k], ends[k], np.inf
        top = 1
        while top > 0:
            top -= 1
            lo, hi, alive = stack_lo[top], stack_hi[top], stack_alive[top]
            if hi - lo < 2:
                continue
            ax, ay = points[lo, 0], points[lo, 1]
            dx, dy = points[hi, 0] - ax, points[hi, 1] - ay
            length2 = dx * dx + dy * dy
            worst, at = -1.0, -1
            for i in range(lo + 1, hi):
                px, py = points[i, 0] - ax, points[i, 1] - ay
                s = 0.0
                if length2 > 0.0:
                    s = min(max((px * dx + py * dy) / length2, 0.0), 1.0)
                distance = math.hypot(px - s * dx, py - s * dy)
                if distance > worst:  # the first of equals
                    worst, at = distance, i
            if worst > tolerance_m:
                kept_below = min(alive, worst)
                survives[at] = kept_below
                stack_lo[top], stack_hi[top], stack_alive[top] = lo, at, kept_below
                stack_lo[top + 1], stack_hi[top + 1], stack_alive[top + 1] = at, hi, kept_below
                top += 2
    return survives
