"""What a solve returns: the timed trajectory, how it was reached, and how good it is."""
from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from solver.model import evaluate_trajectory
from solver.problem import WaypointProblem


@dataclass(frozen=True)
class IterationRecord:
    """One solver iteration.

    Attributes:
        iteration: 0-based iteration index.
        cost: J of the current iterate (no penalty terms).
        constraint_violation_m: max waypoint distance of the current iterate, metres.
        segment_times_s: current segment times, shape (S,).
        step_size: accepted line-search step alpha (0 when no step was taken, e.g. a multiplier update).
        penalty: largest waypoint penalty weight mu in use (the zone penalty when there are no waypoints).
        zone_violation_m: largest fence-zone violation over nodes and zones of the current iterate, metres
            (0 without zones).
    """

    iteration: int
    cost: float
    constraint_violation_m: float
    segment_times_s: np.ndarray
    step_size: float
    penalty: float
    zone_violation_m: float = 0.0


@dataclass(frozen=True)
class SolverHistory(Sequence):
    """Per-iteration records as arrays (one row per iteration); indexing gives :class:`IterationRecord`.

    Attributes:
        cost: (I,) J of each iterate.
        constraint_violation_m: (I,) max waypoint distance, metres.
        segment_times_s: (I, S) segment times, seconds.
        step_size: (I,) accepted line-search step (0 when no step was taken).
        penalty: (I,) largest waypoint penalty mu in use.
        zone_violation_m: (I,) largest fence-zone violation, metres (zeros without zones; empty for methods
            that record none).
    """

    cost: np.ndarray = field(default_factory=lambda: np.zeros(0))
    constraint_violation_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    segment_times_s: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    step_size: np.ndarray = field(default_factory=lambda: np.zeros(0))
    penalty: np.ndarray = field(default_factory=lambda: np.zeros(0))
    zone_violation_m: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __len__(self) -> int:
        return int(self.cost.shape[0])

    def __getitem__(self, index):  # type: ignore[override]
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        i = range(len(self))[index]
        return IterationRecord(
            iteration=i,
            cost=float(self.cost[i]),
            constraint_violation_m=float(self.constraint_violation_m[i]),
            segment_times_s=self.segment_times_s[i].copy(),
            step_size=float(self.step_size[i]),
            penalty=float(self.penalty[i]),
            zone_violation_m=float(self.zone_violation_m[i]) if i < self.zone_violation_m.shape[0] else 0.0,
        )

    def __iter__(self) -> Iterator[IterationRecord]:
        return (self[i] for i in range(len(self)))

    @classmethod
    def from_arrays(cls, cost, violation, segment_times, step_size, penalty, stop: int,
                    zone_violation=None) -> "SolverHistory":
        """The first ``stop`` rows of the solver's preallocated history arrays (copied)."""
        zones = np.zeros(stop) if zone_violation is None else zone_violation[:stop].copy()
        return cls(cost[:stop].copy(), violation[:stop].copy(), segment_times[:stop].copy(),
                   step_size[:stop].copy(), penalty[:stop].copy(), zones)


