"""Acceptance radii of a run's waypoints (``planning.acceptance``) against the rules written out point by point."""
import math

import numpy as np

from gcs_planner.planning.acceptance import (GAP_MARGIN_M, MAX_RADIUS_M, MIN_RADIUS_M, OWN_WAYPOINT_RADIUS_M,
                                             acceptance_radii_m)


def _one_by_one(points, own, turn_radius, next_xy):
    """The module docstring's rules, one waypoint at a time."""
    ahead = [tuple(p) for p in points] + ([tuple(next_xy)] if next_xy is not None else [])
    owned = [k for k, is_own in enumerate(own) if is_own]
    out = []
    for k in range(len(points) - 1):
        here = 1 + k

        def distance(step):
            return math.dist(ahead[here], ahead[here + step]) if here + step < len(ahead) else math.inf

        gap, reach = distance(1), max(distance(1), distance(2))
        radius = turn_radius[k] if np.ndim(turn_radius) else turn_radius
        if own[k] and k in (owned[0], owned[-1]):
            value = min(OWN_WAYPOINT_RADIUS_M, gap - GAP_MARGIN_M)
        elif own[k]:
            value = min(radius, gap - GAP_MARGIN_M)
        else:
            value = min(radius, reach - GAP_MARGIN_M)
        out.append(int(min(max(math.floor(value), MIN_RADIUS_M), MAX_RADIUS_M)))
    return out


def test_radii_follow_the_rules_point_by_point():
    rng = np.random.default_rng(2)
    for _ in range(400):
        count = int(rng.integers(2, 12))
        points = np.cumsum(rng.uniform(-40.0, 40.0, (count, 2)), axis=0)
        points[int(rng.integers(count))] = points[0]  # a polyline folding back onto itself
        own = rng.random(count - 1) < 0.4
        turn_radius = float(rng.uniform(10.0, 300.0)) if rng.random() < 0.5 else rng.uniform(10.0, 300.0, count - 1)
        next_xy = None if rng.random() < 0.3 else tuple(rng.uniform(-200.0, 200.0, 2))
        radii = acceptance_radii_m(points, own, turn_radius, next_xy)
        assert radii.tolist() == _one_by_one(points, own, turn_radius, next_xy)
