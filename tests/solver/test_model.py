"""The action model's derivatives against central finite differences, and the rollout against plain numpy."""
import math

import numpy as np
import pytest

from solver import model

N, V = 90, 30.0


def _y_to_args(y):
    return y[:3], y[3], y[4]


@pytest.mark.parametrize("seed", range(5))
def test_step_jacobian_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    y = np.array([*rng.uniform(-100, 100, 2), rng.uniform(-4, 4), rng.uniform(-30, 30), rng.uniform(5, 20)])
    jac = model.step_jacobian(*_y_to_args(y), N, V)
    eps = 1e-6
    fd = np.empty((3, 5))
    for i in range(5):
        e = np.zeros(5)
        e[i] = eps
        fd[:, i] = (model.step(*_y_to_args(y + e), N, V) - model.step(*_y_to_args(y - e), N, V)) / (2 * eps)
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("seed", range(5))
def test_weighted_step_hessian_matches_finite_differences_of_the_jacobian(seed):
    rng = np.random.default_rng(10 + seed)
    y = np.array([*rng.uniform(-100, 100, 2), rng.uniform(-4, 4), rng.uniform(-30, 30), rng.uniform(5, 20)])
    w = rng.normal(size=3) * 50
    hess = model.weighted_step_hessian(*_y_to_args(y), N, V, w)
    eps = 1e-5
    fd = np.empty((5, 5))
    for i in range(5):
        e = np.zeros(5)
        e[i] = eps
        grad_plus = w @ model.step_jacobian(*_y_to_args(y + e), N, V)
        grad_minus = w @ model.step_jacobian(*_y_to_args(y - e), N, V)
        fd[:, i] = (grad_plus - grad_minus) / (2 * eps)
    np.testing.assert_allclose(hess, fd, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(hess, hess.T)


def test_running_cost_derivatives_match_finite_differences():
    a, theta, r, wt = 12.5, 8.3, 1.7, 40.0
    grad = np.empty(2)
    hess = np.empty((2, 2))
    model.running_cost_derivatives_into(a, theta, N, r, wt, grad, hess)
    f = lambda y: model.running_cost(y[0], y[1], N, r, wt)  # noqa: E731
    eps = 1e-5
    y = np.array([a, theta])
    fd_grad = np.array([(f(y + e) - f(y - e)) / (2 * eps) for e in np.eye(2) * eps])
    np.testing.assert_allclose(grad, fd_grad, rtol=1e-7)
    h = 1e-3
    fd_hess = np.array([[(f(y + ei + ej) - f(y + ei - ej) - f(y - ei + ej) + f(y - ei - ej)) / (4 * h * h)
                         for ej in np.eye(2) * h] for ei in np.eye(2) * h])
    np.testing.assert_allclose(hess, fd_hess, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("angle, expected", [(0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi),
                                             (3 * math.pi / 2, -math.pi / 2), (7.0, 7.0 - 2 * math.pi)])
def test_wrap_angle_lands_in_half_open_interval(angle, expected):
    assert model.wrap_angle(angle) == pytest.approx(expected, abs=1e-12)


def test_rollout_is_the_euler_recursion_of_the_contract():
    rng = np.random.default_rng(3)
    n, times = 7, np.array([3.0, 5.0, 2.5])
    controls = rng.uniform(-30, 30, 3 * n)
    start = np.array([1.0, -2.0, 0.3])
    states = model.rollout(start, controls, times, n, V)
    x = start.copy()
    expected = [x.copy()]
    for k, a in enumerate(controls):
        dt = times[k // n] / n
        x = x + dt * np.array([V * np.cos(x[2]), V * np.sin(x[2]), a / V])
        expected.append(x.copy())
    np.testing.assert_allclose(states, np.array(expected), rtol=0, atol=1e-10)


def test_trajectory_cost_is_terminal_plus_energy_plus_time():
    n, times = 5, np.array([2.0, 4.0])
    controls = np.linspace(-3, 3, 2 * n)
    states = model.rollout(np.zeros(3), controls, times, n, V)
    target = np.array([100.0, 20.0, 2 * math.pi + 0.1])  # the heading error must be wrapped
    err = states[-1] - target
    err[2] = math.atan2(math.sin(err[2]), math.cos(err[2]))
    dt = np.repeat(times / n, n)
    expected = 0.5 * 15.0 * err @ err + np.sum(0.5 * 2.0 * controls**2 * dt)
    assert model.trajectory_cost(states, controls, times, n, target, 15.0, 2.0, 0.0) == pytest.approx(expected, rel=1e-12)
    with_time = model.trajectory_cost(states, controls, times, n, target, 15.0, 2.0, 7.0)
    assert with_time == pytest.approx(expected + 7.0 * times.sum(), rel=1e-12)
