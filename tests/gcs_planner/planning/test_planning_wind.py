"""Planning in a steady wind: the solver's problem, the legs' ground speeds, the unplanned items over the ground,
the refusals, and the wind kept with the plan. Truth computed here from vector sums, not from the planner."""
import math

import numpy as np
import pytest

from gcs_planner.missions import read_mission, write_mission
from gcs_planner.planning import PlanningError, PlanningOptions, plan_mission, route_mission
from gcs_planner.planning.passages import Circle, advance_on_circle, circle_time_s
from gcs_planner.planning.timed_mission import write_timed_mission
from locations import MISSIONS
from mavlink_mission.wind import Wind

SCENARIO2 = MISSIONS / "paper_scenario2.plan"
V = 30.0


def ground_velocity(psi, wind):
    return np.array([V * math.cos(psi) + wind[0], V * math.sin(psi) + wind[1]])


def test_the_problem_flies_the_wind_with_air_headings_that_hold_the_ground_courses():
    wind = Wind(10.0, 90.0).east_north_m_s  # from the east: the air moves west
    (run,) = route_mission(read_mission(SCENARIO2), PlanningOptions(wind_m_s=wind)).runs
    problem = run.problem
    assert problem.wind_m_s == pytest.approx(wind)
    # the start heading points the ground velocity at the first waypoint (the run starts toward it)
    first = np.array(problem.waypoints[0]) - np.array(problem.start[:2])
    velocity = ground_velocity(problem.start[2], wind)
    assert velocity[0] * first[1] - velocity[1] * first[0] == pytest.approx(0.0, abs=1e-9) and velocity @ first > 0
    # each segment's lower time bound is its chord over the ground speed along it
    ends = np.vstack([problem.start[:2], problem.waypoints])
    for k, (a, b) in enumerate(zip(ends[:-1], ends[1:])):
        u = (b - a) / np.linalg.norm(b - a)
        cross = wind[0] * u[1] - wind[1] * u[0]
        ground = wind[0] * u[0] + wind[1] * u[1] + math.sqrt(V**2 - cross**2)
        assert problem.segment_time_bounds_s[k][0] == pytest.approx(np.linalg.norm(b - a) / ground)


def test_a_headwind_makes_the_plan_longer_and_the_schedule_is_its_ground_time():
    mission = read_mission(SCENARIO2)
    still = plan_mission(mission)
    windy = plan_mission(mission, PlanningOptions(wind_m_s=Wind(10.0, 45.0).east_north_m_s))  # into its course
    assert windy.solutions[0].total_time_s > still.solutions[0].total_time_s + 3.0
    assert windy.solutions[0].converged and windy.solutions[0].waypoint_errors_m.max() < 0.01
    last = windy.timed.schedule[windy.timed.new_seq[windy.runs[0].target_item]].planned_time_s
    node = windy.runs[0].problem.waypoint_nodes[windy.runs[0].num_legs - 1]
    assert last == pytest.approx(float(windy.solutions[0].times[node]))


def test_a_wind_the_vehicle_cannot_fly_against_is_refused_naming_the_items():
    mission = read_mission(SCENARIO2)
    with pytest.raises(PlanningError, match=r"item 1-item 3: a 27.0 m/s wind is at least 90% of the 30 m/s"):
        route_mission(mission, PlanningOptions(wind_m_s=Wind(27.0, 0.0).east_north_m_s))
    with pytest.raises(PlanningError, match="wind must be"):
        route_mission(mission, PlanningOptions(wind_m_s=(math.nan, 0.0)))


def stepped_circle_time(circle, start, end, wind, steps=200_000):
    """Seconds around ``circle`` from ``start`` to ``end``: tiny steps, each at the ground speed the vehicle
    needs to stay on the circle (the along-track solution of |v_air| = V with v_ground = g t + w)."""
    angles = np.linspace(start, end, steps + 1)
    mid = 0.5 * (angles[1:] + angles[:-1])
    course = mid + circle.direction * math.pi / 2
    t = np.column_stack([np.cos(course), np.sin(course)])
    along = t @ np.asarray(wind)
    cross = wind[0] * t[:, 1] - wind[1] * t[:, 0]
    ground = along + np.sqrt(V**2 - cross**2)
    return float(np.sum(circle.radius_m * np.abs(np.diff(angles)) / ground))


@pytest.mark.parametrize("direction", [1, -1])
def test_a_loiter_is_flown_over_the_ground_faster_downwind(direction):
    circle = Circle((0.0, 0.0), 60.0, direction)
    wind = Wind(10.0, 270.0).east_north_m_s
    lap = circle_time_s(circle, 0.0, direction * 2 * math.pi, V, wind)
    assert lap == pytest.approx(stepped_circle_time(circle, 0.0, direction * 2 * math.pi, wind), rel=1e-4)
    assert lap > 2 * math.pi * 60.0 / V  # a lap in wind takes longer than in still air
    quarter = circle_time_s(circle, 0.0, direction * math.pi / 2, V, wind)
    assert quarter == pytest.approx(stepped_circle_time(circle, 0.0, direction * math.pi / 2, wind), rel=1e-4)
    # and advancing for that long comes back to the quarter
    assert advance_on_circle(circle, 0.0, quarter, V, wind) == pytest.approx(direction * math.pi / 2, abs=1e-3)


def test_the_wind_is_kept_with_the_plan(tmp_path):
    wind = Wind(12.0, 200.0)
    plan = plan_mission(read_mission(SCENARIO2), PlanningOptions(wind_m_s=wind.east_north_m_s))
    out = tmp_path / "timed.plan"
    csv_path = write_timed_mission(plan.timed, out)
    back = read_mission(out)
    assert back.plan_info.planned_wind_m_s == pytest.approx(wind.east_north_m_s)
    first = csv_path.read_text().splitlines()[0]
    assert first.startswith("# wayfinder schedule, ground time; planned for wind 12 m/s from 200 deg")
    # a .plan with the key written back keeps it
    again = tmp_path / "again.plan"
    write_mission(back, again)
    assert read_mission(again).plan_info.planned_wind_m_s == pytest.approx(wind.east_north_m_s)


@pytest.mark.parametrize("speed, from_deg", [(2.654, 130.89), (3.296, 170.47), (3.327393, 170.771225),
                                             (3.257160, 179.762665)])
def test_a_survey_whose_climb_out_ends_past_its_first_waypoint_is_planned(speed, from_deg):
    """Draws of a 1000-run campaign: in these tailwinds the takeoff climb-out ends a few metres past the first
    survey line's end, behind the vehicle; the default solve stops at its regularization limit, a fallback
    (``plan.FALLBACK_OPTIONS``) finds the path back, through every waypoint exactly. The last two (runs 313 and
    916 of the README's campaign, as their vehicles report the wind) failed from every start but the solver's
    fallback start that flies the loop back to a waypoint a quarter turn radius off."""
    options = PlanningOptions(wind_m_s=Wind(speed, from_deg).east_north_m_s)
    mission = read_mission(MISSIONS / "survey_lawnmower.plan")
    (run,) = route_mission(mission, options).runs
    start, first = np.asarray(run.problem.start[:2]), np.asarray(run.problem.waypoints[0])
    course = run.problem.start[2]
    assert float(np.dot(start - first, (math.cos(course), math.sin(course)))) > 0.0  # the waypoint is behind
    plan = plan_mission(mission, options)
    assert plan.solutions[0].converged and float(plan.solutions[0].waypoint_errors_m.max()) < 0.01
