"""Plan a mission end to end: runs -> solved trajectories (checked) -> timed mission, and what each leg costs.

``plan_mission`` is the one call the CLI, the benchmark and the closed loop share::

    plan = plan_mission(read_mission("survey.plan"), tolerance_m=2.0)
    write_timed_mission(plan.timed, "survey-timed.plan")

A solve that does not converge, or leaves a waypoint further than ``WAYPOINT_TOLERANCE_M`` from its node, is a
``PlanningError`` naming the run's items and the solver's reason: a plan is never returned half-met.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from gcs_planner.mission import Mission
from gcs_planner.problem_from_mission import (
    DEFAULT_ACCEL_LIMIT_M_S2,
    DEFAULT_AIRSPEED_RANGE_M_S,
    DEFAULT_CLIMB_RATE_M_S,
    DEFAULT_TIME_WEIGHT,
    PlannedRun,
    PlanningError,
    problems_from_mission,
)
from gcs_planner.timed_mission import DEFAULT_TOLERANCE_M, TimedMission, build_timed_mission
from solver import IterationRecord, Solution, solve

WAYPOINT_TOLERANCE_M = 0.01
"""Largest accepted distance (m) of a waypoint from its node in the solution."""

RunCallback = Callable[[int, IterationRecord], None]
"""Progress: (run index, the solver's record of one iteration)."""


@dataclass(frozen=True)
class MissionPlan:
    """A planned mission: its runs, their solutions (same order) and the timed mission built from them."""

    mission: Mission
    runs: list[PlannedRun]
    solutions: list[Solution]
    timed: TimedMission


@dataclass(frozen=True)
class LegSummary:
    """One leg of a run, optimized and as drawn.

    Attributes:
        to_item: Mission.items index of the waypoint ending the leg.
        planned_time_s: optimized flight time of the leg (s).
        path_length_m: optimized path length (m).
        waypoint_error_m: distance of the leg's end waypoint from the optimized path's node (m).
        energy: lateral-acceleration energy sum 1/2 a^2 dt over the leg (m^2/s^3).
        drawn_time_s: the straight leg's length at the same speed (s).
        drawn_length_m: the straight leg's length (m).
    """

    to_item: int
    planned_time_s: float
    path_length_m: float
    waypoint_error_m: float
    energy: float
    drawn_time_s: float
    drawn_length_m: float


def solve_run(run: PlannedRun, callback: Optional[Callable[[IterationRecord], None]] = None) -> Solution:
    """Solve ``run.problem`` with C-PDDP; PlanningError naming the run's items unless every waypoint is met."""
    solution = solve(run.problem, method="cpddp", callback=callback)
    items = ", ".join(str(i) for i in run.waypoint_items)
    if not solution.converged:
        raise PlanningError(
            f"items {items} (from {run.start_label}): no feasible turn-limited path found "
            f"({solution.status}); the waypoints may be too close for a {run.speed_m_s:g} m/s fixed-wing",
            run.waypoint_items)
    errors = solution.waypoint_errors_m
    if errors.size and float(errors.max()) > WAYPOINT_TOLERANCE_M:
        worst = int(np.argmax(errors))
        raise PlanningError(
            f"item {run.waypoint_items[worst]}: the optimized path misses it by {errors[worst]:.3f} m",
            [run.waypoint_items[worst]])
    return solution


def plan_mission(
    mission: Mission,
    *,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
    speed_m_s: float | None = None,
    accel_limit_m_s2: float = DEFAULT_ACCEL_LIMIT_M_S2,
    vehicle_position: tuple[float, float] | None = None,
    vehicle_course_rad: float | None = None,
    callback: Optional[RunCallback] = None,
    time_weight: float = DEFAULT_TIME_WEIGHT,
    anticipate_turns: bool = True,
    climb_rate_m_s: float = DEFAULT_CLIMB_RATE_M_S,
    airspeed_range_m_s: tuple[float, float] = DEFAULT_AIRSPEED_RANGE_M_S,
) -> MissionPlan:
    """Problems from ``mission``, each solved and checked, and the timed mission (tolerance in metres).

    ``speed_m_s``: cruise airspeed before any DO_CHANGE_SPEED (default: the mission's, else 30 m/s).
    ``vehicle_position`` (lat_deg, lon_deg) / ``vehicle_course_rad``: plan from the vehicle's live state.
    ``time_weight``: the solver's price of a second of flight, (m/s^2)^2 (0: the paper's energy-only cost).
    ``anticipate_turns``: inserted waypoints accept at the turn radius (see ``gcs_planner.timed_mission``).
    ``climb_rate_m_s``: the vehicle's takeoff climb rate (sets the climb-out and its duration).
    ``airspeed_range_m_s``: (min, max) airspeed the vehicle holds; mission speeds are planned inside it.
    Raises PlanningError (a ValueError) for anything that cannot be planned.
    """
    runs = problems_from_mission(mission, vehicle_position=vehicle_position, vehicle_course_rad=vehicle_course_rad,
                                 speed_m_s=speed_m_s, accel_limit_m_s2=accel_limit_m_s2, time_weight=time_weight,
                                 climb_rate_m_s=climb_rate_m_s, airspeed_range_m_s=airspeed_range_m_s)
    solutions = []
    for index, run in enumerate(runs):
        per_iteration = None if callback is None else (lambda record, i=index: callback(i, record))
        solutions.append(solve_run(run, per_iteration))
    timed = build_timed_mission(mission, runs, solutions, tolerance_m=tolerance_m, cruise_speed_m_s=speed_m_s,
                                accel_limit_m_s2=accel_limit_m_s2, anticipate_turns=anticipate_turns,
                                climb_rate_m_s=climb_rate_m_s, airspeed_range_m_s=airspeed_range_m_s)
    return MissionPlan(mission=mission, runs=runs, solutions=solutions, timed=timed)


def leg_summaries(run: PlannedRun, solution: Solution) -> list[LegSummary]:
    """Per leg of ``run``: optimized time, length, waypoint error and energy beside the straight leg as drawn."""
    points = run.problem.segment_endpoints
    legs = []
    for leg in range(run.num_legs):
        first, last = run.leg_nodes(leg)
        steps = np.diff(solution.states[first:last + 1, :2], axis=0)
        dt = np.diff(solution.times[first:last + 1])
        drawn = math.dist(points[leg], points[leg + 1])
        legs.append(LegSummary(
            to_item=run.waypoint_items[leg],
            planned_time_s=float(solution.segment_times[leg]),
            path_length_m=float(np.hypot(steps[:, 0], steps[:, 1]).sum()),
            waypoint_error_m=float(solution.waypoint_errors_m[leg]),
            energy=float(0.5 * np.sum(solution.controls[first:last] ** 2 * dt)),
            drawn_time_s=drawn / run.speed_m_s,
            drawn_length_m=drawn,
        ))
    return legs
