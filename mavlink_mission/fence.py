"""A geofence as MAVLink carries it (mission_type FENCE), and its plane geometry.

Both ends of the link read a fence the same way: the ground station plans inside it and measures a flight
against it, the simulated vehicle enforces it. Nothing here knows either of them.

Items -> zones, as the firmwares group them (ArduPilot ``AC_PolyFence_loader``: ``validate_fence`` and
``write_fence``; PX4 ``navigator/geofence.cpp``: ``Geofence::_updateFence``):

* ``MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION`` / ``_EXCLUSION``: ``param1`` (the vertex count) consecutive
  items of the same command, each carrying that count, are one polygon (PX4 steps ``current_seq +=
  vertex_count``; ArduPilot refuses a run whose count changes before it is complete). At least 3 vertices.
* ``MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION`` / ``_EXCLUSION``: one item, ``param1`` the radius in metres.
* ``MAV_CMD_NAV_FENCE_RETURN_POINT``: where ArduPlane's GUIDED fence action flies (kept, not a zone).

Breach (a point, horizontally):

* inside any exclusion zone: breached (both firmwares);
* inclusion zones: ArduPilot is breached outside *any* of them (their intersection is the allowed area,
  unless FENCE_OPTIONS has INCLUSION_UNION; ``AC_PolyFence_loader::breached``); PX4 is breached outside *all*
  of them (their union, ``Geofence::isInsidePolygonOrCircle``). ``breached(..., inclusion_union=...)``.
* circles: ArduPilot breaches an inclusion circle beyond its radius and an exclusion circle within it
  (``diff_cm > radius`` / ``diff_cm < radius``).

Geometry is in the local ENU plane of an :class:`~mavlink_mission.geodesy.EnuOrigin` (metres east, north; the
vertices taken at the origin's height), where ArduPilot works in NE offsets from its EKF origin and PX4 in a
local projection: at fence scales (kilometres) the three differ by centimetres. The signed distance is the
Euclidean distance to the zone's boundary, negative inside the zone; a point's *clearance* from a zone is
that distance on the side the zone allows (inside an inclusion zone, outside an exclusion zone) and negative
on the other side. All functions take and return numpy arrays of metres.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.item import MissionItem

POLYGON_INCLUSION = mavlink2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
POLYGON_EXCLUSION = mavlink2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
CIRCLE_INCLUSION = mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
CIRCLE_EXCLUSION = mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
RETURN_POINT = mavlink2.MAV_CMD_NAV_FENCE_RETURN_POINT
FENCE_COMMANDS = frozenset({POLYGON_INCLUSION, POLYGON_EXCLUSION, CIRCLE_INCLUSION, CIRCLE_EXCLUSION, RETURN_POINT})
MIN_POLYGON_VERTICES = 3
"""ArduPilot refuses a polygon of fewer vertices (``AC_Fence: invalid polygon vertex count``)."""


class FenceError(ValueError):
    """Fence items that do not make a fence; ``item`` is the index (in the fence list) of the first bad one."""

    def __init__(self, item: int, reason: str) -> None:
        super().__init__(f"fence item {item}: {reason}")
        self.item = item
        self.reason = reason


@dataclass(frozen=True)
class FenceZone:
    """One zone of a fence in the local plane (metres).

    Attributes:
        number: the zone's 1-based place in the fence (the order of its items).
        inclusion: True for a zone the vehicle must stay inside, False for one it must stay out of.
        items: indices of the fence items that make it (one for a circle).
        vertices_m: (N, 2) east/north vertices of a polygon, in the items' order; None for a circle.
        center_m: (east, north) of a circle; None for a polygon.
        radius_m: radius of a circle (m); None for a polygon.
    """

    number: int
    inclusion: bool
    items: tuple[int, ...]
    vertices_m: np.ndarray | None = None
    center_m: tuple[float, float] | None = None
    radius_m: float | None = None

    @property
    def is_circle(self) -> bool:
        """True for a circle, False for a polygon."""
        return self.vertices_m is None

    def describe(self) -> str:
        """The zone in words, as messages name it: 'fence zone 2 (exclusion circle, 60 m radius, fence item 4)'."""
        kind = "inclusion" if self.inclusion else "exclusion"
        items = (f"fence item {self.items[0]}" if len(self.items) == 1
                 else f"fence items {self.items[0]}-{self.items[-1]}")
        if self.is_circle:
            shape = f"{kind} circle, {self.radius_m:g} m radius"
        else:
            shape = f"{kind} polygon of {len(self.vertices_m)} vertices"
        return f"fence zone {self.number} ({shape}, {items})"


@dataclass(frozen=True)
class Fence:
    """A fence as its items say, before any projection: the items and how they group into zones.

    ``zones``: per zone (command, item indices); ``return_point``: index of the FENCE_RETURN_POINT item, or None.
    """

    items: tuple[MissionItem, ...]
    zones: tuple[tuple[int, tuple[int, ...]], ...]
    return_point: int | None = None

    def __bool__(self) -> bool:
        return bool(self.zones)

    def local_zones(self, origin: EnuOrigin) -> tuple[FenceZone, ...]:
        """The zones in the ENU plane of ``origin`` (vertices and centres at the origin's height)."""
        out = []
        for number, (command, indices) in enumerate(self.zones, start=1):
            points = np.array([origin.point_to_enu(self.items[i].x * 1e-7, self.items[i].y * 1e-7, origin.alt_m)[:2]
                               for i in indices], dtype=float)
            inclusion = command in (POLYGON_INCLUSION, CIRCLE_INCLUSION)
            if command in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION):
                out.append(FenceZone(number, inclusion, indices, center_m=(float(points[0, 0]), float(points[0, 1])),
                                     radius_m=float(self.items[indices[0]].param1)))
            else:
                points.setflags(write=False)
                out.append(FenceZone(number, inclusion, indices, vertices_m=points))
        return tuple(out)


