"""Solution -> timed mission: decimation tolerance, exact originals, DO_JUMP remap, speed items, schedule, files."""
import csv
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as m2

from gcs_planner.missions.errors import MissionFileError
from mavlink_mission.item import same_on_wire
from gcs_planner.missions import read_mission
from gcs_planner.planning import plan_mission
from gcs_planner.planning import PlanningError
from gcs_planner.planning.geodesy import geodetic_to_xy
from gcs_planner.planning.acceptance import OWN_WAYPOINT_RADIUS_M
from gcs_planner.planning.schedule import SCHEDULE_COLUMNS
from gcs_planner.planning.decimation import douglas_peucker, polyline_distances
from gcs_planner.planning.timed_mission import build_timed_mission, schedule_path, write_timed_mission
from locations import ALL_FILES, MISSIONS, file_id, over_shape, own_or_real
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


@over_shape("circuit")
def test_fewer_items_at_a_looser_tolerance(path):
    mission = read_mission(path)
    tight = plan_mission(mission, PlanningOptions(tolerance_m=0.5)).timed
    loose = plan_mission(mission, PlanningOptions(tolerance_m=5.0)).timed
    assert tight.inserted_waypoints > loose.inserted_waypoints > 0


def test_original_items_kept_in_order_as_the_autopilot_stores_them(plans):
    """Each original item is in the timed mission, in order, exactly as the autopilot holds it (a download would
    return it unchanged); only a run waypoint's default acceptance radius (param2 0) is set, to a whole metre."""
    for name, plan in plans.items():
        timed, route = plan.timed, plan.route
        autopilot = route.options.autopilot_model
        originals = plan.mission.items
        assert sorted(timed.new_seq) == list(range(len(originals)))
        assert list(timed.new_seq.values()) == sorted(timed.new_seq.values())  # order kept
        run_waypoints = {i for run in plan.runs for i in run.waypoint_items}
        for index, item in enumerate(originals):
            new = timed.mission.items[timed.new_seq[index]]
            stored = route.stored[index]
            assert autopilot.store(new if not autopilot.home_at_seq0 else replace(
                new, seq=new.seq + 1, param1=new.param1 + (new.command == m2.MAV_CMD_DO_JUMP)),
                len(timed.mission.items) + autopilot.home_at_seq0).param2 == new.param2  # survives storage
            if item.command == m2.MAV_CMD_DO_JUMP:
                assert new.param1 == timed.new_seq[int(item.param1)]
                new = replace(new, param1=stored.param1)
            if index in run_waypoints and autopilot.uses_item_acceptance and stored.param2 == 0.0:
                assert new.param2 == int(new.param2) and 1 <= new.param2 <= 255, (name, index, new.param2)
                new = replace(new, param2=0.0)
            assert new == replace(stored, seq=timed.new_seq[index]), (name, index)
            if (stored.x, stored.y) != (0, 0):  # a location the autopilot keeps: degE7 identical
                assert (new.x, new.y) == (item.x, item.y)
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
    target = timed.mission.items[int(jump.param1)]
    assert (target.command, target.x, target.y) == (plan.mission.items[1].command, plan.mission.items[1].x,
                                                    plan.mission.items[1].y)
    assert jump.param2 == plan.mission.items[jump_old].param2  # repeat count untouched


@over_shape("speeds")
def test_each_run_starts_with_one_speed_item_and_none_is_stacked(path):
    """Every run is flown at its planned airspeed from its first leg: a DO_CHANGE_SPEED to it comes right before
    the run's first items, inserted unless the mission's own item there already asks that airspeed."""
    plan = plan_mission(read_mission(path))
    timed = plan.timed
    speed_items = 0
    for run in plan.runs:
        seq = timed.new_seq[run.waypoint_items[0]] - 1
        while timed.schedule[seq].original_seq is None and timed.mission.items[seq].command == m2.MAV_CMD_NAV_WAYPOINT:
            seq -= 1  # the first leg's inserted waypoints
        item = timed.mission.items[seq]
        assert item.command == m2.MAV_CMD_DO_CHANGE_SPEED and item.param1 == 0 and item.param2 == run.speed_m_s
        inserted = timed.schedule[seq].original_seq is None
        speed_items += inserted
        if not inserted:  # reused: the mission's own request, exactly at the planned airspeed
            assert plan.mission.items[timed.schedule[seq].original_seq].param2 == run.speed_m_s
        # never two speed items in a row, but after a request the vehicle cannot fly (planned at its limit)
        before = timed.mission.items[seq - 1]
        if before.command == m2.MAV_CMD_DO_CHANGE_SPEED:
            assert inserted and before.param2 != run.speed_m_s and "asks" in run.speed_source
    assert speed_items == timed.inserted_speed_items


