"""The paper's Algorithm 1 (C-PDDP, Zheng et al. 2024), and its fixed-time sibling C-DDP (section 4.3).

As published:
* waypoints by a quadratic penalty 1/2 mu |p_{w_j} - p_j|^2 at each waypoint node (eq. 21-26), mu starting at
  50 and growing 1.2x per iteration (Remark 4);
* Gauss-Newton derivatives of Q (eq. 11/26: no second derivatives of the dynamics), Levenberg-Marquardt
  regularization on the state side, V_xx + rho_v I and V_theta_theta + rho_nu with rho = 1e-5 (Remark 3);
* one time parameter theta_j per segment; its value-function derivatives are accumulated backward inside the
  segment only, and at the segment's first node (the waypoint instant) the update
  delta_theta_j = -V_tt^-1 (V_t + V_tx delta_x_old) uses the previous iteration's state deviation
  (eq. 35-37), clamped to [t_min, t_max];
* controls u_k = clamp(u_k + k_k + K_k dx_k + M_k dtheta_j) (eq. 30, Algorithm 1 line 24);
* stop when the cost changes by less than 1e-4 between iterations.
The model is :mod:`solver.model`'s, so a steady wind is honoured exactly as in the other methods.

Taken literally this diverges on scenario 2: the uncapped penalty grows without bound (1.2^400 ~ 1e32) and the
undamped theta step oscillates. ``stabilized=True`` (the default) departs from the paper in exactly three
places, each the smallest fix that makes it converge:
1. the theta step is damped by the paper's own damping coefficient alpha_l = 0.4 (Table 1), which the paper
   applies to the feedforward in eq. 15-16 but not in eq. 36-37;
2. a backtracking line search on the penalized cost (merit) scales the feedforward and the theta step by
   alpha in {1, 1/2, 1/4, ...}, accepting the first alpha that decreases the merit;
3. the penalty is capped (``max_penalty``, 1e3), and the stopping test is applied once the cap is reached
   (before that the merit changes with mu itself). A higher cap makes the Gauss-Newton model of the
   penalized problem so ill-conditioned that the line search stalls (1e4: no convergence in 1000 iterations
   on scenario 2); 1e3 leaves waypoint errors of millimetres on scenario 2.
Five stalled line searches in a row end the run with ``converged=False``. ``box_controls=True`` (off by
default, not in the paper) replaces the clamping of eq. 30 by a clamped feedforward with zeroed feedback gains.
``free_time=False`` holds the segment times at the guess: the paper's C-DDP baseline.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
from numba import njit

from solver.model import (
    NUMBA_OPTIONS,
    rollout_into,
    step_into,
    step_jacobian_into,
    terminal_error_into,
    trajectory_cost,
)
from solver.options import SolverInputError, check_positive, check_positive_int
from solver.problem import WaypointProblem
from solver.solution import IterationRecord, Solution, SolverHistory, build_solution

CONVERGED = 1
MAX_ITERATIONS = 2
DIVERGED = 3
LINE_SEARCH_FAILED = 4

STATUS_TEXT = {
    CONVERGED: "converged: cost change below tolerance",
    MAX_ITERATIONS: "iteration limit reached before convergence",
    DIVERGED: "diverged: non-finite or exploding merit",
    LINE_SEARCH_FAILED: "stalled: the line search found no decrease of the merit in 5 successive iterations",
}


@dataclass(frozen=True)
class PaperOptions:
    """Options of ``method="cpddp-paper"`` and ``method="cddp"`` (defaults: the paper's Table 1).

    Attributes:
        penalty: initial waypoint penalty mu.
        penalty_growth: factor on mu per iteration.
        max_penalty: cap on mu (stabilization 3; ``inf`` is the paper as published).
        regularization: rho_v = rho_nu added to V_xx and V_theta_theta.
        time_step_damping: factor on the theta step (stabilization 1; 1.0 is the paper as published).
        line_search: backtracking on the merit (stabilization 2).
        box_controls: clamp the feedforward in the backward pass and zero clamped steps' gains (not the paper).
        tolerance: stop when the cost changes by less than this.
        max_iterations: iteration limit.
        stabilized: False selects the paper as published (no cap, no damping, no line search).
    """

    penalty: float = 50.0
    penalty_growth: float = 1.2
    max_penalty: float = 1e3
    regularization: float = 1e-5
    time_step_damping: float = 0.4
    line_search: bool = True
    box_controls: bool = False
    tolerance: float = 1e-4
    max_iterations: int = 3000
    stabilized: bool = True

    def __post_init__(self) -> None:
        check_positive_int(self, "max_iterations")
        for name in ("penalty", "tolerance", "time_step_damping"):
            check_positive(self, name)
        if not self.regularization >= 0.0:
            raise SolverInputError(f"regularization must be non-negative, got {self.regularization!r}")
        if not self.penalty_growth >= 1.0:
            raise SolverInputError(f"penalty_growth must be at least 1, got {self.penalty_growth!r}")
        if not self.max_penalty >= self.penalty:
            raise SolverInputError(f"max_penalty {self.max_penalty!r} is below penalty {self.penalty!r}")


@njit(**NUMBA_OPTIONS)
def _merit(states, cost, waypoints, n, mu):
    total = cost
    for j in range(waypoints.shape[0]):
        node = (j + 1) * n
        cx = states[node, 0] - waypoints[j, 0]
        cy = states[node, 1] - waypoints[j, 1]
        total += 0.5 * mu * (cx * cx + cy * cy)
    return total


@njit(**NUMBA_OPTIONS)
def paper_backward_pass(
    states, controls, times, n, speed, target, terminal_weight, control_weight, time_weight, waypoints, mu, rho,
    dx_old, free_time, accel_limit, box_controls, k_ff, k_fb, m_fb, dtheta, wind_x, wind_y,
):
    """Algorithm 1 lines 7-18: gains k (K,), K (K, 3), M (K,) and per-segment dtheta (S,) (eq. 35)."""
    num_steps = controls.shape[0]
    vx = np.zeros(3)
    vxx = np.zeros((3, 3))
    vxt = np.zeros(3)
    jac = np.empty((3, 5))
    err = np.empty(3)
    fx = np.empty((3, 3))
    fu = np.empty(3)
    ft = np.empty(3)
    vr = np.empty((3, 3))
    qx = np.empty(3)
    qux = np.empty(3)
    qxt = np.empty(3)
    qxx = np.empty((3, 3))
    tmp = np.empty(3)
    terminal_error_into(states[num_steps], target, err)
    for i in range(3):
        vx[i] = terminal_weight * err[i]
        vxx[i, i] = terminal_weight
    vt = 0.0
    vtt = 0.0
    dv = 0.0
    for k in range(num_steps - 1, -1, -1):
        node = k + 1
        seg = k // n
        if node % n == 0 and node < num_steps:
            cx = states[node, 0] - waypoints[seg, 0]
            cy = states[node, 1] - waypoints[seg, 1]
            vx[0] += mu * cx
            vx[1] += mu * cy
            vxx[0, 0] += mu
            vxx[1, 1] += mu
        theta = times[seg]
        a = controls[k]
        h = theta / n
        step_jacobian_into(states[k], a, theta, n, speed, jac, wind_x, wind_y)
        for i in range(3):
            for j in range(3):
                fx[i, j] = jac[i, j]
            fu[i] = jac[i, 3]
            ft[i] = jac[i, 4]
        for i in range(3):
            for j in range(3):
                vr[i, j] = vxx[i, j] + (rho if i == j else 0.0)
        lu = control_weight * a * h
        luu = control_weight * h
        lt = (0.5 * control_weight * a * a + time_weight) / n
        lut = control_weight * a / n
        # Q derivatives (eq. 11 / 26).
        for j in range(3):
            acc = 0.0
            for i in range(3):
                acc += fx[i, j] * vx[i]
            qx[j] = acc
        qu = lu
        qt = lt + vt
        for i in range(3):
            qu += fu[i] * vx[i]
            qt += ft[i] * vx[i]
        # tmp = Vr f_u ; Q_uu = l_uu + f_u^T Vr f_u ; Q_ux = f_u^T Vr f_x ; Q_ut = l_ut + f_u^T Vr f_t + f_u^T V_xt
        for i in range(3):
            acc = 0.0
            for j in range(3):
                acc += vr[i, j] * fu[j]
            tmp[i] = acc
        quu = luu
        qut = lut
        for i in range(3):
            quu += fu[i] * tmp[i]
            qut += tmp[i] * ft[i] + fu[i] * vxt[i]
        for j in range(3):
            acc = 0.0
            for i in range(3):
                acc += tmp[i] * fx[i, j]
            qux[j] = acc
        # Q_xx = f_x^T Vr f_x ; Q_xt = f_x^T Vr f_t + f_x^T V_xt ; Q_tt = V_tt + f_t^T Vr f_t + 2 f_t^T V_xt
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for p in range(3):
                    for q in range(3):
                        acc += fx[p, i] * vr[p, q] * fx[q, j]
                qxx[i, j] = acc
        qtt = vtt
        for i in range(3):
            acc = 0.0
            for p in range(3):
                acc += fx[p, i] * vxt[p]
                for q in range(3):
                    acc += fx[p, i] * vr[p, q] * ft[q]
            qxt[i] = acc
            for q in range(3):
                qtt += ft[i] * vr[i, q] * ft[q]
            qtt += 2.0 * ft[i] * vxt[i]
        if not quu > 0.0:
            return False, 0.0
        kk = -qu / quu
        clamped = False
        if box_controls:
            if a + kk > accel_limit:
                kk = accel_limit - a
                clamped = True
            elif a + kk < -accel_limit:
                kk = -accel_limit - a
                clamped = True
        k_ff[k] = kk
        for i in range(3):
            k_fb[k, i] = 0.0 if clamped else -qux[i] / quu
        mm = -qut / quu if free_time and not clamped else 0.0
        m_fb[k] = mm
        dv += kk * qu + 0.5 * kk * kk * quu
        # Value function (eq. 17 / 29), written for general gains so that clamped steps (K = M = 0) stay
        # consistent; with unclamped gains it reduces to the paper's expressions.
        for i in range(3):
            gi = k_fb[k, i]
            vx[i] = qx[i] + gi * quu * kk + gi * qu + qux[i] * kk
            vxt[i] = qxt[i] + gi * quu * mm + gi * qut + qux[i] * mm
            for j in range(3):
                gj = k_fb[k, j]
                vxx[i, j] = qxx[i, j] + gi * quu * gj + gi * qux[j] + qux[i] * gj
        vt = qt + mm * quu * kk + mm * qu + qut * kk
        vtt = qtt + mm * quu * mm + 2.0 * mm * qut
        if k % n == 0:
            # Waypoint instant (segment start): the time update of eq. 35, then segment seg-1 starts afresh.
            if free_time:
                denom = vtt + rho
                num = vt
                for i in range(3):
                    num += vxt[i] * dx_old[k, i]
                dtheta[seg] = -num / denom if denom > 0.0 else 0.0
            else:
                dtheta[seg] = 0.0
            vt = 0.0
            vtt = 0.0
            vxt[:] = 0.0
    return True, dv


@njit(**NUMBA_OPTIONS)
def paper_forward_pass(
    alpha, time_damping, start, states, controls, times, n, speed, accel_limit, time_lo, time_hi,
    k_ff, k_fb, m_fb, dtheta, new_states, new_controls, new_times, wind_x, wind_y,
):
    """Algorithm 1 lines 19-26: new times (eq. 37) and the clamped closed-loop rollout (eq. 30)."""
    for j in range(times.shape[0]):
        new_times[j] = min(max(times[j] + alpha * time_damping * dtheta[j], time_lo[j]), time_hi[j])
    new_states[0, :] = start
    for k in range(controls.shape[0]):
        seg = k // n
        u = controls[k] + alpha * k_ff[k] + m_fb[k] * (new_times[seg] - times[seg])
        for i in range(3):
            u += k_fb[k, i] * (new_states[k, i] - states[k, i])
        new_controls[k] = min(max(u, -accel_limit), accel_limit)
        step_into(new_states[k], new_controls[k], new_times[seg], n, speed, new_states[k + 1], wind_x, wind_y)


@njit(**NUMBA_OPTIONS)
def paper_run(
    start, target, waypoints, n, speed, accel_limit, time_lo, time_hi, terminal_weight, control_weight, time_weight,
    states, controls, times, free_time, mu0, mu_growth, mu_max, rho, time_damping, line_search, box_controls,
    tol, max_iter, hist_cost, hist_viol, hist_times, hist_alpha, hist_mu, wind_x, wind_y,
):
    """Iterate Algorithm 1 in the wind (``wind_x``, ``wind_y`` m/s); returns (status, iterations). History rows
    are written per iteration."""
    num_steps = controls.shape[0]
    num_segments = times.shape[0]
    k_ff = np.zeros(num_steps)
    k_fb = np.zeros((num_steps, 3))
    m_fb = np.zeros(num_steps)
    dtheta = np.zeros(num_segments)
    dx_old = np.zeros((num_steps + 1, 3))
    new_states = np.empty_like(states)
    new_controls = np.empty_like(controls)
    new_times = np.empty_like(times)
    rollout_into(start, controls, times, n, speed, states, wind_x, wind_y)
    cost = trajectory_cost(states, controls, times, n, target, terminal_weight, control_weight, time_weight)
    mu = mu0
    prev_cost = np.inf
    stalled = 0
    for it in range(max_iter):
        ok, dv = paper_backward_pass(
            states, controls, times, n, speed, target, terminal_weight, control_weight, time_weight, waypoints, mu, rho,
            dx_old, free_time, accel_limit, box_controls, k_ff, k_fb, m_fb, dtheta, wind_x, wind_y,
        )
        if not ok:
            return DIVERGED, it
        merit = _merit(states, cost, waypoints, n, mu)
        alpha = 1.0
        accepted = False
        for _ in range(30 if line_search else 1):
            paper_forward_pass(
                alpha, time_damping, start, states, controls, times, n, speed, accel_limit, time_lo, time_hi,
                k_ff, k_fb, m_fb, dtheta, new_states, new_controls, new_times, wind_x, wind_y,
            )
            new_cost = trajectory_cost(
                new_states, new_controls, new_times, n, target, terminal_weight, control_weight, time_weight
            )
            new_merit = _merit(new_states, new_cost, waypoints, n, mu)
            if not line_search or (math.isfinite(new_merit) and new_merit <= merit):
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            stalled += 1
            if stalled >= 5:
                return LINE_SEARCH_FAILED, it + 1
        else:
            stalled = 0
        if accepted:
            for k in range(num_steps + 1):
                for i in range(3):
                    dx_old[k, i] = new_states[k, i] - states[k, i]
            states[:, :] = new_states
            controls[:] = new_controls
            times[:] = new_times
            cost = new_cost
        else:
            alpha = 0.0
            dx_old[:, :] = 0.0
        worst = 0.0
        for j in range(waypoints.shape[0]):
            node = (j + 1) * n
            worst = max(worst, math.hypot(states[node, 0] - waypoints[j, 0], states[node, 1] - waypoints[j, 1]))
        hist_cost[it] = cost
        hist_viol[it] = worst
        hist_times[it, :] = times
        hist_alpha[it] = alpha
        hist_mu[it] = mu
        if not math.isfinite(cost) or not math.isfinite(mu):
            return DIVERGED, it + 1
        merit_now = _merit(states, cost, waypoints, n, mu)
        if accepted and abs(merit_now - prev_cost) < tol and mu >= mu_max:
            return CONVERGED, it + 1
        prev_cost = merit_now
        mu = min(mu * mu_growth, mu_max)
    return MAX_ITERATIONS, max_iter


def solve_paper(
    problem: WaypointProblem,
    initial_controls: np.ndarray,
    opts: PaperOptions = PaperOptions(),
    *,
    free_time: bool,
    callback: Optional[Callable[[IterationRecord], None]] = None,
) -> Solution:
    """Run Algorithm 1 (``free_time=True``: C-PDDP) or its fixed-time variant (C-DDP) on ``problem``.

    The wind is honoured; fence zones are not part of the paper's method and are refused (SolverInputError).
    """
    if problem.num_zones:
        raise SolverInputError(
            f"method {'cpddp-paper' if free_time else 'cddp'!r} does not handle fence zones (problem has "
            f"{problem.num_zones}); use 'cpddp' or 'ipopt'"
        )
    if not opts.stabilized:
        opts = PaperOptions(**{**opts.__dict__, "max_penalty": np.inf, "time_step_damping": 1.0, "line_search": False})
    bounds = problem.time_bounds
    n = problem.nodes_per_segment
    states = np.empty((problem.num_steps + 1, 3))
    controls = np.asarray(initial_controls, dtype=float).copy()
    times = problem.time_guess.copy()
    rows = opts.max_iterations
    hist = (np.zeros(rows), np.zeros(rows), np.zeros((rows, problem.num_segments)), np.zeros(rows), np.zeros(rows))
    status, iterations = paper_run(
        problem.start_array, problem.target_array, problem.waypoint_array, n, float(problem.speed_m_s),
        float(problem.accel_limit_m_s2), np.ascontiguousarray(bounds[:, 0]), np.ascontiguousarray(bounds[:, 1]),
        float(problem.terminal_weight), float(problem.control_weight), float(problem.time_weight), states, controls,
        times, free_time,
        float(opts.penalty), float(opts.penalty_growth), float(opts.max_penalty), float(opts.regularization),
        float(opts.time_step_damping), bool(opts.line_search), bool(opts.box_controls),
        float(opts.tolerance),
        int(opts.max_iterations),
        *hist, problem.wind_x, problem.wind_y,
    )
    history = SolverHistory.from_arrays(*hist, iterations)
    if callback is not None:
        for record in history:
            callback(record)
    return build_solution(
        problem, controls, times,
        iterations=iterations,
        converged=status == CONVERGED,
        status=STATUS_TEXT[status],
        history=history,
        method="cpddp-paper" if free_time else "cddp",
    )
