"""The production method against the independent IPOPT reference, and its contract."""
import numpy as np
import pytest

from solver import IterationRecord, solve
from solver import cpddp
from solver.api import CpddpOptions, _cpddp_attempt
from solver.model import rollout
from solver.scenarios import random_problem, scenario2
from solver.warm_start import geometric_warm_start

casadi = pytest.importorskip("casadi")
from solver.ipopt_reference import IpoptReference  # noqa: E402


def best_ipopt(problem):
    """The best of IPOPT runs from zero controls and from the geometric warm start (IPOPT is local too)."""
    ref = IpoptReference(problem)
    warm = geometric_warm_start(problem)
    runs = [ref.solve(np.zeros(problem.num_steps)), ref.solve(warm.controls, warm.segment_times)]
    runs = [r for r in runs if r.converged]
    assert runs, "IPOPT did not converge from either start"
    return min(runs, key=lambda r: r.cost)


def assert_reaches(sol, ref, problem):
    assert sol.converged, sol.status
    assert sol.cost <= ref.cost * (1 + 1e-3)
    assert sol.max_waypoint_error_m < 0.01
    assert np.all(np.abs(sol.controls) <= problem.accel_limit_m_s2 + 1e-12)
    bounds = problem.time_bounds
    assert np.all(sol.segment_times >= bounds[:, 0] - 1e-12) and np.all(sol.segment_times <= bounds[:, 1] + 1e-12)


def test_scenario2_reaches_the_ipopt_optimum():
    p = scenario2()
    sol = solve(p)
    ref = best_ipopt(p)
    assert_reaches(sol, ref, p)
    np.testing.assert_allclose(sol.segment_times, ref.segment_times, atol=1e-3)
    # The documented optimum of this discretization.
    np.testing.assert_allclose(sol.segment_times, [7.341, 9.854, 6.930], atol=1e-3)
    assert sol.cost == pytest.approx(511.78, abs=0.01)


@pytest.mark.parametrize("seed", range(12))
def test_random_problems_reach_the_ipopt_optimum(seed):
    rng = np.random.default_rng(1000 + seed)
    p = random_problem(rng, 1 + seed % 4)
    assert_reaches(solve(p), best_ipopt(p), p)


def test_states_are_exactly_the_rollout_and_times_are_cumulative():
    p = scenario2()
    sol = solve(p)
    np.testing.assert_array_equal(
        sol.states, rollout(p.start_array, sol.controls, sol.segment_times, p.nodes_per_segment, p.speed_m_s)
    )
    assert sol.states.shape == (p.num_steps + 1, 3) and sol.controls.shape == (p.num_steps,)
    assert sol.times[0] == 0.0 and sol.times[-1] == pytest.approx(sol.segment_times.sum())
    np.testing.assert_allclose(sol.times[sol.waypoint_nodes], np.cumsum(sol.segment_times)[:-1])
    np.testing.assert_array_equal(sol.waypoint_nodes, [90, 180])


def test_backward_pass_at_the_optimum_gives_a_zero_step():
    p = scenario2()
    opts = CpddpOptions()
    # Re-run the kernel to get its converged multipliers along with the solution.
    sol = solve(p)
    n, k, s = p.nodes_per_segment, p.num_steps, p.num_segments
    bounds = p.time_bounds
    lam = np.zeros((s - 1, 2))
    mu = np.full(s - 1, opts.initial_penalty)
    # Multipliers at the optimum: lambda_j = -dJ/dp_j; recover them from a converged kernel run.
    states = sol.states.copy()
    controls = sol.controls.copy()
    times = sol.segment_times.copy()
    prev = np.full(s - 1, np.inf)
    scalars = np.zeros(cpddp.NUM_SCALARS)
    ints = np.zeros(cpddp.NUM_INTS, dtype=np.int64)
    ints[cpddp.I_NEEDS_ROLLOUT] = 1
    options = np.array([500, 1e-12, 1e-6, 10.0, 1e9, 1e-9, 1e10])
    hist = (np.zeros(501), np.zeros(501), np.zeros((501, s)), np.zeros(501), np.zeros(501))
    status = cpddp.run(p.start_array, p.target_array, p.waypoint_array, n, p.speed_m_s, p.accel_limit_m_s2,
                       bounds[:, 0].copy(), bounds[:, 1].copy(), p.terminal_weight, p.control_weight,
                       states, controls, times, lam, mu, prev, scalars, ints, options, *hist, 501)
    assert status == cpddp.CONVERGED
    k_a, gain_a, k_w, gain_w = np.zeros(k), np.zeros((k, 4)), np.zeros(s), np.zeros((s, 4))
    ok, dv1, dv2 = cpddp.backward_pass(states, controls, times, n, p.speed_m_s, p.accel_limit_m_s2,
                                       bounds[:, 0].copy(), bounds[:, 1].copy(), p.target_array, p.terminal_weight,
                                       p.control_weight, p.waypoint_array, lam, mu, 0.0, k_a, gain_a, k_w, gain_w)
    assert ok
    assert np.max(np.abs(k_a)) < 1e-4  # m/s^2
    assert np.max(np.abs(k_w)) < 1e-5  # s
    assert abs(dv1) < 1e-8


def test_history_and_callback_report_every_iteration():
    p = scenario2()
    seen = []
    sol = solve(p, callback=seen.append, globalize=False)
    assert sol.converged
    assert len(sol.history) == sol.iterations == len(seen)
    assert all(isinstance(r, IterationRecord) for r in seen)
    assert [r.iteration for r in seen] == list(range(sol.iterations))
    last = sol.history[-1]
    assert last.cost == pytest.approx(sol.cost, rel=1e-9)
    np.testing.assert_allclose(last.segment_times_s, sol.segment_times)
    assert last.constraint_violation_m < 1e-4
    assert sol.history[0].constraint_violation_m > 1.0  # it started far from the waypoints


def test_numerical_failure_returns_unconverged_with_a_reason():
    p = scenario2()
    sol = solve(p, max_iterations=2, globalize=False)
    assert not sol.converged
    assert "iteration limit" in sol.status
    assert np.all(np.isfinite(sol.states))


def test_globalization_keeps_the_better_of_user_guess_and_warm_start():
    p = scenario2()
    rng = np.random.default_rng(7)
    guess = rng.uniform(-30, 30, p.num_steps)
    local = _cpddp_attempt(p, guess, p.time_guess, CpddpOptions(), None)
    warm = geometric_warm_start(p)
    from_warm = _cpddp_attempt(p, warm.controls, warm.segment_times, CpddpOptions(), None)
    sol = solve(p, initial_controls=guess)
    assert sol.cost == pytest.approx(min(local.cost, from_warm.cost), rel=1e-12)


def test_bad_initial_controls_are_refused():
    p = scenario2()
    with pytest.raises(ValueError, match="initial_controls must have shape"):
        solve(p, initial_controls=np.zeros(5))
    with pytest.raises(ValueError, match="method must be one of"):
        solve(p, method="newton")