def test_a_timed_mission_planned_again_gets_no_second_speed_item():
    first = plan_mission(read_mission(MISSIONS / "paper_scenario2.plan")).timed.mission
    again = plan_mission(first).timed
    assert again.inserted_speed_items == 0
    assert sum(i.command == m2.MAV_CMD_DO_CHANGE_SPEED for i in again.mission.items) == 1


@pytest.mark.parametrize("anticipate_turns", [True, False])
@over_shape("circuit")
def test_inserted_waypoints_have_pass_through_params_and_interpolated_altitude(path, anticipate_turns):
    plan = plan_mission(read_mission(path), PlanningOptions(anticipate_turns=anticipate_turns, autopilot="ardupilot"))
    timed = plan.timed
    items = timed.mission.items
    # leg into item 4 descends (ours: from 90 m to 35 m; the autotest circuit: from 100 m to 25 m)
    high, low = own_or_real(path, own=(90.0, 35.0), real=(100.0, 25.0))
    assert (plan.mission.items[3].z, plan.mission.items[4].z) == (high, low)
    a, b = timed.new_seq[3], timed.new_seq[4]
    inserted = items[a + 1:b]
    assert inserted and all(row.original_seq is None for row in timed.schedule[a + 1:b])
    turn_radius = plan.runs[0].turn_radius_m
    for k, item in enumerate(inserted):
        # ArduPlane keeps no hold time and no yaw on a waypoint: 0, as a download returns them
        assert item.command == m2.MAV_CMD_NAV_WAYPOINT and item.frame == items[b].frame
        assert (item.param1, item.param3, item.param4) == (0.0, 0.0, 0.0)
        if anticipate_turns:  # a whole metre, 1 .. the turn radius, and short of the waypoint after the next
            after_next = items[min(a + 3 + k, b)]
            reach = math.dist(_enu(item, plan.route.origin), _enu(after_next, plan.route.origin))
            assert item.param2 == int(item.param2) and 1 <= item.param2 <= turn_radius
            assert item.param2 < reach or after_next is items[b]
        else:
            assert item.param2 == 0.0
    alts = [item.z for item in inserted]
    assert all(low < z < high for z in alts)
    assert alts == sorted(alts, reverse=True)


def route_param2(plan, index):
    return plan.route.stored[index].param2


