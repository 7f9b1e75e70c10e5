"""The paper's scenarios as shipped, and the geometric warm start."""
import math

import numpy as np
import pytest

from solver import scenarios, solve
from solver.model import rollout, waypoint_errors
from solver.warm_start import geometric_warm_start, spline_path


def test_scenario2_is_table3():
    p = scenarios.scenario2()
    assert p.waypoints == [(90.0, 180.0), (360.0, 270.0)]
    assert p.target == (450.0, 450.0, pytest.approx(math.radians(45)))
    assert p.num_steps == 270 and p.time_guess.tolist() == [9.0] * 3


def test_scenario1_ships_both_readings():
    cases = scenarios.scenario1_cases()
    assert len(cases) == 5 and all(len(c.waypoints) == 1 and c.num_steps == 270 for c in cases)
    literal = scenarios.scenario1_literal()
    assert len(literal.waypoints) == 5 and literal.num_steps == 270


def test_scenario1_cases_solve_to_the_waypoint():
    for case in scenarios.scenario1_cases():
        sol = solve(case)
        assert sol.converged, sol.status
        assert sol.max_waypoint_error_m < 0.01


def test_spline_passes_through_every_knot():
    p = scenarios.scenario2()
    path = spline_path(p, samples_per_segment=32)
    np.testing.assert_allclose(path[::32], p.segment_endpoints, atol=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_warm_start_flies_close_to_the_waypoints_within_limits(seed):
    p = scenarios.scenario2() if seed == 0 else scenarios.random_problem(np.random.default_rng(seed), 3)
    warm = geometric_warm_start(p)
    assert np.all(np.abs(warm.controls) <= p.accel_limit_m_s2)
    bounds = p.time_bounds
    assert np.all((warm.segment_times >= bounds[:, 0]) & (warm.segment_times <= bounds[:, 1]))
    states = rollout(p.start_array, warm.controls, warm.segment_times, p.nodes_per_segment, p.speed_m_s)
    # Within a few turn radii (30 m) of each waypoint: a guess, not a solution.
    assert np.max(waypoint_errors(states, p.waypoint_array, p.nodes_per_segment)) < 60.0


def test_default_method_converges_on_harsh_random_geometry():
    """Waypoints behind the vehicle or inside its turn circle: the fallback starts rescue what the warm start
    alone leaves at a locally infeasible point (two of these 300 did before them)."""
    rng = np.random.default_rng(3)
    for index in range(300):
        problem = scenarios.random_turning_problem(rng)
        solution = solve(problem)
        assert solution.converged and solution.max_waypoint_error_m < 0.01, (index, solution.status)
