"""The production method against the independent IPOPT reference, and its contract."""
import dataclasses
import re

import numpy as np
import pytest

from solver import IterationRecord, solve
from solver import cpddp
from solver.api import CpddpOptions, _cpddp_attempt
from solver import model
from solver.model import rollout
from solver.scenarios import random_problem, random_turning_problem, scenario2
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


@pytest.mark.parametrize("time_weight", [10.0, 60.0])
def test_a_time_weight_reaches_the_ipopt_optimum_and_shortens_the_flight(time_weight):
    free = solve(scenario2())
    p = dataclasses.replace(scenario2(), time_weight=time_weight)
    sol = solve(p)
    assert_reaches(sol, best_ipopt(p), p)
    assert sol.total_time_s < free.total_time_s
    # J includes the time term: the reported cost is terminal + energy + W_t * T.
    energy = 0.5 * np.sum(sol.controls**2 * np.diff(sol.times))
    err = sol.states[-1] - p.target_array
    err[2] = np.arctan2(np.sin(err[2]), np.cos(err[2]))
    terminal = 0.5 * p.terminal_weight * err @ err
    assert sol.cost == pytest.approx(terminal + energy + time_weight * sol.total_time_s, rel=1e-9)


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


def converged_kernel_state(problem):
    """Run the kernel to convergence; return (states, controls, times, lam, mu) at the optimum."""
    n, s = problem.nodes_per_segment, problem.num_segments
    bounds = problem.time_bounds
    warm = geometric_warm_start(problem)
    states = np.zeros((problem.num_steps + 1, 3))
    controls, times = warm.controls.copy(), warm.segment_times.copy()
    lam, mu, prev = np.zeros((s - 1, 2)), np.full(s - 1, 10.0), np.full(s - 1, np.inf)
    scalars, ints = np.zeros(cpddp.NUM_SCALARS), np.zeros(cpddp.NUM_INTS, dtype=np.int64)
    scalars[cpddp.S_ZMU], scalars[cpddp.S_ZPREV] = 10.0, np.inf
    ints[cpddp.I_NEEDS_ROLLOUT] = 1
    options = np.array([500, 1e-12, 1e-6, 10.0, 1e9, 1e-9, 1e10])
    hist = (np.zeros(501), np.zeros(501), np.zeros((501, s)), np.zeros(501), np.zeros(501))
    z = problem.num_zones
    zone_lam, zone_g = np.zeros((problem.num_steps + 1, z)), np.zeros((problem.num_steps + 1, z))
    zone_ref = np.zeros((problem.num_steps + 1, z, 3))
    zone_ref[:, :, 2] = np.inf
    status = cpddp.run(problem.start_array, problem.target_array, problem.waypoint_array, n, problem.speed_m_s,
                       problem.accel_limit_m_s2, bounds[:, 0].copy(), bounds[:, 1].copy(), problem.terminal_weight,
                       problem.control_weight, problem.time_weight, states, controls, times, lam, mu, prev, scalars, ints, options,
                       *hist, 501, problem.wind_x, problem.wind_y, *problem.zone_arrays, zone_lam, zone_ref, zone_g,
                       np.zeros(501), np.zeros(s))
    assert status == cpddp.CONVERGED
    return states, controls, times, lam, mu


def _zone_values(problem, states):
    """g (K+1, Z) at every node, exactly (node 0 unused)."""
    from solver.zone_kernels import zone_constraint
    params, offsets, vertices = problem.zone_arrays
    return np.array([[zone_constraint(params, offsets, vertices, z, x, y)[0] for z in range(problem.num_zones)]
                     for x, y in states[:, :2]]).reshape(len(states), problem.num_zones)


def kernel_backward(problem, states, controls, times, lam, mu, rho, zone_lam=None, zone_mu=0.0):
    n, k, s = problem.nodes_per_segment, problem.num_steps, problem.num_segments
    bounds = problem.time_bounds
    gains = (np.zeros(k), np.zeros((k, 4)), np.zeros(s), np.zeros((s, 4)))
    if zone_lam is None:
        zone_lam = np.zeros((k + 1, problem.num_zones))
    ok, dv1, dv2 = cpddp.backward_pass(
        states, controls, times, n, problem.speed_m_s, problem.accel_limit_m_s2, bounds[:, 0].copy(),
        bounds[:, 1].copy(), problem.target_array, problem.terminal_weight, problem.control_weight,
        problem.time_weight, problem.waypoint_array, lam, mu, rho, np.cos(states[:-1, 2]), np.sin(states[:-1, 2]),
        *gains, problem.wind_x, problem.wind_y, *problem.zone_arrays, zone_lam, zone_mu,
        _zone_values(problem, states), np.zeros(s), 1e-9, 1e10)
    return ok, dv1, dv2, gains


