"""A timed mission holds its schedule in the wind: planned for the wind (given, or the one the vehicle reports),
flown on the embedded vehicle in that wind. Legs are checked one by one (flown time of each leg against its
planned time), waypoints by their miss distance; a still-air plan in the same wind, beside, does not hold."""
from __future__ import annotations

import json

import pytest

from gcs_planner.cli import main
from gcs_planner.flight import fly_mission
from gcs_planner.planning import PlanningOptions
from locations import MISSIONS, OWN_FILES, file_id
from mavlink_mission.wind import Wind

SCENARIO2 = MISSIONS / "paper_scenario2.plan"
SPEEDUP = 100.0
DIRECTIONS = tuple(range(0, 360, 45))


def leg_errors(report) -> list[float]:
    """|flown - planned| duration of every leg (s): from the launch to the first waypoint, then waypoint to
    waypoint, in flight order."""
    ws = report.waypoints
    errors = [abs(ws[0].arrival_error_s)]
    errors += [abs((b.flown_arrival_s - a.flown_arrival_s) - (b.planned_arrival_s - a.planned_arrival_s))
               for a, b in zip(ws, ws[1:])]
    return errors


def fly_in(path, wind: Wind, plan_wind: Wind | None = None, **options):
    planned = wind if plan_wind is None else plan_wind
    return fly_mission(path, PlanningOptions(wind_m_s=planned.east_north_m_s, **options), speedup=SPEEDUP,
                       wind=wind).optimized.report


@pytest.mark.slow
@pytest.mark.parametrize("from_deg", DIRECTIONS)
def test_scenario2_in_10_m_s_holds_every_leg_within_half_a_second(from_deg):
    wind = Wind(10.0, from_deg)
    report = fly_in(SCENARIO2, wind)
    assert report.mission_complete
    assert max(leg_errors(report)) <= 0.5, report.waypoints
    assert report.max_miss_m <= 3.0
    # the still-air plan in the same wind, beside: it does not hold its schedule
    still = fly_in(SCENARIO2, wind, plan_wind=Wind(0.0, 0.0))
    assert max(abs(w.arrival_error_s) for w in still.waypoints) > 1.0


@pytest.mark.slow
@pytest.mark.parametrize("from_deg", (0, 90, 180, 270))
def test_scenario2_in_15_m_s_plans_and_flies_within_a_second_a_leg(from_deg):
    report = fly_in(SCENARIO2, Wind(15.0, from_deg))
    assert report.mission_complete and max(leg_errors(report)) <= 1.0 and report.max_miss_m <= 5.0


@pytest.mark.slow
@pytest.mark.parametrize("from_deg", (45, 200))
def test_planned_for_the_wind_the_vehicle_reports(from_deg, tmp_path, capsys):
    """``--plan-wind vehicle``: the plan uses the vehicle's WIND estimate (the truth plus its error), read from
    the vehicle before planning; the legs still hold."""
    out = tmp_path / "report.json"
    code = main(["fly", str(SCENARIO2), "--speedup", str(SPEEDUP), "--wind", f"10,{from_deg}", "--plan-wind",
                 "vehicle", "--report", str(out)])
    printed = capsys.readouterr().out
    assert "planning for the vehicle's wind estimate: wind " in printed
    data = json.loads(out.read_text())
    ws = data["optimized"]["waypoints"]
    legs = [abs(ws[0]["arrival_error_s"])] + [
        abs((b["flown_arrival_s"] - a["flown_arrival_s"]) - (b["planned_arrival_s"] - a["planned_arrival_s"]))
        for a, b in zip(ws, ws[1:])]
    assert code == 0 and data["verdict"]["on_plan"]
    assert max(legs) <= 0.5 and max(w["miss_m"] for w in ws) <= 3.0


WIND_EXCEPTIONS = {
    # mission: (leg bound s, miss bound m, cause)
    "loiter_to_alt.plan": (16.0, 3.0, "ArduPlane leaves a loiter only lined up with the next waypoint: in the "
                                      "wind the predicted exit and the flown one can fall a circle apart"),
    "px4_fixed_wing.plan": (8.0, 5.0, "PX4's early switch and its loiter exit, as in still air, with the wind"),
    "speed_changes.txt": (7.0, 3.0, "legs flown at 15 m/s, two-thirds of which is the 10 m/s wind: the L1 law "
                                    "tracks the slow legs late"),
    "survey_lawnmower.plan": (1.5, 9.0, "the hairpins' ground turns in the wind: the vehicle swings 4-8 m wide"),
    "fenced_survey.plan": (1.5, 11.0, "the survey's hairpins in the wind, as above, held 5 m inside a tight fence: "
                                      "from 135 deg the swing crosses the fence once (the margin does not cover it)"),
    "do_jump_loop.waypoints": (1.0, 4.0, "the jump back into the loop is flown straight, not optimized"),
    "takeoff_loiter_land.plan": (1.0, 3.0, "the loiter's exit in the wind"),
}


@pytest.mark.slow
@pytest.mark.parametrize("from_deg", (135, 315))
@pytest.mark.parametrize("path", OWN_FILES, ids=file_id)
def test_every_example_mission_planned_for_a_10_m_s_wind_holds_its_legs(path, from_deg):
    leg_bound, miss_bound, _cause = WIND_EXCEPTIONS.get(path.name, (0.5, 3.0, "floor"))
    report = fly_in(path, Wind(10.0, from_deg))
    assert report.mission_complete, report.end_reason
    assert max(leg_errors(report)) <= leg_bound, (path.name, report.waypoints)
    assert report.max_miss_m <= miss_bound, (path.name, report.waypoints)