def test_at_most_one_waypoint_is_inside_the_acceptance_radius_of_the_one_before(plans):
    """ArduPlane takes a waypoint within its param2, and the next one at its next update if it is inside too: at
    most one may be (the waypoint after it lies beyond the radius), on every mission. A run's first and last own
    waypoint that asked for the default get a few metres (OWN_WAYPOINT_RADIUS_M), not ArduPlane's up-to-90 m
    turn distance; its own waypoints between them are taken up to a turn radius early, as the inserted ones,
    and nothing after any own waypoint is inside its radius."""
    checked = reaching_past = own_inside = 0
    for name, plan in plans.items():
        if plan.route.options.autopilot_model.name != "ardupilot":
            continue
        for r, run in enumerate(plan.runs):
            items, rows = plan.timed.mission.items, plan.timed.schedule
            first = plan.timed.new_seq[run.waypoint_items[0]]
            last = plan.timed.new_seq[run.target_item]
            ends = {run.waypoint_items[0], run.target_item}
            while first > 0 and rows[first - 1].original_seq is None and items[first - 1].command == m2.MAV_CMD_NAV_WAYPOINT:
                first -= 1  # the leg's inserted waypoints come before the run's first waypoint
            seqs = [s for s in range(first, last + 1) if items[s].command == m2.MAV_CMD_NAV_WAYPOINT]
            points = [_enu(plan.timed.mission.items[s], plan.route.origin) for s in seqs]
            radii = [plan.timed.mission.items[s].param2 for s in seqs]
            for k in range(len(seqs) - 1):
                gap = float(np.hypot(*(points[k + 1] - points[k])))
                original = rows[seqs[k]].original_seq
                if k + 2 < len(seqs):
                    reach = float(np.hypot(*(points[k + 2] - points[k])))
                    assert radii[k] < reach, (name, seqs[k], radii[k], reach)
                if original is not None and route_param2(plan, original) == 0:
                    if original in ends:
                        assert 1 <= radii[k] <= OWN_WAYPOINT_RADIUS_M and radii[k] < gap, (name, seqs[k], radii[k])
                    else:
                        assert 1 <= radii[k] <= run.turn_radius_m and radii[k] < gap, (name, seqs[k], radii[k])
                        own_inside += radii[k] > OWN_WAYPOINT_RADIUS_M
                reaching_past += radii[k] >= gap
                checked += 1
    assert checked > 100 and reaching_past > 0  # densely sampled turns: radii that reach past the next waypoint
    assert own_inside > 5  # own waypoints inside runs taken as early as the curve around them


def _enu(item, origin):
    return np.asarray(geodetic_to_xy(item.x / 1e7, item.y / 1e7, origin))


def _arc_length(states, first, last):
    """Length (m) of the dense path from node ``first`` to node ``last``."""
    return float(np.sum(np.hypot(*np.diff(states[first:last + 1, :2], axis=0).T)))


MAV_CMD_NAMES = {value: entry.name for value, entry in m2.enums["MAV_CMD"].items()}
LOITERS = {m2.MAV_CMD_NAV_LOITER_UNLIM, m2.MAV_CMD_NAV_LOITER_TURNS, m2.MAV_CMD_NAV_LOITER_TIME,
           m2.MAV_CMD_NAV_LOITER_TO_ALT}


def _run_speed_item(timed, run):
    """Seq of the DO_CHANGE_SPEED the timed mission starts ``run`` with."""
    seq = timed.new_seq[run.waypoint_items[0]] - 1
    while timed.schedule[seq].original_seq is None and timed.mission.items[seq].command == m2.MAV_CMD_NAV_WAYPOINT:
        seq -= 1
    assert timed.mission.items[seq].command == m2.MAV_CMD_DO_CHANGE_SPEED  # inserted, or the mission's own
    return seq


def test_run_items_are_reached_after_the_dense_path_length_over_speed_from_the_run_start(plans):
    """Inside a run, every waypoint (inserted or original) is planned at the run's start time plus the dense path
    length to its node over the run's speed, measured here on the solution's states."""
    for name, plan in plans.items():
        timed = plan.timed
        rows = timed.schedule
        assert [row.seq for row in rows] == list(range(len(timed.mission.items)))
        for run, solution in zip(plan.runs, plan.solutions):
            start = rows[_run_speed_item(timed, run)].planned_time_s
            if start is None:
                continue
            node = 0
            for seq in range(_run_speed_item(timed, run) + 1, timed.new_seq[run.target_item] + 1):
                item = timed.mission.items[seq]
                if item.command != m2.MAV_CMD_NAV_WAYPOINT:
                    continue
                xy = _enu(item, run.origin)
                window = solution.states[node:run.last_waypoint_node + 1, :2]
                k = node + int(np.argmin(np.hypot(*(window - xy).T)))
                assert math.dist(solution.states[k, :2], xy) < 0.02  # a dense node, to degE7 rounding
                want = start + _arc_length(solution.states, 0, k) / run.speed_m_s
                assert rows[seq].planned_time_s == pytest.approx(want, abs=1e-6), (name, seq)
                node = k


