"""Every mission, ours and the real ones, flown closed loop on both autopilot personalities.

The floors: the mission completes, and every checked waypoint visit is within FLOOR_MISS_M of its waypoint and
FLOOR_ARRIVAL_S of its schedule, except the items named in EXCEPTIONS with their cause (and the looser bound
they must still meet, so that a regression there is caught too). A mission an autopilot cannot hold is
refused before anything is sent, naming the item (REFUSALS).
"""
from __future__ import annotations

import pytest

from gcs_planner.errors import WayfinderError
from gcs_planner.flight.closed_loop import fly_mission
from gcs_planner.planning import PlanningOptions
from locations import ALL_FILES, file_id

FLOOR_MISS_M = 5.0
FLOOR_ARRIVAL_S = 2.0
SPEEDUP = 100.0

PX4_SWITCH = ("PX4's fixed wing takes a waypoint at its L1 switch distance (52 m at 30 m/s with this vehicle's "
              "7 s L1 period), whatever its acceptance radius: it turns for what follows that early")
SLOWING = ("the DO_CHANGE_SPEED before it slows the vehicle from 30 to 15 m/s over 5 s (its 3 m/s^2), flying ahead "
           "of a plan that takes a speed change at once")
EXCEPTIONS: dict[tuple[str, str], dict[int, tuple[float, float, str]]] = {
    # (file, autopilot): {item number: (miss bound m, arrival bound s, cause)}
    ("loiter_to_alt.plan", "ardupilot"): {
        7: (FLOOR_MISS_M, 3.5, "the schedule's loiter model (straight at the centre, joined at the radius, heading "
                               "exit) is 1-2 s off the vehicle's capture of the two loiters before it")},
    ("speed_changes.txt", "ardupilot"): {3: (FLOOR_MISS_M, 3.0, SLOWING), 4: (FLOOR_MISS_M, 3.0, SLOWING)},
    ("ArduPilot_ardupilot__Tools_autotest_ArduPlane_Tests_MAV_CMD_NAV_LOITER_TO_ALT_mission.txt", "ardupilot"): {
        2: (FLOOR_MISS_M, 3.5, "after a NAV_VTOL_TAKEOFF, which a fixed wing skips: the plan starts the first leg "
                               "at its position, the vehicle from where it launched")},
    ("mavlink_MAVSDK__cpp_src_mavsdk_plugins_mission_raw_test_plans_mission_planner_sample.txt", "ardupilot"): {
        1: (FLOOR_MISS_M, 14.0, "MAVSDK's multicopter test mission: waypoints 5 m apart at 15 m; the plan loops "
                                "between them and the vehicle flies its loop wider"),
        2: (15.0, 14.0, "as item 1")},
    ("mavlink_qgroundcontrol__test_MissionManager_MissionPlanner.waypoints", "ardupilot"): {
        1: (8.0, FLOOR_ARRIVAL_S, "93 m from the launch point with a sharp turn at the lateral limit from the "
                                  "first second: the L1 law lags the planned turn"),
        2: (8.0, FLOOR_ARRIVAL_S, "as item 1")},
    ("loiter_to_alt.plan", "px4"): {7: (7.0, 3.5, "the loiter model, as on ArduPlane")},
    ("no_home_row.txt", "px4"): {3: (7.0, FLOOR_ARRIVAL_S, PX4_SWITCH)},
    **{(f"paper_scenario1_case{k}.plan", "px4"): {2: (8.0, FLOOR_ARRIVAL_S, PX4_SWITCH)} for k in range(1, 6)},
    ("paper_scenario2.plan", "px4"): {3: (7.0, FLOOR_ARRIVAL_S, PX4_SWITCH)},
    ("speed_changes.txt", "px4"): {9: (7.0, FLOOR_ARRIVAL_S, PX4_SWITCH)},
    ("perimeter_patrol.plan", "px4"): {1: (7.0, 3.0, PX4_SWITCH + "; it cuts the corner into each lap"),
                                       6: (FLOOR_MISS_M, 3.0, PX4_SWITCH + "; it cuts every lap short")},
    ("survey_lawnmower.plan", "px4"): {14: (FLOOR_MISS_M, 3.0, PX4_SWITCH + ": it cuts each hairpin short"),
                                       15: (7.0, 3.0, "as item 14")},
    ("px4_fixed_wing.plan", "px4"): {2: (FLOOR_MISS_M, 3.5, PX4_SWITCH + "; it cuts the loiter's exit short"),
                                     4: (FLOOR_MISS_M, 3.5, "as item 2")},
    ("do_jump_loop.waypoints", "px4"): {
        item: (20.0, 8.0, PX4_SWITCH + ": the jump back to item 2 is cut by 16 m and each pass arrives 3 s "
                                       "earlier than planned") for item in (2, 3, 4, 5, 8, 9)},
    ("ArduPilot_ardupilot__Tools_autotest_ArduPlane_Tests_DO_CHANGE_SPEED_mission.txt", "px4"): {
        item: (16.0, 5.0, PX4_SWITCH + ": the first leg's corner is cut by 12 m, the rest arrives 3-4 s early")
        for item in (1, 3, 5, 7, 8)},
    ("ArduPilot_ardupilot__Tools_autotest_ArduPlane_Tests_MainFlight_ap1.txt", "px4"): {
        1: (8.0, FLOOR_ARRIVAL_S, PX4_SWITCH),
        3: (22.0, 2.0, PX4_SWITCH + ": item 3's sharp corner is cut by 17 m"),
        5: (FLOOR_MISS_M, 6.0, "after the cut corner the vehicle is 4.5 s ahead"), 6: (FLOOR_MISS_M, 6.0, "as 5")},
    ("PX4_PX4-Autopilot__test_mavsdk_tests_fw_mission.plan", "px4"): {
        2: (FLOOR_MISS_M, 3.5, PX4_SWITCH), 3: (FLOOR_MISS_M, 3.5, PX4_SWITCH)},
    ("mavlink_MAVSDK-Python__examples_example-mission.plan", "px4"): {4: (7.0, FLOOR_ARRIVAL_S, PX4_SWITCH)},
    ("mavlink_MAVSDK__cpp_src_mavsdk_plugins_mission_raw_test_plans_mission_planner_sample.txt", "px4"): {
        1: (45.0, 12.0, "MAVSDK's multicopter test mission (waypoints 5 m apart): PX4 reports each reached from "
                        "its 52 m switch distance and never comes near"), 2: (45.0, 12.0, "as item 1")},
    ("mavlink_MAVSDK__cpp_src_mavsdk_plugins_mission_raw_test_plans_qgroundcontrol_sample.plan", "px4"): {
        2: (FLOOR_MISS_M, 32.0, "MAVSDK's multicopter test plan (waypoints 10 m apart): PX4 switches past the "
                                "loop the plan flies to reach item 2"),
        5: (8.0, FLOOR_ARRIVAL_S, PX4_SWITCH)},
    ("mavlink_qgroundcontrol__test_MissionManager_MissionPlanner.waypoints", "px4"): {
        1: (11.0, FLOOR_ARRIVAL_S, "as on ArduPlane, and PX4's early switch"), 5: (9.0, FLOOR_ARRIVAL_S, PX4_SWITCH)},
    ("fenced_survey.plan", "ardupilot"): {
        4: (8.0, FLOOR_ARRIVAL_S, "the fence holds each hairpin within 25 m of the line ends: the plan turns at the "
                                  "lateral limit into the next line's first waypoint and the saturated L1 law lags it"),
        6: (8.0, FLOOR_ARRIVAL_S, "as item 4")},
    ("fenced_survey.plan", "px4"): {9: (7.0, FLOOR_ARRIVAL_S, PX4_SWITCH)},
    ("fenced_circuit.plan", "px4"): {5: (7.0, FLOOR_ARRIVAL_S, PX4_SWITCH)},
}
REFUSALS = {
    # (file, autopilot): what the one-line refusal must say
    ("px4_fixed_wing.plan", "ardupilot"): "ArduPlane refuses it (MAV_MISSION_INVALID_PARAM4",
    ("PX4_PX4-Autopilot__test_mavsdk_tests_fw_mission.plan", "ardupilot"): "ArduPlane refuses it",
    ("takeoff_loiter_land.plan", "px4"): "item 5: PX4 refuses it (MAV_MISSION_UNSUPPORTED: MAV_CMD_NAV_LOITER_TURNS",
    ("ArduPilot_MAVProxy__MAVProxy_modules_mavproxy_fieldcheck_cmac-foamy-mission-cw.txt", "px4"):
        "DO_JUMP repeats forever (-1), which PX4 cannot hold",
}


