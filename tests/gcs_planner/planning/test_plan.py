"""The per-leg summary of a plan (``plan.leg_summaries``), against the solution it summarizes."""
import numpy as np

from gcs_planner.missions import read_mission
from gcs_planner.planning import PlanningOptions, leg_summaries, plan_mission
from locations import MISSIONS


def test_off_leg_is_the_paths_largest_distance_from_the_straight_leg():
    """Checked point by point against the chord (an independent projection), and large where the optimum spreads
    the survey's hairpins over its 400 m lines: the figure an operator needs before flying swaths."""
    plan = plan_mission(read_mission(MISSIONS / "survey_lawnmower.plan"), PlanningOptions())
    run, solution = plan.runs[0], plan.solutions[0]
    points = np.asarray(run.problem.segment_endpoints, dtype=float)
    legs = leg_summaries(run, solution)
    for k, leg in enumerate(legs):
        first, last = run.leg_nodes(k)
        a, b = points[k], points[k + 1]
        path = solution.states[first:last + 1, :2]
        along = np.clip((path - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        expected = max(float(np.linalg.norm(p - (a + t * (b - a)))) for p, t in zip(path, along))
        assert abs(leg.off_leg_m - expected) < 1e-9
        assert leg.off_leg_m <= leg.path_length_m
    lines = [leg for leg in legs if leg.drawn_length_m > 300.0]
    assert lines and max(leg.off_leg_m for leg in lines) > 20.0
