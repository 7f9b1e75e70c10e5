"""Fence geometry computed another way than ``mavlink_mission.fence``, as the tests' independent truth:
winding-number containment (not crossing numbers), boundary distances edge by edge from the projection onto
each edge's line."""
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


def edge_distances(vertices, points) -> np.ndarray:
    """Distance of each point (M, 2) to the closed polygon's boundary, edge by edge: the foot of the
    perpendicular on the edge's line when it falls on the edge, else the nearer end; (M,)."""
    vertices = np.asarray(vertices, dtype=float)
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    best = np.full(len(p), np.inf)
    for a, b in zip(vertices, np.roll(vertices, -1, axis=0)):
        along = b - a
        length = float(np.hypot(*along))
        unit = along / length
        s = (p - a) @ unit
        normal = np.abs((p - a) @ np.array([-unit[1], unit[0]]))
        ends = np.minimum(np.hypot(*(p - a).T), np.hypot(*(p - b).T))
        best = np.minimum(best, np.where((s >= 0) & (s <= length), normal, ends))
    return best


def polygon_clearances(vertices, inclusion: bool, points) -> np.ndarray:
    """Clearance of each point (M, 2) from a polygon zone: distance to its boundary, positive on the side the zone
    allows (inside an inclusion zone, outside an exclusion zone)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    d = edge_distances(vertices, p)
    inside = np.array([winding_inside(vertices, q) for q in p], dtype=bool)
    return np.where(inside == inclusion, d, -d)


def circle_clearances(center, radius_m: float, inclusion: bool, points) -> np.ndarray:
    """Clearance of each point (M, 2) from a circle zone (positive on the allowed side)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    d = np.hypot(p[:, 0] - center[0], p[:, 1] - center[1]) - radius_m
    return -d if inclusion else d
