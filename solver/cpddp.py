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
lambda_j <- lambda_j + mu_j c_j, and mu_j grows tenfold where |c_j| did not shrink fourfold, up to a cap; an
inner solve that ends with a waypoint still missed at the capped penalty ends the run (WAYPOINT_STALLED): the
start is locally infeasible and the caller tries another (of 1955 attempts in the robustness and scaling
benches, none that reached the cap converged, and 7 went on for 364-474 iterations to the limit). Controls and
segment times are boxes handled exactly by 1-D/2-D box QPs in the backward pass, with the feedback gains of
clamped coordinates set to zero. Steps are accepted by a backtracking line search on the augmented
Lagrangian against the model's predicted decrease; Levenberg-Marquardt regularization on Q_uu adapts
(Tassa, Erez and Todorov 2012): rho grows by ``rho_growth`` where a control Hessian is not positive
definite or the line search fails and falls by 3 after each accepted step. On long missions (the driver's
choice) each segment time also has its own rho, raised alone where only that time's direction is not
convex, so that one hard turn does not damp every other step of the mission (:func:`backward_pass`).

Steady wind enters the step (ground velocity = air velocity + wind; psi is the air heading) and so only the
theta column of its Jacobian. Fence zones are inequalities g_z(p_k) <= 0 at every node k >= 1
(:mod:`solver.zone_kernels`), in the same augmented Lagrangian in PHR form: the cost-to-go receives
(max(0, lambda + mu g)^2 - lambda^2) / (2 mu) per node and zone (its gradient and Hessian on px, py in the
backward pass, its value in the merit), lambda <- max(0, lambda + mu g) at each multiplier update, and one
zone penalty mu grows tenfold while the largest violation does not shrink fourfold. Nodes whose term is
provably inactive (g is 1-Lipschitz) are not evaluated, so a fence costs O(K) plus the nodes near it.
Convergence needs both the waypoint errors and the largest zone violation within the constraint tolerance;
a fence still violated at the largest penalty ends the run with ZONE_INFEASIBLE.

The kernel is re-entrant: all iteration state lives in caller-owned arrays, so the driver can run it in
chunks (to report progress through a callback) or in one call.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from solver.box_qp import box_qp1, box_qp2
from solver.model import NUMBA_OPTIONS, terminal_cost, wrap_angle
from solver.zone_kernels import evaluate_zones, update_zone_multipliers, zone_constraint

# Floating-point contraction and reassociation for the hot loops; never 'nnan'/'ninf', so the finiteness
# checks of the line search stay valid.
KERNEL_OPTIONS = {**NUMBA_OPTIONS, "fastmath": {"nsz", "arcp", "contract", "reassoc"}}

# Kernel status codes.
RUNNING = 0
CONVERGED = 1
MAX_ITERATIONS = 2
REGULARIZATION_FAILED = 3
LINE_SEARCH_FAILED = 4
NON_FINITE = 5
ZONE_INFEASIBLE = 6
WAYPOINT_STALLED = 7

STATUS_TEXT = {
    RUNNING: "running",
    CONVERGED: "converged: waypoints met and the predicted decrease is below tolerance",
    MAX_ITERATIONS: "iteration limit reached before convergence",
    REGULARIZATION_FAILED: "regularization limit reached: the control Hessian could not be made positive definite",
    LINE_SEARCH_FAILED: "line search failed to decrease the augmented Lagrangian at maximum regularization",
    NON_FINITE: "non-finite values appeared in the iteration",
    ZONE_INFEASIBLE: "zone constraints could not be satisfied: a fence is still violated at the maximum penalty",
    WAYPOINT_STALLED: "waypoints could not be met: a waypoint is still missed at the maximum penalty",
}