@dataclass
class Solution:
    """A solved (or attempted) waypoint problem.

    ``states`` is exactly the Euler rollout of ``controls`` with ``segment_times`` from the problem's start.

    Attributes:
        states: (K+1, 3) nodes (x_m, y_m, psi_rad).
        controls: (K,) lateral accelerations, m/s^2.
        times: (K+1,) time of each node, seconds from the start.
        segment_times: (S,) flight time of each segment, seconds.
        waypoint_nodes: (S-1,) node index of each waypoint.
        cost: J of the returned trajectory, exactly the problem's objective: terminal cost + R-weighted control
            energy + the time term W_t * total time (``time_cost``; 0 when the problem's ``time_weight`` is 0).
            No penalty or multiplier terms.
        iterations: iterations used (over all attempts of a globalized solve, the winning attempt's).
        converged: whether the method's convergence test was met.
        status: the reason the solve ended, in words.
        history: per-iteration records of the returned attempt (a sequence of IterationRecord, with the
            same data as arrays).
        method: the method that produced this solution.
        waypoint_errors_m: (S-1,) distance from each waypoint to its node, metres.
        solve_time_s: wall time of the solve, seconds.
        time_weight: the problem's W_t, (m/s^2)^2 per second of flight.
        zone_violation_m: largest fence-zone violation max(0, g_z(p_k)) over nodes k >= 1 and zones, metres
            (0 without zones); margins count, so 0 means every node keeps its zone's margin.
        waypoint_multipliers: (S-1, 2) each waypoint constraint's Lagrange multiplier lambda_j (the cost's
            sensitivity to moving waypoint j, (m/s^2)^2 s per metre); empty where the method keeps none.
        waypoint_penalties: (S-1,) each waypoint's augmented-Lagrangian penalty mu_j at the end; empty where the
            method keeps none.
        step_iterations: the work done: steps x iterations summed over every attempt (and window) the solve
            ran, converged or not; ``step_iterations / K`` is the solve's cost in whole-mission iterations.
    """

    states: np.ndarray
    controls: np.ndarray
    times: np.ndarray
    segment_times: np.ndarray
    waypoint_nodes: np.ndarray
    cost: float
    iterations: int
    converged: bool
    status: str
    history: SolverHistory = field(default_factory=SolverHistory)
    method: str = ""
    waypoint_errors_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    solve_time_s: float = 0.0
    time_weight: float = 0.0
    zone_violation_m: float = 0.0
    waypoint_multipliers: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    waypoint_penalties: np.ndarray = field(default_factory=lambda: np.zeros(0))
    step_iterations: int = 0

    @property
    def time_cost(self) -> float:
        """W_t * total time: the part of ``cost`` that prices flight time."""
        return self.time_weight * self.total_time_s

    @property
    def max_waypoint_error_m(self) -> float:
        """Largest waypoint error in metres (0 without waypoints)."""
        return float(self.waypoint_errors_m.max()) if self.waypoint_errors_m.size else 0.0

    @property
    def total_time_s(self) -> float:
        """Total flight time, seconds."""
        return float(self.segment_times.sum())

    @property
    def control_energy(self) -> float:
        """sum_k 1/2 a_k^2 dt_k (m^2/s^3): the lateral-acceleration energy without the weight R."""
        dt = np.diff(self.times)
        return float(0.5 * np.sum(self.controls**2 * dt))


def build_solution(
    problem: WaypointProblem,
    controls: np.ndarray,
    segment_times: np.ndarray,
    *,
    iterations: int,
    converged: bool,
    status: str,
    history: SolverHistory,
    method: str,
    solve_time_s: float = 0.0,
    waypoint_multipliers: np.ndarray | None = None,
    waypoint_penalties: np.ndarray | None = None,
) -> Solution:
    """A Solution whose states are the rollout of ``controls`` (K,) and ``segment_times`` (S,), never a solver's
    copy, and whose cost is the problem's objective evaluated on that rollout."""
    n = problem.nodes_per_segment
    controls = np.ascontiguousarray(controls, dtype=float)
    segment_times = np.ascontiguousarray(segment_times, dtype=float)
    states, times, cost, errors = evaluate_trajectory(
        problem.start_array, controls, segment_times, n, float(problem.speed_m_s), problem.target_array,
        float(problem.terminal_weight), float(problem.control_weight), float(problem.time_weight),
        problem.waypoint_array, problem.wind_x, problem.wind_y,
    )
    zone_violation_m = 0.0
    if problem.num_zones:
        from solver.zone_kernels import zone_violation  # noqa: PLC0415 - numba, loaded with the kernels

        zone_violation_m = float(zone_violation(states, *problem.zone_arrays))
    return Solution(
        states=states, controls=controls, times=times, segment_times=segment_times,
        waypoint_nodes=problem.waypoint_nodes, cost=float(cost), iterations=int(iterations),
        converged=bool(converged and np.isfinite(cost)), status=status, history=history, method=method,
        waypoint_errors_m=errors, solve_time_s=solve_time_s, time_weight=float(problem.time_weight),
        zone_violation_m=zone_violation_m,
        waypoint_multipliers=np.zeros((0, 2)) if waypoint_multipliers is None else waypoint_multipliers,
        waypoint_penalties=np.zeros(0) if waypoint_penalties is None else waypoint_penalties,
        step_iterations=int(iterations) * int(controls.shape[0]),
    )