def test_nothing_is_planned_faster_than_the_straight_line(plans):
    """Visit by visit the schedule never decreases, and between two positioned navigation items (a takeoff's
    climb-out aside) it allows at least the straight distance at the fastest airspeed; a LOITER_TIME holds at
    least its time."""
    fastest = PlanningOptions().airspeed_range_m_s[1]
    for name, plan in plans.items():
        timed = plan.timed
        times = [row.planned_time_s for row in timed.visits if row.planned_time_s is not None]
        assert times == sorted(times) and times[0] >= 0.0, name
        previous = None
        for row in timed.visits:
            item = timed.mission.items[row.seq]
            if row.planned_time_s is None or not MAV_CMD_NAMES.get(item.command, "").startswith("MAV_CMD_NAV_"):
                continue
            if row.lat_deg is not None and previous is not None:
                prev_row, prev_item = previous
                gap = math.dist(_enu(item, plan.route.origin), _enu(prev_item, plan.route.origin))
                if item.command in LOITERS:  # reached on its circle
                    gap -= plan.route.options.autopilot_model.loiter_circle(item)[0]
                assert row.planned_time_s - prev_row.planned_time_s >= gap / fastest - 1e-6, (name, row.seq)
                if prev_item.command == m2.MAV_CMD_NAV_LOITER_TIME:
                    assert row.planned_time_s - prev_row.planned_time_s >= prev_item.param1, (name, row.seq)
            if row.lat_deg is not None:
                # a takeoff is not flown to: the vehicle climbs out from where it is (ArduPlane ignores its lat/lon)
                previous = None if item.command == m2.MAV_CMD_NAV_TAKEOFF else (row, item)


@over_shape("circuit")
def test_takeoff_is_planned_after_its_climb(path):
    plan = plan_mission(read_mission(path), PlanningOptions(climb_rate_m_s=4.0))
    takeoff = plan.mission.items[0]
    assert takeoff.command == m2.MAV_CMD_NAV_TAKEOFF
    assert plan.timed.schedule[plan.timed.new_seq[0]].planned_time_s == pytest.approx(takeoff.z / 4.0)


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


def test_schedule_csv_holds_every_visit_numbered_as_the_files(plans, tmp_path):
    for name, plan in plans.items():
        timed = plan.timed
        out = tmp_path / f"{name.replace(':', '_')}-timed.plan"
        csv_path = write_timed_mission(timed, out)
        with open(csv_path, newline="") as handle:
            rows = list(csv.reader(line for line in handle if not line.startswith("#")))
        assert tuple(rows[0]) == SCHEDULE_COLUMNS
        assert len(rows) == len(timed.visits) + 1
        assert csv_path.read_text().splitlines()[0] == "# wayfinder schedule, ground time; planned for still air"
        original_first = plan.mission.first_number
        for row, visit in zip(rows[1:], timed.visits):
            item = timed.mission.items[visit.seq]
            assert int(row[0]) == visit.seq + 1  # a .plan numbers its first item 1 (Mission Start is 0)
            assert int(row[1]) == visit.visit >= 1
            assert (row[6] == "") == (visit.original_seq is None)
            if visit.original_seq is not None:  # as the original file numbers it
                assert int(row[6]) == visit.original_seq + original_first
            if visit.planned_time_s is None:
                assert row[2] == ""
            else:
                assert float(row[2]) == pytest.approx(visit.planned_time_s, abs=5e-4)
            if item.is_global and (item.x, item.y) != (0, 0):
                assert (round(float(row[3]) * 1e7), round(float(row[4]) * 1e7)) == (item.x, item.y)
            else:
                assert row[3] == row[4] == ""