def dense_backward(problem, states, controls, times, lam, mu, rho, zone_lam=None, zone_mu=0.0):
    """Independent dense reference of the augmented-state backward pass, built from the model's derivatives.

    Q is formed over c = (px, py, psi, tau, a, w) by plain matrix products; controls are unconstrained here
    (the test keeps them inside their bounds), so k = -Q_uu^-1 Q_u and K = -Q_uu^-1 Q_uz. The wind enters
    through the model's Jacobian; each zone's PHR term (mu/2) max(0, g + lambda/mu)^2 at node k+1 adds
    max(0, lambda + mu g) grad g and mu grad g grad g^T + max(0, lambda + mu g) hess g to V there.
    """
    from solver.zone_kernels import zone_constraint
    params, offsets, vertices = problem.zone_arrays
    wind = (problem.wind_x, problem.wind_y)
    n, num_steps = problem.nodes_per_segment, problem.num_steps
    w_n, r, v = problem.terminal_weight, problem.control_weight, problem.speed_m_s
    err = states[-1] - problem.target_array
    err[2] = np.arctan2(np.sin(err[2]), np.cos(err[2]))
    vz = np.concatenate([w_n * err, [0.0]])
    vzz = np.diag([w_n, w_n, w_n, 0.0])
    k_a, gain_a = np.zeros(num_steps), np.zeros((num_steps, 4))
    k_w, gain_w = np.zeros(problem.num_segments), np.zeros((problem.num_segments, 4))
    y_to_c = [0, 1, 2, 4, 3]
    for k in range(num_steps - 1, -1, -1):
        node, seg = k + 1, k // n
        switch = node % n == 0 and node < num_steps
        for z in range(problem.num_zones):
            g, gx, gy, gxx, gxy, gyy = zone_constraint(params, offsets, vertices, z, *states[node, :2])
            shifted = zone_lam[node, z] + zone_mu * g
            if shifted > 0:
                grad, hess_g = np.array([gx, gy]), np.array([[gxx, gxy], [gxy, gyy]])
                vz[:2] += shifted * grad
                vzz[:2, :2] += zone_mu * np.outer(grad, grad) + shifted * hess_g
        if switch:
            c = states[node, :2] - problem.waypoint_array[seg]
            vz[:2] += lam[seg] + mu[seg] * c
            vzz[0, 0] += mu[seg]
            vzz[1, 1] += mu[seg]
        theta, a = times[seg], controls[k]
        jac = model.step_jacobian(states[k], a, theta, n, v, wind)      # (3, 5) over (px, py, psi, a, theta)
        hess = model.weighted_step_hessian(states[k], a, theta, n, v, vz[:3])
        f = np.zeros((4, 6))                                              # d z' / d c
        f[:3, y_to_c] = jac
        f[3, 5 if switch else 3] = 1.0
        h2 = np.zeros((6, 6))
        h2[np.ix_(y_to_c, y_to_c)] = hess
        lg, lh = np.empty(2), np.empty((2, 2))  # over (a, theta)
        model.running_cost_derivatives_into(a, theta, n, r, problem.time_weight, lg, lh)
        grad_l = np.zeros(6)
        grad_l[[4, 3]] = lg
        hess_l = np.zeros((6, 6))
        hess_l[np.ix_([4, 3], [4, 3])] = lh
        q = grad_l + f.T @ vz
        qq = hess_l + f.T @ vzz @ f + h2
        u = [4, 5] if switch else [4]
        quu = qq[np.ix_(u, u)] + rho * np.eye(len(u))
        kk = -np.linalg.solve(quu, q[u])
        gg = -np.linalg.solve(quu, qq[np.ix_(u, [0, 1, 2, 3])])
        qz, qzz, quz, quu0 = q[:4], qq[:4, :4], qq[np.ix_(u, [0, 1, 2, 3])], qq[np.ix_(u, u)]
        vz = qz + gg.T @ quu0 @ kk + gg.T @ q[u] + quz.T @ kk
        vzz = qzz + gg.T @ quu0 @ gg + gg.T @ quz + quz.T @ gg
        vzz = 0.5 * (vzz + vzz.T)
        k_a[k], gain_a[k] = kk[0], gg[0]
        if switch:
            k_w[seg + 1], gain_w[seg + 1] = kk[1], gg[1]
    k_w[0] = -vz[3] / (vzz[3, 3] + rho)
    return k_a, gain_a, k_w, gain_w


@pytest.mark.parametrize("time_weight", [0.0, 25.0])
def test_backward_pass_matches_a_dense_reference_built_from_the_model(time_weight):
    _check_backward_pass_against_dense(dataclasses.replace(scenario2(), time_weight=time_weight))


@pytest.mark.parametrize("wind", [(8.0, -6.0), (-14.0, 3.0)])
def test_backward_pass_in_wind_matches_the_dense_reference(wind):
    _check_backward_pass_against_dense(dataclasses.replace(scenario2(), time_weight=5.0, wind_m_s=wind))


