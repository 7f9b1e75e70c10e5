"""Closed loop: paper scenario 2 planned, flown on the embedded simulated vehicle, measured from telemetry.

Floors (issue 4, as they stand): no wind, every waypoint within 3 m and arrival within 0.5 s of the plan, less
lateral-acceleration energy and less cross-track error than the mission as drawn, and with a large time weight a
plan within 1 % of the minimum time through the exact waypoints (computed independently, ``tests/min_time.py``);
5 m/s wind, every waypoint within 10 m. (The floor "faster than the mission as drawn" was withdrawn: flown
fly-through, the mission as drawn cuts its corners and is already within ~0.1 s of that minimum time.)
Everything runs on loopback and ends by itself (wall-clock bounds in the recorder).
"""
from __future__ import annotations

import json
import time

import numpy as np
import pytest

from mavlink_mission.wind import Wind
from locations import file_id, MISSIONS, shape_files
from gcs_planner.planning import PlanningOptions, VehicleStart

SCENARIO2 = MISSIONS / "paper_scenario2.plan"
SPEEDUP = 200.0


# ------------------------------------------------------------------------------------------- closed loop


@pytest.fixture(scope="module")
def scenario2_no_wind():
    from gcs_planner.flight import fly_mission

    started = time.monotonic()
    result = fly_mission(SCENARIO2, speedup=SPEEDUP, compare_as_drawn=True, launch_heading_rad=0.0)  # the paper's
    wall = time.monotonic() - started
    print(f"\nscenario 2 closed loop, no wind: {wall:.2f} s wall (planning {result.planning.solve_time_s:.2f} s, "
          f"flights {result.optimized.log.wall_time_s:.2f} + {result.as_drawn.log.wall_time_s:.2f} s)")
    return result


def test_scenario2_no_wind_meets_the_waypoint_and_timing_floors(scenario2_no_wind):
    report = scenario2_no_wind.optimized.report
    assert report.mission_complete
    assert [w.seq for w in report.waypoints] == [1, 2, 3]  # as QGroundControl numbers the .plan (Mission Start 0)
    for w in report.waypoints:
        assert w.miss_m <= 3.0, w
        assert abs(w.arrival_error_s) <= 0.5, w


def _flown_arrivals(log, points_enu):
    """Seconds after launch at which the flown track comes closest to each point in turn (the track taken as
    straight between samples, finely resampled), and that closest distance: from the telemetry alone."""
    t = log.position_time_s
    fine = np.arange(t[0], t[-1], 0.005)
    east = np.interp(fine, t, log.position_enu_m[:, 0])
    north = np.interp(fine, t, log.position_enu_m[:, 1])
    arrivals, start = [], int(np.searchsorted(fine, log.launch_time_s))
    for e, n in points_enu:
        d = np.hypot(east[start:] - e, north[start:] - n)
        i = start + int(np.argmin(d))
        arrivals.append((fine[i] - log.launch_time_s, float(d[i - start])))
        start = i
    return arrivals


def test_scenario2_optimized_flies_every_waypoint_on_schedule(scenario2_no_wind):
    """Every waypoint's flown arrival within 0.5 s of the plan: flown times from the telemetry, planned times
    from the mission planned here again (the vehicle launches east, the paper's start course)."""
    from gcs_planner.missions import read_mission
    from gcs_planner.planning import plan_mission
    from mavlink_mission.geodesy import geodetic_to_enu

    mission = read_mission(SCENARIO2)
    plan = plan_mission(mission, start=VehicleStart(course_rad=0.0))
    planned = [plan.timed.schedule[plan.timed.new_seq[i]].planned_time_s for i in range(len(mission.items))]
    home = scenario2_no_wind.home
    points = [tuple(map(float, geodetic_to_enu(i.x / 1e7, i.y / 1e7, home.alt_m, home)[:2])) for i in mission.items]
    flown = _flown_arrivals(scenario2_no_wind.optimized.log, points)
    report = scenario2_no_wind.optimized.report
    assert len(flown) == len(planned) == len(report.waypoints) == 3
    for (t_flown, miss), t_planned, w in zip(flown, planned, report.waypoints):
        assert abs(t_flown - t_planned) <= 0.5, (t_flown, t_planned)
        assert miss <= 3.0
        # and the report measures the same
        assert w.flown_arrival_s == pytest.approx(t_flown, abs=0.02) and w.miss_m == pytest.approx(miss, abs=0.05)
        assert w.planned_arrival_s == pytest.approx(t_planned, abs=1e-9)
    assert planned == sorted(planned) and planned[-1] == pytest.approx(scenario2_no_wind.planning.planned_time_s)


