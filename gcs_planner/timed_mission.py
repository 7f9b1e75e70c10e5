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
starts after, see ``problem_from_mission``); loiter-to-altitude climbs take no extra time; LOITER_TIME adds its param1 seconds
and LOITER_TURNS its turns at radius |param3| (V^2/a if 0). A LOITER_UNLIM never ends, so every later item
has no planned time (None, an empty CSV cell). Non-navigation items get the time of the preceding navigation
item (DO items run when it completes). Times follow the mission in order: DO_JUMP loops are not unrolled.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_planner.geodesy import EnuOrigin
from gcs_planner.mission import Mission, MissionItem
from gcs_planner.mission_files import write_mission
from gcs_planner.problem_from_mission import (
    DEFAULT_ACCEL_LIMIT_M_S2,
    DEFAULT_AIRSPEED_RANGE_M_S,
    DEFAULT_CLIMB_RATE_M_S,
    DO_JUMP,
    RETURN_TO_LAUNCH,
    TAKEOFF,
    PlannedRun,
    PlanningError,
    altitude_in_frame,
    has_position,
    takeoff_climb_s,
    is_navigation,
    item_xy,
    origin_of,
    speeds_in_effect,
    xy_to_geodetic,
)
from solver import Solution

DEFAULT_TOLERANCE_M = 2.0
"""Default largest distance (m) of the dense optimized path from the timed mission's polyline."""
DEGE7_ROUNDING_M = 0.01
"""Bound on the horizontal shift (m) from rounding a position to degE7 (half a unit is <= 5.6 mm)."""
MIN_TOLERANCE_M = 0.05
"""Smallest decimation tolerance accepted (m)."""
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


def turn_radius_m(run: PlannedRun) -> float:
    """The vehicle's minimum turn radius V^2 / a_max on ``run`` (m)."""
    return run.speed_m_s**2 / run.problem.accel_limit_m_s2


def _position_of(item: MissionItem) -> tuple[float | None, float | None, float | None]:
    if item.is_global and (item.x, item.y) != (0, 0):
        return item.x / 1e7, item.y / 1e7, float(item.z)
    return None, None, None


def loiter_duration_s(item: MissionItem, speed_m_s: float, accel_limit_m_s2: float) -> float | None:
    """Time (s) spent at a navigation item after arriving: loiter time or turns; None if it never ends."""
    if item.command == mavlink2.MAV_CMD_NAV_LOITER_UNLIM:
        return None
    if item.command == mavlink2.MAV_CMD_NAV_LOITER_TIME and math.isfinite(item.param1):
        return max(float(item.param1), 0.0)
    if item.command == mavlink2.MAV_CMD_NAV_LOITER_TURNS and math.isfinite(item.param1):
        radius = abs(item.param3) if math.isfinite(item.param3) and item.param3 != 0.0 else (
            speed_m_s**2 / accel_limit_m_s2)
        return abs(float(item.param1)) * 2.0 * math.pi * radius / speed_m_s
    return 0.0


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
    if leg == 0:
        z_start = run.start_alt_m
    else:
        previous = mission.items[run.waypoint_items[leg - 1]]
        z_start = altitude_in_frame((float(previous.z), previous.frame), end_item.frame, mission.home)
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


def _origin_or_none(mission: Mission) -> EnuOrigin | None:
    """The mission's ENU origin, or None when it has no position at all (then nothing is timed by distance)."""
    try:
        return origin_of(mission)
    except PlanningError:
        return None


def _check_inputs(runs: Sequence[PlannedRun], solutions: Sequence[Solution], tolerance_m: float) -> None:
    if len(runs) != len(solutions):
        raise ValueError(f"{len(runs)} runs but {len(solutions)} solutions")
    if not (math.isfinite(tolerance_m) and tolerance_m >= MIN_TOLERANCE_M):
        raise PlanningError(f"decimation tolerance must be at least {MIN_TOLERANCE_M} m, got {tolerance_m!r} m")
    for run, solution in zip(runs, solutions):
        expected = (run.problem.num_steps + 1, 3)
        if solution.states.shape != expected:
            raise ValueError(f"solution for items {run.waypoint_items} has states {solution.states.shape}, "
                             f"expected {expected}")


