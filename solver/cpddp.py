"""Production C-PDDP: free-time DDP with exact waypoints (augmented Lagrangian), box-QP controls, line search.

Free segment times, made exact and linear in the horizon. Each segment's flight time theta_j is carried
as a fourth state tau along the trajectory (tau is constant inside a segment), and it is *chosen* as a
control at the step that enters the segment: at the virtual step before node 0 for theta_0, and at the last
step of segment j-1 (the step that lands on waypoint j-1) for theta_j. The augmented problem

    z = (px, py, psi, tau),   z_{k+1} = (f(x_k, a_k, tau_k), tau_k)     inside a segment
                              z_{k+1} = (f(x_k, a_k, tau_k), w_j)       on the step entering segment j

is an ordinary optimal control problem with controls a_k (and w_j on S-1 steps), so full second-order DDP
(including the dynamics' second derivatives) optimizes controls and all segment times together, with
per-step cost independent of the number of segments. This is the paper's parameterization (theta_j is a
per-segment parameter updated at the waypoint instant), but the value function's coupling between the
segment times, which the paper approximates with delta-x-old, is carried exactly.

Waypoints are equality constraints p_{(j+1)n} = w_j, handled by an augmented Lagrangian: the cost-to-go
receives lambda_j^T c_j + mu_j / 2 |c_j|^2 at each waypoint node; after each inner DDP solve
lambda_j <- lambda_j + mu_j c_j, and mu_j grows tenfold where |c_j| did not shrink fourfold. Controls and
segment times are boxes handled exactly by 1-D/2-D box QPs in the backward pass, with the feedback gains of
clamped coordinates set to zero. Steps are accepted by a backtracking line search on the augmented
Lagrangian against the model's predicted decrease; Levenberg-Marquardt regularization on Q_uu adapts
(Tassa, Erez and Todorov 2012).

The kernel is re-entrant: all iteration state lives in caller-owned arrays, so the driver can run it in
chunks (to report progress through a callback) or in one call.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from solver.box_qp import box_qp1, box_qp2
from solver.model import (
    NUMBA_OPTIONS,
    rollout_into,
    running_cost_derivatives_into,
    step_into,
    step_jacobian_into,
    terminal_error_into,
    trajectory_cost,
    weighted_step_hessian_into,
)

# Kernel status codes.
RUNNING = 0
CONVERGED = 1
MAX_ITERATIONS = 2
REGULARIZATION_FAILED = 3
LINE_SEARCH_FAILED = 4
NON_FINITE = 5

STATUS_TEXT = {
    RUNNING: "running",
    CONVERGED: "converged: waypoints met and the predicted decrease is below tolerance",
    MAX_ITERATIONS: "iteration limit reached before convergence",
    REGULARIZATION_FAILED: "regularization limit reached: the control Hessian could not be made positive definite",
    LINE_SEARCH_FAILED: "line search failed to decrease the augmented Lagrangian at maximum regularization",
    NON_FINITE: "non-finite values appeared in the iteration",
}

# Indices into the float scalar state array.
S_RHO, S_MERIT, S_COST, S_VIOL, S_ALPHA = 0, 1, 2, 3, 4
NUM_SCALARS = 5
# Indices into the integer state array.
I_ITER, I_STATUS, I_NEEDS_ROLLOUT = 0, 1, 2
NUM_INTS = 3

# Combined index layout of Q's arguments: state z = (px, py, psi, tau) at 0..3, controls a at 4, w at 5.
_Y_TO_C = (0, 1, 2, 4, 3)  # model derivative order (px, py, psi, a, theta) -> combined order


@njit(**NUMBA_OPTIONS)
def _clamp(value: float, lo: float, hi: float) -> float:
    return min(max(value, lo), hi)


@njit(**NUMBA_OPTIONS)
def constraint_violation(states: np.ndarray, waypoints: np.ndarray, n: int) -> float:
    """max_j |p_{(j+1)n} - w_j| in metres (0 when there are no waypoints)."""
    worst = 0.0
    for j in range(waypoints.shape[0]):
        node = (j + 1) * n
        worst = max(worst, math.hypot(states[node, 0] - waypoints[j, 0], states[node, 1] - waypoints[j, 1]))
    return worst


@njit(**NUMBA_OPTIONS)
def augmented_lagrangian(
    states: np.ndarray, cost: float, waypoints: np.ndarray, n: int, lam: np.ndarray, mu: np.ndarray
) -> float:
    """J + sum_j lambda_j^T c_j + mu_j / 2 |c_j|^2 with c_j = p_{(j+1)n} - w_j."""
    total = cost
    for j in range(waypoints.shape[0]):
        node = (j + 1) * n
        cx = states[node, 0] - waypoints[j, 0]
        cy = states[node, 1] - waypoints[j, 1]
        total += lam[j, 0] * cx + lam[j, 1] * cy + 0.5 * mu[j] * (cx * cx + cy * cy)
    return total


@njit(**NUMBA_OPTIONS)
def backward_pass(
    states: np.ndarray,
    controls: np.ndarray,
    times: np.ndarray,
    n: int,
    speed: float,
    accel_limit: float,
    time_lo: np.ndarray,
    time_hi: np.ndarray,
    target: np.ndarray,
    terminal_weight: float,
    control_weight: float,
    waypoints: np.ndarray,
    lam: np.ndarray,
    mu: np.ndarray,
    rho: float,
    k_a: np.ndarray,
    gain_a: np.ndarray,
    k_w: np.ndarray,
    gain_w: np.ndarray,
) -> tuple[bool, float, float]:
    """One DDP backward pass of the augmented-state problem.

    Fills feedforward/feedback gains: ``k_a`` (K,), ``gain_a`` (K, 4) for the accelerations and ``k_w`` (S,),
    ``gain_w`` (S, 4) for the segment times (entry 0 is theta_0, chosen at the virtual step before node 0).
    Returns (ok, dV1, dV2): the predicted change of the merit for step alpha is alpha dV1 + alpha^2 dV2.
    ok is False when a control Hessian is not positive definite at this regularization ``rho``.
    """
    num_steps = controls.shape[0]
    vz = np.zeros(4)
    vzz = np.zeros((4, 4))
    jac = np.empty((3, 5))
    hess = np.empty((5, 5))
    lgrad = np.empty(2)
    lhess = np.empty((2, 2))
    jc = np.zeros((3, 6))
    qc = np.empty(6)
    qcc = np.empty((6, 6))
    tmp = np.empty((3, 6))
    r = np.empty(6)
    err = np.empty(3)
    huu = np.empty((2, 2))
    gu = np.empty(2)
    lo = np.empty(2)
    hi = np.empty(2)
    du = np.empty(2)
    free = np.empty(2, dtype=np.bool_)
    gain = np.zeros((2, 4))

    terminal_error_into(states[num_steps], target, err)
    for i in range(3):
        vz[i] = terminal_weight * err[i]
        vzz[i, i] = terminal_weight
    dv1 = 0.0
    dv2 = 0.0

    for k in range(num_steps - 1, -1, -1):
        node = k + 1
        seg = k // n
        switch = node % n == 0 and node < num_steps
        if switch:
            # Waypoint seg sits at this node: add the augmented-Lagrangian term to the cost-to-go.
            cx = states[node, 0] - waypoints[seg, 0]
            cy = states[node, 1] - waypoints[seg, 1]
            vz[0] += lam[seg, 0] + mu[seg] * cx
            vz[1] += lam[seg, 1] + mu[seg] * cy
            vzz[0, 0] += mu[seg]
            vzz[1, 1] += mu[seg]
        theta = times[seg]
        a = controls[k]
        step_jacobian_into(states[k], a, theta, n, speed, jac)
        weighted_step_hessian_into(states[k], a, theta, n, speed, vz[:3], hess)
        running_cost_derivatives_into(a, theta, n, control_weight, lgrad, lhess)

        for m in range(3):
            for yi in range(5):
                jc[m, _Y_TO_C[yi]] = jac[m, yi]
        sel = 5 if switch else 3  # where the next node's tau comes from: a new choice w, or tau itself
        # Q gradient.
        for c in range(6):
            acc = 0.0
            for m in range(3):
                acc += jc[m, c] * vz[m]
            qc[c] = acc
        qc[4] += lgrad[0]
        qc[3] += lgrad[1]
        qc[sel] += vz[3]
        # Q Hessian: Jc^T Vxx Jc + second-order dynamics + running cost + the tau' coupling.
        for m in range(3):
            for c in range(6):
                acc = 0.0
                for p in range(3):
                    acc += vzz[m, p] * jc[p, c]
                tmp[m, c] = acc
        for c1 in range(6):
            for c2 in range(c1, 6):
                acc = 0.0
                for m in range(3):
                    acc += jc[m, c1] * tmp[m, c2]
                qcc[c1, c2] = acc
                qcc[c2, c1] = acc
        for yi in range(5):
            for yj in range(5):
                qcc[_Y_TO_C[yi], _Y_TO_C[yj]] += hess[yi, yj]
        qcc[4, 4] += lhess[0, 0]
        qcc[4, 3] += lhess[0, 1]
        qcc[3, 4] += lhess[1, 0]
        qcc[3, 3] += lhess[1, 1]
        for c in range(6):
            acc = 0.0
            for m in range(3):
                acc += jc[m, c] * vzz[m, 3]
            r[c] = acc
        for c in range(6):
            qcc[sel, c] += r[c]
            qcc[c, sel] += r[c]
        qcc[sel, sel] += vzz[3, 3]

        # Control subproblem.
        gain[:, :] = 0.0
        if switch:
            nxt = seg + 1
            huu[0, 0] = qcc[4, 4] + rho
            huu[0, 1] = qcc[4, 5]
            huu[1, 0] = qcc[5, 4]
            huu[1, 1] = qcc[5, 5] + rho
            gu[0] = qc[4]
            gu[1] = qc[5]
            lo[0] = -accel_limit - a
            hi[0] = accel_limit - a
            lo[1] = time_lo[nxt] - times[nxt]
            hi[1] = time_hi[nxt] - times[nxt]
            if not box_qp2(huu, gu, lo, hi, du, free):
                return False, 0.0, 0.0
            if free[0] and free[1]:
                det = huu[0, 0] * huu[1, 1] - huu[0, 1] * huu[1, 0]
                for c in range(4):
                    gain[0, c] = -(huu[1, 1] * qcc[4, c] - huu[0, 1] * qcc[5, c]) / det
                    gain[1, c] = -(-huu[1, 0] * qcc[4, c] + huu[0, 0] * qcc[5, c]) / det
            elif free[0]:
                for c in range(4):
                    gain[0, c] = -qcc[4, c] / huu[0, 0]
            elif free[1]:
                for c in range(4):
                    gain[1, c] = -qcc[5, c] / huu[1, 1]
            nu = 2
        else:
            ok, d0, free0 = box_qp1(qcc[4, 4] + rho, qc[4], -accel_limit - a, accel_limit - a)
            if not ok:
                return False, 0.0, 0.0
            du[0] = d0
            du[1] = 0.0
            if free0:
                for c in range(4):
                    gain[0, c] = -qcc[4, c] / (qcc[4, 4] + rho)
            nu = 1

        # Predicted decrease and value function update (with the unregularized Q_uu).
        for i in range(nu):
            dv1 += du[i] * qc[4 + i]
            for j in range(nu):
                dv2 += 0.5 * du[i] * qcc[4 + i, 4 + j] * du[j]
        for c in range(4):
            acc = qc[c]
            for i in range(nu):
                acc += qcc[4 + i, c] * du[i]
                acc += gain[i, c] * qc[4 + i]
                for j in range(nu):
                    acc += gain[i, c] * qcc[4 + i, 4 + j] * du[j]
            vz[c] = acc
        for c1 in range(4):
            for c2 in range(c1, 4):
                acc = qcc[c1, c2]
                for i in range(nu):
                    acc += gain[i, c1] * qcc[4 + i, c2] + qcc[4 + i, c1] * gain[i, c2]
                    for j in range(nu):
                        acc += gain[i, c1] * qcc[4 + i, 4 + j] * gain[j, c2]
                vzz[c1, c2] = acc
                vzz[c2, c1] = acc
        k_a[k] = du[0]
        for c in range(4):
            gain_a[k, c] = gain[0, c]
        if switch:
            k_w[seg + 1] = du[1]
            for c in range(4):
                gain_w[seg + 1, c] = gain[1, c]

    # Virtual step before node 0: choose theta_0 (the start state itself is fixed).
    ok, d0, _ = box_qp1(vzz[3, 3] + rho, vz[3], time_lo[0] - times[0], time_hi[0] - times[0])
    if not ok:
        return False, 0.0, 0.0
    k_w[0] = d0
    gain_w[0, :] = 0.0
    dv1 += d0 * vz[3]
    dv2 += 0.5 * d0 * vzz[3, 3] * d0
    return True, dv1, dv2


@njit(**NUMBA_OPTIONS)
def forward_pass(
    alpha: float,
    start: np.ndarray,
    states: np.ndarray,
    controls: np.ndarray,
    times: np.ndarray,
    n: int,
    speed: float,
    accel_limit: float,
    time_lo: np.ndarray,
    time_hi: np.ndarray,
    k_a: np.ndarray,
    gain_a: np.ndarray,
    k_w: np.ndarray,
    gain_w: np.ndarray,
    new_states: np.ndarray,
    new_controls: np.ndarray,
    new_times: np.ndarray,
) -> None:
    """Roll out the closed-loop update with feedforward step ``alpha`` into the ``new_*`` arrays."""
    num_steps = controls.shape[0]
    new_times[0] = _clamp(times[0] + alpha * k_w[0], time_lo[0], time_hi[0])
    new_states[0, :] = start
    dz = np.empty(4)
    for k in range(num_steps):
        seg = k // n
        for i in range(3):
            dz[i] = new_states[k, i] - states[k, i]
        dz[3] = new_times[seg] - times[seg]
        a = controls[k] + alpha * k_a[k]
        for c in range(4):
            a += gain_a[k, c] * dz[c]
        new_controls[k] = _clamp(a, -accel_limit, accel_limit)
        if (k + 1) % n == 0 and k + 1 < num_steps:
            nxt = seg + 1
            w = times[nxt] + alpha * k_w[nxt]
            for c in range(4):
                w += gain_w[nxt, c] * dz[c]
            new_times[nxt] = _clamp(w, time_lo[nxt], time_hi[nxt])
        step_into(new_states[k], new_controls[k], new_times[seg], n, speed, new_states[k + 1])


@njit(**NUMBA_OPTIONS)
def run(
    start: np.ndarray,
    target: np.ndarray,
    waypoints: np.ndarray,
    n: int,
    speed: float,
    accel_limit: float,
    time_lo: np.ndarray,
    time_hi: np.ndarray,
    terminal_weight: float,
    control_weight: float,
    states: np.ndarray,
    controls: np.ndarray,
    times: np.ndarray,
    lam: np.ndarray,
    mu: np.ndarray,
    prev_err: np.ndarray,
    scalars: np.ndarray,
    ints: np.ndarray,
    options: np.ndarray,
    hist_cost: np.ndarray,
    hist_viol: np.ndarray,
    hist_times: np.ndarray,
    hist_alpha: np.ndarray,
    hist_mu: np.ndarray,
    iteration_stop: int,
) -> int:
    """Iterate C-PDDP until convergence, failure, or ``ints[I_ITER] == iteration_stop``; returns a status.

    State (updated in place): ``states`` (K+1, 3), ``controls`` (K,), ``times`` (S,), multipliers ``lam``
    (S-1, 2), penalties ``mu`` (S-1,) and the waypoint errors at the last multiplier update ``prev_err``
    (S-1,), ``scalars`` (rho, merit, cost, violation, alpha) and ``ints``
    (iteration, status, needs_rollout). ``options`` = (max_iter, tol, constraint_tol, mu_growth, mu_max,
    rho_min, rho_max). History rows are written at each iteration's index.
    """
    max_iter = int(options[0])
    tol = options[1]
    constraint_tol = options[2]
    mu_growth = options[3]
    mu_max = options[4]
    rho_min = options[5]
    rho_max = options[6]
    num_steps = controls.shape[0]
    num_segments = times.shape[0]
    num_wp = waypoints.shape[0]

    k_a = np.zeros(num_steps)
    gain_a = np.zeros((num_steps, 4))
    k_w = np.zeros(num_segments)
    gain_w = np.zeros((num_segments, 4))
    new_states = np.empty_like(states)
    new_controls = np.empty_like(controls)
    new_times = np.empty_like(times)

    if ints[I_NEEDS_ROLLOUT] == 1:
        rollout_into(start, controls, times, n, speed, states)
        cost = trajectory_cost(states, controls, times, n, target, terminal_weight, control_weight)
        scalars[S_COST] = cost
        scalars[S_MERIT] = augmented_lagrangian(states, cost, waypoints, n, lam, mu)
        scalars[S_VIOL] = constraint_violation(states, waypoints, n)
        ints[I_NEEDS_ROLLOUT] = 0
        if not math.isfinite(scalars[S_MERIT]):
            ints[I_STATUS] = NON_FINITE
            return NON_FINITE

    rho = scalars[S_RHO]
    merit = scalars[S_MERIT]
    cost = scalars[S_COST]
    viol = scalars[S_VIOL]
    it = ints[I_ITER]
    status = RUNNING
    while it < iteration_stop:
        if it >= max_iter:
            status = MAX_ITERATIONS
            break
        # Backward pass, raising the regularization until the control Hessians are positive definite.
        ok = False
        dv1 = 0.0
        dv2 = 0.0
        while True:
            ok, dv1, dv2 = backward_pass(
                states, controls, times, n, speed, accel_limit, time_lo, time_hi, target, terminal_weight,
                control_weight, waypoints, lam, mu, rho, k_a, gain_a, k_w, gain_w,
            )
            if ok:
                break
            rho = max(rho * 10.0, rho_min)
            if rho > rho_max:
                break
        if not ok:
            status = REGULARIZATION_FAILED
            break

        alpha = 0.0
        predicted = -(dv1 + dv2)
        if predicted < tol * (1.0 + abs(merit)):
            # Inner problem solved at these multipliers: finish or update the augmented Lagrangian.
            if viol <= constraint_tol:
                status = CONVERGED
                hist_cost[it] = cost
                hist_viol[it] = viol
                hist_times[it, :] = times
                hist_alpha[it] = 0.0
                hist_mu[it] = mu.max() if num_wp > 0 else 0.0
                it += 1
                break
            for j in range(num_wp):
                node = (j + 1) * n
                cx = states[node, 0] - waypoints[j, 0]
                cy = states[node, 1] - waypoints[j, 1]
                lam[j, 0] += mu[j] * cx
                lam[j, 1] += mu[j] * cy
                err = math.hypot(cx, cy)
                if err > 0.25 * prev_err[j] and err > constraint_tol:
                    mu[j] = min(mu[j] * mu_growth, mu_max)
                prev_err[j] = err
            merit = augmented_lagrangian(states, cost, waypoints, n, lam, mu)
        else:
            accepted = False
            alpha = 1.0
            for _ in range(20):
                forward_pass(
                    alpha, start, states, controls, times, n, speed, accel_limit, time_lo, time_hi,
                    k_a, gain_a, k_w, gain_w, new_states, new_controls, new_times,
                )
                new_cost = trajectory_cost(
                    new_states, new_controls, new_times, n, target, terminal_weight, control_weight
                )
                new_merit = augmented_lagrangian(new_states, new_cost, waypoints, n, lam, mu)
                expected = alpha * dv1 + alpha * alpha * dv2
                if math.isfinite(new_merit) and expected < 0.0 and (new_merit - merit) / expected > 1e-4:
                    accepted = True
                    break
                alpha *= 0.5
            if accepted:
                states[:, :] = new_states
                controls[:] = new_controls
                times[:] = new_times
                merit = new_merit
                cost = new_cost
                viol = constraint_violation(states, waypoints, n)
                rho = rho / 3.0 if rho / 3.0 >= rho_min else 0.0
            else:
                alpha = 0.0
                rho = max(rho * 10.0, rho_min)
                if rho > rho_max:
                    status = LINE_SEARCH_FAILED
                    break
        hist_cost[it] = cost
        hist_viol[it] = viol
        hist_times[it, :] = times
        hist_alpha[it] = alpha
        hist_mu[it] = mu.max() if num_wp > 0 else 0.0
        it += 1

    scalars[S_RHO] = rho
    scalars[S_MERIT] = merit
    scalars[S_COST] = cost
    scalars[S_VIOL] = viol
    ints[I_ITER] = it
    ints[I_STATUS] = status
    return status
