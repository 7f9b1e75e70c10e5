"""The action model: constant-speed planar fixed-wing, one Euler step, its cost and their derivatives.

One step of segment j with duration theta (step dt = theta / n), state x = (px_m, py_m, psi_rad) and
lateral acceleration a (m/s^2), in a steady wind w = (w_x, w_y) m/s (east, north):

    f(x, a, theta) = x + (theta / n) * (V cos psi + w_x, V sin psi + w_y, a / V)
    l(a, theta)    = (1/2 R a^2 + W_t) theta / n      (W_t: optional weight on flight time, default 0)

psi is the air-relative heading (the direction the airframe points; the lateral acceleration turns it), so
the ground velocity is the air velocity V (cos psi, sin psi) plus the wind. The wind enters only the
theta column of the Jacobian (w / n); the second derivatives of f do not depend on it. Every function takes
the wind as trailing arguments ``wind_x``, ``wind_y`` (m/s, default 0: still air).

Derivatives are taken with respect to y = (px, py, psi, a, theta) (index order used everywhere below).
All functions are numba-compiled; the ``*_into`` variants write into caller-owned arrays so the solvers'
hot loops never allocate. The allocating wrappers exist for tests and for callers outside the hot path.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

NUMBA_OPTIONS = dict(cache=True, fastmath=False, nogil=True)


@njit(**NUMBA_OPTIONS)
def wrap_angle(angle: float) -> float:
    """Wrap an angle in radians to (-pi, pi].

    The kernels' jitted twin of ``mavlink_mission.geodesy.wrap_angle`` (same interval, compared in the tests):
    numba kernels need a jitted function, and the solver imports nothing of the MAVLink side.
    """
    wrapped = math.atan2(math.sin(angle), math.cos(angle))
    return math.pi if wrapped <= -math.pi else wrapped


@njit(**NUMBA_OPTIONS)
def step_into(
    x: np.ndarray, a: float, theta: float, n: int, speed: float, out: np.ndarray, wind_x: float = 0.0,
    wind_y: float = 0.0,
) -> None:
    """x_next = f(x, a, theta) written into ``out`` (3,). ``x`` (3,) and ``out`` may be the same array."""
    h = theta / n
    psi = x[2]
    out[0] = x[0] + h * (speed * math.cos(psi) + wind_x)
    out[1] = x[1] + h * (speed * math.sin(psi) + wind_y)
    out[2] = psi + h * a / speed


@njit(**NUMBA_OPTIONS)
def step_jacobian_into(
    x: np.ndarray, a: float, theta: float, n: int, speed: float, jac: np.ndarray, wind_x: float = 0.0,
    wind_y: float = 0.0,
) -> None:
    """Jacobian of f with respect to y = (px, py, psi, a, theta) written into ``jac`` (3, 5)."""
    h = theta / n
    c = math.cos(x[2])
    s = math.sin(x[2])
    jac[:, :] = 0.0
    jac[0, 0] = 1.0
    jac[1, 1] = 1.0
    jac[2, 2] = 1.0
    jac[0, 2] = -h * speed * s
    jac[1, 2] = h * speed * c
    jac[2, 3] = h / speed
    jac[0, 4] = (speed * c + wind_x) / n
    jac[1, 4] = (speed * s + wind_y) / n
    jac[2, 4] = a / (speed * n)


@njit(**NUMBA_OPTIONS)
def weighted_step_hessian_into(
    x: np.ndarray, a: float, theta: float, n: int, speed: float, weights: np.ndarray, hess: np.ndarray
) -> None:
    """sum_m weights[m] * d^2 f_m / dy^2 for y = (px, py, psi, a, theta), written into ``hess`` (5, 5).

    This is the second-order dynamics term of DDP (weights = the next node's value gradient). It does not
    depend on the wind (f is linear in theta with a psi-independent wind term), so it takes none.
    """
    h = theta / n
    c = math.cos(x[2])
    s = math.sin(x[2])
    hess[:, :] = 0.0
    # d2 px / dpsi2 = -h V cos, d2 py / dpsi2 = -h V sin
    hess[2, 2] = -h * speed * (weights[0] * c + weights[1] * s)
    # d2 px / dpsi dtheta = -V sin / n, d2 py / dpsi dtheta = V cos / n
    cross = speed * (-weights[0] * s + weights[1] * c) / n
    hess[2, 4] = cross
    hess[4, 2] = cross
    # d2 psi / da dtheta = 1 / (V n)
    hess[3, 4] = weights[2] / (speed * n)
    hess[4, 3] = hess[3, 4]


@njit(**NUMBA_OPTIONS)
def running_cost(a: float, theta: float, n: int, control_weight: float, time_weight: float) -> float:
    """l(a, theta) = (1/2 R a^2 + W_t) theta / n: control energy and flight time of one step."""
    return (0.5 * control_weight * a * a + time_weight) * theta / n


@njit(**NUMBA_OPTIONS)
def running_cost_derivatives_into(
    a: float, theta: float, n: int, control_weight: float, time_weight: float, grad: np.ndarray, hess: np.ndarray
) -> None:
    """Gradient (2,) and Hessian (2, 2) of l with respect to (a, theta)."""
    grad[0] = control_weight * a * theta / n
    grad[1] = (0.5 * control_weight * a * a + time_weight) / n
    hess[0, 0] = control_weight * theta / n
    hess[0, 1] = control_weight * a / n
    hess[1, 0] = hess[0, 1]
    hess[1, 1] = 0.0


@njit(**NUMBA_OPTIONS)
def terminal_error_into(x: np.ndarray, target: np.ndarray, out: np.ndarray) -> None:
    """x - target with the heading error wrapped to (-pi, pi], written into ``out`` (3,)."""
    out[0] = x[0] - target[0]
    out[1] = x[1] - target[1]
    out[2] = wrap_angle(x[2] - target[2])


@njit(**NUMBA_OPTIONS)
def terminal_cost(x: np.ndarray, target: np.ndarray, weight: float) -> float:
    """phi(x) = 1/2 W |x - target|^2 with the heading error wrapped."""
    ex = x[0] - target[0]
    ey = x[1] - target[1]
    epsi = wrap_angle(x[2] - target[2])
    return 0.5 * weight * (ex * ex + ey * ey + epsi * epsi)


@njit(**NUMBA_OPTIONS)
def rollout_into(
    start: np.ndarray, controls: np.ndarray, segment_times: np.ndarray, n: int, speed: float, states: np.ndarray,
    wind_x: float = 0.0, wind_y: float = 0.0,
) -> None:
    """Integrate the Euler steps from ``start`` (3,) under ``controls`` (K,) into ``states`` (K+1, 3).

    The arithmetic is :func:`step_into`'s, operation for operation, written inline (no per-step views).
    """
    states[0, :] = start
    for k in range(controls.shape[0]):
        h = segment_times[k // n] / n
        psi = states[k, 2]
        states[k + 1, 0] = states[k, 0] + h * (speed * math.cos(psi) + wind_x)
        states[k + 1, 1] = states[k, 1] + h * (speed * math.sin(psi) + wind_y)
        states[k + 1, 2] = psi + h * controls[k] / speed


@njit(**NUMBA_OPTIONS)
def rollout(
    start: np.ndarray, controls: np.ndarray, segment_times: np.ndarray, n: int, speed: float, wind_x: float = 0.0,
    wind_y: float = 0.0,
) -> np.ndarray:
    """States (K+1, 3) of the Euler rollout of ``controls`` (K,) with per-segment ``segment_times`` (S,)."""
    states = np.empty((controls.shape[0] + 1, 3))
    rollout_into(start, controls, segment_times, n, speed, states, wind_x, wind_y)
    return states


@njit(**NUMBA_OPTIONS)
def trajectory_cost(
    states: np.ndarray,
    controls: np.ndarray,
    segment_times: np.ndarray,
    n: int,
    target: np.ndarray,
    terminal_weight: float,
    control_weight: float,
    time_weight: float,
) -> float:
    """J = phi(x_K) + sum_k l(a_k, theta_j(k)) for a rolled-out trajectory (no penalty terms)."""
    total = terminal_cost(states[states.shape[0] - 1], target, terminal_weight)
    for k in range(controls.shape[0]):
        total += running_cost(controls[k], segment_times[k // n], n, control_weight, time_weight)
    return total


@njit(**NUMBA_OPTIONS)
def waypoint_errors(states: np.ndarray, waypoints: np.ndarray, n: int) -> np.ndarray:
    """Distance (m) from each waypoint to its node (j+1)*n, shape (S-1,)."""
    out = np.empty(waypoints.shape[0])
    for j in range(waypoints.shape[0]):
        node = (j + 1) * n
        out[j] = math.hypot(states[node, 0] - waypoints[j, 0], states[node, 1] - waypoints[j, 1])
    return out


def step(x: np.ndarray, a: float, theta: float, n: int, speed: float, wind: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """f(x, a, theta), shape (3,) (allocating wrapper of :func:`step_into`); ``wind`` (east, north) m/s."""
    out = np.empty(3)
    step_into(np.asarray(x, dtype=float), float(a), float(theta), int(n), float(speed), out,
              float(wind[0]), float(wind[1]))
    return out


def step_jacobian(
    x: np.ndarray, a: float, theta: float, n: int, speed: float, wind: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """df/dy, shape (3, 5), y = (px, py, psi, a, theta); ``wind`` (east, north) m/s."""
    jac = np.empty((3, 5))
    step_jacobian_into(np.asarray(x, dtype=float), float(a), float(theta), int(n), float(speed), jac,
                       float(wind[0]), float(wind[1]))
    return jac


def weighted_step_hessian(x: np.ndarray, a: float, theta: float, n: int, speed: float, weights: np.ndarray) -> np.ndarray:
    """sum_m weights[m] d^2 f_m / dy^2, shape (5, 5)."""
    hess = np.empty((5, 5))
    weighted_step_hessian_into(
        np.asarray(x, dtype=float), float(a), float(theta), int(n), float(speed), np.asarray(weights, dtype=float), hess
    )
    return hess


@njit(**NUMBA_OPTIONS)
def evaluate_trajectory(
    start: np.ndarray,
    controls: np.ndarray,
    segment_times: np.ndarray,
    n: int,
    speed: float,
    target: np.ndarray,
    terminal_weight: float,
    control_weight: float,
    time_weight: float,
    waypoints: np.ndarray,
    wind_x: float = 0.0,
    wind_y: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """(states (K+1, 3), node times (K+1,) in s, cost J, waypoint errors (S-1,) in m) of a control sequence.

    One call for everything a Solution reports: :func:`rollout` (in the wind ``wind_x``, ``wind_y`` m/s),
    the cumulative node times, :func:`trajectory_cost` and :func:`waypoint_errors`.
    """
    states = rollout(start, controls, segment_times, n, speed, wind_x, wind_y)
    num_steps = controls.shape[0]
    node_times = np.empty(num_steps + 1)
    node_times[0] = 0.0
    for k in range(num_steps):
        node_times[k + 1] = node_times[k] + segment_times[k // n] / n
    cost = trajectory_cost(states, controls, segment_times, n, target, terminal_weight, control_weight, time_weight)
    return states, node_times, cost, waypoint_errors(states, waypoints, n)
