"""Independent reference: the same discrete problem solved by CasADi + IPOPT (``method="ipopt"``).

Direct multiple shooting over exactly the project's discretization: decision variables are every node's
state (K+1, 3), every control (K,) and every segment time (S,); the Euler steps, the start state and the
waypoints (position at node (j+1)*n) are hard equality constraints; controls and times are bounded; the
objective is J (the terminal heading error wrapped with atan2, plus W_t sum theta when set). IPOPT uses exact
second derivatives. The steady wind enters the Euler step; every fence zone is the inequality g_z(p_k) <= 0 at
every node k >= 1, written independently of the kernels (:func:`_zone_expression`: circles as squared radii,
polygons as CasADi expressions of the exact point-to-edge distance with the crossing number's sign).

CasADi is an optional dependency: ``pip install .[reference]``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Optional

import numpy as np

from solver.model import rollout
from solver.options import SolverInputError, check_positive, check_positive_int
from solver.problem import WaypointProblem
from solver.solution import Solution, SolverHistory, build_solution


@dataclass(frozen=True)
class IpoptOptions:
    """Options of ``method="ipopt"``.

    Attributes:
        tol: IPOPT's convergence tolerance.
        max_iter: IPOPT's iteration limit.
        initial_times: segment times (S,) to start from, seconds; None: the problem's guess.
    """

    tol: float = 1e-10
    max_iter: int = 3000
    initial_times: Optional[tuple[float, ...]] = None

    def __post_init__(self) -> None:
        check_positive(self, "tol")
        check_positive_int(self, "max_iter")
        if self.initial_times is not None:
            times = np.asarray(self.initial_times, dtype=float)
            if times.ndim != 1 or not np.all(np.isfinite(times)) or np.any(times <= 0):
                raise SolverInputError(f"initial_times must be positive segment times, got {self.initial_times!r}")


def _import_casadi():
    try:
        import casadi  # noqa: PLC0415
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ImportError("method='ipopt' needs CasADi: pip install 'wayfinder[reference]'") from exc
    return casadi


def _zone_expression(ca, zone, px, py):
    """g_z(p) = s d(p) + margin as a CasADi expression of the position (px, py) (SX scalars); see
    :mod:`solver.zones`. Circles use the squared form (|p - c|^2 against (r -+ margin)^2, smooth, the same
    feasible set); polygons the minimum over edges of the point-to-segment distance, negated inside (the
    crossing number, piecewise constant in p)."""
    from solver.zones import CircleZone  # noqa: PLC0415

    if isinstance(zone, CircleZone):
        cx, cy = zone.center
        r2 = (px - cx) ** 2 + (py - cy) ** 2
        if zone.inclusion:
            return r2 - (zone.radius_m - zone.margin_m) ** 2
        return (zone.radius_m + zone.margin_m) ** 2 - r2
    v = np.asarray(zone.vertices, dtype=float)
    d2 = None
    crossings = 0
    for i in range(len(v)):
        (ax, ay), (bx, by) = v[i], v[(i + 1) % len(v)]
        ex, ey = bx - ax, by - ay
        t = ca.fmin(ca.fmax(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0), 1.0)
        e2 = (px - ax - t * ex) ** 2 + (py - ay - t * ey) ** 2
        d2 = e2 if d2 is None else ca.fmin(d2, e2)
        if ay != by:
            lo, hi = min(ay, by), max(ay, by)
            crossings = crossings + (py >= lo) * (py < hi) * (px < ax + ex * (py - ay) / ey)
    inside = ca.fmod(crossings, 2)
    signed = (1.0 - 2.0 * inside) * ca.sqrt(d2 + 1e-12)
    side = 1.0 if zone.inclusion else -1.0
    return side * signed + zone.margin_m


class IpoptReference:
    """The NLP of one problem, built once, solvable from many initial guesses.

    Building the symbolic problem is excluded from :meth:`solve`'s reported time, so benchmarks compare
    solver against solver.
    """

    def __init__(self, problem: WaypointProblem, *, tol: float = 1e-10, max_iter: int = 3000) -> None:
        ca = _import_casadi()
        self.problem = problem
        p = problem
        n, num_steps, num_segments = p.nodes_per_segment, p.num_steps, p.num_segments
        speed = float(p.speed_m_s)
        wind_x, wind_y = p.wind_x, p.wind_y
        x = ca.SX.sym("x", 3, num_steps + 1)
        a = ca.SX.sym("a", num_steps)
        theta = ca.SX.sym("theta", num_segments)
        constraints = [x[:, 0] - ca.DM(p.start_array)]
        energy = 0
        for k in range(num_steps):
            h = theta[k // n] / n
            psi = x[2, k]
            nxt = x[:, k] + h * ca.vertcat(speed * ca.cos(psi) + wind_x, speed * ca.sin(psi) + wind_y, a[k] / speed)
            constraints.append(x[:, k + 1] - nxt)
            energy += 0.5 * p.control_weight * a[k] ** 2 * h
        for j, (wx, wy) in enumerate(p.waypoint_array):
            node = (j + 1) * n
            constraints.append(x[:2, node] - ca.DM([wx, wy]))
        zone_rows = [
            _zone_expression(ca, zone, x[0, k], x[1, k]) for k in range(1, num_steps + 1) for zone in p.zones
        ]
        num_equalities = sum(int(c.shape[0]) for c in constraints)
        constraints.extend(zone_rows)
        tx, ty, tpsi = p.target_array
        heading_error = ca.atan2(ca.sin(x[2, num_steps] - tpsi), ca.cos(x[2, num_steps] - tpsi))
        terminal = 0.5 * p.terminal_weight * (
            (x[0, num_steps] - tx) ** 2 + (x[1, num_steps] - ty) ** 2 + heading_error**2
        )
        time_cost = p.time_weight * ca.sum1(theta)
        decision = ca.vertcat(ca.reshape(x, -1, 1), a, theta)
        g = ca.vertcat(*constraints)
        options = {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.tol": tol,
            "ipopt.max_iter": max_iter,
        }
        self._solver = ca.nlpsol("wayfinder_reference", "ipopt", {"x": decision, "f": terminal + energy + time_cost, "g": g}, options)
        bounds = p.time_bounds
        inf = np.inf
        self._lbx = np.concatenate([np.full(3 * (num_steps + 1), -inf), np.full(num_steps, -p.accel_limit_m_s2), bounds[:, 0]])
        self._ubx = np.concatenate([np.full(3 * (num_steps + 1), inf), np.full(num_steps, p.accel_limit_m_s2), bounds[:, 1]])
        self._num_constraints = int(g.shape[0])
        self._lbg = np.concatenate([np.zeros(num_equalities), np.full(len(zone_rows), -inf)])
        self._ubg = np.zeros(self._num_constraints)

    def solve(self, initial_controls: np.ndarray, initial_times: Optional[np.ndarray] = None) -> Solution:
        """Solve from ``initial_controls`` (K,) and ``initial_times`` (S,) (default: the problem's guess)."""
        p = self.problem
        times = p.time_guess if initial_times is None else np.asarray(initial_times, dtype=float)
        controls = np.clip(np.asarray(initial_controls, dtype=float), -p.accel_limit_m_s2, p.accel_limit_m_s2)
        states = rollout(p.start_array, controls, times, p.nodes_per_segment, float(p.speed_m_s), p.wind_x, p.wind_y)
        x0 = np.concatenate([states.reshape(-1), controls, times])
        started = time.perf_counter()
        result = self._solver(x0=x0, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg)
        elapsed = time.perf_counter() - started
        stats = self._solver.stats()
        w = np.asarray(result["x"]).ravel()
        num_steps = p.num_steps
        offset = 3 * (num_steps + 1)
        solved_controls = np.clip(w[offset:offset + num_steps], -p.accel_limit_m_s2, p.accel_limit_m_s2)
        solved_times = np.clip(w[offset + num_steps:], p.time_bounds[:, 0], p.time_bounds[:, 1])
        return build_solution(
            p, solved_controls, solved_times,
            iterations=int(stats.get("iter_count", 0)),
            converged=bool(stats.get("success", False)),
            status=f"IPOPT: {stats.get('return_status', 'unknown')}",
            history=SolverHistory(),
            method="ipopt",
            solve_time_s=elapsed,
        )


def solve_ipopt(problem: WaypointProblem, initial_controls: np.ndarray,
                opts: IpoptOptions = IpoptOptions()) -> Solution:
    """Build and solve the reference NLP from ``initial_controls`` (K,) with ``opts``."""
    times = None if opts.initial_times is None else np.asarray(opts.initial_times, dtype=float)
    return IpoptReference(problem, tol=opts.tol, max_iter=opts.max_iter).solve(initial_controls, times)
