"""Solution -> timed mission: decimation tolerance, exact originals, DO_JUMP remap, speed items, schedule, files."""
import csv
import dataclasses
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as m2

from gcs_planner.missions.errors import MissionFileError
from gcs_planner.missions import read_mission
from gcs_planner.planning import plan_mission
from gcs_planner.planning import PlanningError
from gcs_planner.planning.geodesy import geodetic_to_xy
from gcs_planner.planning.timed_mission import (
    build_timed_mission,
    douglas_peucker,
    polyline_distances,
    SCHEDULE_COLUMNS,
    schedule_path,
    write_timed_mission,
)
from locations import ALL_FILES, file_id, over_shape, OWN_FILES, own_or_real
from gcs_planner.planning import PlanningOptions

NAV_POSITIONED = {m2.MAV_CMD_NAV_WAYPOINT, m2.MAV_CMD_NAV_SPLINE_WAYPOINT, m2.MAV_CMD_NAV_TAKEOFF,
                  m2.MAV_CMD_NAV_LAND, m2.MAV_CMD_NAV_LOITER_UNLIM, m2.MAV_CMD_NAV_LOITER_TURNS,
                  m2.MAV_CMD_NAV_LOITER_TIME, m2.MAV_CMD_NAV_LOITER_TO_ALT, m2.MAV_CMD_NAV_VTOL_TAKEOFF,
                  m2.MAV_CMD_NAV_VTOL_LAND, m2.MAV_CMD_NAV_PAYLOAD_PLACE}
"""Navigation commands whose position the vehicle flies to (MAVLink common.xml: x/y is latitude/longitude)."""


@pytest.fixture(scope="module")
def plans():
    """Every mission, ours and the real ones when present, planned at the default tolerance (all of them plan)."""
    return {file_id(path): plan_mission(read_mission(path)) for path in ALL_FILES}


def run_polyline(plan, r):
    """ENU polyline the timed mission flies for run r: its start, then every NAV_WAYPOINT up to its target."""
    run = plan.runs[r]
    timed = plan.timed
    last = timed.new_seq[run.target_item]
    first = timed.new_seq[run.start_item] + 1 if run.start_item is not None else 0
    points = [tuple(run.problem.start[:2])]
    for item in timed.mission.items[first:last + 1]:
        if item.command == m2.MAV_CMD_NAV_WAYPOINT:
            points.append(geodetic_to_xy(item.x / 1e7, item.y / 1e7, run.origin))
    return np.array(points)


@pytest.mark.parametrize("tolerance", [2.0, 0.5])
@pytest.mark.parametrize("path", ALL_FILES, ids=file_id)
def test_every_dense_point_is_within_tolerance_of_the_timed_polyline(path, tolerance):
    plan = plan_mission(read_mission(path), PlanningOptions(tolerance_m=tolerance))
    assert plan.runs  # every example and real mission has at least one run to decimate
    for r, (run, solution) in enumerate(zip(plan.runs, plan.solutions)):
        dense = solution.states[:run.last_waypoint_node + 1, :2]
        polyline = run_polyline(plan, r)
        assert len(polyline) >= len(run.waypoint_items) + 1  # the start, then at least every waypoint
        distances = polyline_distances(dense, polyline)
        assert distances.max() <= tolerance, (path.name, r, distances.max())


def test_decimation_is_curvature_adaptive():
    # 200 m straight, then a quarter circle of radius 100 m, sampled uniformly
    straight = np.column_stack([np.linspace(0, 200, 201), np.zeros(201)])
    angles = np.linspace(0, math.pi / 2, 158)[1:]
    arc = np.column_stack([200 + 100 * np.sin(angles), 100 - 100 * np.cos(angles)])
    path = np.vstack([straight, arc])
    kept = douglas_peucker(path, 1.0)
    interior = kept[1:-1]
    assert np.all(interior >= 199)  # nothing kept inside the straight part but its end
    assert len(interior) >= 4  # the arc needs several chords at 1 m (sagitta of 90 deg at r 100 is 29 m)
    assert polyline_distances(path, path[kept]).max() <= 1.0
    assert len(douglas_peucker(path, 0.1)) > len(kept)


@over_shape("circuit")
def test_fewer_items_at_a_looser_tolerance(path):
    mission = read_mission(path)
    tight = plan_mission(mission, PlanningOptions(tolerance_m=0.5)).timed
    loose = plan_mission(mission, PlanningOptions(tolerance_m=5.0)).timed
    assert tight.inserted_waypoints > loose.inserted_waypoints > 0


