"""From solved runs back to a mission any autopilot flies: the timed mission and its schedule.

The timed mission is the original mission with, per optimized run:

* a DO_CHANGE_SPEED (airspeed = the planned speed) at the start of the run, after the original items that
  precede its first leg;
* each leg's dense optimized path decimated into inserted NAV_WAYPOINT items, curvature-adaptively:
  Douglas-Peucker on the leg's dense nodes (each kept chord's farthest dense point, measured to the chord
  *segment*, must lie within the tolerance, else the chord is split there). Every dense point is then within
  the tolerance of the polyline, curved parts get many items and straight parts none. The tolerance applied
  is ``tolerance_m - DEGE7_ROUNDING_M`` so that the degE7 rounding of the inserted positions cannot break it;
* the original waypoint ending each leg, unchanged (same degE7 position, params and frame).

Inserted waypoints: the frame of the waypoint they lead to, altitude interpolated by path length between the
leg's original altitudes (held at the leg end's altitude when the start's altitude is not known in that frame),
hold 0, pass radius 0 (fly through), yaw NaN (no request) and, with ``anticipate_turns`` (the default), the
acceptance radius V^2 / a_max, the vehicle's minimum turn radius (30 m at 30 m/s and 30 m/s^2): an L1 autopilot
then switches to the next chord of the decimated path a turn radius early instead of overshooting each corner,
as ArduPlane's own turn anticipation does (without it, 0: the autopilot's default). Measured on paper scenario 2
(no wind, 2 m decimation, the simulated vehicle): with the vehicle's default 5 m the flown track lags the plan
by 0.3-0.8 s and misses waypoints by up to 4 m; with 30 m it is within 0.1 s and 1 m. The mission's own
waypoints keep their params. The altitude is rounded to the centimetre and stored as the float32 MAVLink carries, so the vehicle holds it exactly.

Every other item is kept, in order; DO_JUMP targets (param1) are renumbered to the new sequence numbers of the
items they pointed at (a jump to a run's waypoint lands on that waypoint, not on the items inserted before it,
which belong to the approach from the run's start).

Schedule: planned arrival time of every item, seconds from the mission start. Run items take the solution's
node times. Between runs the vehicle is assumed to fly straight at the speed in effect to each positioned
navigation item; a TAKEOFF lasts its altitude above home over the climb rate (the climb-out the next run
starts after, see ``runs``); loiter-to-altitude climbs take no extra time; LOITER_TIME adds its param1 seconds
and LOITER_TURNS its turns at radius |param3| (V^2/a if 0). A LOITER_UNLIM never ends, so every later item
has no planned time (None, an empty CSV cell). Non-navigation items get the time of the preceding navigation
item (DO items run when it completes). Times follow the mission in order: DO_JUMP loops are not unrolled.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_planner.missions import Mission, MissionFileError, MissionItem, write_mission
from gcs_planner.planning.errors import PlanningError
from gcs_planner.planning.geodesy import xy_to_geodetic
from gcs_planner.planning.options import DEFAULT_TOLERANCE_M
from gcs_planner.planning.runs import DO_JUMP, MissionRoute, PlannedRun

if TYPE_CHECKING:
    from solver import Solution

DEGE7_ROUNDING_M = 0.01
"""Bound on the horizontal shift (m) from rounding a position to degE7 (half a unit is <= 5.6 mm)."""
SCHEDULE_COLUMNS = ("seq", "planned_time_s", "lat_deg", "lon_deg", "alt_m", "original_seq")


@dataclass(frozen=True)
class ScheduleRow:
    """Planned arrival of one item of the timed mission.

    ``planned_time_s``: seconds from the mission start (None when not known, after a LOITER_UNLIM).
    ``lat_deg``/``lon_deg``/``alt_m``: the item's position (None for items without one, such as DO commands);
    ``alt_m`` is in the item's frame. ``original_seq``: the item's index in the original mission, None if inserted.
    """

    seq: int
    planned_time_s: float | None
    lat_deg: float | None
    lon_deg: float | None
    alt_m: float | None
    original_seq: int | None


@dataclass
class TimedMission:
    """The timed mission, its schedule (one row per item, same order) and how it was made.

    ``new_seq``: original item index -> seq in the timed mission. ``tolerance_m``: the decimation tolerance.
    """

    mission: Mission
    schedule: list[ScheduleRow]
    new_seq: dict[int, int] = field(default_factory=dict)
    tolerance_m: float = DEFAULT_TOLERANCE_M

    @property
    def inserted_waypoints(self) -> int:
        """Number of NAV_WAYPOINT items inserted from the optimized path."""
        return sum(1 for row, item in zip(self.schedule, self.mission.items)
                   if row.original_seq is None and item.command == mavlink2.MAV_CMD_NAV_WAYPOINT)

    @property
    def inserted_speed_items(self) -> int:
        """Number of DO_CHANGE_SPEED items inserted (one per optimized run)."""
        return sum(1 for row, item in zip(self.schedule, self.mission.items)
                   if row.original_seq is None and item.command == mavlink2.MAV_CMD_DO_CHANGE_SPEED)

    def write_schedule_csv(self, path: str | Path) -> None:
        """Write the schedule as CSV with columns seq,planned_time_s,lat_deg,lon_deg,alt_m,original_seq.

        Unknown values are empty cells; times to the millisecond, positions to 1e-7 degrees, altitude to 1 mm.
        """
        with open(path, "w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(SCHEDULE_COLUMNS)
            for row in self.schedule:
                writer.writerow([
                    row.seq,
                    "" if row.planned_time_s is None else f"{row.planned_time_s:.3f}",
                    "" if row.lat_deg is None else f"{row.lat_deg:.7f}",
                    "" if row.lon_deg is None else f"{row.lon_deg:.7f}",
                    "" if row.alt_m is None else f"{row.alt_m:.3f}",
                    "" if row.original_seq is None else row.original_seq,
                ])


def schedule_path(output: str | Path) -> Path:
    """Where the schedule of a timed mission written to ``output`` goes: ``<output>.schedule.csv``."""
    output = Path(output)
    return output.with_name(output.name + ".schedule.csv")


# --------------------------------------------------------------------------------------------- decimation


def point_segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) of each point (M, 2) to the segment a-b (each (2,)); shape (M,)."""
    ab = b - a
    length2 = float(ab @ ab)
    if length2 == 0.0:
        return np.hypot(points[:, 0] - a[0], points[:, 1] - a[1])
    s = np.clip(((points - a) @ ab) / length2, 0.0, 1.0)
    closest = a + s[:, None] * ab
    return np.hypot(points[:, 0] - closest[:, 0], points[:, 1] - closest[:, 1])