def parse_fence(items: Sequence[MissionItem]) -> Fence:
    """Group fence ``items`` (mission_type FENCE, in order) into zones; FenceError naming the first bad item.

    Refused: a command that is not a fence command, a polygon run shorter than its count or whose items change
    command or count before it is complete, a count below 3, a circle radius that is not positive, a vertex or
    centre that is not global (latitude/longitude), more than one return point.
    """
    zones: list[tuple[int, tuple[int, ...]]] = []
    return_point = None
    index = 0
    while index < len(items):
        item = items[index]
        command = item.command
        if command not in FENCE_COMMANDS:
            raise FenceError(index, f"command {command} is not a fence command")
        if not item.is_global:
            raise FenceError(index, f"{item.command_name} in {item.frame_name}: a fence needs latitude/longitude")
        if command == RETURN_POINT:
            if return_point is not None:
                raise FenceError(index, f"a second FENCE_RETURN_POINT (the first is fence item {return_point})")
            return_point = index
            index += 1
            continue
        if command in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION):
            if not (math.isfinite(item.param1) and item.param1 > 0.0):
                raise FenceError(index, f"circle radius (param1) must be positive, got {item.param1!r}")
            zones.append((command, (index,)))
            index += 1
            continue
        count = int(item.param1) if math.isfinite(item.param1) and item.param1 == int(item.param1) else -1
        if count < MIN_POLYGON_VERTICES:
            raise FenceError(index, f"polygon vertex count (param1) must be an integer of at least "
                                    f"{MIN_POLYGON_VERTICES}, got {item.param1!r}")
        run = tuple(range(index, index + count))
        if run[-1] >= len(items):
            raise FenceError(index, f"polygon of {count} vertices, but only {len(items) - index} fence items follow")
        for j in run[1:]:
            other = items[j]
            if other.command != command or other.param1 != item.param1:
                raise FenceError(j, f"vertex {j - index + 1} of a {count}-vertex polygon is {other.command_name} "
                                    f"with count {other.param1!r}")
            if not other.is_global:
                raise FenceError(j, f"{other.command_name} in {other.frame_name}: a fence needs latitude/longitude")
        zones.append((command, run))
        index += count
    return Fence(items=tuple(items), zones=tuple(zones), return_point=return_point)


