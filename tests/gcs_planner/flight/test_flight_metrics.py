"""Flight metrics and launch detection on synthetic tracks with known answers (no network)."""
from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from gcs_planner.flight.errors import FlightError
from gcs_planner.flight.metrics import (
    accel_from_roll,
    accel_from_track,
    closest_approach,
    distances_to_polyline,
    ENERGY_FROM_ATTITUDE,
    flight_metrics,
    PlannedFlight,
    PlannedPath,
    trapezoid_energy,
)
from gcs_planner.flight.recording import FlightEvent, FlightLog, launch_time
from mavlink_mission.geodesy import EnuOrigin



# ------------------------------------------------------------------------------------------- synthetic


def straight_log(offset_m: float = 2.0, speed: float = 30.0, rate_hz: float = 10.0, duration: float = 10.0,
                 t_boot: float = 5.0, roll: float = 0.0) -> FlightLog:
    """A vehicle still at (0, offset) until t_boot, then flying east along y = offset at ``speed``."""
    still = np.arange(0.0, t_boot, 1.0 / rate_hz)
    # first moving sample 0.04 s after the launch instant (between two samples)
    moving = t_boot + 0.04 + np.arange(0.0, duration, 1.0 / rate_hz)
    t = np.concatenate([still, moving])
    x = np.concatenate([np.zeros_like(still), speed * (moving - t_boot)])
    pos = np.column_stack([x, np.full_like(t, offset_m), np.zeros_like(t)])
    vel = np.column_stack([np.concatenate([np.zeros_like(still), np.full_like(moving, speed)]), np.zeros_like(t)])
    return FlightLog(
        origin=EnuOrigin(0.0, 0.0, 0.0), position_time_s=t, position_enu_m=pos, ground_velocity_m_s=vel,
        attitude_time_s=t, roll_rad=np.full_like(t, roll), airspeed_time_s=t, airspeed_m_s=np.full_like(t, speed),
        reached=(), current=(), launch_time_s=launch_time(t, pos[:, :2], vel), complete=True,
        end_reason="mission complete", wall_time_s=0.1, messages=len(t),
    )


def straight_plan(waypoints_x=(60.0, 150.0, 240.0), speed: float = 30.0) -> PlannedFlight:
    wps = np.array([[x, 0.0] for x in waypoints_x])
    path = np.array([[0.0, 0.0], [waypoints_x[-1], 0.0]])
    return PlannedFlight(
        label="synthetic", waypoint_seqs=tuple(range(len(wps))), item_seqs=tuple(range(len(wps))),
        waypoints_enu_m=wps, planned_arrival_s=wps[:, 0] / speed,
        runs=(PlannedPath(path, path[:, 0] / speed, tuple(range(len(wps)))),), planned_energy=0.0,
    )


def test_closest_approach_interpolates_between_samples():
    track = np.array([[0.0, 2.0], [10.0, 2.0], [20.0, 2.0]])
    miss, t, i = closest_approach(track, np.array([0.0, 1.0, 2.0]), np.array([13.0, 0.0]))
    assert miss == pytest.approx(2.0)
    assert t == pytest.approx(1.3)
    assert i == 1


def test_closest_approach_of_a_point_beyond_the_track_is_its_end():
    miss, t, _ = closest_approach(np.array([[0.0, 0.0], [3.0, 4.0]]), np.array([0.0, 1.0]), np.array([6.0, 8.0]))
    assert (miss, t) == (pytest.approx(5.0), pytest.approx(1.0))


def test_distances_to_polyline():
    line = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0]])
    points = np.array([[50.0, 2.0], [103.0, 50.0], [-3.0, -4.0], [110.0, 110.0]])
    np.testing.assert_allclose(distances_to_polyline(points, line), [2.0, 3.0, 5.0, math.hypot(10.0, 10.0)])