def douglas_peucker(points: np.ndarray, tolerance_m: float) -> np.ndarray:
    """Indices (ascending, first and last included) of ``points`` (M, 2) kept by Douglas-Peucker.

    Every point lies within ``tolerance_m`` of the segment between the kept points bracketing it.
    """
    count = len(points)
    if count <= 2:
        return np.arange(count)
    keep = np.zeros(count, dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, count - 1)]
    while stack:
        lo, hi = stack.pop()
        if hi - lo < 2:
            continue
        distances = point_segment_distances(points[lo + 1:hi], points[lo], points[hi])
        worst = int(np.argmax(distances))
        if distances[worst] > tolerance_m:
            mid = lo + 1 + worst
            keep[mid] = True
            stack.append((lo, mid))
            stack.append((mid, hi))
    return np.flatnonzero(keep)


def polyline_distances(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (m) of each point (M, 2) to the polyline (P, 2) (nearest of its segments); shape (M,)."""
    if len(polyline) == 1:
        return np.hypot(points[:, 0] - polyline[0, 0], points[:, 1] - polyline[0, 1])
    best = np.full(len(points), np.inf)
    for a, b in zip(polyline[:-1], polyline[1:]):
        best = np.minimum(best, point_segment_distances(points, a, b))
    return best


# --------------------------------------------------------------------------------------------- items


def speed_item(speed_m_s: float) -> MissionItem:
    """DO_CHANGE_SPEED to airspeed ``speed_m_s`` (throttle unchanged), seq 0 (renumbered later)."""
    return MissionItem(seq=0, frame=mavlink2.MAV_FRAME_MISSION, command=mavlink2.MAV_CMD_DO_CHANGE_SPEED,
                       param1=0.0, param2=float(speed_m_s), param3=-1.0, param4=0.0)


def wire_altitude(alt_m: float) -> float:
    """``alt_m`` rounded to the centimetre and then to float32, MISSION_ITEM_INT's type for z.

    An inserted altitude is thus exactly what a vehicle stores and sends back, and what a file holds.
    """
    return float(np.float32(round(float(alt_m), 2)))


def inserted_waypoint(lat_deg: float, lon_deg: float, alt_m: float, frame: int,
                      acceptance_radius_m: float = 0.0) -> MissionItem:
    """A pass-through NAV_WAYPOINT (hold 0, fly through, yaw NaN) at degE7 of the position.

    ``acceptance_radius_m`` is param2 (0: the autopilot's default)."""
    return MissionItem(seq=0, frame=frame, command=mavlink2.MAV_CMD_NAV_WAYPOINT, param1=0.0,
                       param2=float(acceptance_radius_m),
                       param3=0.0, param4=math.nan, x=int(round(lat_deg * 1e7)), y=int(round(lon_deg * 1e7)),
                       z=wire_altitude(alt_m))


def _position_of(item: MissionItem) -> tuple[float | None, float | None, float | None]:
    if item.is_global and (item.x, item.y) != (0, 0):
        return item.x / 1e7, item.y / 1e7, float(item.z)
    return None, None, None


@dataclass(frozen=True)
class _Leg:
    """The items a leg inserts before its end waypoint, and when the end is reached."""

    items: list[MissionItem]
    times_s: list[float]
    end_time_s: float


def _leg_items(run: PlannedRun, solution: Solution, leg: int, mission: Mission, tolerance_m: float,
               start_time_s: float, acceptance_radius_m: float) -> _Leg:
    """Decimated inserted waypoints of ``leg`` of ``run`` (times from ``start_time_s``)."""
    first, last = run.leg_nodes(leg)
    dense = solution.states[first:last + 1, :2].copy()
    end_item = mission.items[run.waypoint_items[leg]]
    dense[0] = run.problem.start[:2] if leg == 0 else run.problem.waypoints[leg - 1]
    dense[-1] = run.problem.waypoints[leg]
    kept = douglas_peucker(dense, tolerance_m - DEGE7_ROUNDING_M)[1:-1]
    z_start = run.leg_start_alts_m[leg]
    z_end = float(end_item.z)
    steps = np.hypot(*np.diff(dense, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    fraction = arc / arc[-1] if arc[-1] > 0.0 else np.zeros_like(arc)
    if z_start is None or not math.isfinite(z_end):
        alts = np.full(len(kept), z_end)
    else:
        alts = z_start + (z_end - z_start) * fraction[kept]
    lats, lons = xy_to_geodetic(dense[kept, 0], dense[kept, 1], run.origin)
    items = [inserted_waypoint(float(la), float(lo), float(z), end_item.frame, acceptance_radius_m)
             for la, lo, z in zip(lats, lons, alts)]
    times = [start_time_s + float(solution.times[first + k]) for k in kept]
    return _Leg(items=items, times_s=times, end_time_s=start_time_s + float(solution.times[last]))


def _check_inputs(route: MissionRoute, solutions: Sequence[Solution]) -> None:
    runs = route.runs
    if len(runs) != len(solutions):
        raise ValueError(f"{len(runs)} runs but {len(solutions)} solutions")
    for run, solution in zip(runs, solutions):
        expected = (run.problem.num_steps + 1, 3)
        if solution.states.shape != expected:
            raise ValueError(f"solution for items {run.waypoint_items} has states {solution.states.shape}, "
                             f"expected {expected}")


def build_timed_mission(route: MissionRoute, solutions: Sequence[Solution]) -> TimedMission:
    """The timed mission of ``route.mission`` given the solutions of its runs (see the module docstring).

    Reads only its inputs: the route says what every item is, where the vehicle flies for it, at what speed
    and for how long; the solutions give the runs' paths and times; ``route.options`` the tolerance and
    whether inserted waypoints anticipate turns.
    """
    _check_inputs(route, solutions)
    mission, runs, options = route.mission, route.runs, route.options
    tolerance_m = options.tolerance_m
    items: list[MissionItem] = []
    times: list[float | None] = []
    originals: list[int | None] = []
    new_seq: dict[int, int] = {}
    t: float | None = 0.0
    run_start: dict[int, float | None] = {}
    xy = route.start_xy

    def emit(item: MissionItem, time_s: float | None, original: int | None) -> None:
        if original is not None:
            new_seq[original] = len(items)
        items.append(item)
        times.append(time_s)
        originals.append(original)

    for routed, item in zip(route.items, mission.items):
        index = routed.index
        if routed.run is not None:
            r, j = routed.run, routed.leg
            run, solution = runs[r], solutions[r]
            if j == 0:
                run_start[r] = t
                emit(speed_item(run.speed_m_s), t, None)
            start = run_start[r]
            radius = run.turn_radius_m if options.anticipate_turns else 0.0
            leg = _leg_items(run, solution, j, mission, tolerance_m, 0.0 if start is None else start, radius)
            for inserted, time_s in zip(leg.items, leg.times_s):
                emit(inserted, None if start is None else time_s, None)
            t = None if start is None else leg.end_time_s
            emit(item, t, index)
            xy = routed.position_xy
            continue
        if routed.navigation:
            target = routed.position_xy
            if t is not None:
                travel = math.dist(xy, target) / routed.speed_m_s if target is not None and xy is not None else 0.0
                t += max(travel, routed.climb_s)
            if target is not None:
                xy = target
            emit(item, t, index)
            if t is not None:
                t = None if routed.stay_s is None else t + routed.stay_s
            continue
        emit(item, t, index)

    renumbered = []
    for seq, item in enumerate(items):
        item = replace(item, seq=seq)
        if item.command == DO_JUMP and originals[seq] is not None:
            target = int(item.param1)
            if target not in new_seq:
                raise PlanningError(f"item {originals[seq]}: DO_JUMP target {target} is not an item", [originals[seq]])
            item = replace(item, param1=float(new_seq[target]))
        renumbered.append(item)
    timed = replace(mission, items=renumbered)
    timed.source = None
    timed.validate()
    schedule = []
    for seq, item in enumerate(renumbered):
        lat, lon, alt = _position_of(item)
        schedule.append(ScheduleRow(seq=seq, planned_time_s=times[seq], lat_deg=lat, lon_deg=lon, alt_m=alt,
                                    original_seq=originals[seq]))
    return TimedMission(mission=timed, schedule=schedule, new_seq=new_seq, tolerance_m=tolerance_m)


def write_timed_mission(timed: TimedMission, path: str | Path) -> Path:
    """Write the timed mission to ``path`` (format by extension) and its schedule beside it; returns the CSV path."""
    write_mission(timed.mission, path)
    csv_path = schedule_path(path)
    try:
        timed.write_schedule_csv(csv_path)
    except OSError as exc:
        raise MissionFileError(str(csv_path), f"cannot write: {exc.strerror or exc}") from None
    return csv_path
