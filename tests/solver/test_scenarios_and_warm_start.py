"""The paper's scenarios as shipped, and the geometric warm start."""
import math

import numpy as np
import pytest

from solver import scenarios, solve
from solver.api import CpddpOptions, _cpddp_attempt, _knot_aiming_starts, _straight_starts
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


def test_a_mission_the_warm_start_cannot_solve_takes_the_cheapest_knot_aiming_start():
    """100 random waypoints, draw 4: the warm start stalls; of the fallback starts, the warm start's controls at
    the longest segment times converge too, 36 % costlier than the cheaper of the two starts aiming at the
    knots, which is what the default method returns."""
    problem = scenarios.random_turning_problem(np.random.default_rng([100, 4]), num_waypoints=100)
    warm = geometric_warm_start(problem)
    opts = CpddpOptions()
    aiming = [_cpddp_attempt(problem, c, t, opts, None) for c, t in _knot_aiming_starts(problem, warm)]
    straight = [_cpddp_attempt(problem, c, t, opts, None) for c, t in _straight_starts(problem, warm)]
    cheapest = min(s.cost for s in aiming if s.converged)
    longest = straight[2]
    assert longest.converged and longest.cost > 1.3 * cheapest
    solution = solve(problem)
    assert solution.converged and solution.max_waypoint_error_m < 0.01
    assert solution.cost == pytest.approx(cheapest, rel=1e-12)


def test_default_method_converges_on_harsh_random_geometry():
    """Waypoints behind the vehicle or inside its turn circle: the fallback starts rescue what the warm start
    alone leaves at a locally infeasible point (two of these 300 did before them)."""
    rng = np.random.default_rng(3)
    for index in range(300):
        problem = scenarios.random_turning_problem(rng)
        solution = solve(problem)
        assert solution.converged and solution.max_waypoint_error_m < 0.01, (index, solution.status)
