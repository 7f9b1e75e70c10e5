"""Decimation: the fewest points of a dense path whose polyline stays within a tolerance of it.

Douglas-Peucker (each kept chord's farthest dense point, measured to the chord *segment*, must lie within the
tolerance, else the chord is split there) spends points only where the path curves. ``douglas_peucker_many``
decimates many paths stacked in one array in one compiled call (``decimation_kernel``, numba): the 3000-waypoint
survey's 633 000 dense points take about 25 ms, and each point's survival tolerance comes with it. With a fence,
``keep_fence`` then splits any chord that would cut closer to a zone than the dense path does.

Units: metres in the planner's ENU plane; points are arrays (M, 2) of (east, north).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from gcs_planner.planning.fencing import PlannedFence
from mavlink_mission.fence import clearance, segment_clearance

FENCE_SLACK_M = 0.001
"""A chord may come this much (m) closer to a zone than its margin (or its dense points) before it is split."""


def point_segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) of each point (M, 2) to the segment a-b (each (2,)); shape (M,)."""
    ab = b - a
    length2 = float(ab @ ab)
    if length2 == 0.0:
        return np.hypot(points[:, 0] - a[0], points[:, 1] - a[1])
    s = np.clip(((points - a) @ ab) / length2, 0.0, 1.0)
    closest = a + s[:, None] * ab
    return np.hypot(points[:, 0] - closest[:, 0], points[:, 1] - closest[:, 1])


def douglas_peucker_thresholds(points: np.ndarray, starts: np.ndarray, ends: np.ndarray, tolerance_m: float
                               ) -> np.ndarray:
    """Douglas-Peucker on several paths at once, with the tolerance each kept point survives.

    ``points`` (M, 2) holds path k as rows ``starts[k]`` to ``ends[k]`` (inclusive, disjoint ranges). Returns
    (M,): for each row kept at ``tolerance_m``, the largest tolerance at which it is still kept (inf for each
    path's ends); -inf for the rows not kept. A chord's farthest point (the first of equals) does not depend on
    the tolerance, only whether the chord is split there: a point is kept exactly while the tolerance is below
    its own distance to its chord and every enclosing chord's, so the kept set shrinks as the tolerance grows
    and ``thresholds > t`` is the decimation at any t >= ``tolerance_m`` (``fit_item_budget`` counts on it).
    """
    from gcs_planner.planning.decimation_kernel import survival  # noqa: PLC0415 (numba, on first use)

    points = np.ascontiguousarray(points, dtype=float)
    if not len(points):
        return np.zeros(0)
    return survival(points, np.asarray(starts, dtype=np.int64), np.asarray(ends, dtype=np.int64), float(tolerance_m))


def douglas_peucker_many(points: np.ndarray, starts: np.ndarray, ends: np.ndarray, tolerance_m: float
                         ) -> np.ndarray:
    """Douglas-Peucker on several paths at once (see ``douglas_peucker_thresholds``): a mask (M,) of the rows
    kept, each path's ends and the farthest point of every chord whose farthest point lies beyond
    ``tolerance_m``, exactly what the recursive algorithm keeps on each path alone."""
    return douglas_peucker_thresholds(points, starts, ends, tolerance_m) > tolerance_m


def douglas_peucker(points: np.ndarray, tolerance_m: float) -> np.ndarray:
    """Indices (ascending, first and last included) of ``points`` (M, 2) kept by Douglas-Peucker.

    Every point lies within ``tolerance_m`` of the segment between the kept points bracketing it.
    """
    if len(points) <= 2:
        return np.arange(len(points))
    return np.flatnonzero(douglas_peucker_many(points, np.array([0]), np.array([len(points) - 1]), tolerance_m))


def keep_fence(dense: np.ndarray, kept: np.ndarray, fence: PlannedFence, margins_m: Sequence[float]) -> np.ndarray:
    """``kept`` (ascending indices of ``dense`` (M, 2), ends included) with indices added until every chord
    between consecutive kept points keeps, from each zone of ``fence``, its margin (``margins_m``) or the
    clearance of the dense points it replaces where that is less (within FENCE_SLACK_M). A chord that does not
    is split at its dense point farthest from it; neighbouring nodes are never split."""
    if not fence:
        return kept
    gaps = np.vstack([clearance(zone, dense) for zone in fence.zones])  # (Z, M)
    steps = np.hypot(*np.diff(dense, axis=0).T)
    keep = np.zeros(len(dense), dtype=bool)
    keep[kept] = True
    stack = list(zip(kept[:-1], kept[1:]))
    while stack:
        lo, hi = stack.pop()
        if hi - lo < 2:
            continue
        deviation = point_segment_distances(dense[lo + 1:hi], dense[lo], dense[hi])
        nearest = gaps[:, lo:hi + 1].min(axis=1)
        needed = np.minimum(np.asarray(margins_m, dtype=float), nearest) - FENCE_SLACK_M
        # every point of the chord is within the largest deviation of the dense path's steps, and every point of
        # a step within half its length of a node: clearance is 1-Lipschitz, so this bounds the chord's
        bound = nearest - float(deviation.max()) - 0.5 * float(steps[lo:hi].max())
        if all(low >= need or segment_clearance(zone, dense[lo], dense[hi]) >= need
               for zone, need, low in zip(fence.zones, needed, bound)):
            continue
        mid = lo + 1 + int(np.argmax(deviation))
        keep[mid] = True
        stack += [(lo, mid), (mid, hi)]
    return np.flatnonzero(keep)


def polyline_distances(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (m) of each point (M, 2) to the polyline (P, 2) (nearest of its segments); shape (M,)."""
    if len(polyline) == 1:
        return np.hypot(points[:, 0] - polyline[0, 0], points[:, 1] - polyline[0, 1])
    best = np.full(len(points), np.inf)
    for a, b in zip(polyline[:-1], polyline[1:]):
        best = np.minimum(best, point_segment_distances(points, a, b))
    return best
