"""Fence zones: polygons and circles the path must stay inside (inclusion) or outside (exclusion).

Semantics (every node k >= 1 of the plan; the start is checked when the problem is built):

* inclusion: the path stays inside the zone, at least ``margin_m`` from its boundary;
* exclusion: the path stays outside the zone, at least ``margin_m`` from its boundary.

Each zone is the constraint g(p) = s d(p) + margin <= 0, with d the signed distance to the boundary
(positive outside, negative inside; metres) and s = +1 for inclusion, -1 for exclusion. This module is
plain numpy (``import solver`` must not load numba): the dataclasses, their checks, a reference signed
distance used for validation, and the packing into arrays for the numba kernels of
:mod:`solver.zone_kernels`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np


def _as_vertices(vertices) -> np.ndarray:
    arr = np.array(vertices, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"PolygonZone vertices must be an (N, 2) array of (x_m, y_m), got shape {arr.shape}")
    if arr.shape[0] < 3:
        raise ValueError(f"PolygonZone needs at least 3 vertices, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("PolygonZone vertices must be finite")
    return arr


def signed_area(vertices: np.ndarray) -> float:
    """Shoelace signed area (m^2) of the closed polygon ``vertices`` (N, 2): positive counter-clockwise."""
    x, y = vertices[:, 0], vertices[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _segments_cross(p1, p2, q1, q2) -> bool:
    """Whether segments p1p2 and q1q2 properly intersect (interiors cross)."""
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return d1 * d2 < 0 and d3 * d4 < 0


@dataclass(frozen=True, eq=False)
class PolygonZone:
    """A polygon fence: ``vertices`` (N, 2) metres in order (either orientation, convex or not, N >= 3).

    ``inclusion``: True keeps the path inside, False outside; ``margin_m``: the clearance kept from the
    boundary, metres (>= 0). Refused: fewer than 3 vertices, repeated consecutive vertices, zero area,
    self-intersecting edges.
    """

    vertices: np.ndarray
    inclusion: bool
    margin_m: float = 0.0

    def __post_init__(self) -> None:
        arr = _as_vertices(self.vertices)
        if not (math.isfinite(float(self.margin_m)) and float(self.margin_m) >= 0.0):
            raise ValueError(f"PolygonZone margin_m must be non-negative and finite, got {self.margin_m!r}")
        edges = np.roll(arr, -1, axis=0) - arr
        lengths = np.hypot(edges[:, 0], edges[:, 1])
        scale = float(np.max(np.ptp(arr, axis=0)))
        if np.any(lengths <= 1e-9 * max(scale, 1.0)):
            raise ValueError(f"PolygonZone has a zero-length edge at vertex {int(np.argmin(lengths))}")
        n = arr.shape[0]
        for i in range(n):
            for j in range(i + 2, n):
                if i == 0 and j == n - 1:
                    continue
                if _segments_cross(arr[i], arr[(i + 1) % n], arr[j], arr[(j + 1) % n]):
                    raise ValueError(f"PolygonZone is self-intersecting: edges {i} and {j} cross")
        area = signed_area(arr)
        if abs(area) <= 1e-9 * max(scale, 1.0) ** 2:
            raise ValueError(f"PolygonZone is degenerate: zero area ({area:.3g} m^2)")
        arr.setflags(write=False)
        object.__setattr__(self, "vertices", arr)
        object.__setattr__(self, "inclusion", bool(self.inclusion))
        object.__setattr__(self, "margin_m", float(self.margin_m))

    @property
    def ccw_vertices(self) -> np.ndarray:
        """The vertices in counter-clockwise order, (N, 2)."""
        return self.vertices if signed_area(self.vertices) > 0 else self.vertices[::-1].copy()

    def signed_distance(self, point) -> float:
        """Distance (m) from ``point`` (2,) to the boundary, negative inside (numpy reference)."""
        p = np.asarray(point, dtype=float)
        a = self.vertices
        b = np.roll(a, -1, axis=0)
        e = b - a
        t = np.clip(np.einsum("ij,ij->i", p - a, e) / np.einsum("ij,ij->i", e, e), 0.0, 1.0)
        q = a + t[:, None] * e
        d = float(np.min(np.hypot(*(p - q).T)))
        return -d if self.contains(p) else d

    def contains(self, point) -> bool:
        """Whether ``point`` (2,) is strictly inside (crossing number)."""
        x, y = float(point[0]), float(point[1])
        inside = False
        v = self.vertices
        for i in range(len(v)):
            (ax, ay), (bx, by) = v[i], v[(i + 1) % len(v)]
            if (ay > y) != (by > y) and x < ax + (bx - ax) * (y - ay) / (by - ay):
                inside = not inside
        return inside


@dataclass(frozen=True)
class CircleZone:
    """A circular fence: ``center`` (2,) metres, ``radius_m`` > 0; ``inclusion`` and ``margin_m`` as for
    :class:`PolygonZone`."""

    center: tuple[float, float]
    radius_m: float
    inclusion: bool
    margin_m: float = 0.0

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=float)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ValueError(f"CircleZone center must be finite (x_m, y_m), got {self.center!r}")
        if not (math.isfinite(float(self.radius_m)) and float(self.radius_m) > 0.0):
            raise ValueError(f"CircleZone radius_m must be positive and finite, got {self.radius_m!r}")
        if not (math.isfinite(float(self.margin_m)) and float(self.margin_m) >= 0.0):
            raise ValueError(f"CircleZone margin_m must be non-negative and finite, got {self.margin_m!r}")
        object.__setattr__(self, "center", (float(c[0]), float(c[1])))
        object.__setattr__(self, "radius_m", float(self.radius_m))
        object.__setattr__(self, "inclusion", bool(self.inclusion))
        object.__setattr__(self, "margin_m", float(self.margin_m))

    def signed_distance(self, point) -> float:
        """Distance (m) from ``point`` (2,) to the circle, negative inside."""
        return float(math.hypot(point[0] - self.center[0], point[1] - self.center[1]) - self.radius_m)


Zone = Union[PolygonZone, CircleZone]


def constraint_value(zone: Zone, point) -> float:
    """g(p) = s d(p) + margin (m; <= 0 where the point respects the zone), s = +1 inclusion, -1 exclusion."""
    s = 1.0 if zone.inclusion else -1.0
    return s * zone.signed_distance(point) + zone.margin_m


def describe(zone: Zone) -> str:
    """A short human description of a zone, for error messages."""
    kind = "inclusion" if zone.inclusion else "exclusion"
    if isinstance(zone, CircleZone):
        return f"{kind} circle at ({zone.center[0]:.1f}, {zone.center[1]:.1f}) radius {zone.radius_m:.1f} m"
    return f"{kind} polygon of {len(zone.vertices)} vertices"


def check_zones(zones: Sequence[Zone], points: Sequence[tuple[str, np.ndarray]]) -> None:
    """ValueError naming the point and the zone index where a named point violates a zone (margin included,
    with 1 mm slack)."""
    for index, zone in enumerate(zones):
        if not isinstance(zone, (PolygonZone, CircleZone)):
            raise ValueError(f"zones[{index}] must be a PolygonZone or CircleZone, got {type(zone).__name__}")
    for name, point in points:
        for index, zone in enumerate(zones):
            g = constraint_value(zone, point)
            if g > 1e-3:
                where = "outside" if zone.inclusion else "inside"
                raise ValueError(
                    f"{name} at ({point[0]:.1f}, {point[1]:.1f}) lies {where} zones[{index}] ({describe(zone)}, "
                    f"margin {zone.margin_m:.1f} m) by {g:.2f} m"
                )


def pack_zones(zones: Sequence[Zone]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernels' arrays (params (Z, 6), offsets (Z+1,) int64, vertices (V, 2) counter-clockwise); see
    :mod:`solver.zone_kernels`."""
    params = np.zeros((len(zones), 6))
    offsets = np.zeros(len(zones) + 1, dtype=np.int64)
    chunks = []
    count = 0
    for z, zone in enumerate(zones):
        params[z, 1] = 1.0 if zone.inclusion else -1.0
        params[z, 2] = zone.margin_m
        if isinstance(zone, CircleZone):
            params[z, 0] = 1.0
            params[z, 3], params[z, 4] = zone.center
            params[z, 5] = zone.radius_m
        else:
            ccw = zone.ccw_vertices
            chunks.append(ccw)
            count += len(ccw)
        offsets[z + 1] = count
    vertices = np.ascontiguousarray(np.vstack(chunks)) if chunks else np.zeros((0, 2))
    return params, offsets, vertices
