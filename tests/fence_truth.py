"""Fence geometry computed another way than ``mavlink_mission.fence``, as the tests' independent truth:
winding-number containment and boundary distances from the polygon's edges sampled densely."""
from __future__ import annotations

import math

import numpy as np


def winding_inside(vertices, point) -> bool:
    """Winding number of the closed polygon ``vertices`` (N, 2) about ``point`` (sum of signed angles): inside
    when it is +-1."""
    vertices = np.asarray(vertices, dtype=float)
    point = np.asarray(point, dtype=float)
    total = 0.0
    for a, b in zip(vertices, np.roll(vertices, -1, axis=0)):
        u, v = a - point, b - point
        total += math.atan2(u[0] * v[1] - u[1] * v[0], u @ v)
    return abs(round(total / (2 * math.pi))) == 1


def sampled_boundary(vertices, step_m: float = 0.01) -> np.ndarray:
    """The closed polygon's edges sampled every ``step_m`` metres, (P, 2)."""
    vertices = np.asarray(vertices, dtype=float)
    out = []
    for a, b in zip(vertices, np.roll(vertices, -1, axis=0)):
        n = max(int(math.ceil(np.hypot(*(b - a)) / step_m)), 1)
        out.append(a + np.linspace(0, 1, n + 1)[:, None] * (b - a))
    return np.vstack(out)


def boundary_distance(vertices, point, step_m: float = 0.01) -> float:
    """Distance of ``point`` to the polygon's boundary from its sampled edges (an upper bound within step/2)."""
    samples = sampled_boundary(vertices, step_m)
    return float(np.min(np.hypot(*(samples - np.asarray(point, dtype=float)).T)))


def polygon_clearances(vertices, inclusion: bool, points, step_m: float = 0.05) -> np.ndarray:
    """Clearance of each point (M, 2) from a polygon zone: distance to its boundary, positive on the side the zone
    allows (inside an inclusion zone, outside an exclusion zone)."""
    samples = sampled_boundary(vertices, step_m)
    out = []
    for p in np.asarray(points, dtype=float).reshape(-1, 2):
        d = float(np.min(np.hypot(*(samples - p).T)))
        inside = winding_inside(vertices, p)
        out.append(d if inside == inclusion else -d)
    return np.array(out)


def circle_clearances(center, radius_m: float, inclusion: bool, points) -> np.ndarray:
    """Clearance of each point (M, 2) from a circle zone (positive on the allowed side)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    d = np.hypot(p[:, 0] - center[0], p[:, 1] - center[1]) - radius_m
    return -d if inclusion else d