@over_shape("circuit")
def test_schedule_numbers_match_a_wpl_file_with_a_home_row(path, tmp_path):
    """QGC WPL with a home row: the file's seq column is the number; the schedule and the timed file agree."""
    plan = plan_mission(read_mission(path))
    out = tmp_path / "timed.waypoints"
    csv_path = write_timed_mission(plan.timed, out)
    seqs_in_file = [int(line.split("\t")[0]) for line in out.read_text().splitlines()[1:]]
    assert seqs_in_file[0] == 0 and plan.mission.home is not None  # the home row
    with open(csv_path, newline="") as handle:
        rows = list(csv.DictReader(line for line in handle if not line.startswith("#")))
    assert [int(r["seq"]) for r in rows if r["visit"] == "1"] == seqs_in_file[1:]
    original_lines = [int(line.split()[0]) for line in Path(path).read_text().splitlines()[1:] if line.strip()]
    kept = [int(r["original_seq"]) for r in rows if r["original_seq"] and r["visit"] == "1"]
    assert kept == original_lines[1:]  # the original file's own seq column, home row excluded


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
    written, holding = 0, 0  # files written; missions with a fence or rally points (a .waypoints cannot hold them)
    for name, plan in plans.items():
        timed = plan.timed.mission
        out = tmp_path / f"{Path(name).stem}-timed{suffix}"
        holding += bool(timed.rally or timed.fence)
        if suffix == ".waypoints" and (timed.rally or timed.fence):
            with pytest.raises(MissionFileError, match="QGC WPL 110 cannot hold fence or rally"):
                write_timed_mission(plan.timed, out)  # refused, never written with a silent change
            continue
        csv_path = write_timed_mission(plan.timed, out)
        written += 1
        assert csv_path == schedule_path(out) == out.with_name(out.name + ".schedule.csv") and csv_path.is_file()
        back = read_mission(out)
        expected = timed.items if suffix == ".waypoints" else [replace(i, current=0) for i in timed.items]
        assert len(back.items) == len(expected), name  # .plan has no 'current' flag (see plan_file)
        assert all(same_on_wire(a, b) for a, b in zip(back.items, expected)), name  # float32 fields as float32
        if timed.home is not None:
            assert (back.home.x, back.home.y) == (timed.home.x, timed.home.y)
        # the original items are in the file read back, at their new seq, as the autopilot stores them
        for index, stored in enumerate(plan.route.stored):
            got = back.items[plan.timed.new_seq[index]]
            assert (got.command, got.x, got.y, got.frame) == (stored.command, stored.x, stored.y, stored.frame)
            assert np.float32(got.z) == np.float32(stored.z)  # the altitude as the float32 it travels as
        # and the schedule beside it has a row per visit, numbered as the file numbers its items
        first = 1 if suffix == ".plan" or timed.home is not None else 0
        with open(csv_path, newline="") as handle:
            listed = [int(row[0]) for row in list(csv.reader(line for line in handle if not line.startswith("#")))[1:]]
        assert listed == [row.seq + first for row in plan.timed.visits]
    assert written == len(plans) - (holding if suffix == ".waypoints" else 0) and holding >= 3


@over_shape("circuit")
def test_mismatched_inputs_are_refused(path):
    plan = plan_mission(read_mission(path))
    with pytest.raises(ValueError, match="1 runs but 0 solutions"):
        build_timed_mission(plan.route, [])
    with pytest.raises(PlanningError, match="tolerance must be at least"):
        plan_mission(read_mission(path), PlanningOptions(tolerance_m=0.001))


