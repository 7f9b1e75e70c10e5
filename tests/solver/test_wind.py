"""Steady wind: the model's derivatives by finite differences, the validation, and every method's optimum
against IPOPT (the exhaustive 8 directions x 3 speeds sweep is bench/solver_wind.py)."""
import dataclasses
import math

import numpy as np
import pytest

from solver import WaypointProblem, model, solve
from solver.problem import MAX_WIND_FRACTION
from solver.scenarios import random_problem, random_turning_problem, scenario2
from solver.wind import air_heading_for_course, ground_speed_along

N, V = 90, 30.0
WINDS = [(7.0, -4.0), (-12.0, 5.0), (0.0, 14.9)]


def _args(y):
    return y[:3], y[3], y[4]


@pytest.mark.parametrize("wind", WINDS)
@pytest.mark.parametrize("seed", range(3))
def test_step_jacobian_in_wind_matches_finite_differences(seed, wind):
    rng = np.random.default_rng(seed)
    y = np.array([*rng.uniform(-100, 100, 2), rng.uniform(-4, 4), rng.uniform(-30, 30), rng.uniform(5, 20)])
    jac = model.step_jacobian(*_args(y), N, V, wind)
    eps = 1e-6
    fd = np.empty((3, 5))
    for i in range(5):
        e = np.zeros(5)
        e[i] = eps
        fd[:, i] = (model.step(*_args(y + e), N, V, wind) - model.step(*_args(y - e), N, V, wind)) / (2 * eps)
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-8)
    # The wind is really in it: the theta column differs from still air by w / n.
    still = model.step_jacobian(*_args(y), N, V)
    np.testing.assert_allclose(jac[:2, 4] - still[:2, 4], np.array(wind) / N, rtol=1e-12)


@pytest.mark.parametrize("wind", WINDS)
def test_weighted_hessian_is_the_derivative_of_the_wind_jacobian(wind):
    rng = np.random.default_rng(4)
    y = np.array([*rng.uniform(-100, 100, 2), rng.uniform(-4, 4), rng.uniform(-30, 30), rng.uniform(5, 20)])
    w = rng.normal(size=3) * 50
    hess = model.weighted_step_hessian(*_args(y), N, V, w)
    eps = 1e-5
    fd = np.empty((5, 5))
    for i in range(5):
        e = np.zeros(5)
        e[i] = eps
        fd[:, i] = (w @ model.step_jacobian(*_args(y + e), N, V, wind)
                    - w @ model.step_jacobian(*_args(y - e), N, V, wind)) / (2 * eps)
    np.testing.assert_allclose(hess, fd, rtol=1e-5, atol=1e-7)