def test_original_items_kept_exactly_in_order(plans):
    for name, plan in plans.items():
        timed = plan.timed
        originals = plan.mission.items
        assert sorted(timed.new_seq) == list(range(len(originals)))
        assert list(timed.new_seq.values()) == sorted(timed.new_seq.values())  # order kept
        for index, item in enumerate(originals):
            new = timed.mission.items[timed.new_seq[index]]
            if item.command == m2.MAV_CMD_DO_JUMP:
                assert new.param1 == timed.new_seq[int(item.param1)]
                new = replace(new, param1=item.param1)
            assert new == replace(item, seq=timed.new_seq[index]), (name, index)
            if item.is_global:
                assert (new.x, new.y) == (item.x, item.y)  # degE7 identical
        assert timed.mission.home == plan.mission.home
        assert timed.mission.fence == plan.mission.fence and timed.mission.rally == plan.mission.rally


@over_shape("do_jump")
def test_do_jump_target_remapped(path):
    plan = plan_mission(read_mission(path))
    timed = plan.timed
    jump_old = next(i for i, it in enumerate(plan.mission.items) if it.command == m2.MAV_CMD_DO_JUMP)
    assert plan.mission.items[jump_old].param1 == 1
    jump = timed.mission.items[timed.new_seq[jump_old]]
    assert jump.param1 == timed.new_seq[1] != 1
    assert timed.mission.items[int(jump.param1)] == replace(plan.mission.items[1], seq=int(jump.param1))
    assert jump.param2 == plan.mission.items[jump_old].param2  # repeat count untouched


@over_shape("speeds")
def test_one_speed_item_at_the_start_of_each_run(path):
    plan = plan_mission(read_mission(path))
    timed = plan.timed
    inserted_speeds = [(seq, item) for seq, (item, row) in enumerate(zip(timed.mission.items, timed.schedule))
                       if row.original_seq is None and item.command == m2.MAV_CMD_DO_CHANGE_SPEED]
    assert len(inserted_speeds) == len(plan.runs) == timed.inserted_speed_items
    for (seq, item), run in zip(inserted_speeds, plan.runs):
        assert item.param1 == 0 and item.param2 == run.speed_m_s and item.param3 == -1
        first_wp = timed.new_seq[run.waypoint_items[0]]
        between = timed.mission.items[seq + 1:first_wp]
        assert all(i.command == m2.MAV_CMD_NAV_WAYPOINT for i in between)  # only the leg's inserted points
        # after the original speed item that set it, if any
        if run.start_item is not None:
            assert seq > timed.new_seq[run.start_item]


@pytest.mark.parametrize("anticipate_turns, radius_m", [(True, 30.0), (False, 0.0)])
@over_shape("circuit")
def test_inserted_waypoints_have_pass_through_params_and_interpolated_altitude(path, anticipate_turns, radius_m):
    # turn anticipation: inserted waypoints accept at the turn radius V^2 / a = 30 m, else the default (0)
    plan = plan_mission(read_mission(path), PlanningOptions(anticipate_turns=anticipate_turns))
    timed = plan.timed
    items = timed.mission.items
    # leg into item 4 descends (ours: from 90 m to 35 m; the autotest circuit: from 100 m to 25 m)
    high, low = own_or_real(path, own=(90.0, 35.0), real=(100.0, 25.0))
    assert (plan.mission.items[3].z, plan.mission.items[4].z) == (high, low)
    a, b = timed.new_seq[3], timed.new_seq[4]
    inserted = items[a + 1:b]
    assert inserted and all(row.original_seq is None for row in timed.schedule[a + 1:b])
    for item in inserted:
        assert item.command == m2.MAV_CMD_NAV_WAYPOINT and item.frame == items[b].frame
        assert (item.param1, item.param2, item.param3) == (0.0, radius_m, 0.0) and math.isnan(item.param4)
    for i, item in ((3, items[a]), (4, items[b])):  # the originals keep their params (only seq is renumbered)
        assert dataclasses.replace(item, seq=i) == plan.mission.items[i]
    alts = [item.z for item in inserted]
    assert all(low < z < high for z in alts)
    assert alts == sorted(alts, reverse=True)


def _enu(item, origin):
    return np.asarray(geodetic_to_xy(item.x / 1e7, item.y / 1e7, origin))


def _arc_length(states, first, last):
    """Length (m) of the dense path from node ``first`` to node ``last``."""
    return float(np.sum(np.hypot(*np.diff(states[first:last + 1, :2], axis=0).T)))