def test_distances_to_polyline_through_the_k_d_tree_are_the_brute_force_ones(monkeypatch):
    """Large inputs go through the k-d tree of polyline pieces: exactly the distances of a plain loop over every
    segment, on random weaving polylines with long and short segments."""
    import gcs_planner.flight.metrics as metrics

    monkeypatch.setattr(metrics, "ALL_PAIRS_LIMIT", 0)
    rng = np.random.default_rng(3)
    for count in (2, 7, 400):
        line = np.cumsum(rng.normal(0.0, 60.0, (count, 2)), axis=0)
        points = rng.uniform(line.min(axis=0) - 80.0, line.max(axis=0) + 80.0, (500, 2))
        brute = []
        for p in points:
            best = math.inf
            for a, b in zip(line[:-1], line[1:]):
                ab = b - a
                u = min(max(float((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0), 1.0)
                best = min(best, float(np.hypot(*(p - (a + u * ab)))))
            brute.append(best)
        np.testing.assert_allclose(distances_to_polyline(points, line), brute, atol=1e-9)


@pytest.mark.parametrize("seed, lengths", [(0, [3.0]), (1, [3.0] * 30 + [40.0]), (2, [3.0, 3.0, 3.0, 150.0]),
                                           (3, [0.0, 3.0, 4.5])])
def test_distances_to_a_long_polyline_are_those_to_every_segment(seed, lengths):
    """The k-d tree search gives the brute force's distances: dense wandering paths, some with long straight
    segments or repeated vertices, and points on them, near them, far from them and beyond their ends."""
    from gcs_planner.flight.metrics import _all_pairs

    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(0.0, 0.15, 1500))
    steps = np.column_stack([np.cos(heading), np.sin(heading)]) * rng.choice(lengths, 1500)[:, None]
    path = np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
    near = path[rng.integers(0, len(path), 2000)] + rng.normal(0.0, 8.0, (2000, 2))
    far = rng.uniform(path.min(axis=0) - 500.0, path.max(axis=0) + 500.0, (500, 2))
    points = np.vstack([near, far, path[:3], path[-3:]])
    np.testing.assert_allclose(distances_to_polyline(points, path), _all_pairs(points, path[:-1], path[1:]),
                               rtol=0, atol=1e-9)


def test_launch_time_is_moved_back_to_the_last_stationary_sample():
    log = straight_log()
    assert log.launch_time_s == pytest.approx(5.0, abs=1e-9)


def test_launch_time_already_moving_and_never_moving():
    t = np.array([1.0, 1.1])
    assert launch_time(t, np.zeros((2, 2)), np.array([[30.0, 0.0], [30.0, 0.0]])) == 1.0
    assert math.isnan(launch_time(t, np.zeros((2, 2)), np.zeros((2, 2))))


def test_metrics_of_a_straight_track_offset_by_2_m():
    report = flight_metrics(straight_plan(), straight_log(offset_m=2.0))
    assert [w.miss_m for w in report.waypoints] == pytest.approx([2.0, 2.0, 2.0])
    # flown exactly on schedule: the arrival times equal the plan to the interpolation's precision
    assert [w.arrival_error_s for w in report.waypoints] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    assert report.cross_track_rms_m == pytest.approx(2.0)
    assert report.cross_track_max_m == pytest.approx(2.0)
    assert report.flown_total_time_s == pytest.approx(8.0)
    assert report.flown_energy == pytest.approx(0.0)
    assert report.energy_source == ENERGY_FROM_ATTITUDE
    # the JSON report (strict JSON: NaN is null) holds the same values, known from the construction: waypoints
    # at x = 60, 150, 240 m reached at x / 30 m/s after the launch, 2 m abeam, planned at the same times
    data = json.loads(json.dumps(report.to_dict(), allow_nan=False))
    assert [(w["seq"], w["east_m"], w["north_m"]) for w in data["waypoints"]] == [(0, 60.0, 0.0), (1, 150.0, 0.0),
                                                                                   (2, 240.0, 0.0)]
    assert [w["flown_arrival_s"] for w in data["waypoints"]] == pytest.approx([2.0, 5.0, 8.0])
    assert [w["planned_arrival_s"] for w in data["waypoints"]] == pytest.approx([2.0, 5.0, 8.0])
    assert [w["arrival_error_s"] for w in data["waypoints"]] == pytest.approx([0.0] * 3, abs=1e-9)
    assert [w["miss_m"] for w in data["waypoints"]] == pytest.approx([2.0] * 3)
    assert (data["max_miss_m"], data["max_arrival_error_s"]) == (pytest.approx(2.0), pytest.approx(0.0, abs=1e-9))
    assert (data["cross_track_rms_m"], data["cross_track_max_m"]) == (pytest.approx(2.0), pytest.approx(2.0))
    assert (data["planned_total_time_s"], data["flown_total_time_s"]) == (pytest.approx(8.0), pytest.approx(8.0))
    assert data["flown_energy"] == pytest.approx(0.0) and data["flown_energy_from_track"] == pytest.approx(0.0)
    assert data["samples"] == 150 and data["mission_complete"] is True  # 5 s still + 10 s moving at 10 Hz
    nan_plan = PlannedFlight(**{**straight_plan().__dict__, "planned_energy": math.nan})
    assert flight_metrics(nan_plan, straight_log()).to_dict()["planned_energy"] is None


def test_cross_track_of_a_weaving_track_is_the_rms_of_its_offsets():
    """A track weaving y = 3 sin(pi (t - 5)) m about the planned straight line y = 0: the cross-track RMS and
    maximum are those of |y| over the samples from launch to the last waypoint, computed here directly."""
    still = np.arange(0.0, 5.0, 0.1)
    moving = 5.0 + 0.04 + np.arange(0.0, 10.0, 0.1)
    t = np.concatenate([still, moving])
    x = np.concatenate([np.zeros_like(still), 30.0 * (moving - 5.0)])
    y = np.concatenate([np.zeros_like(still), 3.0 * np.sin(math.pi * (moving - 5.0))])
    vy = np.concatenate([np.zeros_like(still), 3.0 * math.pi * np.cos(math.pi * (moving - 5.0))])
    vx = np.concatenate([np.zeros_like(still), np.full_like(moving, 30.0)])
    pos, vel = np.column_stack([x, y, np.zeros_like(t)]), np.column_stack([vx, vy])
    base = straight_log()
    log = FlightLog(**{**base.__dict__, "position_time_s": t, "position_enu_m": pos, "ground_velocity_m_s": vel,
                       "attitude_time_s": t, "roll_rad": np.zeros_like(t), "airspeed_time_s": t,
                       "airspeed_m_s": np.full_like(t, 30.0), "launch_time_s": launch_time(t, pos[:, :2], vel)})
    report = flight_metrics(straight_plan(), log)
    assert log.launch_time_s == pytest.approx(5.0, abs=1e-3)
    end = log.launch_time_s + report.flown_total_time_s
    assert report.flown_total_time_s == pytest.approx(8.0, abs=0.05)  # x = 240 m at 8 s, where y crosses 0
    inside = (t >= log.launch_time_s) & (t <= end)
    assert report.cross_track_rms_m == pytest.approx(float(np.sqrt(np.mean(y[inside] ** 2))), rel=1e-9)
    assert report.cross_track_max_m == pytest.approx(float(np.abs(y[inside]).max()), rel=1e-9)
    assert report.cross_track_rms_m == pytest.approx(3.0 / math.sqrt(2.0), rel=0.03)  # a sine's RMS
    assert [w.miss_m for w in report.waypoints] == pytest.approx([0.0] * 3, abs=0.5)  # y crosses 0 at each one


def test_late_flight_shows_as_arrival_error():
    log = straight_log(speed=25.0)
    report = flight_metrics(straight_plan(speed=30.0), log)
    assert [w.arrival_error_s for w in report.waypoints] == pytest.approx([60 / 25 - 2, 150 / 25 - 5, 240 / 25 - 8])


def test_energy_of_a_constant_bank():
    roll = math.radians(30.0)
    report = flight_metrics(straight_plan(), straight_log(roll=roll))
    a = 9.80665 * math.tan(roll)
    assert report.flown_energy == pytest.approx(0.5 * a * a * 8.0, rel=1e-9)


def test_accelerations_from_roll_and_from_a_circular_track():
    assert accel_from_roll(np.array([math.atan(1.0)]))[0] == pytest.approx(9.80665)
    speed, radius = 30.0, 60.0
    t = np.arange(0.0, 10.0, 0.1)
    course = math.pi / 2 + speed / radius * t
    vel = speed * np.column_stack([np.cos(course), np.sin(course)])
    np.testing.assert_allclose(accel_from_track(t, vel), speed**2 / radius, rtol=1e-9)
    assert trapezoid_energy(t, np.full_like(t, 2.0), 1.05, 3.05) == pytest.approx(0.5 * 4.0 * 2.0)


def test_reached_report_bounds_the_search_to_the_first_pass():
    """A track that comes back closer later (a loop) is measured at the pass the vehicle reported."""
    t = np.arange(0.0, 20.0, 0.1)
    x = np.where(t < 10.0, 30.0 * t, 300.0 - 30.0 * (t - 10.0))
    y = np.where(t < 10.0, 3.0, 1.0)
    pos = np.column_stack([x, y, np.zeros_like(t)])
    vel = np.column_stack([np.gradient(x, t), np.zeros_like(t)])
    base = straight_log()
    log = FlightLog(origin=base.origin, position_time_s=t, position_enu_m=pos, ground_velocity_m_s=vel,
                    attitude_time_s=t, roll_rad=np.zeros_like(t), airspeed_time_s=t,
                    airspeed_m_s=np.full_like(t, 30.0), reached=(FlightEvent(1.9, 0),), current=(),
                    launch_time_s=0.0, complete=True, end_reason="", wall_time_s=0.0, messages=0)
    report = flight_metrics(straight_plan(waypoints_x=(60.0,)), log)
    assert report.waypoints[0].miss_m == pytest.approx(3.0)
    assert report.waypoints[0].flown_arrival_s == pytest.approx(2.0)


def test_a_log_without_launch_is_refused():
    log = straight_log(duration=0.0)
    with pytest.raises(FlightError, match="never moved"):
        flight_metrics(straight_plan(), log)


def test_run_window_starts_when_the_vehicle_reports_the_runs_first_item():
    """Energy and cross-track count only while the vehicle flies the run (here: from t = 7 s, item 3)."""
    base = straight_log(roll=math.radians(20.0))
    log = FlightLog(**{**base.__dict__, "current": (FlightEvent(1.0, 0), FlightEvent(7.0, 3), FlightEvent(9.0, 4))})
    plan = straight_plan()
    plan = PlannedFlight(**{**plan.__dict__, "runs": (PlannedPath(**{**plan.runs[0].__dict__, "first_item_seq": 3}),)})
    a = 9.80665 * math.tan(math.radians(20.0))
    report = flight_metrics(plan, log)
    assert report.flown_energy == pytest.approx(0.5 * a * a * (13.0 - 7.0))
    plan0 = PlannedFlight(**{**plan.__dict__, "runs": (PlannedPath(**{**plan.runs[0].__dict__, "first_item_seq": 0}),)})
    assert flight_metrics(plan0, log).flown_energy == pytest.approx(0.5 * a * a * 8.0)


def circuit_log(passes: int = 2, radius: float = 100.0, speed: float = 30.0, rate_hz: float = 10.0,
                gap_m: float = 0.0) -> FlightLog:
    """A vehicle circling (0, 0) at ``radius`` counter-clockwise from (radius, 0) for ``passes`` laps; on the
    first lap it passes ``gap_m`` wide of the circle (outside) near the north point."""
    lap_s = 2 * math.pi * radius / speed
    t = np.arange(0.0, passes * lap_s, 1.0 / rate_hz)
    angle = speed * t / radius
    wide = np.where((t < lap_s) & (np.abs(np.sin(angle) - 1.0) < 0.05), gap_m, 0.0)
    r = radius + wide
    pos = np.column_stack([r * np.cos(angle), r * np.sin(angle), np.zeros_like(t)])
    vel = np.column_stack([-speed * np.sin(angle), speed * np.cos(angle)])
    return FlightLog(
        origin=EnuOrigin(0.0, 0.0, 0.0), position_time_s=t, position_enu_m=pos, ground_velocity_m_s=vel,
        attitude_time_s=t, roll_rad=np.zeros_like(t), airspeed_time_s=t, airspeed_m_s=np.full_like(t, speed),
        reached=(), current=(), launch_time_s=0.0, complete=True, end_reason="mission complete", wall_time_s=0.1,
        messages=len(t),
    )


def test_a_lost_reached_report_does_not_match_a_later_pass_of_a_loop():
    """Two laps of a loop; the first lap passes the north waypoint 4 m wide and its MISSION_ITEM_REACHED was
    lost on the link. Each visit is matched to its own lap: the first keeps its 4 m miss at its own time,
    the second lap's 0 m is not taken for it."""
    radius, speed = 100.0, 30.0
    lap_s = 2 * math.pi * radius / speed
    log = circuit_log(gap_m=4.0)
    north, west = (0.0, radius), (-radius, 0.0)
    planned = np.array([0.25, 0.5, 1.25, 1.5]) * lap_s
    plan = PlannedFlight(label="loop", waypoint_seqs=(1, 2, 1, 2), item_seqs=(1, 2, 1, 2),
                         waypoints_enu_m=np.array([north, west, north, west]), planned_arrival_s=planned,
                         runs=(), visits=(1, 1, 2, 2))
    report = flight_metrics(plan, log)
    first, _, second, _ = report.waypoints
    assert first.visit == 1 and first.miss_m == pytest.approx(4.0, abs=0.05)
    assert first.flown_arrival_s == pytest.approx(0.25 * lap_s, abs=0.2)
    assert second.visit == 2 and second.miss_m < 0.05
    assert second.flown_arrival_s == pytest.approx(1.25 * lap_s, abs=0.2)


# ------------------------------------------------------------------------------------------- fence


def _square_zone(east_limit: float):
    from mavlink_mission.fence import FenceZone

    return FenceZone(1, True, (0, 1, 2, 3), vertices_m=np.array(
        [(-100.0, -50.0), (east_limit, -50.0), (east_limit, 50.0), (-100.0, 50.0)]))


def test_fence_flight_counts_the_track_outside_and_the_vehicle_reports():
    """The straight track (y = 2 m, east at 30 m/s from t = 5 s, 10 s) against a square ending 150 m east: it leaves
    at x = 150, 5 s after the launch, and stays out for the remaining ~5 s (about 50 samples at 10 Hz)."""
    from gcs_planner.flight.metrics import vehicle_breaches
    from gcs_planner.flight.recording import FenceReport, StatusText
    from gcs_planner.flight.verdict import judge

    reports = (FenceReport(4.0, False, 3, 0, 1.0), FenceReport(9.0, False, 3, 0, 1.0),
               FenceReport(11.0, True, 4, 3, 10.1))  # a count of 3 from before this flight
    log = replace(straight_log(), fence_reports=reports)
    plan = replace(straight_plan(), fence=(_square_zone(150.0),))
    fence = flight_metrics(plan, log).fence
    x = log.position_enu_m[:, 0]
    after = log.position_time_s >= log.launch_time_s
    outside = after & (x > 150.0)
    assert fence.samples_outside == int(np.count_nonzero(outside)) and fence.excursions == 1
    assert fence.time_outside_s == pytest.approx(0.1 * np.count_nonzero(outside) - 0.1, abs=0.11)
    ((zone, gap),) = fence.clearances_m
    assert gap == pytest.approx(150.0 - x[after].max(), abs=1e-9)
    assert fence.vehicle_breaches == 1 and fence.vehicle_source == "FENCE_STATUS"
    verdict = judge(flight_metrics(plan, log), 10.0, 10.0)
    assert not verdict.on_plan and "FENCE BREACHED: the vehicle reported 1 breach; the track left it 1 time" in verdict.text
    # a vehicle without FENCE_STATUS (PX4): its breach STATUSTEXTs after the launch count, other texts do not
    texts = (StatusText(2.0, 2, "Geofence violation"), StatusText(11.0, 2, "Geofence violation"),
             StatusText(12.0, 6, "Mission finished"))
    assert vehicle_breaches(replace(log, fence_reports=(), status_texts=texts), log.launch_time_s) == (1, "STATUSTEXT")
    assert vehicle_breaches(replace(log, fence_reports=()), log.launch_time_s) == (None, "")


def test_a_flight_inside_the_fence_is_on_plan_and_says_how_close_it_came():
    from gcs_planner.flight.verdict import judge

    log = straight_log()
    plan = replace(straight_plan(), fence=(_square_zone(400.0),))
    report = flight_metrics(plan, log)
    assert report.fence.samples_outside == 0 and report.fence.excursions == 0 and not report.fence.breached
    assert report.fence.min_clearance_m == pytest.approx(50.0 - 2.0)  # the north/south sides, 48 m off y = 2
    assert report.fence.vehicle_breaches is None
    verdict = judge(report, 10.0, 10.0)
    assert verdict.on_plan and "inside the fence throughout (closest 48.0 m)" in verdict.text
    assert flight_metrics(straight_plan(), log).fence is None  # no fence, nothing said of one
def test_a_position_sample_stamped_as_the_last_one_replaces_it():
    """The vehicle's launch sample can share its millisecond with the tube's last: the later state is kept, so the
    track has strictly increasing times (and the launch is that sample's time)."""
    from types import SimpleNamespace

    from gcs_planner.flight.recording import _Recorder

    def gpi(ms, vx):
        return SimpleNamespace(get_type=lambda: "GLOBAL_POSITION_INT", get_srcSystem=lambda: 1,
                               get_srcComponent=lambda: 1, time_boot_ms=ms, lat=0, lon=0, alt=0, vx=vx, vy=0)

    rec = _Recorder(1, 1, 0, EnuOrigin(0.0, 0.0, 0.0))
    for ms, vx in ((900, 0), (1000, 0), (1000, 3000), (1100, 3000)):
        rec(None, gpi(ms, vx))
    log = rec.log(True, "mission complete", 0.1, lost_messages=2)
    assert log.position_time_s.tolist() == [0.9, 1.0, 1.1]
    assert log.ground_velocity_m_s[:, 1].tolist() == [0.0, 30.0, 30.0]
    assert log.launch_time_s == 1.0 and log.lost_messages == 2
