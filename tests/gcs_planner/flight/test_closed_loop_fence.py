"""Closed loop with a fence (issue 10 floors): the fenced examples flown on the embedded simulated vehicle, which
holds and enforces the uploaded fence, with no breach in no wind and in 5 m/s wind; the mission as drawn, whose
leg crosses a no-fly circle, breaches it and the verdict says so. The track is checked against the fence with
geometry computed here (``tests/fence_truth.py``), not the project's fence module."""
from __future__ import annotations

import pytest

from fence_truth import circle_clearances, polygon_clearances
from locations import MISSIONS
from mavlink_mission.wind import CALM, Wind

SPEEDUP = 200.0
WINDS = {"calm": CALM, "5 m/s from the west": Wind(5.0, 270.0)}


def track_clearance(log, zones) -> float:
    """The smallest clearance of the flown track (after the launch) from any zone, by independent geometry."""
    track = log.position_enu_m[log.position_time_s >= log.launch_time_s, :2]
    gaps = []
    for zone in zones:
        if zone.is_circle:
            gaps.append(circle_clearances(zone.center_m, zone.radius_m, zone.inclusion, track).min())
        else:
            gaps.append(polygon_clearances(zone.vertices_m, zone.inclusion, track).min())
    return float(min(gaps))


@pytest.fixture(scope="module")
def flights():
    from gcs_planner.flight import fly_mission

    out = {}
    for name in ("fenced_survey.plan", "fenced_circuit.plan"):
        for label, wind in WINDS.items():
            out[name, label] = fly_mission(MISSIONS / name, speedup=SPEEDUP, wind=wind,
                                           compare_as_drawn=name == "fenced_circuit.plan" and wind == CALM)
    return out


@pytest.mark.timeout(300)
@pytest.mark.parametrize("name", ["fenced_survey.plan", "fenced_circuit.plan"])
@pytest.mark.parametrize("wind", list(WINDS))
def test_the_optimized_flight_stays_inside_the_fence(flights, name, wind):
    result = flights[name, wind]
    run = result.optimized
    zones = run.plan.fence
    assert zones and run.report.mission_complete
    fence = run.report.fence
    truth = track_clearance(run.log, zones)
    assert truth > 0.0  # the floor: no sample of the flown track outside the fence
    assert fence.samples_outside == 0 and fence.min_clearance_m == pytest.approx(truth, abs=1e-6)
    # the vehicle held the fence it was sent and counted no breach (ArduPlane streams FENCE_STATUS)
    assert run.log.fence_reports and fence.vehicle_breaches == 0
    assert all(not r.breached for r in run.log.fence_reports)
    assert "FENCE BREACHED" not in result.verdict(miss_threshold_m=15.0, arrival_threshold_s=5.0).text


@pytest.mark.timeout(300)
def test_the_mission_as_drawn_breaches_the_no_fly_circle_and_the_verdict_says_so(flights):
    from gcs_planner.flight.report import format_report
    from gcs_planner.flight.verdict import judge

    result = flights["fenced_circuit.plan", "calm"]
    drawn = result.as_drawn
    circle = [z for z in drawn.plan.fence if z.is_circle][0]
    assert track_clearance(drawn.log, [circle]) < -20.0  # its straight leg goes through the circle
    assert drawn.report.fence.vehicle_breaches >= 1 and drawn.report.fence.samples_outside > 0
    assert any(t.text == "Polygon fence breached" for t in drawn.log.status_texts)
    verdict = judge(drawn.report)
    assert not verdict.on_plan and verdict.text.startswith("OFF PLAN: FENCE BREACHED: the vehicle reported")
    table = format_report(result)
    assert "breaches  |" in table and "fence: closest approach flown" in table
    assert "inside the fence throughout" in result.verdict(miss_threshold_m=15.0, arrival_threshold_s=5.0).text