def test_rollout_in_wind_is_the_euler_recursion_of_the_contract():
    rng = np.random.default_rng(3)
    n, times, wind = 7, np.array([3.0, 5.0, 2.5]), (4.0, -9.0)
    controls = rng.uniform(-30, 30, 3 * n)
    start = np.array([1.0, -2.0, 0.3])
    states = model.rollout(start, controls, times, n, V, *wind)
    x = start.copy()
    expected = [x.copy()]
    for k, a in enumerate(controls):
        dt = times[k // n] / n
        x = x + dt * np.array([V * np.cos(x[2]) + wind[0], V * np.sin(x[2]) + wind[1], a / V])
        expected.append(x.copy())
    np.testing.assert_allclose(states, np.array(expected), rtol=0, atol=1e-10)


def _cost(problem, controls, times):
    return model.evaluate_trajectory(
        problem.start_array, controls, times, problem.nodes_per_segment, problem.speed_m_s, problem.target_array,
        problem.terminal_weight, problem.control_weight, problem.time_weight, problem.waypoint_array,
        problem.wind_x, problem.wind_y)[2]


def _adjoint_gradient(problem, controls, times):
    """dJ/d(controls, times) by the adjoint recursion over the model's Jacobian (with the wind)."""
    n, wind = problem.nodes_per_segment, (problem.wind_x, problem.wind_y)
    states = model.rollout(problem.start_array, controls, times, n, problem.speed_m_s, *wind)
    err = states[-1] - problem.target_array
    err[2] = math.atan2(math.sin(err[2]), math.cos(err[2]))
    lam = problem.terminal_weight * err
    g_a, g_t = np.zeros_like(controls), np.zeros_like(times)
    grad, hess = np.empty(2), np.empty((2, 2))
    for k in range(len(controls) - 1, -1, -1):
        seg = k // n
        jac = model.step_jacobian(states[k], controls[k], times[seg], n, problem.speed_m_s, wind)
        model.running_cost_derivatives_into(controls[k], times[seg], n, problem.control_weight,
                                            problem.time_weight, grad, hess)
        g_a[k] = lam @ jac[:, 3] + grad[0]
        g_t[seg] += lam @ jac[:, 4] + grad[1]
        lam = jac[:, :3].T @ lam
    return g_a, g_t


def test_cost_gradient_in_wind_matches_finite_differences():
    p = dataclasses.replace(scenario2(), wind_m_s=(8.0, -5.0), time_weight=3.0, waypoints=[],
                            segment_time_guess_s=25.0, segment_time_bounds_s=(5.0, 60.0), nodes_per_segment=30)
    rng = np.random.default_rng(9)
    controls, times = rng.uniform(-10, 10, p.num_steps), np.array([24.0])
    g_a, g_t = _adjoint_gradient(p, controls, times)
    eps = 1e-6
    for k in rng.choice(p.num_steps, 6, replace=False):
        e = np.zeros(p.num_steps)
        e[k] = eps
        fd = (_cost(p, controls + e, times) - _cost(p, controls - e, times)) / (2 * eps)
        assert g_a[k] == pytest.approx(fd, rel=1e-5, abs=1e-7)
    fd_t = (_cost(p, controls, times + eps) - _cost(p, controls, times - eps)) / (2 * eps)
    assert g_t[0] == pytest.approx(fd_t, rel=1e-6)
    # ... and the wind changes the cost (it moves the end point).
    assert _cost(p, controls, times) != pytest.approx(_cost(dataclasses.replace(p, wind_m_s=(0.0, 0.0)), controls, times))


@pytest.mark.parametrize("course_deg, wind, expected", [
    (0.0, (10.0, 0.0), 40.0),                       # tailwind
    (0.0, (-10.0, 0.0), 20.0),                      # headwind
    (90.0, (10.0, 0.0), math.sqrt(30.0**2 - 100)),  # crosswind
    (45.0, (0.0, 0.0), 30.0),
])
def test_ground_speed_along_a_course(course_deg, wind, expected):
    got = ground_speed_along(math.radians(course_deg), 30.0, wind)
    assert got == pytest.approx(expected, rel=1e-12)
    # The air heading that holds the course really makes the ground velocity point along it at that speed.
    psi = air_heading_for_course(math.radians(course_deg), 30.0, wind)
    ground = 30.0 * np.array([math.cos(psi), math.sin(psi)]) + wind
    np.testing.assert_allclose(ground, got * np.array([math.cos(math.radians(course_deg)),
                                                       math.sin(math.radians(course_deg))]), atol=1e-12)


@pytest.mark.parametrize("wind, words", [((0.0, 31.0), "crosswind"), ((-35.0, 0.0), "no progress")])
def test_ground_speed_along_refuses_what_cannot_be_flown(wind, words):
    with pytest.raises(ValueError, match=words):
        ground_speed_along(0.0, 30.0, wind)
    assert ground_speed_along(0.0, 30.0, (-29.0, 0.0)) == pytest.approx(1.0)  # slow, but progress


def test_too_strong_a_wind_is_refused_naming_the_field_and_values():
    with pytest.raises(ValueError) as info:
        dataclasses.replace(scenario2(), wind_m_s=(27.0, 1.0))
    assert "wind_m_s" in str(info.value) and "27.0" in str(info.value) and "1.0" in str(info.value)
    assert MAX_WIND_FRACTION == 0.9
    dataclasses.replace(scenario2(), wind_m_s=(26.9, 0.0))  # just below 0.9 V is accepted
    with pytest.raises(ValueError, match="wind_m_s"):
        dataclasses.replace(scenario2(), wind_m_s=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="wind_m_s"):
        dataclasses.replace(scenario2(), wind_m_s=(float("nan"), 0.0))


def test_the_time_bound_check_uses_the_ground_speed_along_the_chord():
    base = dict(start=(0.0, 0.0, 0.0), target=(400.0, 0.0, 0.0), segment_time_guess_s=10.0,
                segment_time_bounds_s=(5.0, 11.0))
    # 400 m in at most 11 s: 30 m/s covers 330 m, too short in still air and in a headwind...
    with pytest.raises(ValueError, match=r"segment_time_bounds_s\[0\]"):
        WaypointProblem(**base)
    with pytest.raises(ValueError, match="best-case ground speed 22.00"):
        WaypointProblem(**base, wind_m_s=(-8.0, 0.0))
    # ... but a 10 m/s tailwind makes it 440 m.
    WaypointProblem(**base, wind_m_s=(10.0, 0.0))


def test_random_generators_take_a_wind_and_bound_times_by_the_ground_speed():
    still = random_problem(np.random.default_rng(4), 3)
    windy = random_problem(np.random.default_rng(4), 3, wind_m_s=(10.0, 0.0))
    assert windy.waypoints == still.waypoints and windy.wind_m_s == (10.0, 0.0)
    ends = windy.segment_endpoints
    for j in range(windy.num_segments):
        chord = ends[j + 1] - ends[j]
        lower = np.hypot(*chord) / ground_speed_along(math.atan2(chord[1], chord[0]), 30.0, (10.0, 0.0))
        assert windy.time_bounds[j, 0] == pytest.approx(lower, rel=1e-12)
    turning = random_turning_problem(np.random.default_rng(4), wind_m_s=(0.0, -12.0))
    assert turning.wind_m_s == (0.0, -12.0)
    assert random_turning_problem(np.random.default_rng(4)).waypoints == turning.waypoints


casadi = pytest.importorskip("casadi")
from solver.ipopt_reference import IpoptReference  # noqa: E402
from solver.warm_start import geometric_warm_start  # noqa: E402


def best_ipopt(problem):
    ref = IpoptReference(problem)
    warm = geometric_warm_start(problem)
    runs = [r for r in (ref.solve(np.zeros(problem.num_steps)), ref.solve(warm.controls, warm.segment_times))
            if r.converged]
    assert runs, "IPOPT did not converge from either start"
    return min(runs, key=lambda r: r.cost)


def assert_agrees(sol, ref, problem):
    assert sol.converged, sol.status
    assert sol.max_waypoint_error_m < 0.01
    assert abs(sol.cost - ref.cost) <= 1e-4 * ref.cost
    np.testing.assert_allclose(sol.segment_times, ref.segment_times, atol=2e-3)
    np.testing.assert_array_equal(
        sol.states, model.rollout(problem.start_array, sol.controls, sol.segment_times, problem.nodes_per_segment,
                                  problem.speed_m_s, problem.wind_x, problem.wind_y))


def test_scenario2_in_wind_reaches_the_ipopt_optimum():
    p = dataclasses.replace(scenario2(), wind_m_s=(6.0, -8.0))
    sol = solve(p)
    assert_agrees(sol, best_ipopt(p), p)
    # The wind changes the plan: a 10 m/s wind from the north-west slows the legs toward it.
    assert sol.cost > 520.0 and sol.total_time_s > 26.0


# Representative directions and speeds (all 8 x 3 in bench/solver_wind.py).
@pytest.mark.parametrize("direction, speed", [(0, 5.0), (3, 10.0), (5, 15.0), (6, 15.0), (1, 10.0)])
def test_random_problems_in_wind_reach_the_ipopt_optimum(direction, speed):
    angle = direction * math.pi / 4
    p = random_problem(np.random.default_rng(2000 + direction), 1 + direction % 4,
                       wind_m_s=(speed * math.cos(angle), speed * math.sin(angle)))
    assert_agrees(solve(p), best_ipopt(p), p)


def test_the_paper_methods_fly_the_wind():
    p = dataclasses.replace(scenario2(), wind_m_s=(3.0, 2.0))
    paper = solve(p, method="cpddp-paper")
    assert paper.converged, paper.status
    assert paper.max_waypoint_error_m < 0.05
    # IPOPT polishing from the paper's answer barely moves it: a local optimum of the problem in wind.
    polished = IpoptReference(p).solve(paper.controls, paper.segment_times)
    assert polished.converged
    assert paper.cost == pytest.approx(polished.cost, rel=2e-3)
    np.testing.assert_allclose(paper.segment_times, polished.segment_times, atol=0.01)
    fixed = solve(p, method="cddp")
    assert fixed.converged, fixed.status
    np.testing.assert_array_equal(fixed.segment_times, [9.0, 9.0, 9.0])
    np.testing.assert_array_equal(
        fixed.states, model.rollout(p.start_array, fixed.controls, fixed.segment_times, p.nodes_per_segment,
                                    p.speed_m_s, p.wind_x, p.wind_y))
    still = solve(scenario2(), method="cddp")
    assert fixed.cost != pytest.approx(still.cost, rel=1e-3)


def test_ground_speeds_along_is_the_scalar_formula_for_every_course():
    from solver.wind import ground_speed_along, ground_speeds_along

    rng = np.random.default_rng(3)
    courses = rng.uniform(-np.pi, np.pi, 400)
    for wind in ((0.0, 0.0), (8.0, -5.0), (29.0, 12.0)):  # the last one cannot hold some courses at 30 m/s
        speeds = ground_speeds_along(courses, 30.0, wind)
        unheld = 0
        for course, speed in zip(courses, speeds):
            try:
                expected = ground_speed_along(float(course), 30.0, wind)
            except ValueError:
                expected, unheld = 0.0, unheld + 1
            assert speed == pytest.approx(max(expected, 0.0), abs=1e-12)
        assert (unheld > 0) == (wind == (29.0, 12.0))
