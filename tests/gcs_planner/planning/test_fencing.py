"""The mission's fence in the planner: every run's problem keeps it, refusals name the item and the zone."""
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as m2

from fence_truth import circle_clearances, polygon_clearances
from fenced_missions import SQUARE, circle, fenced, latlon, polygon, waypoint
from gcs_planner.planning import PlanningError, PlanningOptions, VehicleStart, plan_mission, route_mission
from gcs_planner.planning.fencing import EXTENSION_STEPS, START_SLACK_M
from gcs_planner.planning.runs import EXTENSION_S
from mavlink_mission.item import MissionItem
from solver import CircleZone, PolygonZone


def test_every_run_problem_holds_the_fence_with_the_margin():
    mission = fenced([(300, 0), (400, 300), (100, 400)], polygon(SQUARE) + circle(250, 250, 40))
    route = route_mission(mission, PlanningOptions(fence_margin_m=7.0))
    (run,) = route.runs
    square, keepout = run.problem.zones
    assert isinstance(square, PolygonZone) and square.inclusion and square.margin_m == 7.0
    np.testing.assert_allclose(square.vertices, SQUARE, atol=0.02)
    assert isinstance(keepout, CircleZone) and not keepout.inclusion and keepout.radius_m == 40.0
    assert route.fence.margin_m == 7.0 and len(route.fence.zones) == 2


def test_the_plan_keeps_the_margin_at_every_node_by_independent_geometry():
    # the drawn leg (400, 300) -> (100, 400) crosses the no-fly circle through its centre
    mission = fenced([(300, 0), (400, 300), (100, 400)], polygon(SQUARE) + circle(250, 350, 40))
    plan = plan_mission(mission)
    (solution,) = plan.solutions
    nodes = solution.states[1:, :2]
    inside_square = polygon_clearances(SQUARE, True, nodes[::5])
    outside_circle = circle_clearances((250, 350), 40.0, False, nodes)
    assert inside_square.min() >= 5.0 - 0.05 and outside_circle.min() >= 5.0 - 0.05
    assert solution.max_waypoint_error_m < 0.01
    unfenced = fenced([(300, 0), (400, 300), (100, 400)], [])
    free = plan_mission(unfenced).solutions[0]
    assert circle_clearances((250, 350), 40.0, False, free.states[:, :2]).min() < 0  # it would have gone through


@pytest.mark.parametrize("where, words", [
    ((700.0, 200.0), "item 2 lies outside fence zone 1 (inclusion polygon of 4 vertices, fence items 0-3) by 100.0 m"),
    ((597.0, 200.0), "item 2 is 3.0 m inside fence zone 1 (inclusion polygon of 4 vertices, fence items 0-3), within "
                     "the 5 m fence margin"),
    ((250.0, 250.0), "item 2 lies inside fence zone 2 (exclusion circle, 40 m radius, fence item 4) by 40.0 m"),
])
def test_a_waypoint_outside_or_within_the_margin_is_refused_naming_item_and_zone(where, words):
    mission = fenced([(300, 0), where, (100, 400)], polygon(SQUARE) + circle(250, 250, 40))
    with pytest.raises(PlanningError) as info:
        route_mission(mission)
    assert words in str(info.value)
    assert info.value.items == (1,)


def test_a_smaller_margin_accepts_a_waypoint_near_the_boundary():
    mission = fenced([(300, 0), (597.0, 200.0), (100, 400)], polygon(SQUARE))
    (run,) = route_mission(mission, PlanningOptions(fence_margin_m=2.0)).runs
    assert run.problem.zones[0].margin_m == 2.0


def test_a_start_outside_the_fence_is_refused():
    mission = fenced([(300, 0), (400, 300)], polygon(SQUARE))
    start = VehicleStart(position_deg=tuple(d * 1e-7 for d in latlon(-150.0, 0.0)), course_rad=0.0)
    with pytest.raises(PlanningError, match=r"the run from vehicle position starts outside fence zone 1 .* by 50\.0 m"):
        route_mission(mission, start=start)


def test_a_start_within_the_margin_keeps_the_clearance_it_has_and_says_so():
    mission = fenced([(300, 0), (400, 300)], polygon(SQUARE), home=(-98.0, 0.0))
    route = route_mission(mission)
    (run,) = route.runs
    assert run.problem.zones[0].margin_m == pytest.approx(2.0 - START_SLACK_M, abs=0.02)
    assert any("starts 2.0 m inside fence zone 1" in note and "keeps 1.9 m" in note for note in route.notes)


def test_the_terminal_extension_stops_short_of_the_margin():
    # the last leg runs east toward the fence's east side: its last waypoint 12 m inside, 7 m short of the margin;
    # the 30 m extension is shortened to the longest of its twentieths that keeps the margin: 4 of them, 6 m
    mission = fenced([(300, 0), (588.0, 0.0)], polygon(SQUARE))
    (run,) = route_mission(mission).runs
    full = 30.0 * EXTENSION_S
    assert run.extension_m == pytest.approx(full * 4 / EXTENSION_STEPS)
    assert polygon_clearances(SQUARE, True, [run.problem.target[:2]])[0] >= 5.0 - 0.05
    assert math.isclose(run.problem.target[1], 0.0, abs_tol=0.1)