def build_timed_mission(
    mission: Mission,
    runs: Sequence[PlannedRun],
    solutions: Sequence[Solution],
    *,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
    cruise_speed_m_s: float | None = None,
    accel_limit_m_s2: float = DEFAULT_ACCEL_LIMIT_M_S2,
    anticipate_turns: bool = True,
    climb_rate_m_s: float = DEFAULT_CLIMB_RATE_M_S,
    airspeed_range_m_s: tuple[float, float] = DEFAULT_AIRSPEED_RANGE_M_S,
) -> TimedMission:
    """The timed mission of ``mission`` given its planned ``runs`` and their ``solutions`` (see module docstring).

    ``cruise_speed_m_s``/``accel_limit_m_s2``: what the runs were planned with (``problems_from_mission``'s
    ``speed_m_s``), used to time the flight between runs. ``anticipate_turns``: inserted waypoints get the
    run's turn radius as acceptance radius (module docstring). ``climb_rate_m_s``: a takeoff lasts its
    altitude above home over this rate (at least the flight to its position, when it has one).
    ``airspeed_range_m_s``: the vehicle's airspeeds, as the runs were planned with.
    """
    _check_inputs(runs, solutions, tolerance_m)
    leg_of: dict[int, tuple[int, int]] = {}
    for r, run in enumerate(runs):
        for j, index in enumerate(run.waypoint_items):
            leg_of[index] = (r, j)
    speeds = speeds_in_effect(mission, cruise_speed_m_s, airspeed_range_m_s)
    origin = runs[0].origin if runs else _origin_or_none(mission)
    items: list[MissionItem] = []
    times: list[float | None] = []
    originals: list[int | None] = []
    new_seq: dict[int, int] = {}
    t: float | None = 0.0
    run_start: dict[int, float | None] = {}
    home = mission.home
    home_xy = (item_xy(home, origin) if origin is not None and home is not None and home.is_global
               and (home.x, home.y) != (0, 0) else None)
    xy = home_xy
    if runs and runs[0].start_item is None:
        xy = tuple(runs[0].problem.start[:2])

    def emit(item: MissionItem, time_s: float | None, original: int | None) -> None:
        if original is not None:
            new_seq[original] = len(items)
        items.append(item)
        times.append(time_s)
        originals.append(original)

    for index, item in enumerate(mission.items):
        if index in leg_of:
            r, j = leg_of[index]
            run, solution = runs[r], solutions[r]
            if j == 0:
                run_start[r] = t
                emit(speed_item(run.speed_m_s), t, None)
            start = run_start[r]
            radius = turn_radius_m(run) if anticipate_turns else 0.0
            leg = _leg_items(run, solution, j, mission, tolerance_m, 0.0 if start is None else start, radius)
            for inserted, time_s in zip(leg.items, leg.times_s):
                emit(inserted, None if start is None else time_s, None)
            t = None if start is None else leg.end_time_s
            emit(item, t, index)
            xy = tuple(run.problem.waypoints[j])
            continue
        if is_navigation(item):
            target = None
            if has_position(item) and origin is not None:
                target = item_xy(item, origin)
            elif item.command == RETURN_TO_LAUNCH:
                target = home_xy
            if t is not None:
                travel = math.dist(xy, target) / speeds[index] if target is not None and xy is not None else 0.0
                if item.command == TAKEOFF:
                    travel = max(travel, takeoff_climb_s(item, mission.home, climb_rate_m_s))
                t += travel
            if target is not None:
                xy = target
            emit(item, t, index)
            if t is not None:
                stay = loiter_duration_s(item, speeds[index], accel_limit_m_s2)
                t = None if stay is None else t + stay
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
    timed.write_schedule_csv(csv_path)
    return csv_path
