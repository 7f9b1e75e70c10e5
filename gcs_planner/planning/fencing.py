"""The mission's geofence in the planner: zones the solver keeps to, points it refuses, what the plan clears.

The fence is ``Mission.fence`` (a .plan's geoFence, a fence downloaded from the vehicle, or ``--fence FILE``),
read as the firmwares read it (:mod:`mavlink_mission.fence`) in the plane of the route's origin (home).

Every zone is a constraint of every run's problem, with the options' ``fence_margin_m``: stay that far inside
each inclusion zone and that far outside each exclusion zone (:class:`solver.PolygonZone`,
:class:`solver.CircleZone`). All inclusion zones hold at once, ArduPilot's reading of several inclusion zones
(their intersection, ``AC_PolyFence_loader::breached``); PX4 allows their union, so on PX4 the plan is the
stricter of the two. Refused, with one line naming the item and the zone (PlanningError):

* a waypoint outside an inclusion zone or inside an exclusion zone, or within the margin of one;
* a run that starts (home, the vehicle's position, the end of a takeoff climb-out or a loiter exit) outside
  the fence. A start inside the fence but within the margin is flown from: that run keeps, from that zone,
  the clearance the start has (a note says so);
* a fence the solver cannot satisfy (``plan.solve_run``, naming the zone the best attempt still breaks).

The run's soft terminal target (``runs.EXTENSION_S`` beyond its last waypoint) is brought back toward the
waypoint until the stretch between them keeps the margin (``fenced_extension``).

What the planner does not shape, the autopilot flies as it always does: a takeoff's climb-out, the straight
approach to a loiter and its circle, the straight line to a land or RTL position, the jump back of a DO_JUMP.
Each of those that comes closer to a zone than the margin is said plainly in a note (``unplanned_notes``),
with how close it comes or how far across it goes: the plan cannot move it; the operator can.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from gcs_planner.planning.errors import PlanningError
from gcs_planner.planning.passages import GoTo, Loiter, Takeoff
from mavlink_mission.fence import (FenceError, FenceZone, clearance, parse_fence, polyline_clearance,
                                   segment_clearance)
from mavlink_mission.geodesy import EnuOrigin
from solver import CircleZone, PolygonZone

if TYPE_CHECKING:
    from gcs_planner.missions import Mission
    from gcs_planner.planning.runs import PlannedRun, RoutedItem

START_SLACK_M = 0.05
"""A run start inside the fence but within the margin keeps its clearance less this (m) from that zone."""
EXTENSION_STEPS = 20
"""Resolution of the search for the longest fence-keeping terminal extension (fractions of it)."""


@dataclass(frozen=True)
class PlannedFence:
    """The fence a route is planned inside.

    Attributes:
        zones: the fence's zones in the route's ENU plane (metres), in the fence's order.
        margin_m: the clearance kept from every zone's boundary (m).
    """

    zones: tuple[FenceZone, ...] = ()
    margin_m: float = 0.0

    def __bool__(self) -> bool:
        return bool(self.zones)


def mission_fence(mission: "Mission", origin: EnuOrigin | None, margin_m: float) -> PlannedFence:
    """The fence of ``mission`` in the plane of ``origin``; PlanningError naming the fence item if malformed."""
    if not mission.fence:
        return PlannedFence(margin_m=margin_m)
    try:
        fence = parse_fence(mission.fence)
    except FenceError as exc:
        raise PlanningError(f"the mission's fence: {exc}") from None
    if not fence or origin is None:
        return PlannedFence(margin_m=margin_m)
    return PlannedFence(zones=fence.local_zones(origin), margin_m=margin_m)


def solver_zones(fence: PlannedFence, margins_m: Sequence[float] | None = None) -> list:
    """The solver's zones (``solver.PolygonZone`` / ``solver.CircleZone``) of ``fence``, one per zone.

    ``margins_m``: each zone's margin (default the fence's). PlanningError naming the zone if the solver refuses
    its shape (a self-intersecting or degenerate polygon).
    """
    margins = [fence.margin_m] * len(fence.zones) if margins_m is None else list(margins_m)
    out = []
    for zone, margin in zip(fence.zones, margins):
        try:
            if zone.is_circle:
                out.append(CircleZone(zone.center_m, zone.radius_m, inclusion=zone.inclusion, margin_m=margin))
            else:
                out.append(PolygonZone(np.array(zone.vertices_m), inclusion=zone.inclusion, margin_m=margin))
        except ValueError as exc:
            raise PlanningError(f"{zone.describe()}: {exc}") from None
    return out


def where(zone: FenceZone) -> tuple[str, str]:
    """('outside', 'inside') words of a point on the wrong side of ``zone``, and of one on the right side."""
    return ("outside", "inside") if zone.inclusion else ("inside", "outside")


def check_waypoint(fence: PlannedFence, xy: tuple[float, float], label: str, items: Sequence[int]) -> None:
    """PlanningError unless the waypoint ``label`` (e.g. 'item 4') at ``xy`` keeps the margin from every zone."""
    for zone in fence.zones:
        gap = float(clearance(zone, [xy])[0])
        wrong, right = where(zone)
        if gap < 0.0:
            raise PlanningError(f"{label} lies {wrong} {zone.describe()} by {-gap:.1f} m; move it {right} the fence",
                                items)
        if gap < fence.margin_m:
            raise PlanningError(f"{label} is {gap:.1f} m {right} {zone.describe()}, within the {fence.margin_m:g} m "
                                f"fence margin; move it, or lower --fence-margin", items)


def start_margins(fence: PlannedFence, xy: tuple[float, float], label: str, items: Sequence[int]
                  ) -> tuple[list[float], list[str]]:
    """Each zone's margin for a run starting at ``xy`` (``label``), and notes for those the start reduces.

    PlanningError when the start lies on the wrong side of a zone (the vehicle would start in breach).
    """
    margins, notes = [], []
    for zone in fence.zones:
        gap = float(clearance(zone, [xy])[0])
        wrong, right = where(zone)
        if gap <= 0.0:
            raise PlanningError(f"the run from {label} starts {wrong} {zone.describe()} by {-gap:.1f} m: the vehicle "
                                "would be in breach before the first waypoint", items)
        if gap < fence.margin_m + START_SLACK_M:
            kept = max(gap - START_SLACK_M, 0.0)
            margins.append(kept)
            notes.append(f"the run from {label} starts {gap:.1f} m {right} {zone.describe()}, within the "
                         f"{fence.margin_m:g} m margin: that run keeps {kept:.1f} m from it")
        else:
            margins.append(fence.margin_m)
    return margins, notes


def fenced_extension(fence: PlannedFence, margins_m: Sequence[float], last_xy: tuple[float, float],
                     course_rad: float, length_m: float) -> float:
    """The longest extension (m, at most ``length_m``) beyond the run's last waypoint ``last_xy`` along
    ``course_rad`` whose straight stretch keeps every zone's margin (``margins_m``); searched in
    ``EXTENSION_STEPS`` steps, never below one step."""
    direction = np.array([math.cos(course_rad), math.sin(course_rad)])
    start = np.asarray(last_xy, dtype=float)
    for k in range(EXTENSION_STEPS, 0, -1):
        length = length_m * k / EXTENSION_STEPS
        end = start + length * direction
        if all(segment_clearance(zone, start, end) >= margin for zone, margin in zip(fence.zones, margins_m)):
            return length
    return length_m / EXTENSION_STEPS


def worst_zone(fence: PlannedFence, points: np.ndarray, margins_m: Sequence[float] | None = None
               ) -> tuple[FenceZone, float, np.ndarray] | None:
    """The zone whose margin ``points`` (M, 2) break the most: (zone, how far short of its margin in m, the
    point); None if every point keeps every margin."""
    margins = [fence.margin_m] * len(fence.zones) if margins_m is None else list(margins_m)
    worst = None
    for zone, margin in zip(fence.zones, margins):
        short = margin - clearance(zone, points)
        k = int(np.argmax(short))
        if short[k] > 0.0 and (worst is None or short[k] > worst[1]):
            worst = (zone, float(short[k]), np.asarray(points[k], dtype=float))
    return worst


CIRCLE_POINTS = 180
"""Points on a loiter circle when it is checked against the fence."""


def _circle_points(center: tuple[float, float], radius_m: float) -> np.ndarray:
    angles = np.linspace(0.0, 2.0 * math.pi, CIRCLE_POINTS + 1)
    return np.column_stack([center[0] + radius_m * np.cos(angles), center[1] + radius_m * np.sin(angles)])


def _nearest_on_circle(point: tuple[float, float], center: tuple[float, float], radius_m: float) -> np.ndarray:
    offset = np.asarray(point, dtype=float) - np.asarray(center, dtype=float)
    length = float(np.hypot(*offset))
    direction = offset / length if length > 0.0 else np.array([1.0, 0.0])
    return np.asarray(center, dtype=float) + radius_m * direction


def _flown_shapes(items: "Sequence[RoutedItem]", runs: "Sequence[PlannedRun]", commands: Sequence[int],
                  jump_targets: dict[int, int], start_xy: tuple[float, float] | None
                  ) -> list[tuple[int, str, np.ndarray]]:
    """(item index, what, polyline (P, 2) m) of every stretch the autopilot flies outside the runs."""
    from gcs_planner.planning.runs import DO_JUMP

    shapes = []
    at = start_xy
    for routed in items:
        index = routed.index
        if routed.run is not None:
            run = runs[routed.run]
            last = routed.leg == run.num_legs - 1
            at = tuple(run.problem.target[:2]) if last and run.run_out else routed.position_xy
            continue
        if commands[index] == DO_JUMP and at is not None and index in jump_targets:
            target = items[jump_targets[index]].position_xy
            if target is not None:
                shapes.append((index, "the jump back", np.array([at, target], dtype=float)))
            continue
        motion, passage = routed.motion, routed.passage
        if motion is None:
            continue
        leave = passage.leave_xy if passage is not None else None
        if isinstance(motion, Loiter):
            circle = motion.circle
            if at is not None:
                shapes.append((index, "the approach to its circle",
                               np.array([at, _nearest_on_circle(at, circle.center, circle.radius_m)])))
            shapes.append((index, f"its {circle.radius_m:g} m circle", _circle_points(circle.center, circle.radius_m)))
        elif isinstance(motion, Takeoff):
            if at is not None and leave is not None:
                shapes.append((index, "its climb-out", np.array([at, leave], dtype=float)))
        elif isinstance(motion, GoTo) and at is not None:
            shapes.append((index, "the straight line to it", np.array([at, motion.target_xy], dtype=float)))
        at = leave if leave is not None else (routed.position_xy if routed.position_xy is not None else at)
    return shapes


def unplanned_notes(fence: PlannedFence, items: "Sequence[RoutedItem]", runs: "Sequence[PlannedRun]",
                    mission: "Mission", start_xy: tuple[float, float] | None) -> list[str]:
    """Notes on what the autopilot flies outside the runs (see the module docstring) that comes closer to a zone
    than the margin, one per item and zone, naming the item as the user's file numbers it."""
    if not fence:
        return []
    from gcs_planner.planning.runs import DO_JUMP

    commands = [item.command for item in mission.items]
    jumps = {i: int(item.param1) for i, item in enumerate(mission.items)
             if item.command == DO_JUMP and 0 <= int(item.param1) < len(mission.items)}
    notes = []
    worst: dict[tuple[int, int], tuple[float, str]] = {}
    for index, what, shape in _flown_shapes(items, runs, commands, jumps, start_xy):
        for zone in fence.zones:
            gap = polyline_clearance(zone, shape)
            key = (index, zone.number)
            if gap < fence.margin_m and (key not in worst or gap < worst[key][0]):
                worst[key] = (gap, what)
    for (index, number), (gap, what) in sorted(worst.items()):
        zone = fence.zones[number - 1]
        name = mission.items[index].command_name.removeprefix("MAV_CMD_")
        how = (f"goes {-gap:.1f} m {where(zone)[0]}" if gap < 0.0
               else f"comes within {gap:.1f} m (margin {fence.margin_m:g} m) of")
        notes.append(f"item {mission.number(index)} ({name}): {what}, flown by the autopilot, not planned, "
                     f"{how} {zone.describe()}")
    return notes
