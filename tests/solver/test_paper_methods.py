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
    """Taken literally (no penalty cap, undamped theta step, no line search) Algorithm 1 diverges on scenario 2;
    the stabilized run on the same problem, as a control, converges to the optimum."""
    p = scenario2()
    limit = 1000  # the stabilized control needs 220-540 iterations: where in that range moves with the last bit
    sol = solve(p, method="cpddp-paper", stabilized=False, max_iterations=limit)
    h = sol.history
    penalty, cost = np.asarray(h.penalty), np.asarray(h.cost)
    violation, times = np.asarray(h.constraint_violation_m), np.asarray(h.segment_times_s)
    # it stops by itself, on divergence, well before the iteration limit
    assert not sol.converged and "diverged" in sol.status
    assert len(h) == sol.iterations < limit / 2
    # the penalty grows 1.2x per iteration without bound, from the paper's 50
    np.testing.assert_allclose(penalty, 50.0 * 1.2 ** np.arange(len(h)), rtol=1e-12)
    assert penalty[-1] > 1e12
    # the penalized cost (merit) explodes, and the cost itself never comes near the optimum
    merit = cost + 0.5 * penalty * violation**2
    assert np.all(np.isfinite(merit[:-1])) and merit[-1] > 1e10 * merit[0]
    control = solve(p, method="cpddp-paper", max_iterations=limit)
    # (how near it passes before blowing up is chaotic: a one-ulp change in the model's rounding moved its best
    # cost from 36x to 3x the optimum; it never settles there)
    assert cost.min() > 2.0 * control.cost
    # it ends far from the waypoints (on the way it may pass near them: the path is chaotic, see above)
    assert sol.max_waypoint_error_m > 10.0 and violation[-1] > 10.0
    # the undamped time step bangs between the bounds (5 s, 20 s) instead of settling
    lo, hi = p.time_bounds[0]
    at_bound = np.isclose(times, lo) | np.isclose(times, hi)
    assert at_bound.mean() > 0.5
    assert max(int(np.sum(np.diff(np.sign(np.diff(times[:, j]))) != 0)) for j in range(times.shape[1])) >= 20
    # the control: the stabilized algorithm on the same problem and iteration limit converges, capped at 1e3
    assert control.converged, control.status
    assert control.cost == pytest.approx(511.78, rel=0.002) and control.max_waypoint_error_m < 0.05
    assert np.asarray(control.history.penalty).max() == 1e3
