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
from locations import REAL_MISSIONS
from gcs_planner.planning import PlanningOptions

REAL = REAL_MISSIONS
CMAC = "ArduPilot_MAVProxy__MAVProxy_modules_mavproxy_fieldcheck_cmac-foamy-mission-cw.txt"
CIRCUIT = "ArduPilot_ardupilot__Tools_autotest_ArduPlane_Tests_Circuit_ap-circuit.txt"
SPEEDS = "ArduPilot_ardupilot__Tools_autotest_ArduPlane_Tests_DO_CHANGE_SPEED_mission.txt"
REAL_FILES = sorted(p.name for p in REAL.glob("*") if p.suffix in (".txt", ".plan", ".waypoints")) \
    if REAL.is_dir() else []


def real(name):
    path = REAL / name
    if not path.is_file():
        pytest.skip(f"{path} not present")
    return read_mission(path)


@pytest.fixture(scope="module")
def plans():
    """Every real mission planned at the default tolerance (all of them plan)."""
    if not REAL_FILES:
        pytest.skip("real missions not present")
    return {name: plan_mission(read_mission(REAL / name)) for name in REAL_FILES}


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
def test_every_dense_point_is_within_tolerance_of_the_timed_polyline(tolerance):
    for name in REAL_FILES:
        plan = plan_mission(read_mission(REAL / name), PlanningOptions(tolerance_m=tolerance))
        for r, (run, solution) in enumerate(zip(plan.runs, plan.solutions)):
            dense = solution.states[:run.last_waypoint_node + 1, :2]
            distances = polyline_distances(dense, run_polyline(plan, r))
            assert distances.max() <= tolerance, (name, r, distances.max())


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


def test_fewer_items_at_a_looser_tolerance():
    mission = real(CIRCUIT)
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


def test_do_jump_target_remapped():
    plan = plan_mission(real(CMAC))
    timed = plan.timed
    jump_old = next(i for i, it in enumerate(plan.mission.items) if it.command == m2.MAV_CMD_DO_JUMP)
    assert plan.mission.items[jump_old].param1 == 1
    jump = timed.mission.items[timed.new_seq[jump_old]]
    assert jump.param1 == timed.new_seq[1] != 1
    assert timed.mission.items[int(jump.param1)] == replace(plan.mission.items[1], seq=int(jump.param1))
    assert jump.param2 == plan.mission.items[jump_old].param2  # repeat count untouched


def test_one_speed_item_at_the_start_of_each_run():
    plan = plan_mission(real(SPEEDS))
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
def test_inserted_waypoints_have_pass_through_params_and_interpolated_altitude(anticipate_turns, radius_m):
    # turn anticipation: inserted waypoints accept at the turn radius V^2 / a = 30 m, else the default (0)
    plan = plan_mission(real(CIRCUIT), PlanningOptions(anticipate_turns=anticipate_turns))
    timed = plan.timed
    items = timed.mission.items
    # leg into item 4 descends from 100 m (item 3) to 25 m (item 4)
    assert (plan.mission.items[3].z, plan.mission.items[4].z) == (100.0, 25.0)
    a, b = timed.new_seq[3], timed.new_seq[4]
    inserted = items[a + 1:b]
    assert inserted and all(row.original_seq is None for row in timed.schedule[a + 1:b])
    for item in inserted:
        assert item.command == m2.MAV_CMD_NAV_WAYPOINT and item.frame == items[b].frame
        assert (item.param1, item.param2, item.param3) == (0.0, radius_m, 0.0) and math.isnan(item.param4)
    for i, item in ((3, items[a]), (4, items[b])):  # the originals keep their params (only seq is renumbered)
        assert dataclasses.replace(item, seq=i) == plan.mission.items[i]
    alts = [item.z for item in inserted]
    assert all(25.0 < z < 100.0 for z in alts)
    assert alts == sorted(alts, reverse=True)


def test_schedule_times_and_csv(plans, tmp_path):
    for name, plan in plans.items():
        timed = plan.timed
        assert [row.seq for row in timed.schedule] == list(range(len(timed.mission.items)))
        times = [row.planned_time_s for row in timed.schedule if row.planned_time_s is not None]
        assert times == sorted(times) and times[0] >= 0.0
        for run, solution in zip(plan.runs, plan.solutions):
            seq_target = timed.new_seq[run.target_item]
            seq_first = timed.new_seq[run.waypoint_items[0]]
            t_target, t_first = timed.schedule[seq_target].planned_time_s, timed.schedule[seq_first].planned_time_s
            if t_target is not None:
                node = run.leg_nodes(0)[1]
                assert t_target - t_first == pytest.approx(
                    solution.times[run.last_waypoint_node] - solution.times[node])
        path = tmp_path / f"{name}.schedule.csv"
        timed.write_schedule_csv(path)
        with open(path, newline="") as handle:
            rows = list(csv.reader(handle))
        assert tuple(rows[0]) == SCHEDULE_COLUMNS
        assert len(rows) == len(timed.mission.items) + 1
        for row, sched in zip(rows[1:], timed.schedule):
            assert int(row[0]) == sched.seq
            assert (row[5] == "") == (sched.original_seq is None)
            if sched.planned_time_s is not None:
                assert float(row[1]) == pytest.approx(sched.planned_time_s, abs=5e-4)


def test_loiter_unlimited_leaves_later_items_untimed():
    plan = plan_mission(real("ArduPilot_ardupilot__Tools_autotest_ArduPlane_Tests_MAV_CMD_NAV_LOITER_TO_ALT_mission.txt"))
    loiter = next(i for i, it in enumerate(plan.mission.items) if it.command == m2.MAV_CMD_NAV_LOITER_UNLIM)
    rows = plan.timed.schedule
    at = plan.timed.new_seq[loiter]
    assert rows[at].planned_time_s is not None
    assert all(row.planned_time_s is None for row in rows[at + 1:])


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
        assert read_mission(out).items == back.items
    assert written >= 8


def test_mismatched_inputs_are_refused():
    plan = plan_mission(real(CIRCUIT))
    with pytest.raises(ValueError, match="1 runs but 0 solutions"):
        build_timed_mission(plan.route, [])
    with pytest.raises(PlanningError, match="tolerance must be at least"):
        plan_mission(real(CIRCUIT), PlanningOptions(tolerance_m=0.001))
