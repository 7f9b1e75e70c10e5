"""The item budget: the timed mission fits the vehicle's flight plan, loosening the tolerance only as far as it
must and saying so; a mission whose fewest items do not fit is refused in one line."""
from __future__ import annotations

import importlib.util
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gcs_planner.flight.metrics import distances_to_polyline
from gcs_planner.flight import fly_mission
from gcs_planner.missions import read_mission, write_mission
from gcs_planner.planning import PlanningError, PlanningOptions, plan_mission
from gcs_planner.planning.item_budget import LOOSEST_TOLERANCE_M, TOLERANCE_RESOLUTION, fit_item_budget
from gcs_planner.planning.plan import solve_run
from gcs_planner.planning.runs import route_mission
from gcs_planner.planning.timed_mission import build_timed_mission, decimate, timed_item_count
from locations import MISSIONS
from mavlink_mission.autopilots import ARDUPLANE, PX4_FIXED_WING as PX4

SURVEY = MISSIONS / "survey_lawnmower.plan"


def survey(lines: int):
    """``missions/make_missions.py``'s survey with ``lines`` 400 m lines (two waypoints each)."""
    spec = importlib.util.spec_from_file_location("make_missions", MISSIONS / "make_missions.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    mission = module.survey_lawnmower(lines)
    mission.source = f"survey_{2 * lines}.plan"
    return mission


def within_tolerance(plan) -> float:
    """The largest distance (m) of a dense planned point from the polyline the timed mission flies."""
    worst = 0.0
    for run, solution, path in zip(plan.runs, plan.solutions, plan.timed.run_paths):
        dense = np.asarray(solution.states[:run.last_waypoint_node + 1, :2])
        worst = max(worst, float(distances_to_polyline(dense, path).max()))
    return worst


def test_a_timed_mission_that_fits_keeps_its_tolerance_and_knows_its_budget():
    for autopilot in (ARDUPLANE, PX4):
        plan = plan_mission(read_mission(SURVEY), PlanningOptions(autopilot=autopilot.name))
        timed = plan.timed
        assert timed.item_budget == autopilot.mission_capacity and timed.wire_items <= timed.item_budget
        assert timed.tolerance_m == 2.0 and not timed.tolerance_loosened
        assert timed.wire_items == len(timed.mission.items) + (1 if autopilot.home_at_seq0 else 0)


@pytest.mark.parametrize("budget", [40, 33, 60])
@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_the_loosened_tolerance_is_the_smallest_centimetre_that_fits(budget, autopilot):
    plan = plan_mission(read_mission(SURVEY), PlanningOptions(autopilot=autopilot, max_items=budget))
    timed = plan.timed
    assert timed.tolerance_loosened and timed.wire_items <= budget
    below = round(timed.tolerance_m - 0.01, 2)
    assert build_timed_mission(plan.route, plan.solutions, below).wire_items > budget  # a centimetre less: too many
    # the counts the budget reads off the decimation are what the built missions hold, tolerance by tolerance
    from gcs_planner.planning.timed_mission import decimate

    decimation = decimate(plan.route, plan.solutions, 2.0)
    thresholds = decimation.inserted_thresholds()
    fewest = build_timed_mission(plan.route, plan.solutions, 1e6).wire_items
    for tolerance in (2.0, 2.5, 3.3, below, timed.tolerance_m, 8.0, 20.0):
        built = build_timed_mission(plan.route, plan.solutions, tolerance)
        assert built.wire_items == fewest + int(np.sum(thresholds > tolerance))
        assert [i for i in build_timed_mission(plan.route, plan.solutions, tolerance, decimation).mission.items] \
            == [i for i in built.mission.items]


def test_a_small_budget_loosens_the_tolerance_to_about_the_smallest_that_fits():
    plan = plan_mission(read_mission(SURVEY), PlanningOptions(max_items=40))
    timed = plan.timed
    assert timed.wire_items <= 40 < plan_mission(read_mission(SURVEY)).timed.wire_items
    assert timed.tolerance_loosened and timed.requested_tolerance_m == 2.0
    assert within_tolerance(plan) <= timed.tolerance_m  # the loosened tolerance still holds, as the old one did
    tighter = build_timed_mission(plan.route, plan.solutions, timed.tolerance_m * (1.0 - 2 * TOLERANCE_RESOLUTION))
    assert tighter.wire_items > 40  # no much smaller tolerance would have fitted
    assert any(f"fits the 40-item budget at {timed.tolerance_m:.2f} m tolerance (asked 2 m" in n for n in timed.notes)


def test_a_budget_below_the_fewest_items_is_refused_naming_both_counts():
    with pytest.raises(PlanningError, match=r"survey_lawnmower.plan: the timed mission needs at least \d+ items "
                                            r"\(at 2 m tolerance: \d+\), more than the 10 the vehicle holds "
                                            r"\(--max-items\)"):
        plan_mission(read_mission(SURVEY), PlanningOptions(max_items=10))



def test_the_cycle_collector_is_paused_while_converting_and_resumed_after_success_or_refusal(monkeypatch):
    import gc

    import gcs_planner.planning.item_budget as item_budget_module

    route = route_mission(read_mission(SURVEY), PlanningOptions(max_items=10))
    solutions = [solve_run(run) for run in route.runs]
    seen = []
    real = item_budget_module.build_timed_mission

    def watched(*args, **kwargs):
        seen.append(gc.isenabled())
        return real(*args, **kwargs)

    monkeypatch.setattr(item_budget_module, "build_timed_mission", watched)
    assert gc.isenabled()
    with pytest.raises(PlanningError):
        fit_item_budget(route, solutions)  # refused: needs more than 10 items
    assert gc.isenabled()
    fit_item_budget(replace(route, options=replace(route.options, max_items=None)), solutions)
    assert gc.isenabled() and seen and not any(seen)
    gc.disable()
    try:  # a caller that paused it keeps it paused
        fit_item_budget(replace(route, options=replace(route.options, max_items=None)), solutions)
        assert not gc.isenabled()
    finally:
        gc.enable()

def test_the_100_waypoint_survey_fits_arduplanes_default_capacity():
    """Issue 15's survey: 754 items at the default 2 m for ArduPlane, more than its 724; planned into them."""
    plan = plan_mission(survey(50), PlanningOptions(autopilot="ardupilot"))
    timed = plan.timed
    assert sum(1 for i in plan.route.mission.items if i.command == 16) == 100
    assert timed.wire_items <= ARDUPLANE.mission_capacity
    assert within_tolerance(plan) <= timed.tolerance_m <= 3.0


@pytest.mark.slow
def test_the_100_waypoint_survey_flies_within_3_m_of_every_waypoint_on_arduplane():
    """Issue 15's floor, closed loop on the embedded ArduPlane in still air, within its default capacity: every
    waypoint within 3 m (3.77 m when each own waypoint was taken 5 m early: the line starts, in the survey's long
    turns, lagged outside by 3.6 m; ``planning.acceptance``)."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "survey_100.plan"
        write_mission(survey(50), path)
        result = fly_mission(path, PlanningOptions(autopilot="ardupilot"), speedup=500.0)
    report = result.optimized.report
    assert report.mission_complete and len(report.waypoints) == 100
    assert len(result.optimized.items) + 1 <= ARDUPLANE.mission_capacity  # and its home row
    assert report.max_miss_m <= 3.0, sorted(w.miss_m for w in report.waypoints)[-5:]


def test_fitting_is_the_identity_when_the_budget_holds_the_plan():
    plan = plan_mission(read_mission(SURVEY))
    again = fit_item_budget(plan.route, plan.solutions)
    assert [i for i in again.mission.items] == [i for i in plan.timed.mission.items]
    route = replace(plan.route, options=replace(plan.route.options, max_items=plan.timed.wire_items))
    assert not fit_item_budget(route, plan.solutions).tolerance_loosened  # exactly full: still fits


@pytest.mark.parametrize("name", ["survey_lawnmower.plan", "fenced_circuit.plan", "do_jump_loop.waypoints",
                                  "speed_changes.txt", "loiter_to_alt.plan"])
@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_the_item_count_laid_out_is_what_the_built_mission_holds(name, autopilot):
    """``timed_item_count`` (the budget's count of the fewest items, laid out and not built) against the built
    timed mission, at the tolerance asked for and at looser ones; fences, jumps, speed items and run-outs in."""
    route = route_mission(read_mission(MISSIONS / name), PlanningOptions(autopilot=autopilot))
    solutions = [solve_run(run) for run in route.runs]
    decimation = decimate(route, solutions, route.options.tolerance_m)
    counts = set()
    for tolerance in (route.options.tolerance_m, 5.0, 40.0, LOOSEST_TOLERANCE_M):
        try:
            built = build_timed_mission(route, solutions, tolerance, decimation).wire_items
        except PlanningError:
            continue
        assert timed_item_count(route, solutions, tolerance, decimation) == built, tolerance
        counts.add(built)
    assert len(counts) >= 2  # the tolerances lay out different missions
