"""Decimation: Douglas-Peucker (one path and many at once, against a recursive reference), and the fence's splits."""
import math

import numpy as np
import pytest

from gcs_planner.planning.decimation import (
    douglas_peucker,
    douglas_peucker_many,
    keep_fence,
    point_segment_distances,
    polyline_distances,
)


def recursive_douglas_peucker(points, tolerance):
    """The textbook recursion, written independently: the reference the vectorized version must equal."""
    keep = {0, len(points) - 1}

    def split(lo, hi):
        if hi - lo < 2:
            return
        distances = point_segment_distances(points[lo + 1:hi], points[lo], points[hi])
        worst = int(np.argmax(distances))
        if distances[worst] > tolerance:
            keep.add(lo + 1 + worst)
            split(lo, lo + 1 + worst)
            split(lo + 1 + worst, hi)

    split(0, len(points) - 1)
    return np.array(sorted(keep))


def test_decimation_is_curvature_adaptive():
    # 200 m straight, then a quarter circle of radius 100 m, sampled uniformly
    straight = np.column_stack([np.linspace(0, 200, 201), np.zeros(201)])
    angles = np.linspace(0, math.pi / 2, 158)[1:]
    arc = np.column_stack([200 + 100 * np.sin(angles), 100 - 100 * np.cos(angles)])
    path = np.vstack([straight, arc])
    kept = douglas_peucker(path, 1.0)
    interior = kept[1:-1]
    assert np.all(interior >= 199)  # nothing kept inside the straight part but its end
    assert len(interior) >= 4  # the arc needs several chords at 1 m (sagitta of 90 deg at r 100 is 29 m)
    assert polyline_distances(path, path[kept]).max() <= 1.0
    assert len(douglas_peucker(path, 0.1)) > len(kept)



@pytest.mark.parametrize("seed", range(20))
def test_many_paths_at_once_keep_what_each_keeps_alone(seed):
    rng = np.random.default_rng(seed)
    paths = []
    for _ in range(rng.integers(1, 8)):
        count = int(rng.integers(1, 400))
        turn = np.cumsum(rng.normal(0.0, rng.uniform(0.0, 0.3), count))
        steps = rng.uniform(0.0, 2.0, count)  # some zero-length steps: repeated points
        paths.append(np.column_stack([np.cumsum(steps * np.cos(turn)), np.cumsum(steps * np.sin(turn))]))
    tolerance = float(rng.uniform(0.05, 5.0))
    ends = np.cumsum([len(p) for p in paths]) - 1
    starts = ends - [len(p) - 1 for p in paths]
    keep = douglas_peucker_many(np.vstack(paths), starts, ends, tolerance)
    for path, start, end in zip(paths, starts, ends):
        kept = np.flatnonzero(keep[start:end + 1])
        expected = recursive_douglas_peucker(path, tolerance) if len(path) > 1 else np.array([0])
        assert np.array_equal(kept, expected)
        assert polyline_distances(path, path[kept]).max() <= tolerance + 1e-9
    assert keep.sum() == sum(len(recursive_douglas_peucker(p, tolerance)) if len(p) > 1 else 1 for p in paths)


def test_a_path_of_one_or_two_points_is_kept_whole():
    assert np.array_equal(douglas_peucker(np.zeros((1, 2)), 1.0), [0])
    assert np.array_equal(douglas_peucker(np.array([[0.0, 0.0], [5.0, 0.0]]), 1.0), [0, 1])
    # a closed loop: first and last the same point, the farthest point is kept
    t = np.linspace(0.0, 2.0 * math.pi, 50)
    loop = np.column_stack([np.cos(t), np.sin(t)]) * 100.0
    assert len(douglas_peucker(loop, 1.0)) > 3


def test_keep_fence_splits_the_chords_that_cut_a_corner_the_fence_holds():
    from fence_truth import polygon_clearances
    from gcs_planner.planning.fencing import PlannedFence
    from mavlink_mission.fence import FenceZone

    # a path rounding a square's corner (an exclusion zone) 10 m off, on a 10 m radius, nodes 0.26-0.5 m apart
    block = np.array([(0.0, 0.0), (100.0, 0.0), (100.0, 100.0), (0.0, 100.0)])
    zone = FenceZone(1, False, (0, 1, 2, 3), vertices_m=block)
    t = np.linspace(0.0, np.pi / 2, 60)
    path = np.vstack([np.column_stack([np.linspace(50, 100, 101), np.full(101, -10.0)]),
                      np.column_stack([100 + 10 * np.sin(t), -10 * np.cos(t)])[1:],
                      np.column_stack([np.full(100, 110.0), np.linspace(0, 50, 101)[1:]])])
    dense_gap = polygon_clearances(block, False, path).min()
    assert dense_gap == pytest.approx(10.0, abs=0.06)
    plain = douglas_peucker(path, 8.0)
    assert polygon_clearances(block, False, _densified(path[plain])).min() < 7.5  # DP alone cuts into the margin
    fence = PlannedFence(zones=(zone,), margin_m=8.0)
    kept = keep_fence(path, plain, fence, [8.0])
    assert set(plain) <= set(kept) and len(kept) > len(plain)
    assert polygon_clearances(block, False, _densified(path[kept])).min() >= 8.0 - 0.06



def _densified(polyline, step=0.25):
    from mavlink_mission.fence import densify

    return densify(polyline, step)


@pytest.mark.parametrize("seed", range(10))
def test_a_points_threshold_is_the_loosest_tolerance_that_still_keeps_it(seed):
    from gcs_planner.planning.decimation import douglas_peucker_thresholds

    rng = np.random.default_rng(100 + seed)
    turn = np.cumsum(rng.normal(0.0, 0.2, 300))
    path = np.column_stack([np.cumsum(np.cos(turn)), np.cumsum(np.sin(turn))])
    thresholds = douglas_peucker_thresholds(path, np.array([0]), np.array([299]), 0.05)
    for tolerance in [0.05, 0.1, 0.3, 1.0, 2.5, 7.0, 50.0] + list(rng.uniform(0.05, 5.0, 10)):
        assert np.array_equal(np.flatnonzero(thresholds > tolerance), recursive_douglas_peucker(path, tolerance))