@pytest.mark.slow
@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
@pytest.mark.parametrize("path", ALL_FILES, ids=file_id)
def test_every_mission_flies_within_the_floors(path, autopilot):
    key = (path.name, autopilot)
    if key in REFUSALS:
        with pytest.raises(WayfinderError, match=None) as refused:
            fly_mission(path, PlanningOptions(autopilot=autopilot), speedup=SPEEDUP)
        assert REFUSALS[key] in str(refused.value)
        return
    result = fly_mission(path, PlanningOptions(autopilot=autopilot), speedup=SPEEDUP)
    report = result.optimized.report
    assert report.mission_complete, report.end_reason
    assert report.waypoints
    named = EXCEPTIONS.get(key, {})
    for w in report.waypoints:
        miss_bound, arrival_bound, cause = named.get(w.seq, (FLOOR_MISS_M, FLOOR_ARRIVAL_S, "floor"))
        assert w.miss_m <= miss_bound, (key, w, cause)
        assert abs(w.arrival_error_s) <= arrival_bound, (key, w, cause)


def test_every_exception_names_a_mission_and_a_cause():
    names = {p.name for p in ALL_FILES}
    for (name, autopilot), items in EXCEPTIONS.items():
        assert autopilot in ("ardupilot", "px4")
        assert all(len(cause) > 3 for _, _, cause in items.values())
        if not name.startswith(("ArduPilot_", "PX4_", "mavlink_")):
            assert name in names, name  # our own missions are always here
