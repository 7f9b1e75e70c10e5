"""Long missions: the closed-loop warm start does not drift, and iterations stay flat from 100 to 3000 waypoints
(timings are bench/solver_scaling.py's)."""
import numpy as np
import pytest

from solver import solve
from solver.model import rollout, waypoint_errors
from solver.scenarios import hairpin_problem, lawnmower_problem, random_turning_problem
from solver.warm_start import geometric_warm_start


def family(name, size):
    if name == "lawnmower":
        return lawnmower_problem(size)
    if name == "hairpin":
        return hairpin_problem(np.random.default_rng(size), size)
    return random_turning_problem(np.random.default_rng(size), num_waypoints=size)


def warm_errors(problem):
    warm = geometric_warm_start(problem)
    states = rollout(problem.start_array, warm.controls, warm.segment_times, problem.nodes_per_segment,
                     problem.speed_m_s, problem.wind_x, problem.wind_y)
    return waypoint_errors(states, problem.waypoint_array, problem.nodes_per_segment), warm


@pytest.mark.parametrize("name", ["lawnmower", "hairpin", "random"])
def test_the_warm_start_rollout_does_not_drift_with_length(name):
    """Its controls come from feedback at the solver's own step: rolled out, they fly the pursuit's path, so
    the waypoint errors are local tracking errors (the open-loop resampled guess drifted 21 km at 3000)."""
    short, _ = warm_errors(family(name, 100))
    long, warm = warm_errors(family(name, 3000))
    # Hairpins and survey turns are flown to within metres; the random family has waypoints inside the 30 m
    # turn circle, which a pursuit misses by up to a few turn diameters, but never more as the mission grows.
    assert np.max(long) < (10.0 if name != "random" else 200.0)
    assert np.median(long) < 3.0
    assert np.median(long) < 2.0 * np.median(short) + 1.0
    p = family(name, 3000)
    assert np.all(np.abs(warm.controls) <= p.accel_limit_m_s2)
    assert np.all((warm.segment_times >= p.time_lower_s) & (warm.segment_times <= p.time_upper_s))


def whole_mission_iterations(solution, problem):
    """The solve's work in whole-mission iterations: steps x iterations over every attempt and window, / K."""
    return solution.step_iterations / problem.num_steps


@pytest.mark.parametrize("name", ["lawnmower", "hairpin", "random"])
def test_three_thousand_waypoints_converge_in_flat_iterations(name):
    """The floor: the work at 3000 waypoints is at most twice that at 100, counted in whole-mission iterations
    over every attempt (the random family is solved in windows first: 28 -> 34, was 28 -> 112 whole)."""
    small_problem, large_problem = family(name, 100), family(name, 3000)
    small, large = solve(small_problem), solve(large_problem)
    for sol in (small, large):
        assert sol.converged, sol.status
        assert sol.max_waypoint_error_m < 0.01
    assert len(large.waypoint_errors_m) == 3000
    ratio = whole_mission_iterations(large, large_problem) / whole_mission_iterations(small, small_problem)
    assert ratio <= 2.0, (whole_mission_iterations(small, small_problem), whole_mission_iterations(large, large_problem))
