"""Plans and tracks as plain arrays for the viewer: ENU points, map points, poses, growing track strips.

Pure functions (no rerun): what ``RerunViewer`` draws is computed here and tested without a viewer.
"""
from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Mapping

import numpy as np
import numpy.typing as npt

from gcs_planner.viewer.entities import TRACK_BLOCK
from mavlink_mission.frames import height_above_home_m
from mavlink_mission.geodesy import EnuOrigin, enu_to_geodetic

if TYPE_CHECKING:  # pragma: no cover - types only
    from gcs_planner.planning import MissionPlan
    from mavlink_mission.fence import FenceZone


def has_display(environ: Mapping[str, str] | None = None, platform: str | None = None) -> bool:
    """Whether a native viewer window can be opened: always on macOS/Windows, else $DISPLAY or $WAYLAND_DISPLAY."""
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if platform.startswith(("darwin", "win")):
        return True
    return bool(environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"))


def body_quaternions_xyzw(course_rad: npt.ArrayLike, roll_rad: npt.ArrayLike) -> np.ndarray:
    """Attitude of the body frame (x forward, y left, z up) in ENU, as quaternions (x, y, z, w), shape (N, 4).

    The rotation is yaw by the course angle ``course_rad`` (CCW from east) about z, then roll ``roll_rad``
    about the body's forward axis, MAVLink convention (positive = right wing down). Shapes (N,) or scalars.
    """
    half_psi = 0.5 * np.atleast_1d(np.asarray(course_rad, dtype=float))
    half_phi = 0.5 * np.atleast_1d(np.asarray(roll_rad, dtype=float))
    cz, sz, cx, sx = np.cos(half_psi), np.sin(half_psi), np.cos(half_phi), np.sin(half_phi)
    return np.column_stack([cz * sx, sz * sx, sz * cx, cz * cx])


def as_enu3(points: npt.ArrayLike, up_m: float | npt.ArrayLike = 0.0) -> np.ndarray:
    """Points (N, 2) east/north or (N, 3) east/north/up, metres -> (N, 3); 2-column input gets z = ``up_m``."""
    p = np.asarray(points, dtype=float)
    if p.size == 0:
        return np.zeros((0, 3))
    p = p.reshape(-1, p.shape[-1])
    if p.shape[1] == 3:
        return p
    if p.shape[1] != 2:
        raise ValueError(f"expected points of shape (N, 2) or (N, 3), got {p.shape}")
    up = np.broadcast_to(np.asarray(up_m, dtype=float), (p.shape[0],))
    return np.column_stack([p, up])


def enu_to_lat_lon(points_enu: np.ndarray, origin: EnuOrigin) -> np.ndarray:
    """ENU points (N, 3) metres about ``origin`` -> (N, 2) latitude, longitude in degrees (for the map)."""
    if points_enu.shape[0] == 0:
        return np.zeros((0, 2))
    lat, lon, _ = enu_to_geodetic(points_enu[:, 0], points_enu[:, 1], points_enu[:, 2], origin)
    return np.column_stack([np.atleast_1d(lat), np.atleast_1d(lon)])


def growing_strip_indices(first_sample: int, count: int, block: int = TRACK_BLOCK) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """How samples ``first_sample .. first_sample+count-1`` extend the track's block strips.

    Returns per block touched: (block number, the global sample indices of the block's rows (R,), and for each
    row the flat indices of its strip's points concatenated (sum of strip lengths,)). Block b's strip at sample
    k is samples max(b*block - 1, 0) .. k (it starts at the previous block's last sample, so the drawn track
    has no gaps).
    """
    out = []
    k = first_sample
    end = first_sample + count
    while k < end:
        b = k // block
        last = min(end, (b + 1) * block)
        rows = np.arange(k, last)
        start = max(b * block - 1, 0)
        flat = np.concatenate([np.arange(start, r + 1) for r in rows])
        out.append((b, rows, flat))
        k = last
    return out


CIRCLE_SEGMENTS = 72
"""Straight pieces of a fence circle's drawn outline."""


def zone_outline(zone: "FenceZone", segments: int = CIRCLE_SEGMENTS) -> np.ndarray:
    """The closed outline (N+1, 2) of a fence zone, ENU metres: a polygon's vertices then its first again, or a
    circle as a ``segments``-gon through points of the circle."""
    if zone.is_circle:
        angles = np.linspace(0.0, 2.0 * math.pi, segments + 1)
        return np.column_stack([zone.center_m[0] + zone.radius_m * np.cos(angles),
                                zone.center_m[1] + zone.radius_m * np.sin(angles)])
    vertices = np.asarray(zone.vertices_m, dtype=float)
    return np.vstack([vertices, vertices[:1]])


@dataclass(frozen=True)
class FenceGeometry:
    """The fence as drawn (ENU metres about the plan's origin, on the ground).

    ``outlines``: one closed (N+1, 3) outline per zone; ``inclusion``: per zone; ``labels``: per zone, its
    description and the timed mission's closest approach; ``closest_enu`` (Z, 3): where the timed mission comes
    closest to each zone.
    """

    outlines: tuple[np.ndarray, ...] = ()
    inclusion: tuple[bool, ...] = ()
    labels: tuple[str, ...] = ()
    closest_enu: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def fence_geometry(plan: "MissionPlan") -> FenceGeometry:
    """The FenceGeometry of a planned mission (empty without a fence): outlines, and the timed mission's closest
    approach to each zone, found on its polyline densified to 1 m."""
    from mavlink_mission.fence import clearance, densify

    zones = plan.route.fence.zones
    if not zones:
        return FenceGeometry()
    samples = np.vstack([densify(path, 1.0) for path in plan.timed.run_paths]) if plan.timed.run_paths else None
    labels, closest = [], []
    for zone in zones:
        if samples is None:
            labels.append(zone.describe())
            closest.append((math.nan, math.nan, 0.0))
            continue
        gaps = clearance(zone, samples)
        k = int(np.argmin(gaps))
        labels.append(f"{zone.describe()}: closest {gaps[k]:.2f} m")
        closest.append((samples[k, 0], samples[k, 1], 0.0))
    return FenceGeometry(outlines=tuple(as_enu3(zone_outline(zone)) for zone in zones),
                         inclusion=tuple(zone.inclusion for zone in zones), labels=tuple(labels),
                         closest_enu=np.asarray(closest, dtype=float).reshape(-1, 3))


@dataclass(frozen=True)
class PlanGeometry:
    """A plan as plain arrays, ENU metres about ``origin`` (what ``Viewer.log_plan`` draws).

    Attributes:
        origin: the ENU origin (home).
        waypoints_enu: (W, 3) the original waypoints.
        waypoint_labels: (W,) their labels.
        paths_enu: one (M_r, 3) dense optimized path per run.
        timed_items_enu: (T, 3) the timed mission's positioned items.
        timed_item_seqs: (T,) their seq in the timed mission (items numbered from 0, home excluded).
        as_drawn_enu: (D, 3) the mission as drawn: home, then every positioned navigation item in order.
        fence: the fence's outlines and the timed mission's closest approach to each zone.
    """

    origin: EnuOrigin
    waypoints_enu: np.ndarray
    waypoint_labels: tuple[str, ...]
    paths_enu: tuple[np.ndarray, ...]
    timed_items_enu: np.ndarray
    timed_item_seqs: tuple[int, ...]
    as_drawn_enu: np.ndarray
    fence: FenceGeometry = field(default_factory=FenceGeometry)


def item_up_m(z: float, frame: int, origin: EnuOrigin) -> float:
    """Height above the origin (m) of an item altitude ``z`` in MAV_FRAME ``frame`` (0 when not finite)."""
    up = height_above_home_m(z, frame, origin.alt_m)
    return float(up) if math.isfinite(up) else 0.0


def plan_geometry(plan: "MissionPlan") -> PlanGeometry:
    """The arrays of a ``gcs_planner.planning.MissionPlan``: runs' dense paths, waypoints, timed items, as drawn.

    Path altitudes: linear in node index between the run's start altitude (the first waypoint's if unknown) and
    its waypoints' altitudes, held after the last waypoint.
    """
    from gcs_planner.planning.geodesy import item_xy
    from gcs_planner.planning.runs import has_position, origin_of

    runs = plan.runs
    origin = runs[0].origin if runs else origin_of(plan.mission)
    waypoints, labels, paths = [], [], []
    for run, solution in zip(runs, plan.solutions):
        ups = [item_up_m(z, f, origin) for z, f in zip(run.waypoint_alts_m, run.waypoint_frames)]
        start_up = ups[0] if run.start_alt_m is None else item_up_m(run.start_alt_m, run.waypoint_frames[0], origin)
        nodes = np.asarray(run.problem.waypoint_nodes[:run.num_legs], dtype=float)
        k = np.arange(solution.states.shape[0], dtype=float)
        up = np.interp(k, np.concatenate([[0.0], nodes]), np.concatenate([[start_up], ups]))
        paths.append(as_enu3(solution.states[:, :2], up))
        for j, index in enumerate(run.waypoint_items):
            waypoints.append((*run.problem.waypoints[j], ups[j]))
            labels.append(f"WP {plan.mission.number(index)}")  # as the mission file numbers it
    def enu(item) -> tuple[float, float, float]:
        return (*item_xy(item, origin), item_up_m(item.z, item.frame, origin))

    timed_seqs = [seq for seq, item in enumerate(plan.timed.mission.items) if has_position(item)]
    timed_pts = [enu(plan.timed.mission.items[seq]) for seq in timed_seqs]
    drawn = [(0.0, 0.0, 0.0)] + [enu(item) for item in plan.mission.items if has_position(item)]
    return PlanGeometry(
        origin=origin, waypoints_enu=np.asarray(waypoints, dtype=float).reshape(-1, 3), waypoint_labels=tuple(labels),
        paths_enu=tuple(paths), timed_items_enu=np.asarray(timed_pts, dtype=float).reshape(-1, 3),
        timed_item_seqs=tuple(timed_seqs), as_drawn_enu=np.asarray(drawn, dtype=float).reshape(-1, 3),
        fence=fence_geometry(plan))