# Indices into the float scalar state array.
S_RHO, S_MERIT, S_COST, S_VIOL, S_ALPHA, S_ZVIOL, S_ZMU, S_ZPREV = 0, 1, 2, 3, 4, 5, 6, 7
NUM_SCALARS = 8
# Indices into the integer state array.
I_ITER, I_STATUS, I_NEEDS_ROLLOUT = 0, 1, 2
NUM_INTS = 3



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
def _missed_at_max_penalty(states: np.ndarray, waypoints: np.ndarray, n: int, mu: np.ndarray, mu_max: float,
                           constraint_tol: float) -> bool:
    """Whether a waypoint whose penalty is already ``mu_max`` is still more than ``constraint_tol`` (m) off."""
    for j in range(waypoints.shape[0]):
        if mu[j] >= mu_max:
            node = (j + 1) * n
            if math.hypot(states[node, 0] - waypoints[j, 0], states[node, 1] - waypoints[j, 1]) > constraint_tol:
                return True
    return False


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


@njit(**KERNEL_OPTIONS)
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
    time_weight: float,
    waypoints: np.ndarray,
    lam: np.ndarray,
    mu: np.ndarray,
    rho: float,
    cos_psi: np.ndarray,
    sin_psi: np.ndarray,
    k_a: np.ndarray,
    gain_a: np.ndarray,
    k_w: np.ndarray,
    gain_w: np.ndarray,
    wind_x: float,
    wind_y: float,
    zone_params: np.ndarray,
    zone_offsets: np.ndarray,
    zone_vertices: np.ndarray,
    zone_lam: np.ndarray,
    zone_mu: float,
    zone_g: np.ndarray,
    rho_time: np.ndarray,
    rho_min: float,
    rho_max: float,
) -> tuple[bool, float, float]:
    """One DDP backward pass of the augmented-state problem.

    Fills feedforward/feedback gains: ``k_a`` (K,), ``gain_a`` (K, 4) for the accelerations and ``k_w`` (S,),
    ``gain_w`` (S, 4) for the segment times (entry 0 is theta_0, chosen at the virtual step before node 0).
    Returns (ok, dV1, dV2): the predicted change of the merit for step alpha is alpha dV1 + alpha^2 dV2.
    ok is False when a control Hessian is not positive definite at this regularization ``rho``.

    Segment times have a regularization of their own, ``rho_time`` (S,), added to their Hessians (``rho``
    too): where a switch step's control Hessian is positive in the acceleration but not positive definite
    once the next segment's time joins (the value is not convex in that time), that time's rho_time rises by
    ten (to at least ``rho_min``) and only its segment is redone, from the value function saved at the
    segment's end; likewise for theta_0 at the virtual step. A long mission's time nonconvexity thus damps its
    own time, not every step of the mission (which the global ``rho`` would); ok is False when a rho_time
    would pass ``rho_max`` (with ``rho_max`` <= ``rho_min`` there is no separate time regularization: such a
    step fails as an acceleration's does). ``rho_time`` is updated in place.
    ``cos_psi``, ``sin_psi`` (K,) are cos/sin of each node's course, as the forward pass leaves them.

    The wind (``wind_x``, ``wind_y``, m/s) enters the theta column of the step Jacobian only. Fence zones
    (:mod:`solver.zone_kernels`; multipliers ``zone_lam`` (K+1, Z), penalty ``zone_mu``, constraint values
    ``zone_g`` (K+1, Z) as :func:`solver.zone_kernels.evaluate_zones` left them for these states) add their
    PHR terms' gradient and Hessian on (px, py) at every node k >= 1 where the term is active.

    The step Jacobian Fz = diag(1, 1, 1, keep) + E is sparse (E has five entries; keep = 0 on the step that
    enters a new segment, where tau' = w), and Q is assembled from that structure rather than dense products.
    The derivatives are those of :mod:`solver.model` written out inline (the hot loop must not allocate or
    zero dense blocks); tests compare this pass with a dense reference built from the model's functions.
    """
    num_steps = controls.shape[0]

    # Value function at the next node: gradient (v0..v3) and the symmetric Hessian (w00..w33), as scalars
    # so that the recursion stays in registers.
    v0 = terminal_weight * (states[num_steps, 0] - target[0])
    v1 = terminal_weight * (states[num_steps, 1] - target[1])
    v2 = terminal_weight * wrap_angle(states[num_steps, 2] - target[2])
    v3 = 0.0
    w00 = terminal_weight
    w11 = terminal_weight
    w22 = terminal_weight
    w01 = w02 = w03 = w12 = w13 = w23 = w33 = 0.0
    dv1 = 0.0
    dv2 = 0.0
    num_zones = zone_params.shape[0]

    saved_seg = -1
    b_v0 = b_v1 = b_v2 = b_v3 = 0.0
    b_w00 = b_w01 = b_w02 = b_w03 = b_w11 = b_w12 = b_w13 = b_w22 = b_w23 = b_w33 = 0.0
    b_dv1 = b_dv2 = 0.0
    k = num_steps - 1
    while k >= 0:
        node = k + 1
        seg = k // n
        switch = node % n == 0 and node < num_steps
        if seg != saved_seg:
            # First step of segment seg (going backward): keep the value function here to redo the segment.
            saved_seg = seg
            b_v0, b_v1, b_v2, b_v3 = v0, v1, v2, v3
            b_w00, b_w01, b_w02, b_w03, b_w11 = w00, w01, w02, w03, w11
            b_w12, b_w13, b_w22, b_w23, b_w33 = w12, w13, w22, w23, w33
            b_dv1, b_dv2 = dv1, dv2
        for z in range(num_zones):
            shifted = zone_lam[node, z] + zone_mu * zone_g[node, z]
            if shifted > 0.0:
                g, gx, gy, gxx, gxy, gyy = zone_constraint(
                    zone_params, zone_offsets, zone_vertices, z, states[node, 0], states[node, 1]
                )
                shifted = zone_lam[node, z] + zone_mu * g
                if shifted > 0.0:
                    v0 += shifted * gx
                    v1 += shifted * gy
                    w00 += zone_mu * gx * gx + shifted * gxx
                    w01 += zone_mu * gx * gy + shifted * gxy
                    w11 += zone_mu * gy * gy + shifted * gyy
        if switch:
            # Waypoint seg sits at this node: add the augmented-Lagrangian term to the cost-to-go.
            cx = states[node, 0] - waypoints[seg, 0]
            cy = states[node, 1] - waypoints[seg, 1]
            v0 += lam[seg, 0] + mu[seg] * cx
            v1 += lam[seg, 1] + mu[seg] * cy
            w00 += mu[seg]
            w11 += mu[seg]
        theta = times[seg]
        a = controls[k]
        keep = 0.0 if switch else 1.0
        h = theta / n
        cs = cos_psi[k]
        sn = sin_psi[k]
        # Jacobian entries (model.step_jacobian_into) and the second-order terms
        # (model.weighted_step_hessian_into with weights v0..v2).
        e02 = -h * speed * sn
        e12 = h * speed * cs
        e03 = (speed * cs + wind_x) / n
        e13 = (speed * sn + wind_y) / n
        e23 = a / (speed * n)
        fa = h / speed
        h22 = -h * speed * (v0 * cs + v1 * sn)
        h23 = speed * (-v0 * sn + v1 * cs) / n
        ha3 = v2 / (speed * n)
        la = control_weight * a * h
        laa = control_weight * h
        lt = (0.5 * control_weight * a * a + time_weight) / n
        lat = control_weight * a / n

        # Q gradient: Fz^T v + l_z, Q_a = Fa^T v + l_a, Q_w = v_3.
        qz0 = v0
        qz1 = v1
        qz2 = v2 + e02 * v0 + e12 * v1
        qz3 = keep * v3 + e03 * v0 + e13 * v1 + e23 * v2 + lt
        qa = fa * v2 + la
        qw = v3
        # M = W Fz (rows 2 and 3 needed beyond what Q_zz reuses), Q_zz = Fz^T M, Q_az = Fa^T M, Q_wz = e3^T M.
        m22 = w22 + e02 * w02 + e12 * w12
        m23 = keep * w23 + e03 * w02 + e13 * w12 + e23 * w22
        m32 = w23 + e02 * w03 + e12 * w13
        m33 = keep * w33 + e03 * w03 + e13 * w13 + e23 * w23
        q00 = w00
        q01 = w01
        q11 = w11
        q02 = w02 + e02 * w00 + e12 * w01
        q12 = w12 + e02 * w01 + e12 * w11
        q03 = keep * w03 + e03 * w00 + e13 * w01 + e23 * w02
        q13 = keep * w13 + e03 * w01 + e13 * w11 + e23 * w12
        q22 = m22 + e02 * q02 + e12 * q12 + h22
        q23 = m23 + e02 * q03 + e12 * q13 + h23
        q33 = keep * m33 + e03 * q03 + e13 * q13 + e23 * m23
        qa0 = fa * w02
        qa1 = fa * w12
        qa2 = fa * m22
        qa3 = fa * m23 + ha3 + lat
        qw0 = w03
        qw1 = w13
        qw2 = m32
        qw3 = m33
        qaa = fa * fa * w22 + laa
        qaw = fa * w23
        qww = w33

        # Control subproblem: box QP, gains of clamped coordinates zero.
        k00 = k01 = k02 = k03 = 0.0  # acceleration feedback
        k10 = k11 = k12 = k13 = 0.0  # segment-time feedback
        if switch:
            nxt = seg + 1
            h00 = qaa + rho
            h11 = qww + rho + rho_time[nxt]
            ok, d0, d1, free0, free1 = box_qp2(
                h00, qaw, h11, qa, qw, -accel_limit - a, accel_limit - a,
                time_lo[nxt] - times[nxt], time_hi[nxt] - times[nxt],
            )
            if not ok:
                if not h00 > 0.0 or not rho_max > rho_min:
                    return False, 0.0, 0.0
                # Not convex in the next segment's time: damp that time and redo this segment.
                rho_time[nxt] = max(rho_time[nxt] * 10.0, rho_min)
                if rho_time[nxt] > rho_max:
                    return False, 0.0, 0.0
                v0, v1, v2, v3 = b_v0, b_v1, b_v2, b_v3
                w00, w01, w02, w03, w11 = b_w00, b_w01, b_w02, b_w03, b_w11
                w12, w13, w22, w23, w33 = b_w12, b_w13, b_w22, b_w23, b_w33
                dv1, dv2 = b_dv1, b_dv2
                k = (seg + 1) * n - 1
                continue
            if free0 and free1:
                det = h00 * h11 - qaw * qaw
                i00 = h11 / det
                i01 = -qaw / det
                i11 = h00 / det
                k00 = -(i00 * qa0 + i01 * qw0)
                k01 = -(i00 * qa1 + i01 * qw1)
                k02 = -(i00 * qa2 + i01 * qw2)
                k03 = -(i00 * qa3 + i01 * qw3)
                k10 = -(i01 * qa0 + i11 * qw0)
                k11 = -(i01 * qa1 + i11 * qw1)
                k12 = -(i01 * qa2 + i11 * qw2)
                k13 = -(i01 * qa3 + i11 * qw3)
            elif free0:
                inv = 1.0 / h00
                k00, k01, k02, k03 = -qa0 * inv, -qa1 * inv, -qa2 * inv, -qa3 * inv
            elif free1:
                inv = 1.0 / h11
                k10, k11, k12, k13 = -qw0 * inv, -qw1 * inv, -qw2 * inv, -qw3 * inv
        else:
            ok, d0, free0 = box_qp1(qaa + rho, qa, -accel_limit - a, accel_limit - a)
            if not ok:
                return False, 0.0, 0.0
            d1 = 0.0
            if free0:
                inv = 1.0 / (qaa + rho)
                k00, k01, k02, k03 = -qa0 * inv, -qa1 * inv, -qa2 * inv, -qa3 * inv

        # Predicted decrease and the value function (with the unregularized Q_uu):
        # V_z = Q_z + K^T (Q_uu d + Q_u) + Q_zu d ;  V_zz = Q_zz + K^T Q_uu K + K^T Q_uz + Q_zu K.
        dv1 += d0 * qa + d1 * qw
        dv2 += 0.5 * (d0 * qaa * d0 + 2.0 * d0 * qaw * d1 + d1 * qww * d1)
        r0 = qaa * d0 + qaw * d1 + qa
        r1 = qaw * d0 + qww * d1 + qw
        v0 = qz0 + k00 * r0 + k10 * r1 + qa0 * d0 + qw0 * d1
        v1 = qz1 + k01 * r0 + k11 * r1 + qa1 * d0 + qw1 * d1
        v2 = qz2 + k02 * r0 + k12 * r1 + qa2 * d0 + qw2 * d1
        v3 = qz3 + k03 * r0 + k13 * r1 + qa3 * d0 + qw3 * d1
        # p_c = Q_uu K[:, c] + Q_uz[:, c] for each state coordinate c.
        p00 = qaa * k00 + qaw * k10 + qa0
        p01 = qaa * k01 + qaw * k11 + qa1
        p02 = qaa * k02 + qaw * k12 + qa2
        p03 = qaa * k03 + qaw * k13 + qa3
        p10 = qaw * k00 + qww * k10 + qw0
        p11 = qaw * k01 + qww * k11 + qw1
        p12 = qaw * k02 + qww * k12 + qw2
        p13 = qaw * k03 + qww * k13 + qw3
        # V_zz[i, j] = Q_zz[i, j] + K0[j] p0[i] + K1[j] p1[i] + Q_az[j] K0[i] + Q_wz[j] K1[i]
        w00 = q00 + k00 * p00 + k10 * p10 + qa0 * k00 + qw0 * k10
        w01 = q01 + k01 * p00 + k11 * p10 + qa1 * k00 + qw1 * k10
        w02 = q02 + k02 * p00 + k12 * p10 + qa2 * k00 + qw2 * k10
        w03 = q03 + k03 * p00 + k13 * p10 + qa3 * k00 + qw3 * k10
        w11 = q11 + k01 * p01 + k11 * p11 + qa1 * k01 + qw1 * k11
        w12 = q12 + k02 * p01 + k12 * p11 + qa2 * k01 + qw2 * k11
        w13 = q13 + k03 * p01 + k13 * p11 + qa3 * k01 + qw3 * k11
        w22 = q22 + k02 * p02 + k12 * p12 + qa2 * k02 + qw2 * k12
        w23 = q23 + k03 * p02 + k13 * p12 + qa3 * k02 + qw3 * k12
        w33 = q33 + k03 * p03 + k13 * p13 + qa3 * k03 + qw3 * k13
        k_a[k] = d0
        gain_a[k, 0] = k00
        gain_a[k, 1] = k01
        gain_a[k, 2] = k02
        gain_a[k, 3] = k03
        if switch:
            k_w[seg + 1] = d1
            gain_w[seg + 1, 0] = k10
            gain_w[seg + 1, 1] = k11
            gain_w[seg + 1, 2] = k12
            gain_w[seg + 1, 3] = k13
        k -= 1

    # Virtual step before node 0: choose theta_0 (the start state itself is fixed).
    while True:
        ok, d0, _ = box_qp1(w33 + rho + rho_time[0], v3, time_lo[0] - times[0], time_hi[0] - times[0])
        if ok:
            break
        if not rho_max > rho_min:
            return False, 0.0, 0.0
        rho_time[0] = max(rho_time[0] * 10.0, rho_min)
        if rho_time[0] > rho_max:
            return False, 0.0, 0.0
    k_w[0] = d0
    gain_w[0, :] = 0.0
    dv1 += d0 * v3
    dv2 += 0.5 * d0 * w33 * d0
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
    target: np.ndarray,
    terminal_weight: float,
    control_weight: float,
    time_weight: float,
    k_a: np.ndarray,
    gain_a: np.ndarray,
    k_w: np.ndarray,
    gain_w: np.ndarray,
    new_states: np.ndarray,
    new_controls: np.ndarray,
    new_times: np.ndarray,
    new_cos: np.ndarray,
    new_sin: np.ndarray,
    wind_x: float,
    wind_y: float,
) -> float:
    """Roll out the closed-loop update with feedforward step ``alpha`` into the ``new_*`` arrays.

    Returns the cost J of the new trajectory. The Euler step and the cost are those of
    :func:`solver.model.step_into` and :func:`solver.model.trajectory_cost`, fused into one pass that also
    keeps cos/sin of every node's course (``new_cos``, ``new_sin`` (K,)) for the next backward pass.
    With ``alpha = 0`` and zero gains it evaluates the current controls and times.
    """
    num_steps = controls.shape[0]
    new_times[0] = _clamp(times[0] + alpha * k_w[0], time_lo[0], time_hi[0])
    new_states[0, :] = start
    energy = 0.0
    for k in range(num_steps):
        seg = k // n
        d0 = new_states[k, 0] - states[k, 0]
        d1 = new_states[k, 1] - states[k, 1]
        d2 = new_states[k, 2] - states[k, 2]
        d3 = new_times[seg] - times[seg]
        a = controls[k] + alpha * k_a[k] + gain_a[k, 0] * d0 + gain_a[k, 1] * d1 + gain_a[k, 2] * d2 + gain_a[k, 3] * d3
        a = _clamp(a, -accel_limit, accel_limit)
        new_controls[k] = a
        if (k + 1) % n == 0 and k + 1 < num_steps:
            nxt = seg + 1
            w = times[nxt] + alpha * k_w[nxt]
            w += gain_w[nxt, 0] * d0 + gain_w[nxt, 1] * d1 + gain_w[nxt, 2] * d2 + gain_w[nxt, 3] * d3
            new_times[nxt] = _clamp(w, time_lo[nxt], time_hi[nxt])
        theta = new_times[seg]
        h = theta / n
        psi = new_states[k, 2]
        cs = math.cos(psi)
        sn = math.sin(psi)
        new_cos[k] = cs
        new_sin[k] = sn
        new_states[k + 1, 0] = new_states[k, 0] + h * (speed * cs + wind_x)
        new_states[k + 1, 1] = new_states[k, 1] + h * (speed * sn + wind_y)
        new_states[k + 1, 2] = psi + h * a / speed
        energy += (0.5 * control_weight * a * a + time_weight) * theta / n
    return energy + terminal_cost(new_states[num_steps], target, terminal_weight)