def _roll_energy(log, t_end_s):
    """1/2 integral a^2 dt, a = g tan(roll), from launch to ``t_end_s`` after it (m^2/s^3): a^2 from the ATTITUDE
    samples, linear between them (and at both ends of the window)."""
    t = log.attitude_time_s - log.launch_time_s
    a2 = (9.80665 * np.tan(log.roll_rad)) ** 2
    grid = np.concatenate([[0.0], t[(t > 0.0) & (t < t_end_s)], [t_end_s]])
    return 0.5 * float(np.trapezoid(np.interp(grid, t, a2), grid))


def test_scenario2_optimized_turns_less_and_tracks_closer_than_as_drawn(scenario2_no_wind):
    opt, drawn = scenario2_no_wind.optimized, scenario2_no_wind.as_drawn
    assert drawn.report.mission_complete
    # lateral-acceleration energy: the report's, and recomputed here from the roll angles flown
    assert opt.report.flown_energy < drawn.report.flown_energy
    mine = [_roll_energy(run.log, run.report.flown_total_time_s) for run in (opt, drawn)]
    assert mine[0] < mine[1]
    assert mine == pytest.approx([opt.report.flown_energy, drawn.report.flown_energy], rel=0.01)
    # cross-track error to each one's own planned path (the optimized path; the straight legs as drawn)
    assert opt.report.cross_track_rms_m < drawn.report.cross_track_rms_m
    print(f"\nenergy {opt.report.flown_energy:.0f} vs {drawn.report.flown_energy:.0f} m^2/s^3 (here from roll: "
          f"{mine[0]:.0f} vs {mine[1]:.0f}); cross-track RMS {opt.report.cross_track_rms_m:.2f} vs "
          f"{drawn.report.cross_track_rms_m:.2f} m")


def test_scenario2_with_a_large_time_weight_is_within_1_percent_of_the_minimum_time():
    """The plan's time to the last waypoint at time weight 5000 against the minimum time through the exact
    waypoints on the same discretization (same start state, same n, speed and turn limit), solved by IPOPT in
    ``tests/min_time.py`` with the course at the last waypoint free: a lower bound, so also planned >= it."""
    pytest.importorskip("casadi")
    from gcs_planner.missions import read_mission
    from gcs_planner.planning import plan_mission
    from min_time import euler_rollout, minimum_time_through_waypoints

    mission = read_mission(SCENARIO2)
    fast = plan_mission(mission, PlanningOptions(time_weight=5000.0), start=VehicleStart(course_rad=0.0))
    default = plan_mission(mission, start=VehicleStart(course_rad=0.0))
    (run,) = fast.runs
    p = run.problem
    assert p.start == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)  # home, heading east
    assert np.asarray(p.waypoints) == pytest.approx(np.array([(90, 180), (360, 270), (450, 450)]), abs=0.02)
    planned = fast.timed.schedule[fast.timed.new_seq[run.target_item]].planned_time_s
    default_planned = default.timed.schedule[default.timed.new_seq[run.target_item]].planned_time_s
    best = minimum_time_through_waypoints(p.start, p.waypoints, p.nodes_per_segment, p.speed_m_s,
                                          p.accel_limit_m_s2)
    assert best.converged, best.status
    # the reference is what it claims: its controls flown by plain Euler steps pass every waypoint, within |a|
    states = euler_rollout(p.start, best.controls, best.segment_times_s, p.nodes_per_segment, p.speed_m_s)
    nodes = np.arange(1, len(p.waypoints) + 1) * p.nodes_per_segment
    assert np.hypot(*(states[nodes, :2] - np.asarray(p.waypoints)).T).max() < 1e-6
    assert np.abs(best.controls).max() <= p.accel_limit_m_s2 + 1e-6
    slack = (planned - best.total_s) / best.total_s
    print(f"\nplanned {planned:.3f} s (time weight 5000) vs minimum {best.total_s:.3f} s: {100 * slack:+.2f} %; "
          f"default time weight 50: {default_planned:.3f} s")
    assert planned >= best.total_s - 1e-3
    assert slack <= 0.01
    # the weight is what buys the time: the default plan (time weight 50) is slower
    assert default_planned > planned + 0.1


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
    assert [w["seq"] for w in data["optimized"]["waypoints"]] == [1, 2, 3]  # numbered as in the .plan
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
    code = main(["fly", str(SCENARIO2), "--speedup", str(SPEEDUP), "--wind", "5,270", "--report", str(out),
                 "--miss-threshold", "10", "--arrival-threshold", "3"])
    printed = capsys.readouterr().out
    assert "max miss" in printed
    data = json.loads(out.read_text())
    assert data["optimized"]["mission_complete"] and data["optimized"]["max_miss_m"] <= 10.0
    verdict = data["verdict"]
    assert (verdict["miss_threshold_m"], verdict["arrival_threshold_s"]) == (10.0, 3.0)
    assert code == (0 if verdict["on_plan"] else 4) and f"verdict: {verdict['text']}" in printed
    # a threshold no flight meets: the verdict says which item missed by how much, and the exit code is 4
    code = main(["fly", str(SCENARIO2), "--speedup", str(SPEEDUP), "--miss-threshold", "0.01"])
    line = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("verdict:"))
    assert code == 4 and line.startswith("verdict: OFF PLAN: item ") and "missed by" in line and "0.01 m" in line