def _check_backward_pass_against_dense(p, zone_lam=None, zone_mu=0.0):
    rng = np.random.default_rng(5)
    _, optimal_controls, optimal_times, lam, _ = converged_kernel_state(p)
    # Near (not at) the optimum, so that gains and deviations are all non-trivial.
    controls = np.clip(optimal_controls + rng.normal(0.0, 1.0, p.num_steps), -25.0, 25.0)
    times = optimal_times + np.array([0.3, -0.2, 0.25])
    states = rollout(p.start_array, controls, times, p.nodes_per_segment, p.speed_m_s, p.wind_x, p.wind_y)
    lam = lam + rng.normal(0.0, 1.0, lam.shape)
    mu = np.array([3.0, 7.0])
    rho = 1e3  # every control Hessian positive definite, no bound active
    ok, _, _, gains = kernel_backward(p, states, controls, times, lam, mu, rho, zone_lam, zone_mu)
    assert ok
    reference = dense_backward(p, states, controls, times, lam, mu, rho, zone_lam, zone_mu)
    assert np.all(np.abs(controls + gains[0]) < p.accel_limit_m_s2)  # unconstrained, as the reference assumes
    for got, want in zip(gains, reference):
        np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-10)
    return states


def test_backward_pass_at_the_optimum_gives_a_zero_step():
    p = scenario2()
    states, controls, times, lam, mu = converged_kernel_state(p)
    ok, dv1, _, (k_a, _, k_w, _) = kernel_backward(p, states, controls, times, lam, mu, 0.0)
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
    assert last.constraint_violation_m <= CpddpOptions().constraint_tolerance_m
    assert sol.history[0].constraint_violation_m > 1.0  # it started far from the waypoints


def test_numerical_failure_returns_unconverged_with_a_reason():
    p = scenario2()
    sol = solve(p, max_iterations=2, globalize=False)
    assert not sol.converged
    assert "iteration limit" in sol.status
    assert np.all(np.isfinite(sol.states))


def test_a_waypoint_still_missed_at_the_largest_penalty_ends_the_attempt():
    """100 random waypoints, draw 4: from the warm start a waypoint stays 6 m off while its penalty climbs to the
    cap. The attempt ends there, with that reason, instead of crawling on to the iteration limit (500) stuck
    0.15 m off."""
    problem = random_turning_problem(np.random.default_rng([100, 4]), num_waypoints=100)
    warm = geometric_warm_start(problem)
    opts = CpddpOptions()
    sol = _cpddp_attempt(problem, warm.controls, warm.segment_times, opts, None)
    assert not sol.converged and "still missed at the maximum penalty" in sol.status
    assert sol.iterations < 100 and sol.history[-1].penalty == opts.max_penalty
    assert sol.max_waypoint_error_m > opts.constraint_tolerance_m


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


@pytest.mark.parametrize("method, options, message", [
    ("cpddp", {"max_iterations": -1}, "max_iterations must be a positive integer"),
    ("cpddp", {"max_iteration": 10}, "unknown option 'max_iteration' for method 'cpddp'; its options are: max_iterations"),
    ("cpddp", {"tolerance": 0.0}, "tolerance must be a positive number"),
    ("cpddp-paper", {"max_iterations": 0}, "max_iterations must be a positive integer"),
    ("cddp", {"penalty_growth": 0.5}, "penalty_growth must be at least 1"),
    ("cpddp-paper", {"globalize": True}, "unknown option 'globalize' for method 'cpddp-paper'"),
    ("ipopt", {"max_iter": 2.5}, "max_iter must be a positive integer"),
])
def test_bad_options_raise_what_the_docstring_says(method, options, message):
    from solver import SolverInputError

    with pytest.raises(SolverInputError, match=re.escape(message)):
        solve(scenario2(), method=method, **options)
    assert issubclass(SolverInputError, ValueError)


def test_cost_is_the_objective_including_the_time_term():
    from solver.model import terminal_cost

    base = scenario2()
    weighted = dataclasses.replace(base, time_weight=50.0)
    sol = solve(weighted)
    energy = float(0.5 * weighted.control_weight * np.sum(sol.controls**2 * np.diff(sol.times)))
    terminal = terminal_cost(sol.states[-1], weighted.target_array, weighted.terminal_weight)
    assert sol.time_cost == pytest.approx(50.0 * sol.segment_times.sum())
    assert sol.cost == pytest.approx(terminal + energy + sol.time_cost, rel=1e-12)
    assert solve(base).time_cost == 0.0


def test_white_noise_starts_reach_the_optimum_locally():
    """The paper's Monte Carlo (section 4.4) in small: uniform random controls, the local solve alone. Guards the
    short-mission regularization (local time damping here sent a majority of such starts into loops)."""
    p = scenario2()
    rng = np.random.default_rng(0)
    for _ in range(20):
        sol = solve(p, initial_controls=rng.uniform(-30.0, 30.0, p.num_steps), globalize=False)
        assert sol.converged, sol.status
        assert sol.cost == pytest.approx(511.78, abs=0.01)


@pytest.mark.parametrize("option, value", [("regularization_growth", 1.0), ("long_mission_segments", 0)])
def test_bad_regularization_options_are_refused(option, value):
    with pytest.raises(ValueError, match=option):
        solve(scenario2(), **{option: value})
