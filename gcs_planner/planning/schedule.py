"""The schedule of a timed mission: when the vehicle is planned to reach each item, visit by visit.

The timed mission is walked as the autopilot flies it, from the mission start (t = 0):

* a run's items (its speed item, the inserted waypoints, its waypoints) take the solution's node times from
  the run's start (a speed change is taken as immediate: modelling the vehicle's 3 m/s^2 change made the
  schedule worse on the missions measured, the slower-turning faster vehicle losing on the turns what it
  gains on the straights); a run entered at one of its waypoints by a DO_JUMP is flown to from where the vehicle is
  (a turn at the minimum radius, then straight) and on from there by the node times;
* every other navigation item is flown as the route's motion for it (``gcs_planner.planning.passages``) from
  where the vehicle is then: its row is when it is reached, and the next item starts when the vehicle
  leaves it; a loiter without end, a land or a final RTL leaves nothing later a time;
* a DO_CHANGE_SPEED changes the speed flown from then on, as the autopilot reads it;
* a DO_JUMP is followed as ArduPilot's ``AP_Mission`` and PX4's ``Mission`` follow it: it jumps its repeat
  count of times (a counter per DO_JUMP item, never reset during the mission), so a finite loop is unrolled
  into one visit per pass. A jump that repeats forever (-1) is scheduled for its first pass only: what follows
  it is never reached and has no time, and the schedule's ``notes`` say so;
* any other item takes the time of the navigation step before it (DO items run when it completes).

``rows`` has one row per item (its first visit; no time if it is never reached), ``visits`` one per visit in
flight order. Units: seconds, degrees and metres in the item's frame.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_planner.planning.errors import PlanningError
from gcs_planner.planning.passages import fly_passage, turn_then_straight
from gcs_planner.planning.runs import MissionRoute, flyable_speed, ground_speed_or_refuse, speed_change
from mavlink_mission.item import MissionItem
from mavlink_mission.wind import Wind

SCHEDULE_COLUMNS = ("seq", "visit", "planned_time_s", "lat_deg", "lon_deg", "alt_m", "original_seq")
MAX_VISITS = 1_000_000
"""Largest number of item visits a schedule unrolls (DO_JUMP loops); more is a PlanningError."""


@dataclass(frozen=True)
class ScheduleRow:
    """Planned arrival of one visit of one item of the timed mission.

    ``seq``: the item's index in the timed mission (0-based; files and the CSV number it as the user's tool
    does). ``visit``: 1 for the first pass, 2 for the second (a DO_JUMP loop), ... ``planned_time_s``: seconds
    from the mission start, None when not known. ``lat_deg``/``lon_deg``/``alt_m``: the item's position (None
    for items without one); ``alt_m`` is in the item's frame. ``original_seq``: the item's index in the original
    mission, None if inserted.
    """

    seq: int
    planned_time_s: float | None
    lat_deg: float | None
    lon_deg: float | None
    alt_m: float | None
    original_seq: int | None
    visit: int = 1


@dataclass(slots=True)
class ItemTiming:
    """What the walk needs of one timed-mission item beside the item itself.

    ``original``: its index in the original mission (None if inserted). For a run's items: ``run`` its index,
    ``run_time_s`` its node time from the run's start (0 for the run's speed item), ``xy`` its ENU position (m)
    and ``leave_course_rad`` the course it is left on, when fixed (the run's last waypoint: the final course).
    One is made for every item of every timed mission: a slotted dataclass, not a frozen one, is made in a third
    of the time (0.2 us against 0.9).
    """

    original: int | None
    run: int | None = None
    run_time_s: float | None = None
    xy: tuple[float, float] | None = None
    leave_course_rad: float | None = None


@dataclass(frozen=True)
class Schedule:
    """``rows``: one per item (first visit); ``visits``: every visit in flight order; ``notes``: what to tell;
    ``endless``: why the mission never ends (a loiter without end, a DO_JUMP forever), None if it does."""

    rows: list[ScheduleRow]
    visits: list[ScheduleRow]
    notes: tuple[str, ...] = ()
    endless: str | None = None


def _position_of(item: MissionItem) -> tuple[float | None, float | None, float | None]:
    if item.is_global and (item.x, item.y) != (0, 0):
        return item.x / 1e7, item.y / 1e7, float(item.z)
    return None, None, None


def _course(a: tuple[float, float] | None, b: tuple[float, float]) -> float | None:
    if a is None or math.dist(a, b) < 1e-9:
        return None
    return math.atan2(b[1] - a[1], b[0] - a[0])


def _stretch_end(items: Sequence[MissionItem], timings: Sequence[ItemTiming], start: int, room: int) -> int:
    """One past the last of the items from ``start`` (a run's item, not a speed item) that are flown one after
    the other by their run's node times: the same run's items up to its next speed item or an item of no run;
    at most ``room`` of them (at least one)."""
    run, end, last = timings[start].run, start + 1, min(len(items), start + max(room, 1))
    while end < last and timings[end].run == run and items[end].command != mavlink2.MAV_CMD_DO_CHANGE_SPEED:
        end += 1
    return end


def _course_leaving(timings: Sequence[ItemTiming], start: int, end: int, xy_before: tuple[float, float] | None,
                    course: float | None) -> float | None:
    """The course a run's items ``start``..``end - 1``, flown one after the other from ``xy_before``, are left on:
    the last fixed leave course or chord of non-zero length into an item, whichever is later; ``course`` if
    none (the same as setting it item by item, read from the last item back)."""
    for seq in range(end - 1, start - 1, -1):
        timing = timings[seq]
        if timing.leave_course_rad is not None:
            return timing.leave_course_rad
        chord = _course(timings[seq - 1].xy if seq > start else xy_before, timing.xy)
        if chord is not None:
            return chord
    return course


def walk_schedule(items: Sequence[MissionItem], timings: Sequence[ItemTiming], route: MissionRoute) -> Schedule:
    """Walk the timed mission ``items`` (as the autopilot stores them) and time every visit (module docstring).

    The notes name items as the original file numbers them.
    """
    def number(seq: int) -> str:
        original = timings[seq].original
        if original is None:
            return f"{seq} of the timed mission"
        return str(route.mission.number(original))

    options = route.options
    autopilot = options.autopilot_model
    speed = route.cruise_m_s
    t: float | None = 0.0
    xy, course = route.start_xy, route.launch_course_rad
    run_base: float | None = None
    current_run: int | None = None
    jumps: dict[int, int] = {}
    visits_of = [0] * len(items)
    visits: list[ScheduleRow] = []
    notes: list[str] = []
    endless: str | None = None
    pc = 0

    def record(seq: int, time_s: float | None) -> None:
        visits_of[seq] += 1
        lat, lon, alt = _position_of(items[seq])
        visits.append(ScheduleRow(seq, time_s, lat, lon, alt, timings[seq].original, visits_of[seq]))

    while pc < len(items):
        if len(visits) >= MAX_VISITS:
            raise PlanningError(f"the mission's DO_JUMP loops make more than {MAX_VISITS} item visits; "
                                "nothing can fly that long")
        item, timing = items[pc], timings[pc]
        if t is None:  # never reached: what follows is not flown either; jumps are not followed
            if visits_of[pc] == 0:
                record(pc, None)
            pc += 1
            continue
        if item.command == mavlink2.MAV_CMD_DO_CHANGE_SPEED:
            change = speed_change(item, route.cruise_m_s, autopilot, speed)
            if change is not None:
                speed, _ = flyable_speed(change, "", options.airspeed_range_m_s)
        if timing.run is not None:
            if item.command == mavlink2.MAV_CMD_DO_CHANGE_SPEED:
                run_base, current_run = t, timing.run
                record(pc, t)
                pc += 1
                continue
            if current_run != timing.run or run_base is None:  # entered by a jump: flown to from here
                approach = turn_then_straight(xy, course, timing.xy, speed**2 / options.accel_limit_m_s2) \
                    if xy is not None else None
                if approach is not None:
                    ground = ground_speed_or_refuse(approach.course_rad, speed, options.wind_m_s, "the jump back") \
                        if approach.course_rad is not None else speed
                    t = t + approach.turn_m / speed + approach.straight_m / ground
                run_base, current_run = t - timing.run_time_s, timing.run
            else:
                t = run_base + timing.run_time_s
            record(pc, t)
            end = _stretch_end(items, timings, pc, MAX_VISITS - len(visits))
            for seq in range(pc + 1, end):  # the same run's items after it, by the node times
                t = run_base + timings[seq].run_time_s
                record(seq, t)
            course = _course_leaving(timings, pc, end, xy, course)
            xy, pc = timings[end - 1].xy, end
            continue
        if item.command == mavlink2.MAV_CMD_DO_JUMP:
            record(pc, t)
            target, repeat = int(item.param1), int(item.param2)
            if repeat < 0:
                notes.append(f"DO_JUMP item {number(pc)} repeats forever: the schedule covers the first pass of "
                             f"its loop (from item {number(target)}); nothing after it is ever reached")
                endless = endless or f"DO_JUMP item {number(pc)} repeats forever"
                t = None
                pc += 1
                continue
            if jumps.get(pc, 0) < repeat:
                jumps[pc] = jumps.get(pc, 0) + 1
                pc, current_run = target, None
                continue
            pc += 1
            continue
        routed = route.items[timing.original] if timing.original is not None else None
        if routed is not None and routed.navigation:
            current_run = None
            passage = None
            if routed.motion is not None:
                passage = fly_passage(routed.motion, xy, course, speed, speed**2 / options.accel_limit_m_s2,
                                      options.wind_m_s)
            if passage is None:
                record(pc, t)
            else:
                record(pc, t + passage.reach_s)
                if passage.leave_s is None and item.command == mavlink2.MAV_CMD_NAV_LOITER_UNLIM:
                    endless = endless or f"LOITER_UNLIM item {number(pc)} never ends"
                t = None if passage.leave_s is None else t + passage.leave_s
                if passage.leave_xy is not None:
                    xy, course = passage.leave_xy, passage.leave_course_rad
            pc += 1
            continue
        record(pc, t)
        pc += 1
    first: dict[int, ScheduleRow] = {}
    for row in visits:
        first.setdefault(row.seq, row)
    rows = []
    for seq, item in enumerate(items):
        if seq in first:
            rows.append(first[seq])
        else:
            lat, lon, alt = _position_of(item)
            rows.append(ScheduleRow(seq=seq, planned_time_s=None, lat_deg=lat, lon_deg=lon, alt_m=alt,
                                    original_seq=timings[seq].original, visit=0))
    return Schedule(rows=rows, visits=visits, notes=tuple(notes), endless=endless)


def wind_comment(wind_m_s: tuple[float, float]) -> str:
    """The schedule CSV's first line: the wind its ground times assume."""
    wind = Wind.from_east_north(float(wind_m_s[0]), float(wind_m_s[1]))
    if wind.speed_m_s == 0.0:
        return "# wayfinder schedule, ground time; planned for still air"
    return (f"# wayfinder schedule, ground time; planned for {wind.describe()} (east {wind_m_s[0]:.2f}, north "
            f"{wind_m_s[1]:.2f} m/s)")


def write_schedule_csv(visits: Sequence[ScheduleRow], path: str | Path, *, first_number: int = 0,
                       original_first_number: int = 0, wind_m_s: tuple[float, float] = (0.0, 0.0)) -> None:
    """Write ``visits`` as CSV with columns ``SCHEDULE_COLUMNS``, one row per visit in flight order, after one
    ``#`` comment line that says the wind the times assume (``wind_comment``).

    ``seq`` is numbered as the written timed mission numbers its items (``first_number`` for the first, 1 in a
    .plan or a WPL file with a home row) and ``original_seq`` as the original file numbers them. Unknown values
    are empty cells; times to the millisecond, positions to 1e-7 degrees, altitude to 1 mm.
    """
    with open(path, "w", newline="", encoding="utf-8") as handle:
        handle.write(wind_comment(wind_m_s) + "\n")
        writer = csv.writer(handle)
        writer.writerow(SCHEDULE_COLUMNS)
        for row in visits:
            writer.writerow([
                row.seq + first_number,
                row.visit,
                "" if row.planned_time_s is None else f"{row.planned_time_s:.3f}",
                "" if row.lat_deg is None else f"{row.lat_deg:.7f}",
                "" if row.lon_deg is None else f"{row.lon_deg:.7f}",
                "" if row.alt_m is None else f"{row.alt_m:.3f}",
                "" if row.original_seq is None else row.original_seq + original_first_number,
            ])