@njit(**NUMBA_OPTIONS)
def _merit(
    states: np.ndarray, cost: float, waypoints: np.ndarray, n: int, lam: np.ndarray, mu: np.ndarray,
    zone_params: np.ndarray, zone_offsets: np.ndarray, zone_vertices: np.ndarray, zone_lam: np.ndarray,
    zone_mu: float, zone_ref: np.ndarray, zone_g: np.ndarray,
) -> tuple[float, float]:
    """(augmented Lagrangian incl. the zones' PHR terms, max zone violation in m) of ``states``; fills
    ``zone_g`` (see :func:`solver.zone_kernels.evaluate_zones`)."""
    merit = augmented_lagrangian(states, cost, waypoints, n, lam, mu)
    if zone_params.shape[0] == 0:
        return merit, 0.0
    phr, worst = evaluate_zones(states, zone_params, zone_offsets, zone_vertices, zone_lam, zone_mu, zone_ref,
                                zone_g)
    return merit + phr, worst


@njit(**KERNEL_OPTIONS)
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
    time_weight: float,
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
    wind_x: float,
    wind_y: float,
    zone_params: np.ndarray,
    zone_offsets: np.ndarray,
    zone_vertices: np.ndarray,
    zone_lam: np.ndarray,
    zone_ref: np.ndarray,
    zone_g: np.ndarray,
    hist_zone_viol: np.ndarray,
    rho_time: np.ndarray,
) -> int:
    """Iterate C-PDDP until convergence, failure, or ``ints[I_ITER] == iteration_stop``; returns a status.

    State (updated in place): ``states`` (K+1, 3), ``controls`` (K,), ``times`` (S,), multipliers ``lam``
    (S-1, 2), penalties ``mu`` (S-1,) and the waypoint errors at the last multiplier update ``prev_err``
    (S-1,), ``scalars`` (rho, merit, cost, violation, alpha, zone violation, zone penalty, zone violation at
    the last multiplier update) and ``ints`` (iteration, status, needs_rollout). ``options`` = (max_iter, tol,
    constraint_tol, mu_growth, mu_max, rho_min, rho_max, rho_growth, time_rho): time_rho > 0 gives the segment
    times their own regularization (else a time's nonconvexity raises the global rho). History rows are written at each
    iteration's index. ``rho_time`` (S,): the segment times' own regularization (see :func:`backward_pass`),
    divided by 3 with ``rho`` after each accepted step.
    Wind ``wind_x``, ``wind_y`` in m/s. Zones (:mod:`solver.zone_kernels`): packed ``zone_params``,
    ``zone_offsets``, ``zone_vertices``; multipliers ``zone_lam`` (K+1, Z), evaluation references
    ``zone_ref`` (K+1, Z, 3) (g = inf before the first call) and constraint values ``zone_g`` (K+1, Z).
    Convergence needs the waypoint errors and the largest zone violation both within constraint_tol.
    """
    max_iter = int(options[0])
    tol = options[1]
    constraint_tol = options[2]
    mu_growth = options[3]
    mu_max = options[4]
    rho_min = options[5]
    rho_max = options[6]
    rho_growth = options[7] if options.shape[0] > 7 else 10.0
    time_rho = options[8] > 0.0 if options.shape[0] > 8 else False
    time_rho_max = rho_max if time_rho else rho_min  # rho_max <= rho_min: no separate time regularization
    num_steps = controls.shape[0]
    num_segments = times.shape[0]
    num_wp = waypoints.shape[0]
    num_zones = zone_params.shape[0]

    k_a = np.zeros(num_steps)
    gain_a = np.zeros((num_steps, 4))
    k_w = np.zeros(num_segments)
    gain_w = np.zeros((num_segments, 4))
    new_states = np.empty_like(states)
    new_controls = np.empty_like(controls)
    new_times = np.empty_like(times)
    cos_psi = np.empty(num_steps)
    sin_psi = np.empty(num_steps)
    new_cos = np.empty(num_steps)
    new_sin = np.empty(num_steps)
    new_zone_g = np.empty_like(zone_g)

    # Evaluate the current iterate (zero gains, alpha = 0): states, cost and the trig cache. On the first
    # call ``states`` may hold anything; the deviations it feeds are multiplied by zero gains, so clear it.
    if ints[I_NEEDS_ROLLOUT] == 1:
        states[:, :] = 0.0
    cost = forward_pass(
        0.0, start, states, controls, times, n, speed, accel_limit, time_lo, time_hi, target, terminal_weight,
        control_weight, time_weight, k_a, gain_a, k_w, gain_w, new_states, new_controls, new_times, cos_psi,
        sin_psi, wind_x, wind_y,
    )
    states[:, :] = new_states
    controls[:] = new_controls
    times[:] = new_times
    zone_mu = scalars[S_ZMU]
    merit_now, zviol_now = _merit(states, cost, waypoints, n, lam, mu, zone_params, zone_offsets, zone_vertices,
                                  zone_lam, zone_mu, zone_ref, zone_g)
    if ints[I_NEEDS_ROLLOUT] == 1:
        scalars[S_COST] = cost
        scalars[S_MERIT] = merit_now
        scalars[S_VIOL] = constraint_violation(states, waypoints, n)
        scalars[S_ZVIOL] = zviol_now
        ints[I_NEEDS_ROLLOUT] = 0
        if not math.isfinite(scalars[S_MERIT]):
            ints[I_STATUS] = NON_FINITE
            return NON_FINITE

    rho = scalars[S_RHO]
    merit = scalars[S_MERIT]
    cost = scalars[S_COST]
    viol = scalars[S_VIOL]
    zviol = scalars[S_ZVIOL]
    zprev = scalars[S_ZPREV]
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
                control_weight, time_weight, waypoints, lam, mu, rho, cos_psi, sin_psi, k_a, gain_a, k_w, gain_w,
                wind_x, wind_y, zone_params, zone_offsets, zone_vertices, zone_lam, zone_mu, zone_g, rho_time,
                rho_min, time_rho_max,
            )
            if ok:
                break
            rho = max(rho * rho_growth, rho_min)
            if rho > rho_max:
                break
        if not ok:
            status = REGULARIZATION_FAILED
            break

        alpha = 0.0
        predicted = -(dv1 + dv2)
        if predicted < tol * (1.0 + abs(merit)):
            # Inner problem solved at these multipliers: finish or update the augmented Lagrangian.
            if viol <= constraint_tol and zviol <= constraint_tol:
                status = CONVERGED
                hist_cost[it] = cost
                hist_viol[it] = viol
                hist_zone_viol[it] = zviol
                hist_times[it, :] = times
                hist_alpha[it] = 0.0
                hist_mu[it] = mu.max() if num_wp > 0 else zone_mu if num_zones > 0 else 0.0
                it += 1
                break
            if zviol > constraint_tol and zone_mu >= mu_max:
                status = ZONE_INFEASIBLE
                break
            if _missed_at_max_penalty(states, waypoints, n, mu, mu_max, constraint_tol):
                status = WAYPOINT_STALLED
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
            if num_zones > 0:
                update_zone_multipliers(zone_lam, zone_mu, zone_g)
                if zviol > 0.25 * zprev and zviol > constraint_tol:
                    zone_mu = min(zone_mu * mu_growth, mu_max)
                zprev = zviol
            merit, zviol = _merit(states, cost, waypoints, n, lam, mu, zone_params, zone_offsets, zone_vertices,
                                  zone_lam, zone_mu, zone_ref, zone_g)
        else:
            accepted = False
            alpha = 1.0
            new_zviol = 0.0
            for _ in range(20):
                new_cost = forward_pass(
                    alpha, start, states, controls, times, n, speed, accel_limit, time_lo, time_hi, target,
                    terminal_weight, control_weight, time_weight, k_a, gain_a, k_w, gain_w, new_states, new_controls,
                    new_times, new_cos, new_sin, wind_x, wind_y,
                )
                new_merit, new_zviol = _merit(
                    new_states, new_cost, waypoints, n, lam, mu, zone_params, zone_offsets, zone_vertices, zone_lam,
                    zone_mu, zone_ref, new_zone_g,
                )
                expected = alpha * dv1 + alpha * alpha * dv2
                if math.isfinite(new_merit) and expected < 0.0 and (new_merit - merit) / expected > 1e-4:
                    accepted = True
                    break
                alpha *= 0.5
            if accepted:
                states[:, :] = new_states
                controls[:] = new_controls
                times[:] = new_times
                cos_psi[:] = new_cos
                sin_psi[:] = new_sin
                if num_zones > 0:
                    zone_g[:, :] = new_zone_g
                merit = new_merit
                cost = new_cost
                viol = constraint_violation(states, waypoints, n)
                zviol = new_zviol
                rho = rho / 3.0 if rho / 3.0 >= rho_min else 0.0
                for j in range(num_segments):
                    rho_time[j] = rho_time[j] / 3.0 if rho_time[j] / 3.0 >= rho_min else 0.0
            else:
                alpha = 0.0
                rho = max(rho * rho_growth, rho_min)
                if rho > rho_max:
                    status = LINE_SEARCH_FAILED
                    break
        hist_cost[it] = cost
        hist_viol[it] = viol
        hist_zone_viol[it] = zviol
        hist_times[it, :] = times
        hist_alpha[it] = alpha
        hist_mu[it] = mu.max() if num_wp > 0 else zone_mu if num_zones > 0 else 0.0
        it += 1

    scalars[S_RHO] = rho
    scalars[S_MERIT] = merit
    scalars[S_COST] = cost
    scalars[S_VIOL] = viol
    scalars[S_ZVIOL] = zviol
    scalars[S_ZMU] = zone_mu
    scalars[S_ZPREV] = zprev
    ints[I_ITER] = it
    ints[I_STATUS] = status
    return status