def independent_schedule(plan, climb_rate_m_s=5.0, airspeed_range=(15.0, 45.0), accel_m_s2=30.0):
    """Planned time of every original item, computed here from the mission, the runs' dense paths and the
    speeds, without the schedule: a run's items are reached after the dense path length / speed from the run's
    start; between runs the vehicle flies straight at the speed in effect (a TAKEOFF at least climbs at
    ``climb_rate_m_s``), stays at a loiter its time or turns, never leaves a LOITER_UNLIM; DO items happen when
    the preceding navigation item is done. Also returns each run's start time."""
    mission, origin = plan.mission, plan.route.origin
    home = mission.home

    def clamp(v):
        return min(max(v, airspeed_range[0]), airspeed_range[1])

    speed = clamp(mission.cruise_speed if mission.cruise_speed else 30.0)
    where = {index: (r, j) for r, run in enumerate(plan.runs) for j, index in enumerate(run.waypoint_items)}
    t, pos = 0.0, (np.zeros(2) if home is not None else None)
    times, run_start = {}, {}
    for i, item in enumerate(mission.items):
        name = MAV_CMD_NAMES.get(item.command, "")
        if t is None:
            times[i] = None
        elif i in where:
            r, j = where[i]
            run, solution = plan.runs[r], plan.solutions[r]
            if j == 0:
                run_start[r] = t
                assert run.speed_m_s == speed, (i, run.speed_m_s, speed)
            node = run.problem.waypoint_nodes[j]
            t = times[i] = run_start[r] + _arc_length(solution.states, 0, node) / run.speed_m_s
            pos = _enu(item, origin)
        elif name.startswith("MAV_CMD_NAV_"):
            if item.command in NAV_POSITIONED and item.is_global and (item.x, item.y) != (0, 0):
                target = _enu(item, origin)
            elif item.command == m2.MAV_CMD_NAV_RETURN_TO_LAUNCH and home is not None:
                target = np.zeros(2)
            else:
                target = None
            travel = float(np.hypot(*(target - pos))) / speed if target is not None and pos is not None else 0.0
            climb = 0.0
            if item.command == m2.MAV_CMD_NAV_TAKEOFF:
                amsl = item.frame in (m2.MAV_FRAME_GLOBAL, m2.MAV_FRAME_GLOBAL_INT)
                height = (item.z - home.z if home is not None else math.nan) if amsl else item.z  # unknown: 0 s
                climb = max(height, 0.0) / climb_rate_m_s if math.isfinite(height) else 0.0
            t = times[i] = t + max(travel, climb)
            pos = target if target is not None else pos
            if item.command == m2.MAV_CMD_NAV_LOITER_UNLIM:
                t = None
            elif item.command == m2.MAV_CMD_NAV_LOITER_TIME:
                t += max(item.param1, 0.0)
            elif item.command == m2.MAV_CMD_NAV_LOITER_TURNS:
                radius = abs(item.param3) if item.param3 else speed**2 / accel_m_s2
                t += abs(item.param1) * 2.0 * math.pi * radius / speed
        else:
            times[i] = t
        if item.command == m2.MAV_CMD_DO_CHANGE_SPEED and item.param2 > 0:
            speed = clamp(item.param2)
    return times, run_start


MAV_CMD_NAMES = {value: entry.name for value, entry in m2.enums["MAV_CMD"].items()}


def test_schedule_times_are_path_length_over_speed_from_independent_run_starts(plans):
    for name, plan in plans.items():
        timed = plan.timed
        rows = timed.schedule
        assert [row.seq for row in rows] == list(range(len(timed.mission.items)))
        expected, run_start = independent_schedule(plan)
        for index, want in expected.items():
            got = rows[timed.new_seq[index]].planned_time_s
            if want is None:
                assert got is None, (name, index)
            else:
                assert got == pytest.approx(want, abs=1e-6), (name, index, got, want)
        # inside each run, every inserted waypoint is reached after the dense path length to its position / speed
        for r, (run, solution) in enumerate(zip(plan.runs, plan.solutions)):
            if r not in run_start:
                continue
            first = timed.new_seq[run.start_item] + 1 if run.start_item is not None else 0
            last = timed.new_seq[run.target_item]
            node = 0
            for seq in range(first, last + 1):
                item = timed.mission.items[seq]
                if item.command != m2.MAV_CMD_NAV_WAYPOINT or rows[seq].original_seq is not None:
                    continue
                xy = _enu(item, run.origin)
                window = solution.states[node:run.last_waypoint_node + 1, :2]
                k = node + int(np.argmin(np.hypot(*(window - xy).T)))
                assert math.dist(solution.states[k, :2], xy) < 0.02  # a dense node, to degE7 rounding
                want = run_start[r] + _arc_length(solution.states, 0, k) / run.speed_m_s
                assert rows[seq].planned_time_s == pytest.approx(want, abs=1e-6), (name, seq)
                node = k
        times = [row.planned_time_s for row in rows if row.planned_time_s is not None]
        assert times == sorted(times) and times[0] >= 0.0