@over_shape("do_jump")
def test_finite_do_jump_loops_are_unrolled_in_the_schedule(path):
    """ArduPilot and PX4 jump a DO_JUMP's repeat count of times: the loop body is flown repeat + 1 times. Each
    pass repeats the first pass's durations from the jump target on; the jump back flies at least straight."""
    mission = read_mission(path)
    jump_index = next(i for i, it in enumerate(mission.items) if it.command == m2.MAV_CMD_DO_JUMP)
    if mission.items[jump_index].param2 < 1:  # the real autotest mission loops forever: twice here
        mission.items[jump_index] = replace(mission.items[jump_index], param2=2.0)
    plan = plan_mission(mission)
    timed = plan.timed
    jump = plan.mission.items[jump_index]
    target, repeat = int(jump.param1), int(jump.param2)
    body = [timed.new_seq[i] for i in range(target, jump_index + 1)]
    passes = {seq: [v for v in timed.visits if v.seq == seq] for seq in body}
    assert all([v.visit for v in visits] == list(range(1, repeat + 2)) for visits in passes.values())
    after = [v for v in timed.visits if v.seq > timed.new_seq[jump_index]]
    assert after and all(v.visit == 1 for v in after)
    assert min(v.planned_time_s for v in after) >= max(passes[body[-1]][-1].planned_time_s, 0.0)
    first_wp = timed.new_seq[target]
    for k in range(1, repeat + 1):
        for a, b in zip(body[:-1], body[1:]):
            first_pass = passes[b][0].planned_time_s - passes[a][0].planned_time_s
            assert passes[b][k].planned_time_s - passes[a][k].planned_time_s == pytest.approx(first_pass, abs=1e-9)
        back = passes[first_wp][k].planned_time_s - passes[body[-1]][k - 1].planned_time_s
        end_of_loop = timed.mission.items[timed.new_seq[jump_index - 1]]
        gap = math.dist(_enu(end_of_loop, plan.route.origin), _enu(timed.mission.items[first_wp], plan.route.origin))
        assert back >= gap / plan.runs[0].speed_m_s - 1e-6
    assert timed.notes == ()


@over_shape("do_jump")
def test_a_do_jump_forever_is_scheduled_for_its_first_pass_and_said_so(path):
    mission = read_mission(path)
    jump_index = next(i for i, it in enumerate(mission.items) if it.command == m2.MAV_CMD_DO_JUMP)
    mission.items[jump_index] = replace(mission.items[jump_index], param2=-1.0)
    timed = plan_mission(mission, PlanningOptions(autopilot="ardupilot")).timed
    (note,) = timed.notes
    assert f"DO_JUMP item {mission.number(jump_index)} repeats forever" in note
    assert all(v.visit == 1 for v in timed.visits)
    later = timed.schedule[timed.new_seq[jump_index] + 1:]
    assert later and all(row.planned_time_s is None for row in later)
    # PX4 keeps the repeat count unsigned: refused before anything is planned for it, naming the item
    loop = replace(mission, items=[replace(it, frame=m2.MAV_FRAME_MISSION) if it.command == m2.MAV_CMD_DO_JUMP else it
                                   for it in mission.items[:jump_index + 1]])
    with pytest.raises(PlanningError, match=f"item {mission.number(jump_index)}: DO_JUMP repeats forever .*PX4"):
        plan_mission(loop, PlanningOptions(autopilot="px4"))


# --------------------------------------------------------------------------------------------- fence


def _densified(polyline, step=0.25):
    from mavlink_mission.fence import densify

    return densify(polyline, step)