@pytest.mark.parametrize("circuit", shape_files("circuit"), ids=file_id)
def test_a_mission_with_a_takeoff_is_flown_to_its_schedule(circuit):
    """A circuit (ours; ArduPilot's autotest Circuit when present): TAKEOFF to 80 m (no position), five
    waypoints, LAND. The plan starts after the takeoff's climb-out, so the flight keeps to the schedule from the
    first waypoint on."""
    from gcs_planner.flight import fly_mission

    report = fly_mission(circuit, speedup=SPEEDUP).optimized.report
    assert report.mission_complete
    assert len(report.waypoints) == 5
    assert max(w.miss_m for w in report.waypoints) <= 3.0
    assert max(abs(w.arrival_error_s) for w in report.waypoints) <= 1.5


def test_fly_a_vehicle_that_is_already_running():
    """``fly --connect URL``: a vehicle started elsewhere (here: a SimulatedVehicle sending to a loopback port),
    flown optimized, then as drawn by re-uploading to it."""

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


def test_a_seeded_flight_in_wind_and_gusts_measures_the_same_at_full_speed_as_at_25x():
    """The embedded vehicle at full speed (no wall-clock pacing, paced only by the ground station's TIMESYNC
    echoes) and at 25x, same seed, wind and gusts: no telemetry lost, and the same report to rounding (the
    launch falls at another simulated time, so times since the launch differ in the last bits)."""
    from gcs_planner.flight import EmbeddedVehicle, fly_plan, plan_flight

    def fly(speedup):
        vehicle = EmbeddedVehicle(speedup=speedup, wind=Wind(7.0, 200.0), gust_rms_m_s=1.5, seed=11)
        result = fly_plan(plan_flight(SCENARIO2, PlanningOptions(), vehicle))
        return result.optimized

    fast, paced = fly(0.0), fly(25.0)
    assert fast.log.lost_messages == 0 and paced.log.lost_messages == 0
    assert fast.report.mission_complete and paced.report.mission_complete
    for a, b in zip(fast.report.waypoints, paced.report.waypoints, strict=True):
        assert a.miss_m == pytest.approx(b.miss_m, rel=1e-9, abs=1e-9)
        assert a.arrival_error_s == pytest.approx(b.arrival_error_s, rel=1e-9, abs=1e-9)
    for name in ("cross_track_rms_m", "cross_track_max_m", "flown_total_time_s", "flown_energy"):
        assert getattr(fast.report, name) == pytest.approx(getattr(paced.report, name), rel=1e-9), name
    # the gusts are in the flight: another seed flies differently
    other = fly_plan(plan_flight(SCENARIO2, PlanningOptions(),
                                 EmbeddedVehicle(speedup=0.0, wind=Wind(7.0, 200.0), gust_rms_m_s=1.5, seed=12)))
    assert other.optimized.report.cross_track_rms_m != pytest.approx(fast.report.cross_track_rms_m, rel=1e-6)