def test_straight_legs_bound_each_run_leg_from_below(plans):
    """Nothing beats the straight line: each planned leg takes at least its chord / speed, at most that plus a
    full turn and the margin (the time bounds)."""
    for name, plan in plans.items():
        for run, solution in zip(plan.runs, plan.solutions):
            ends = np.vstack([run.problem.start[:2], run.problem.waypoints])
            chords = np.hypot(*np.diff(ends, axis=0).T) / run.speed_m_s
            nodes = np.concatenate([[0], run.problem.waypoint_nodes[:len(chords)]])
            legs = np.diff(solution.times[nodes])
            assert np.all(legs >= chords - 1e-6), (name, legs, chords)
            full_turn = 2 * math.pi * run.speed_m_s / run.problem.accel_limit_m_s2
            assert np.all(legs <= chords + full_turn + 2.0 + 1e-6), (name, legs, chords)


def test_schedule_csv_holds_the_schedule_and_the_item_positions(plans, tmp_path):
    for name, plan in plans.items():
        timed = plan.timed
        path = tmp_path / f"{name.replace(':', '_')}.schedule.csv"
        timed.write_schedule_csv(path)
        with open(path, newline="") as handle:
            rows = list(csv.reader(handle))
        assert tuple(rows[0]) == SCHEDULE_COLUMNS
        assert len(rows) == len(timed.mission.items) + 1
        for row, sched, item in zip(rows[1:], timed.schedule, timed.mission.items):
            assert int(row[0]) == sched.seq == item.seq
            assert (row[5] == "") == (sched.original_seq is None)
            if sched.original_seq is not None:
                assert int(row[5]) == sched.original_seq
            if sched.planned_time_s is None:
                assert row[1] == ""
            else:
                assert float(row[1]) == pytest.approx(sched.planned_time_s, abs=5e-4)
            if item.is_global and (item.x, item.y) != (0, 0):
                assert (round(float(row[2]) * 1e7), round(float(row[3]) * 1e7)) == (item.x, item.y)
            else:
                assert row[2] == row[3] == ""


@over_shape("loiter_to_alt")
def test_loiter_unlimited_leaves_later_items_untimed(path):
    plan = plan_mission(read_mission(path))
    loiter = next(i for i, it in enumerate(plan.mission.items) if it.command == m2.MAV_CMD_NAV_LOITER_UNLIM)
    rows = plan.timed.schedule
    at = plan.timed.new_seq[loiter]
    assert rows[at].planned_time_s is not None
    later = rows[at + 1:]
    assert any(row.original_seq is not None for row in later)  # there are items after it (not vacuous)
    assert all(row.planned_time_s is None for row in later)
    # both LOITER_TO_ALT kinds are in the mission: one climbing, one descending
    climbs = [it.z - plan.mission.items[i - 1].z for i, it in enumerate(plan.mission.items)
              if it.command == m2.MAV_CMD_NAV_LOITER_TO_ALT]
    assert min(climbs) < 0.0 < max(climbs)


@pytest.mark.parametrize("suffix", [".plan", ".waypoints"])
def test_timed_mission_round_trips_through_files(plans, tmp_path, suffix):
    written = 0
    for name, plan in plans.items():
        timed = plan.timed.mission
        out = tmp_path / f"{Path(name).stem}-timed{suffix}"
        if suffix == ".waypoints" and (timed.rally or timed.fence):
            with pytest.raises(MissionFileError, match="QGC WPL 110 cannot hold fence or rally"):
                write_timed_mission(plan.timed, out)  # refused, never written with a silent change
            continue
        csv_path = write_timed_mission(plan.timed, out)
        written += 1
        assert csv_path == schedule_path(out) == out.with_name(out.name + ".schedule.csv") and csv_path.is_file()
        back = read_mission(out)
        expected = timed.items if suffix == ".waypoints" else [replace(i, current=0) for i in timed.items]
        assert back.items == expected, name  # .plan has no 'current' flag (see plan_file)
        if timed.home is not None:
            assert (back.home.x, back.home.y) == (timed.home.x, timed.home.y)
        # the original items are in the file read back, at their new seq, degE7 and params unchanged
        for index, item in enumerate(plan.mission.items):
            got = back.items[plan.timed.new_seq[index]]
            assert (got.command, got.x, got.y, got.z, got.frame) == (item.command, item.x, item.y, item.z, item.frame)
        # and the schedule beside it has one row per item of the file
        with open(csv_path, newline="") as handle:
            assert [int(row[0]) for row in list(csv.reader(handle))[1:]] == [i.seq for i in back.items]
    assert written >= len(OWN_FILES) - 1  # every mission but the one with fence and rally fits a .waypoints


@over_shape("circuit")
def test_mismatched_inputs_are_refused(path):
    plan = plan_mission(read_mission(path))
    with pytest.raises(ValueError, match="1 runs but 0 solutions"):
        build_timed_mission(plan.route, [])
    with pytest.raises(PlanningError, match="tolerance must be at least"):
        plan_mission(read_mission(path), PlanningOptions(tolerance_m=0.001))