def test_a_fence_no_turn_can_keep_is_refused_naming_the_zone():
    # a 16 m wide L corridor, 6 m of it beyond the margins: a 30 m/s vehicle turns on a 30 m radius, and no
    # quarter circle that wide goes round the inner corner (its centre is at least 24 m from both lanes' far sides)
    corridor = [(-20.0, -8.0), (408.0, -8.0), (408.0, 400.0), (392.0, 400.0), (392.0, 8.0), (-20.0, 8.0)]
    mission = fenced([(200.0, 0.0), (400.0, 200.0)], polygon(corridor))
    with pytest.raises(PlanningError) as info:
        plan_mission(mission)
    text = str(info.value)
    assert "items 1, 2 (from home): no turn-limited path at 30 m/s keeps 5 m inside fence zone 1" in text
    assert "widen the fence" in text


def test_a_malformed_fence_is_refused_naming_the_fence_item():
    broken = polygon(SQUARE)[:3] + circle(250, 250, 40)
    broken = [MissionItem(**{**broken[0].__dict__, "param1": 4.0})] + broken[1:]
    with pytest.raises(PlanningError, match=r"the mission's fence: fence item 3: vertex 4 of a 4-vertex polygon"):
        route_mission(fenced([(300, 0), (400, 300)], broken))


def test_fence_margin_must_be_non_negative():
    with pytest.raises(PlanningError, match="fence margin"):
        route_mission(fenced([(300, 0)], polygon(SQUARE)), PlanningOptions(fence_margin_m=-1.0))


FENCED_EXAMPLES = ["fenced_survey.plan", "fenced_circuit.plan", "px4_fixed_wing.plan"]


@pytest.mark.parametrize("name", FENCED_EXAMPLES)
def test_fenced_examples_timed_path_stays_inside_and_keeps_every_waypoint(name):
    from fence_truth import circle_clearances, polygon_clearances
    from gcs_planner.missions import read_mission
    from locations import MISSIONS
    from mavlink_mission.fence import densify

    mission = read_mission(MISSIONS / name)
    plan = plan_mission(mission)
    zones = plan.route.fence.zones
    assert zones
    for path in plan.timed.run_paths:
        samples = densify(path, 1.0)
        for zone in zones:
            if zone.is_circle:
                gaps = circle_clearances(zone.center_m, zone.radius_m, zone.inclusion, samples)
            else:
                gaps = polygon_clearances(zone.vertices_m, zone.inclusion, samples)
            assert np.count_nonzero(gaps < 0.0) == 0  # the floor: no sample of the timed path outside the fence
            assert gaps.min() >= 4.0  # and it keeps most of the 5 m margin (corners: see the plan's clearance)
    for run, solution in zip(plan.runs, plan.solutions):
        assert solution.max_waypoint_error_m < 0.01
        for index in run.waypoint_items:  # every waypoint kept exactly: command, frame, degE7 position, altitude
            kept, own = plan.timed.mission.items[plan.timed.new_seq[index]], plan.route.stored[index]
            assert (kept.command, kept.frame, kept.x, kept.y, kept.z) == (own.command, own.frame, own.x, own.y, own.z)


@pytest.mark.parametrize("name", ["fenced_survey.plan", "fenced_circuit.plan"])
def test_without_the_fence_these_examples_would_leave_it(name):
    from gcs_planner.missions import read_mission
    from gcs_planner.planning import fence_summary
    from locations import MISSIONS

    summary = fence_summary(plan_mission(read_mission(MISSIONS / name)))
    assert min(zone.unfenced_m for zone in summary.zones) < -20.0
    assert min(zone.timed_m for zone in summary.zones) > 4.5


def test_what_the_autopilot_flies_outside_the_runs_is_noted_when_it_nears_or_crosses_the_fence():
    from fenced_missions import fenced
    from gcs_planner.planning.fencing import unplanned_notes

    # waypoints, a loiter whose 60 m circle reaches 10 m past the square's east side, then RTL home across a no-fly
    # circle sitting between the last waypoint and home
    loiter = MissionItem(**{**fenced([(550.0, 200.0)], []).items[0].__dict__, "command": m2.MAV_CMD_NAV_LOITER_TURNS,
                            "param1": 1.0, "param3": 60.0})
    mission = fenced([(300, 0), (400, 300)], polygon(SQUARE) + circle(150, 200, 30))
    rtl = MissionItem(seq=0, frame=m2.MAV_FRAME_MISSION, command=m2.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    mission.items = [MissionItem(**{**item.__dict__, "seq": i}) for i, item in
                     enumerate(mission.items + [loiter, waypoint(300.0, 400.0), rtl])]
    route = route_mission(mission)
    notes = [n for n in route.notes if "flown by the autopilot" in n]
    assert any(n.startswith("item 3 (NAV_LOITER_TURNS): its 60 m circle") and "goes 10.0 m outside fence zone 1"
               in n for n in notes), notes
    # the RTL line from (300, 400) to home (0, 0) goes through the no-fly circle's centre (150, 200)
    assert any(n.startswith("item 5 (NAV_RETURN_TO_LAUNCH): the straight line to it") and "inside fence zone 2" in n
               for n in notes), notes
    assert not any(n.startswith(("item 1", "item 2", "item 4")) for n in notes)  # the runs keep the fence
    assert unplanned_notes(route.fence, route.items, route.runs, mission, route.start_xy) == notes