# --------------------------------------------------------------------------------------------- geometry


def _as_points(points) -> np.ndarray:
    return np.asarray(points, dtype=float).reshape(-1, 2)


def _edges(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start points and vectors of a closed polygon's edges, each (N, 2)."""
    return vertices, np.roll(vertices, -1, axis=0) - vertices


def polygon_contains(vertices_m: np.ndarray, points) -> np.ndarray:
    """Whether each point (M, 2) is inside the polygon ``vertices_m`` (N, 2) (crossing number); (M,) bool."""
    p = _as_points(points)
    a = np.asarray(vertices_m, dtype=float)
    b = np.roll(a, -1, axis=0)
    px, py = p[:, 0:1], p[:, 1:2]
    straddles = (a[None, :, 1] > py) != (b[None, :, 1] > py)
    dy = np.where(b[:, 1] == a[:, 1], 1.0, b[:, 1] - a[:, 1])
    x_cross = a[None, :, 0] + (py - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / dy[None, :]
    return (np.count_nonzero(straddles & (px < x_cross), axis=1) % 2) == 1


def polygon_boundary_distance(vertices_m: np.ndarray, points) -> np.ndarray:
    """Distance (m) of each point (M, 2) to the boundary of the polygon ``vertices_m`` (N, 2); (M,)."""
    p = _as_points(points)
    a, e = _edges(np.asarray(vertices_m, dtype=float))
    length2 = np.maximum(np.einsum("ij,ij->i", e, e), 1e-18)
    rel = p[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("mnj,nj->mn", rel, e) / length2, 0.0, 1.0)
    d = rel - t[..., None] * e[None, :, :]
    return np.sqrt(np.min(np.einsum("mnj,mnj->mn", d, d), axis=1))


def signed_distance(zone: FenceZone, points) -> np.ndarray:
    """Distance (m) of each point (M, 2) to the zone's boundary, negative inside the zone; (M,)."""
    p = _as_points(points)
    if zone.is_circle:
        return np.hypot(p[:, 0] - zone.center_m[0], p[:, 1] - zone.center_m[1]) - zone.radius_m
    d = polygon_boundary_distance(zone.vertices_m, p)
    return np.where(polygon_contains(zone.vertices_m, p), -d, d)


def clearance(zone: FenceZone, points) -> np.ndarray:
    """Distance (m) of each point (M, 2) from the zone's boundary on the side the zone allows (inside an
    inclusion zone, outside an exclusion zone), negative on the other side; (M,)."""
    d = signed_distance(zone, points)
    return -d if zone.inclusion else d


def _segment_distances(p: np.ndarray, q: np.ndarray, a: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Distance (m) between the segment p-q (each (2,)) and each segment a_i + [0, 1] e_i, (N,)."""
    def point_to_edges(point):
        rel = point[None, :] - a
        t = np.clip(np.einsum("ij,ij->i", rel, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-18), 0.0, 1.0)
        return np.hypot(*(rel - t[:, None] * e).T)

    def point_to_segment(points):
        u = q - p
        length2 = max(float(u @ u), 1e-18)
        t = np.clip((points - p) @ u / length2, 0.0, 1.0)
        return np.hypot(*(points - (p + t[:, None] * u)).T)

    best = np.minimum(point_to_edges(p), point_to_edges(q))
    best = np.minimum(best, np.minimum(point_to_segment(a), point_to_segment(a + e)))
    u = q - p
    denom = u[0] * e[:, 1] - u[1] * e[:, 0]
    rel = a - p
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (rel[:, 0] * e[:, 1] - rel[:, 1] * e[:, 0]) / denom
        t = (rel[:, 0] * u[1] - rel[:, 1] * u[0]) / denom
    crossing = (denom != 0.0) & (s >= 0.0) & (s <= 1.0) & (t >= 0.0) & (t <= 1.0)
    return np.where(crossing, 0.0, best)


SEGMENT_SAMPLE_M = 0.25
"""Sample spacing (m) of ``segment_clearance`` on a segment that leaves the allowed side (its depth)."""


def segment_clearance(zone: FenceZone, a, b) -> float:
    """The smallest clearance (m) of any point of the segment a-b (each (2,)) from ``zone``.

    Exact while the segment keeps to the allowed side (then it is the distance between the segment and the
    boundary); a segment that crosses to the other side gets the deepest of its points sampled every
    ``SEGMENT_SAMPLE_M`` (negative), exact for circles.
    """
    a = np.asarray(a, dtype=float).reshape(2)
    b = np.asarray(b, dtype=float).reshape(2)
    if zone.is_circle:
        c = np.asarray(zone.center_m, dtype=float)
        u = b - a
        t = float(np.clip((c - a) @ u / max(float(u @ u), 1e-18), 0.0, 1.0))
        nearest = float(np.hypot(*(a + t * u - c)))
        farthest = max(float(np.hypot(*(a - c))), float(np.hypot(*(b - c))))
        return zone.radius_m - farthest if zone.inclusion else nearest - zone.radius_m
    ends = clearance(zone, np.vstack([a, b]))
    starts, edges = _edges(zone.vertices_m)
    gap = float(np.min(_segment_distances(a, b, starts, edges)))
    if np.all(ends >= 0.0) and gap > 0.0:
        return gap
    count = max(int(math.ceil(float(np.hypot(*(b - a))) / SEGMENT_SAMPLE_M)), 1)
    samples = a + np.linspace(0.0, 1.0, count + 1)[:, None] * (b - a)
    return min(float(np.min(clearance(zone, samples))), 0.0)


def polyline_clearance(zone: FenceZone, polyline) -> float:
    """The smallest ``segment_clearance`` (m) of the polyline (P, 2) from ``zone``; a single point's own.

    Segments are taken by their lower bound (the smaller end clearance less half their length: clearance is
    1-Lipschitz) and the search stops at the first bound above the smallest clearance found."""
    p = _as_points(polyline)
    ends = clearance(zone, p)
    if len(p) == 1:
        return float(ends[0])
    lengths = np.hypot(*np.diff(p, axis=0).T)
    bounds = np.minimum(ends[:-1], ends[1:]) - 0.5 * lengths
    best = math.inf
    for i in np.argsort(bounds, kind="stable"):
        if bounds[i] >= best:
            break
        best = min(best, segment_clearance(zone, p[i], p[i + 1]))
    return best


def breached(zones: Sequence[FenceZone], points, inclusion_union: bool = False) -> np.ndarray:
    """Whether each point (M, 2) breaches the fence ``zones``: inside an exclusion zone, or outside the inclusion
    zones (any of them; all of them with ``inclusion_union``, PX4's reading); (M,) bool."""
    p = _as_points(points)
    out = np.zeros(len(p), dtype=bool)
    inclusions = []
    for zone in zones:
        d = signed_distance(zone, p)
        if zone.inclusion:
            inclusions.append(d > 0.0)
        else:
            out |= d < 0.0
    if inclusions:
        outside = np.vstack(inclusions)
        out |= np.all(outside, axis=0) if inclusion_union else np.any(outside, axis=0)
    return out


def densify(polyline, spacing_m: float) -> np.ndarray:
    """The polyline (P, 2) with points inserted so that consecutive points are at most ``spacing_m`` apart."""
    p = _as_points(polyline)
    if len(p) < 2:
        return p.copy()
    out = [p[:1]]
    for a, b in zip(p[:-1], p[1:]):
        count = max(int(math.ceil(float(np.hypot(*(b - a))) / spacing_m)), 1)
        out.append(a + np.linspace(0.0, 1.0, count + 1)[1:, None] * (b - a))
    return np.vstack(out)
