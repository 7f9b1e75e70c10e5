"""Holding the schedule in flight: the airspeed asked for, the items steered to, the commands sent (a recording
connection), and the survey flown on both embedded autopilots with and without the hold."""
from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as m2

from gcs_planner.cli import main
from gcs_planner.flight import fly_mission
from gcs_planner.flight.schedule_hold import HoldOptions, HoldTarget, ScheduleHold, airspeed_ask, hold_targets
from gcs_planner.missions import read_mission
from gcs_planner.planning import PlanningOptions, plan_mission
from locations import MISSIONS

SURVEY = MISSIONS / "survey_lawnmower.plan"
TARGET = HoldTarget(planned_time_s=100.0, xy=(1000.0, 0.0), airspeed_m_s=25.0)


def test_late_asks_faster_early_slower_and_never_beyond_the_limit():
    options = HoldOptions(horizon_s=10.0, max_change=0.15)
    on_time, late = airspeed_ask(TARGET, 60.0, (0.0, 0.0), 25.0, options)  # 1000 m at 25 m/s: arrives at 100 s
    assert on_time == 25.0 and late == pytest.approx(0.0)
    ask, late = airspeed_ask(TARGET, 61.0, (0.0, 0.0), 25.0, options)
    assert late == pytest.approx(1.0) and ask == pytest.approx(25.0 * 1.1, abs=0.051)
    ask, late = airspeed_ask(TARGET, 59.5, (0.0, 0.0), 25.0, options)
    assert late == pytest.approx(-0.5) and ask == pytest.approx(25.0 * 0.95, abs=0.051)  # to 0.1 m/s
    assert airspeed_ask(TARGET, 90.0, (0.0, 0.0), 25.0, options)[0] == pytest.approx(25.0 * 1.15, abs=0.051)
    assert airspeed_ask(TARGET, 0.0, (0.0, 0.0), 25.0, options)[0] == pytest.approx(25.0 * 0.85, abs=0.051)
    # a headwind: 20 m/s over the ground at the same airspeed is late, so faster
    assert airspeed_ask(TARGET, 60.0, (0.0, 0.0), 20.0, options)[0] > 25.0


def test_the_hold_steers_to_the_first_pass_waypoints_at_the_airspeed_the_mission_sets_there():
    plan = plan_mission(read_mission(SURVEY))
    origin = plan.runs[0].origin
    targets = hold_targets(plan.timed, origin, plan.route.cruise_m_s)
    items = plan.timed.mission.items
    waypoints = [seq for seq, item in enumerate(items) if item.command == m2.MAV_CMD_NAV_WAYPOINT]
    assert set(targets) == set(waypoints) and len(targets) > 20
    assert {t.airspeed_m_s for t in targets.values()} == {25.0}  # the survey's DO_CHANGE_SPEED
    times = [targets[seq].planned_time_s for seq in sorted(targets)]
    assert times == sorted(times) and times[0] > 0.0
    row = plan.timed.schedule[waypoints[3]]
    east, north, _ = origin.point_to_enu(row.lat_deg, row.lon_deg, origin.alt_m)
    assert targets[waypoints[3]].xy == pytest.approx((east, north))


class RecordingConnection:
    """What a pymavlink connection's ``mav.command_long_send`` was given."""

    def __init__(self) -> None:
        self.sent: list[tuple] = []
        self.mav = self

    def command_long_send(self, *args) -> None:
        self.sent.append(args)


def test_commands_are_paced_restored_off_target_and_stopped_after_refusals():
    conn = RecordingConnection()
    hold = ScheduleHold({3: TARGET}, HoldOptions(period_s=1.0, min_step_m_s=0.1, max_refusals=2))
    hold.step(conn, 1, 1, now_s=60.0, launch_s=0.0, seq=3, xy=(0.0, 0.0), ground_speed_m_s=25.0)
    assert conn.sent == []  # on time: nothing to ask
    hold.step(conn, 1, 1, now_s=61.0, launch_s=0.0, seq=3, xy=(0.0, 0.0), ground_speed_m_s=25.0)
    (sent,) = conn.sent
    assert sent[:4] == (1, 1, m2.MAV_CMD_DO_CHANGE_SPEED, 0) and sent[4] == 0.0 and sent[5] == pytest.approx(27.5)
    assert sent[6] == -1.0  # throttle unchanged
    hold.step(conn, 1, 1, now_s=61.5, launch_s=0.0, seq=3, xy=(0.0, 0.0), ground_speed_m_s=20.0)
    assert len(conn.sent) == 1  # within the period
    hold.step(conn, 1, 1, now_s=62.1, launch_s=0.0, seq=3, xy=(0.0, 0.0), ground_speed_m_s=25.0)
    assert len(conn.sent) == 2 and conn.sent[-1][5] == pytest.approx(25.0 * 1.15, abs=0.051)  # 2.1 s late: +15 % at most
    hold.step(conn, 1, 1, now_s=63.2, launch_s=0.0, seq=4, xy=(0.0, 0.0), ground_speed_m_s=25.0)
    assert len(conn.sent) == 3 and conn.sent[-1][5] == 25.0  # off the steered items: the mission's airspeed again
    hold.step(conn, 1, 1, now_s=64.3, launch_s=0.0, seq=4, xy=(0.0, 0.0), ground_speed_m_s=25.0)
    assert len(conn.sent) == 3  # given back once
    refused = m2.MAVLink_command_ack_message(m2.MAV_CMD_DO_CHANGE_SPEED, m2.MAV_RESULT_FAILED, 0, 0, 255, 190)
    hold(None, refused)
    hold(None, refused)
    hold.step(conn, 1, 1, now_s=70.0, launch_s=0.0, seq=3, xy=(0.0, 0.0), ground_speed_m_s=25.0)
    report = hold.report()
    assert len(conn.sent) == 3 and report.refused == 2 and "refused 2 speed commands (MAV_RESULT_FAILED)" in \
        report.stopped
    assert report.commands == 3 and report.largest_change_m_s == pytest.approx(3.75, abs=0.051)
    untimed = ScheduleHold({3: TARGET})
    untimed.step(conn, 1, 1, now_s=61.0, launch_s=math.nan, seq=3, xy=(0.0, 0.0), ground_speed_m_s=25.0)
    assert len(conn.sent) == 3  # not launched yet: nothing to hold to


@pytest.mark.slow
@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_the_survey_holds_its_schedule_in_flight(autopilot):
    """The survey drifts off its schedule when the timed mission flies alone (ArduPlane 0.66 s late by the end,
    PX4 2.2 s early); with the hold every waypoint is within 0.4 s of it and a third of the drift at most, and
    no further off the path."""
    options = PlanningOptions(autopilot=autopilot)
    alone = fly_mission(SURVEY, options, speedup=100.0).optimized
    held = fly_mission(SURVEY, options, speedup=100.0, hold=HoldOptions()).optimized
    assert alone.hold is None and held.hold.commands > 10 and held.hold.refused == 0 and held.hold.stopped is None
    assert alone.report.max_arrival_error_s > 0.5
    assert held.report.max_arrival_error_s < min(0.4, alone.report.max_arrival_error_s / 3.0)
    assert held.report.max_miss_m < alone.report.max_miss_m + 0.5
    assert held.report.mission_complete


@pytest.mark.slow
def test_fly_hold_schedule_says_what_it_did(capsys):
    code = main(["fly", str(SURVEY), "--speedup", "100", "--hold-schedule"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "schedule hold: " in out and " airspeed commands (largest change " in out and ", 0 refused" in out
