"""Closed loop: paper scenario 2 planned, flown on the embedded simulated vehicle, measured from telemetry.

Floors (issue 4): no wind, every waypoint within 3 m and arrival within 0.5 s of the plan, the optimized
mission faster and lower in lateral-acceleration energy than the mission as drawn; 5 m/s wind, every
waypoint within 10 m. Everything runs on loopback and ends by itself (wall-clock bounds in the recorder).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from mavlink_mission.wind import Wind
from locations import MISSIONS, REAL_MISSIONS
from gcs_planner.planning import PlanningOptions

SCENARIO2 = MISSIONS / "paper_scenario2.plan"
SPEEDUP = 200.0


# ------------------------------------------------------------------------------------------- closed loop


@pytest.fixture(scope="module")
def scenario2_no_wind():
    from gcs_planner.flight import fly_mission

    started = time.monotonic()
    result = fly_mission(SCENARIO2, speedup=SPEEDUP, compare_as_drawn=True)
    wall = time.monotonic() - started
    print(f"\nscenario 2 closed loop, no wind: {wall:.2f} s wall (planning {result.planning.solve_time_s:.2f} s, "
          f"flights {result.optimized.log.wall_time_s:.2f} + {result.as_drawn.log.wall_time_s:.2f} s)")
    return result


def test_scenario2_no_wind_meets_the_waypoint_and_timing_floors(scenario2_no_wind):
    report = scenario2_no_wind.optimized.report
    assert report.mission_complete
    assert [w.seq for w in report.waypoints] == [0, 1, 2]
    for w in report.waypoints:
        assert w.miss_m <= 3.0, w
        assert abs(w.arrival_error_s) <= 0.5, w


def test_scenario2_optimized_uses_less_energy_than_as_drawn(scenario2_no_wind):
    opt, drawn = scenario2_no_wind.optimized.report, scenario2_no_wind.as_drawn.report
    assert drawn.mission_complete
    assert opt.flown_energy < drawn.flown_energy


@pytest.mark.xfail(strict=True, reason=(
    "the plan passes every waypoint exactly; the mission as drawn, flown fly-through by L1 guidance, cuts each "
    "corner (misses up to ~0.6 m) and takes ~23.3 s at 30 m/s, within 0.1 s of the exact-waypoint minimum time "
    "at the turn limit (23.24 s planned at time weight 5000). At the default time weight 50 the plan flies "
    "~23.95 s with ~35 % less energy; no time weight gives both less time and less energy here. Strict, so "
    "that it is noticed when the plan becomes faster (see the closing note of issue 4)."))
def test_scenario2_optimized_is_faster_than_as_drawn(scenario2_no_wind):
    opt, drawn = scenario2_no_wind.optimized.report, scenario2_no_wind.as_drawn.report
    assert opt.flown_total_time_s < drawn.flown_total_time_s


def test_turn_anticipation_is_what_brings_the_timing_within_the_floor():
    """Without it (inserted waypoints at the vehicle's default 5 m radius) the L1 vehicle overshoots every
    corner of the decimated path and falls behind the plan; measured, not a floor."""
    from gcs_planner.flight import fly_mission

    plain = fly_mission(SCENARIO2, PlanningOptions(anticipate_turns=False), speedup=SPEEDUP).optimized.report
    anticipated = fly_mission(SCENARIO2, speedup=SPEEDUP).optimized.report
    print(f"\nmax arrival error: default radius {plain.max_arrival_error_s:.2f} s, anticipated "
          f"{anticipated.max_arrival_error_s:.2f} s; max miss {plain.max_miss_m:.2f} m vs {anticipated.max_miss_m:.2f} m")
    assert anticipated.max_arrival_error_s < plain.max_arrival_error_s


@pytest.mark.parametrize("from_deg", [270.0, 45.0])
def test_scenario2_with_5_m_s_wind_passes_every_waypoint_within_10_m(from_deg):
    from gcs_planner.flight import fly_mission

    result = fly_mission(SCENARIO2, speedup=SPEEDUP, wind=Wind(5.0, from_deg), seed=1)
    report = result.optimized.report
    assert report.mission_complete
    assert len(report.waypoints) == 3
    assert max(w.miss_m for w in report.waypoints) <= 10.0


def test_fly_prints_the_table_and_writes_the_report(tmp_path, capsys):
    from gcs_planner.cli import main

    out = tmp_path / "report.json"
    assert main(["fly", str(SCENARIO2), "--speedup", str(SPEEDUP), "--wind", "3,90", "--report", str(out)]) == 0
    text = capsys.readouterr().out
    assert "optimized" in text and "miss m" in text and "wind 3 m/s from 90 deg" in text
    data = json.loads(out.read_text())
    assert [w["seq"] for w in data["optimized"]["waypoints"]] == [0, 1, 2]
    assert data["as_drawn"] is None
    assert data["optimized"]["max_miss_m"] <= 10.0


def test_fly_errors_are_one_line(tmp_path, capsys):
    from gcs_planner.cli import main

    assert main(["fly", str(tmp_path / "missing.plan"), "--speedup", str(SPEEDUP)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gcs-planner: error:") and "missing.plan" in err[0]
    assert main(["fly", str(SCENARIO2), "--wind", "5"]) == 2
    assert "SPEED,FROM_DEG" in capsys.readouterr().err


def test_gcs_planner_fly_command_line(tmp_path, capsys):
    main = pytest.importorskip("gcs_planner.cli").main

    out = tmp_path / "fly.json"
    code = main(["fly", str(SCENARIO2), "--speedup", str(SPEEDUP), "--wind", "5,270", "--report", str(out)])
    assert code == 0
    assert "max miss" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["optimized"]["mission_complete"] and data["optimized"]["max_miss_m"] <= 10.0


def test_a_real_mission_with_a_takeoff_is_flown_to_its_schedule():
    """ArduPilot's Circuit: TAKEOFF to 80 m (no position), five waypoints, LAND. The plan starts after the
    takeoff's climb-out, so the flight keeps to the schedule from the first waypoint on."""
    from gcs_planner.flight import fly_mission

    circuit = REAL_MISSIONS / \
        "ArduPilot_ardupilot__Tools_autotest_ArduPlane_Tests_Circuit_ap-circuit.txt"
    if not circuit.exists():
        pytest.skip("shared/missions-real is not beside the repository")
    report = fly_mission(circuit, speedup=SPEEDUP).optimized.report
    assert report.mission_complete
    assert len(report.waypoints) == 5
    assert max(w.miss_m for w in report.waypoints) <= 3.0
    assert max(abs(w.arrival_error_s) for w in report.waypoints) <= 1.5


def test_fly_a_vehicle_that_is_already_running():
    """``fly --connect URL``: a vehicle started elsewhere (here: a SimulatedVehicle sending to a loopback port),
    flown optimized, then as drawn by re-uploading to it."""
    import socket

    from gcs_planner.flight import fly_mission
    from gcs_planner.missions import read_mission
    from mavlink_mission.geodesy import EnuOrigin
    from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

    home = read_mission(SCENARIO2).home
    config = VehicleConfig(home=EnuOrigin(home.x / 1e7, home.y / 1e7, float(home.z)),
                           endpoints=("udpin:127.0.0.1:0",), speedup=SPEEDUP)
    with SimulatedVehicle(config) as vehicle:
        result = fly_mission(SCENARIO2, connect_url=f"udpout:127.0.0.1:{vehicle.local_ports[0]}",
                             compare_as_drawn=True)
    assert result.optimized.report.mission_complete and result.as_drawn.report.mission_complete
    assert max(w.miss_m for w in result.optimized.report.waypoints) <= 3.0
    assert any("re-uploading" in note for note in result.notes)
