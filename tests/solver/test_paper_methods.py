"""The paper's Algorithm 1 (stabilized) and the fixed-time C-DDP baseline on scenario 2."""
import numpy as np
import pytest

from solver import solve
from solver.scenarios import scenario2


def test_cpddp_paper_converges_near_the_optimum():
    p = scenario2()
    sol = solve(p, method="cpddp-paper")
    assert sol.converged, sol.status
    # A quadratic penalty (capped) leaves a small waypoint error; the times approach the exact optimum.
    assert sol.max_waypoint_error_m < 0.05
    np.testing.assert_allclose(sol.segment_times, [7.341, 9.854, 6.930], atol=0.01)
    assert sol.cost == pytest.approx(511.78, rel=0.002)
    assert np.all(np.abs(sol.controls) <= 30.0)


def test_cddp_holds_the_times_and_cannot_meet_both_waypoints():
    p = scenario2()
    sol = solve(p, method="cddp")
    assert sol.converged, sol.status
    np.testing.assert_array_equal(sol.segment_times, [9.0, 9.0, 9.0])
    # Segment 2 flies 270 m against a 284.6 m chord: the waypoint error cannot go below about 7.3 m.
    assert 7.0 < sol.max_waypoint_error_m < 7.6
    assert sol.total_time_s == pytest.approx(27.0)


def test_the_paper_as_published_diverges():
    p = scenario2()
    sol = solve(p, method="cpddp-paper", stabilized=False, max_iterations=400)
    assert not sol.converged
    assert "diverged" in sol.status
    assert sol.history[-1].penalty > 1e12  # the uncapped 1.2x growth
    assert sol.max_waypoint_error_m > 10.0
