"""From solved runs back to a mission the autopilot flies: the timed mission.

The timed mission is the original mission with, per optimized run:

* a DO_CHANGE_SPEED (airspeed = the planned speed) at the start of the run, after the original items that
  precede its first leg, unless the mission's own item right there already sets that airspeed (speed items
  never stack, so a timed mission planned again gets no second one);
* each leg's dense optimized path decimated into inserted NAV_WAYPOINT items, curvature-adaptively:
  Douglas-Peucker on the leg's dense nodes (each kept chord's farthest dense point, measured to the chord
  *segment*, must lie within the tolerance, else the chord is split there). Every dense point is then within
  the tolerance of the polyline, curved parts get many items and straight parts none. The tolerance applied
  is ``tolerance_m - DEGE7_ROUNDING_M`` so that the degE7 rounding of the inserted positions cannot break it.
  With a fence, every chord must also keep each zone's margin, or the clearance of the dense points it
  replaces where that is less (``keep_fence``): a chord that cuts a corner the fence holds the path around is
  split at its dense point farthest from it, so decimation keeps points where the fence needs them. Two
  neighbouring nodes are the solver's own straight step and are never split;
* the original waypoint ending each leg, at its own position;
* for PX4, after a run that ends before a loiter, land, RTL or the mission's end, a run-out waypoint at the
  run's soft terminal target (``PlannedRun.run_out``), so that the vehicle flies through the last waypoint.

Every item is emitted as the options' autopilot stores it (``Autopilot.storable_mission``): the saved file is
then exactly what the vehicle holds and a download returns. For ArduPlane that means frames read back as
GLOBAL / GLOBAL_RELATIVE_ALT, no hold time or yaw on a waypoint (0, not NaN), integer radii and altitudes on a
centimetre; for PX4, the ``_INT`` frames and yaws in [0, 360). An item the autopilot refuses is a
PlanningError naming it; so is a DO_JUMP that repeats forever on PX4 (it stores the count unsigned: -1 would
read back 0 and the loop would not run).

Inserted waypoints: the frame of the waypoint they lead to, altitude interpolated by path length between the
leg's original altitudes (held at the leg end's altitude when the start's altitude is not known in that frame),
hold 0, pass-by 0, no yaw request. Acceptance (ArduPlane only; ``acceptance``): with ``anticipate_turns`` (the
default) each inserted waypoint gets a turn radius of look-ahead, short of the next waypoint, and each of the
run's own waypoints whose param2 is 0 (the autopilot's default: up to 90 m early) a few metres; a waypoint's
own radius is kept. PX4's fixed wing ignores param2; it is 0 there.

Every other item is kept, in order; DO_JUMP targets (param1) are renumbered to the new sequence numbers of the
items they pointed at (a jump to a run's waypoint lands on that waypoint, not on the items inserted before it,
which belong to the approach from the run's start). The schedule is ``gcs_planner.planning.schedule``'s walk.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_planner.missions import Mission, MissionFileError, MissionItem, PlanInfo, first_number_in_file, write_mission
from gcs_planner.planning.acceptance import acceptance_radii_m
from gcs_planner.planning.errors import PlanningError
from gcs_planner.planning.fencing import PlannedFence
from gcs_planner.planning.geodesy import item_xy, xy_to_geodetic
from gcs_planner.planning.options import DEFAULT_TOLERANCE_M
from gcs_planner.planning.runs import DO_JUMP, MissionRoute, PlannedRun, is_navigation
from gcs_planner.planning.schedule import ItemTiming, ScheduleRow, walk_schedule, write_schedule_csv
from mavlink_mission.autopilots import ItemRefused
from mavlink_mission.fence import clearance, segment_clearance

if TYPE_CHECKING:
    from solver import Solution

DEGE7_ROUNDING_M = 0.01
"""Bound on the horizontal shift (m) from rounding a position to degE7 (half a unit is <= 5.6 mm)."""
FENCE_SLACK_M = 0.001
"""A chord may come this much (m) closer to a zone than its margin (or its dense points) before it is split."""

__all__ = ["ScheduleRow", "TimedMission", "build_timed_mission", "schedule_path", "write_timed_mission"]
@dataclass
class TimedMission:
    """The timed mission, its schedule and how it was made.

    ``schedule``: one row per item (same order), its first visit; ``visits``: every visit in flight order
    (DO_JUMP loops unrolled); ``notes``: what the schedule could not cover (a loop forever). ``new_seq``:
    original item index -> seq in the timed mission. ``tolerance_m``: the decimation tolerance;
    ``autopilot``: the autopilot it was made for; ``endless``: why the mission never ends (a LOITER_UNLIM, a
    DO_JUMP forever: it is then flown and scheduled for its first pass), None if it ends; ``wind_m_s``: the
    steady wind (east, north m/s) it was planned for: the schedule is ground time in that wind. ``run_paths``:
    per run, the polyline the timed mission tells the vehicle to fly (ENU m, from the items' degE7 positions):
    the run's start, then each of its waypoints, inserted and own, and its run-out waypoint if any.
    """

    mission: Mission
    schedule: list[ScheduleRow]
    new_seq: dict[int, int] = field(default_factory=dict)
    tolerance_m: float = DEFAULT_TOLERANCE_M
    visits: list[ScheduleRow] = field(default_factory=list)
    notes: tuple[str, ...] = ()
    autopilot: str = "ardupilot"
    endless: str | None = None
    wind_m_s: tuple[float, float] = (0.0, 0.0)
    run_paths: tuple[np.ndarray, ...] = ()
    item_budget: int | None = None
    requested_tolerance_m: float | None = None

    @property
    def wire_items(self) -> int:
        """Items the vehicle stores for this mission: its items, and ArduPilot's home at seq 0."""
        from mavlink_mission.autopilots import autopilot_named

        return len(self.mission.items) + (1 if autopilot_named(self.autopilot).home_at_seq0 else 0)

    @property
    def tolerance_loosened(self) -> bool:
        """The tolerance was loosened to fit the item budget (``requested_tolerance_m`` was asked for)."""
        return self.requested_tolerance_m is not None and self.tolerance_m > self.requested_tolerance_m

    @property
    def inserted_waypoints(self) -> int:
        """Number of NAV_WAYPOINT items inserted from the optimized path."""
        return sum(1 for row, item in zip(self.schedule, self.mission.items)
                   if row.original_seq is None and item.command == mavlink2.MAV_CMD_NAV_WAYPOINT)

    @property
    def inserted_speed_items(self) -> int:
        """Number of DO_CHANGE_SPEED items inserted (one per optimized run that the mission did not already start
        with its own)."""
        return sum(1 for row, item in zip(self.schedule, self.mission.items)
                   if row.original_seq is None and item.command == mavlink2.MAV_CMD_DO_CHANGE_SPEED)

    @property
    def planned_end_s(self) -> float | None:
        """The latest planned time of any visit (s), None if no item has one."""
        times = [row.planned_time_s for row in self.visits if row.planned_time_s is not None]
        return max(times) if times else None

    def write_schedule_csv(self, path: str | Path, first_number: int | None = None,
                           original_first_number: int = 0) -> None:
        """Write every visit as CSV (``schedule.SCHEDULE_COLUMNS``): ``seq`` numbered from ``first_number``
        (default: the timed mission's own numbering), ``original_seq`` from ``original_first_number``."""
        first = self.mission.first_number if first_number is None else first_number
        write_schedule_csv(self.visits, path, first_number=first, original_first_number=original_first_number,
                           wind_m_s=self.wind_m_s)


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


def keep_fence(dense: np.ndarray, kept: np.ndarray, fence: PlannedFence, margins_m: Sequence[float]) -> np.ndarray:
    """``kept`` (ascending indices of ``dense`` (M, 2), ends included) with indices added until every chord
    between consecutive kept points keeps, from each zone of ``fence``, its margin (``margins_m``) or the
    clearance of the dense points it replaces where that is less (within FENCE_SLACK_M). A chord that does not
    is split at its dense point farthest from it; neighbouring nodes are never split."""
    if not fence:
        return kept
    gaps = np.vstack([clearance(zone, dense) for zone in fence.zones])  # (Z, M)
    steps = np.hypot(*np.diff(dense, axis=0).T)
    keep = np.zeros(len(dense), dtype=bool)
    keep[kept] = True
    stack = list(zip(kept[:-1], kept[1:]))
    while stack:
        lo, hi = stack.pop()
        if hi - lo < 2:
            continue
        deviation = point_segment_distances(dense[lo + 1:hi], dense[lo], dense[hi])
        nearest = gaps[:, lo:hi + 1].min(axis=1)
        needed = np.minimum(np.asarray(margins_m, dtype=float), nearest) - FENCE_SLACK_M
        # every point of the chord is within the largest deviation of the dense path's steps, and every point of
        # a step within half its length of a node: clearance is 1-Lipschitz, so this bounds the chord's
        bound = nearest - float(deviation.max()) - 0.5 * float(steps[lo:hi].max())
        if all(low >= need or segment_clearance(zone, dense[lo], dense[hi]) >= need
               for zone, need, low in zip(fence.zones, needed, bound)):
            continue
        mid = lo + 1 + int(np.argmax(deviation))
        keep[mid] = True
        stack += [(lo, mid), (mid, hi)]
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
    """``alt_m`` rounded to the centimetre: what ArduPilot stores (``Location.alt`` is in cm, AP_Mission
    ``mavlink_int_to_mission_cmd``), and what a file shows as written (42.23, not float32's 42.22999954223633).

    On the wire z is float32; the read-back compares each autopilot's stored form of both sides
    (``mavlink_mission.autopilots``), in which 42.23 and its float32 are the same altitude.
    """
    return round(float(alt_m), 2)


def inserted_waypoint(lat_deg: float, lon_deg: float, alt_m: float, frame: int,
                      acceptance_radius_m: float = 0.0) -> MissionItem:
    """A pass-through NAV_WAYPOINT (hold 0, fly through, yaw NaN: no request) at degE7 of the position.

    ``acceptance_radius_m`` is param2 (0: the autopilot's default; ``acceptance`` sets it for ArduPlane)."""
    return MissionItem(seq=0, frame=frame, command=mavlink2.MAV_CMD_NAV_WAYPOINT, param1=0.0,
                       param2=float(acceptance_radius_m),
                       param3=0.0, param4=math.nan, x=int(round(lat_deg * 1e7)), y=int(round(lon_deg * 1e7)),
                       z=wire_altitude(alt_m))


@dataclass(frozen=True)
class _Leg:
    """The waypoints a leg inserts before its end waypoint: items, node times from the run start, positions."""

    items: list[MissionItem]
    times_s: list[float]
    xy: list[tuple[float, float]]
    end_time_s: float


def _leg_items(run: PlannedRun, solution: Solution, leg: int, mission: Mission, tolerance_m: float,
               fence: PlannedFence = PlannedFence()) -> _Leg:
    """Decimated inserted waypoints of ``leg`` of ``run`` (times from the run's start), chords keeping ``fence``."""
    first, last = run.leg_nodes(leg)
    dense = solution.states[first:last + 1, :2].copy()
    end_item = mission.items[run.waypoint_items[leg]]
    dense[0] = run.problem.start[:2] if leg == 0 else run.problem.waypoints[leg - 1]
    dense[-1] = run.problem.waypoints[leg]
    kept = douglas_peucker(dense, tolerance_m - DEGE7_ROUNDING_M)
    kept = keep_fence(dense, kept, fence, [zone.margin_m for zone in run.problem.zones])[1:-1]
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
    items = [inserted_waypoint(float(la), float(lo), float(z), end_item.frame)
             for la, lo, z in zip(lats, lons, alts)]
    times = [float(solution.times[first + k]) for k in kept]
    xy = [(float(dense[k, 0]), float(dense[k, 1])) for k in kept]
    return _Leg(items=items, times_s=times, xy=xy, end_time_s=float(solution.times[last]))


def _run_out_item(run: PlannedRun, last: MissionItem) -> MissionItem:
    """The run-out waypoint after ``run``'s last waypoint ``last``: at the soft terminal target, its altitude."""
    (lat,), (lon,) = xy_to_geodetic(np.array([run.problem.target[0]]), np.array([run.problem.target[1]]), run.origin)
    return inserted_waypoint(float(lat), float(lon), float(last.z), last.frame)


def _speed_item_to_reuse(items: list[MissionItem], timings: list[ItemTiming], route: MissionRoute,
                         run: PlannedRun) -> int | None:
    """The seq of the mission's own DO_CHANGE_SPEED that already sets ``run``'s airspeed just before it (nothing
    but DO items since), to stand for the run's speed item; None if there is none."""
    autopilot = route.options.autopilot_model
    for seq in range(len(items) - 1, -1, -1):
        item = items[seq]
        if item.command == mavlink2.MAV_CMD_DO_CHANGE_SPEED and timings[seq].run is None:
            request = autopilot.speed_request(item)
            same = request is not None and request.airspeed_m_s is not None and \
                abs(request.airspeed_m_s - run.speed_m_s) < 1e-3
            return seq if same else None
        if is_navigation(item) or item.command == DO_JUMP:
            return None
    return None


def _check_inputs(route: MissionRoute, solutions: Sequence[Solution]) -> None:
    runs = route.runs
    if len(runs) != len(solutions):
        raise ValueError(f"{len(runs)} runs but {len(solutions)} solutions")
    for run, solution in zip(runs, solutions):
        expected = (run.problem.num_steps + 1, 3)
        if solution.states.shape != expected:
            raise ValueError(f"solution for items {run.waypoint_items} has states {solution.states.shape}, "
                             f"expected {expected}")


def _next_position_after(route: MissionRoute, index: int) -> tuple[float, float] | None:
    """Where the vehicle flies after original item ``index``: the next item's position, if it has one."""
    for routed in route.items[index + 1:]:
        if routed.navigation:
            return routed.position_xy
    return None


def _set_acceptance(items: list[MissionItem], timings: list[ItemTiming], run: PlannedRun, route: MissionRoute,
                    waypoint_seqs: list[int]) -> None:
    """Give the run's waypoints (inserted, and its own whose param2 is 0) their acceptance radius, in place."""
    points = np.array([run.problem.start[:2]] + [timings[seq].xy for seq in waypoint_seqs], dtype=float)
    own = np.array([timings[seq].original is not None for seq in waypoint_seqs])
    turn_radius = run.turn_radius_m
    if any(run.problem.wind_m_s):  # the ground track turns at g^2 / a: wider downwind, tighter upwind
        times = np.array([0.0] + [timings[seq].run_time_s for seq in waypoint_seqs])
        ground = _ground_speeds(points, times)
        turn_radius = ground[1:] ** 2 / run.problem.accel_limit_m_s2
    radii = acceptance_radii_m(points, own, turn_radius, _next_position_after(route, run.target_item))
    for seq, radius in zip(waypoint_seqs, radii):
        item = items[seq]
        inserted = timings[seq].original is None
        own = route.stored[timings[seq].original] if not inserted else None
        if inserted or (own is not None and own.param2 == 0.0):
            items[seq] = replace(item, param2=float(radius))


def _ground_speeds(points: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """Planned ground speed (m/s) at each of ``points`` (P, 2) flown at ``times_s`` (P,): the chord between its
    neighbours over their time difference (one-sided at the ends)."""
    before = np.concatenate([[0], np.arange(len(points) - 1)])
    after = np.concatenate([np.arange(1, len(points)), [len(points) - 1]])
    span = np.hypot(*(points[after] - points[before]).T)
    return span / np.maximum(times_s[after] - times_s[before], 1e-9)


def _refused(exc: ItemRefused, originals: Sequence[int | None], route: MissionRoute, timed_first: int) -> PlanningError:
    seq = exc.seq if exc.seq is not None else 0
    autopilot = route.options.autopilot_model
    original = originals[seq] if seq < len(originals) else None
    what = (f"item {route.mission.number(original)}" if original is not None
            else f"inserted item {seq + timed_first} of the timed mission")
    return PlanningError(f"{what}: {autopilot.label} would refuse it ({exc})",
                         [original] if original is not None else [])


def build_timed_mission(route: MissionRoute, solutions: Sequence[Solution],
                        tolerance_m: float | None = None) -> TimedMission:
    """The timed mission of ``route.mission`` given the solutions of its runs (see the module docstring).

    Reads only its inputs: the route says what every item is (as the autopilot stores it), where the vehicle
    flies for it, at what speed and how; the solutions give the runs' paths and times; ``route.options`` the
    tolerance (unless ``tolerance_m`` is given: ``fit_item_budget``), the autopilot and whether waypoints
    anticipate turns.
    """
    _check_inputs(route, solutions)
    mission, runs, options = route.mission, route.runs, route.options
    autopilot = options.autopilot_model
    tolerance_m = options.tolerance_m if tolerance_m is None else float(tolerance_m)
    items: list[MissionItem] = []
    timings: list[ItemTiming] = []
    new_seq: dict[int, int] = {}
    run_waypoints: dict[int, list[int]] = {}

    def emit(item: MissionItem, timing: ItemTiming) -> None:
        if timing.original is not None:
            new_seq[timing.original] = len(items)
        items.append(item)
        timings.append(timing)

    for routed, item in zip(route.items, route.stored):
        index = routed.index
        if routed.run is None:
            if item.command == DO_JUMP and autopilot.name == "px4" and mission.items[index].param2 < 0:
                raise PlanningError(f"item {mission.number(index)}: DO_JUMP repeats forever (-1), which PX4 "
                                    "cannot hold (it stores the count unsigned: it would read back 0 and never "
                                    "jump); give a repeat count", [index])
            emit(item, ItemTiming(original=index))
            continue
        r, j = routed.run, routed.leg
        run, solution = runs[r], solutions[r]
        if j == 0:
            reused = _speed_item_to_reuse(items, timings, route, run)
            if reused is None:
                emit(speed_item(run.speed_m_s), ItemTiming(original=None, run=r, run_time_s=0.0))
            else:  # the mission already sets this airspeed right before the run: never stack a second one
                timings[reused] = replace(timings[reused], run=r, run_time_s=0.0)
        leg = _leg_items(run, solution, j, mission, tolerance_m, route.fence)
        for inserted, time_s, xy in zip(leg.items, leg.times_s, leg.xy):
            run_waypoints.setdefault(r, []).append(len(items))
            emit(inserted, ItemTiming(original=None, run=r, run_time_s=time_s, xy=xy))
        last = j == run.num_legs - 1
        run_waypoints.setdefault(r, []).append(len(items))
        emit(item, ItemTiming(original=index, run=r, run_time_s=leg.end_time_s, xy=tuple(routed.position_xy),
                              leave_course_rad=run.final_course_rad if last else None))
        if last and run.run_out:
            run_waypoints.setdefault(-1 - r, []).append(len(items))  # the run-out: flown, but no acceptance radius
            emit(_run_out_item(run, mission.items[index]),
                 ItemTiming(original=None, run=r, run_time_s=float(solution.times[-1]),
                            xy=(float(run.problem.target[0]), float(run.problem.target[1])),
                            leave_course_rad=run.final_course_rad))

    if options.anticipate_turns and autopilot.uses_item_acceptance:
        for r, seqs in run_waypoints.items():
            if r >= 0:
                _set_acceptance(items, timings, runs[r], route, seqs)

    originals = [timing.original for timing in timings]
    renumbered = []
    for seq, item in enumerate(items):
        item = replace(item, seq=seq)
        if item.command == DO_JUMP and originals[seq] is not None:
            target = int(item.param1)
            if target not in new_seq:
                raise PlanningError(f"item {mission.number(originals[seq])}: DO_JUMP target "
                                    f"{mission.number(target)} is not an item", [originals[seq]])
            item = replace(item, param1=float(new_seq[target]))
        renumbered.append(item)
    try:
        stored = autopilot.storable_mission(renumbered)
    except ItemRefused as exc:
        raise _refused(exc, originals, route, mission.first_number) from None
    info = mission.plan_info or PlanInfo(ground_station="wayfinder", vehicle_type=mavlink2.MAV_TYPE_FIXED_WING)
    wind = (float(options.wind_m_s[0]), float(options.wind_m_s[1]))
    timed = replace(mission, items=stored, plan_info=replace(
        info, planned_wind_m_s=wind,
        firmware_type=autopilot.mav_autopilot if info.firmware_type is None else info.firmware_type))
    timed.source = None
    timed.validate()
    schedule = walk_schedule(stored, timings, route)
    paths = tuple(_run_path(run, [stored[seq] for seq in run_waypoints.get(r, []) + run_waypoints.get(-1 - r, [])])
                  for r, run in enumerate(runs))
    return TimedMission(mission=timed, schedule=schedule.rows, new_seq=new_seq, tolerance_m=tolerance_m,
                        visits=schedule.visits, notes=route.notes + schedule.notes, autopilot=autopilot.name,
                        endless=schedule.endless, wind_m_s=wind, run_paths=paths)


def _run_path(run: PlannedRun, items: Sequence[MissionItem]) -> np.ndarray:
    """The polyline (P, 2) the timed mission flies for ``run``: its start, then ``items``' degE7 positions (m)."""
    points = [tuple(run.problem.start[:2])] + [item_xy(item, run.origin) for item in items]
    return np.asarray(points, dtype=float)


def write_timed_mission(timed: TimedMission, path: str | Path, original_first_number: int | None = None) -> Path:
    """Write the timed mission to ``path`` (format by extension) and its schedule beside it; returns the CSV path.

    The schedule numbers ``seq`` as the written file does and ``original_seq`` as the original file did
    (``original_first_number``, default the timed mission's own ``first_number``, which it inherits).
    """
    write_mission(timed.mission, path)
    csv_path = schedule_path(path)
    original = timed.mission.first_number if original_first_number is None else original_first_number
    try:
        timed.write_schedule_csv(csv_path, first_number=first_number_in_file(timed.mission, path),
                                 original_first_number=original)
    except OSError as exc:
        raise MissionFileError(str(csv_path), f"cannot write: {exc.strerror or exc}") from None
    return csv_path
