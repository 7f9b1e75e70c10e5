"""Minimum time through exact waypoints on the planner's discretization, solved by CasADi/IPOPT.

An independent reference for the closed-loop tests: it imports nothing of ``solver`` (the idea is the one of
``solver.ipopt_reference``, direct multiple shooting over the same Euler discretization, but the problem is
another one and is written out here). Decision variables: every node's state x_k = (east, north, course)
(K+1, 3), every lateral acceleration a_k (K,) and every segment time theta_j (S,), S = number of waypoints
(the segments from the start to the last waypoint; the planner's soft-target extension beyond the last
waypoint is not part of the mission and is left out). Segment j has n Euler steps of theta_j / n:

    x_{k+1} = x_k + theta_j / n * (V cos psi_k, V sin psi_k, a_k / V)

minimise sum_j theta_j subject to x_0 = start, position of node (j+1) n = waypoint j exactly, |a_k| <= a_max.

The course at the last waypoint is free: the minimum time through the waypoints, a lower bound of any plan on
this discretization whatever it asks of the arrival (the planner's soft target asks to arrive about along the
last leg, which can only cost time).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MinimumTime:
    """The solved minimum-time problem (SI units)."""

    total_s: float
    segment_times_s: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    converged: bool
    status: str


def euler_rollout(start, controls, segment_times, n: int, speed: float) -> np.ndarray:
    """States (K+1, 3) of the Euler steps above from ``start``, written out plainly (no solver code)."""
    states = np.empty((len(controls) + 1, 3))
    states[0] = start
    for k, a in enumerate(controls):
        h = segment_times[k // n] / n
        x, y, psi = states[k]
        states[k + 1] = (x + h * speed * math.cos(psi), y + h * speed * math.sin(psi), psi + h * a / speed)
    return states


def minimum_time_through_waypoints(start, waypoints, n: int, speed: float, accel_limit: float,
                                   tol: float = 1e-10) -> MinimumTime:
    """Solve the problem of the module docstring from a guess that knows nothing of any plan: nodes spread
    evenly along the straight legs, course along each leg, no turning, each leg's time its chord / speed."""
    import casadi as ca

    start = np.asarray(start, dtype=float)
    wps = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    num_segments = len(wps)
    num_steps = num_segments * n
    ends = np.vstack([start[:2], wps])
    chords = np.hypot(*np.diff(ends, axis=0).T)

    x = ca.SX.sym("x", 3, num_steps + 1)
    a = ca.SX.sym("a", num_steps)
    theta = ca.SX.sym("theta", num_segments)
    g = [x[:, 0] - ca.DM(start)]
    for k in range(num_steps):
        h = theta[k // n] / n
        psi = x[2, k]
        g.append(x[:, k + 1] - (x[:, k] + h * ca.vertcat(speed * ca.cos(psi), speed * ca.sin(psi), a[k] / speed)))
    for j, (wx, wy) in enumerate(wps):
        g.append(x[:2, (j + 1) * n] - ca.DM([wx, wy]))
    w = ca.vertcat(ca.reshape(x, -1, 1), a, theta)
    nlp = {"x": w, "f": ca.sum1(theta), "g": ca.vertcat(*g)}
    solver = ca.nlpsol("minimum_time", "ipopt", nlp, {
        "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.tol": tol, "ipopt.max_iter": 3000})

    # bounds: generous, and checked to be inactive below (half the straight time; plus two full turns)
    full_turn_s = 2.0 * math.pi * speed / accel_limit
    lower, upper = 0.5 * chords / speed, chords / speed + 2.0 * full_turn_s
    inf = np.inf
    lbx = np.concatenate([np.full(3 * (num_steps + 1), -inf), np.full(num_steps, -accel_limit), lower])
    ubx = np.concatenate([np.full(3 * (num_steps + 1), inf), np.full(num_steps, accel_limit), upper])

    guess = np.empty((num_steps + 1, 3))
    for j in range(num_segments):
        course = math.atan2(*(ends[j + 1] - ends[j])[::-1])
        for i in range(n + (1 if j == num_segments - 1 else 0)):
            guess[j * n + i] = (*(ends[j] + (ends[j + 1] - ends[j]) * i / n), course)
    guess[0, 2] = start[2]
    x0 = np.concatenate([guess.reshape(-1), np.zeros(num_steps), chords / speed])  # node by node, as w

    result = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
    stats = solver.stats()
    values = np.asarray(result["x"]).ravel()
    states = values[:3 * (num_steps + 1)].reshape(num_steps + 1, 3)
    controls = values[3 * (num_steps + 1):3 * (num_steps + 1) + num_steps]
    times = values[-num_segments:]
    inactive = bool(np.all(times > lower + 1e-6) and np.all(times < upper - 1e-6))
    return MinimumTime(total_s=float(np.sum(times)), segment_times_s=times, states=states, controls=controls,
                       converged=bool(stats.get("success", False)) and inactive,
                       status=f"{stats.get('return_status')}, time bounds {'inactive' if inactive else 'ACTIVE'}")