def test_the_timed_mission_keeps_the_fence_the_dense_path_keeps():
    from fence_truth import polygon_clearances
    from fenced_missions import L_SHAPE, fenced, polygon

    # the drawn leg (300, 0) -> (0, 300) cuts the L's inner corner; the plan goes round it with the margin
    mission = fenced([(300, 0), (0, 300)], polygon(L_SHAPE))
    plan = plan_mission(mission, PlanningOptions(tolerance_m=5.0, fence_margin_m=5.0))
    (run,), (solution,) = plan.runs, plan.solutions
    dense = solution.states[:run.last_waypoint_node + 1, :2]
    first, last = run.leg_nodes(1)
    plain = douglas_peucker(solution.states[first:last + 1, :2], 5.0 - 0.01)
    dense_gap = polygon_clearances(L_SHAPE, True, _densified(dense, 0.25)).min()
    assert polygon_clearances(L_SHAPE, True, _densified(solution.states[first:last + 1, :2][plain])).min() \
        < dense_gap - 0.5  # the plain decimation would cut the corner
    (path,) = plan.timed.run_paths
    flown = polygon_clearances(L_SHAPE, True, _densified(path, 0.25))
    assert flown.min() >= dense_gap - 0.03 and flown.min() > 4.0
    # the timed path: start, the run's waypoints in order, its own waypoints exactly
    assert np.allclose(path[0], run.problem.start[:2]) and len(path) == 1 + plan.timed.inserted_waypoints + 2
    assert np.allclose(path[-1], run.problem.waypoints[-1], atol=0.02)


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_inserted_waypoints_built_in_their_stored_form_are_those_stored_one_by_one(autopilot, monkeypatch):
    """The inserted waypoints are made in their stored form (``Autopilot.stored_shape`` at each position, the
    altitudes by ``storable_positions``). Without the array form they are built as they are and stored one by
    one by ``storable_mission``: every mission gives the same items either way, at two tolerances."""
    from gcs_planner.planning.plan import solve_run
    from gcs_planner.planning.runs import route_mission
    from mavlink_mission.autopilots import autopilot_named

    model = type(autopilot_named(autopilot))
    built_missions = 0
    for path in ALL_FILES:
        try:
            route = route_mission(read_mission(path), PlanningOptions(autopilot=autopilot))
        except PlanningError:  # a mission this autopilot refuses (the other autopilot's files)
            continue
        solutions = [solve_run(run) for run in route.runs]
        built_missions += 1
        for tolerance in (2.0, 6.0):
            try:
                built = build_timed_mission(route, solutions, tolerance)
            except PlanningError:  # PX4: a DO_JUMP forever
                with monkeypatch.context() as patch, pytest.raises(PlanningError):
                    patch.setattr(model, "storable_positions", lambda self, x, y, z: None)
                    build_timed_mission(route, solutions, tolerance)
                continue
            with monkeypatch.context() as patch:
                patch.setattr(model, "storable_positions", lambda self, x, y, z: None)
                one_by_one = build_timed_mission(route, solutions, tolerance)
            assert repr(built.mission.items) == repr(one_by_one.mission.items), path.name
            assert built.schedule == one_by_one.schedule
    assert built_missions >= len(ALL_FILES) - 3


def test_a_stretch_of_run_items_is_left_on_the_course_set_item_by_item():
    """``_course_leaving`` reads the course back from a stretch's last item; setting it item by item (its fixed
    leave course, else the chord into it unless of zero length, else the course before) gives the same, over
    stretches with repeated positions and leave courses anywhere."""
    from gcs_planner.planning.schedule import ItemTiming, _course, _course_leaving

    rng = np.random.default_rng(3)
    for _ in range(500):
        count = int(rng.integers(1, 7))
        spots = [(float(x), float(y)) for x, y in rng.integers(0, 3, (count, 2))]
        timings = [ItemTiming(None, 0, float(k), spot, float(rng.uniform(-3, 3)) if rng.random() < 0.2 else None)
                   for k, spot in enumerate(spots)]
        before = None if rng.random() < 0.2 else (float(rng.integers(0, 3)), float(rng.integers(0, 3)))
        course = None if rng.random() < 0.3 else float(rng.uniform(-3, 3))
        expected, xy = course, before
        for timing in timings:
            previous, xy = xy, timing.xy
            if timing.leave_course_rad is not None:
                expected = timing.leave_course_rad
            else:
                chord = _course(previous, xy)
                expected = chord if chord is not None else expected
        assert _course_leaving(timings, 0, count, before, course) == expected


def test_altitudes_rounded_at_once_are_those_rounded_one_by_one():
    """``wire_altitudes`` against ``wire_altitude`` (Python's round to the centimetre) on random altitudes, on
    half centimetres and their neighbouring doubles, negative ones, -0.0, huge ones and those not finite."""
    from gcs_planner.planning.timed_mission import wire_altitude, wire_altitudes

    rng = np.random.default_rng(11)
    ties = np.round(rng.uniform(-500.0, 9000.0, 2000), 2) + 0.005
    values = np.concatenate([rng.uniform(-100.0, 9000.0, 20000), ties, np.nextafter(ties, np.inf),
                             np.nextafter(ties, -np.inf), [-0.0, 0.0, -0.004, 0.005, 1e17, -3e16, 2.0**60,
                                                           math.inf, -math.inf, math.nan]])
    at_once, one_by_one = wire_altitudes(values), [wire_altitude(v) for v in values.tolist()]
    assert repr(at_once) == repr(one_by_one)
