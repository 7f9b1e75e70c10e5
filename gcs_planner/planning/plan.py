"""Plan a mission end to end: runs -> solved trajectories (checked) -> timed mission, and what each leg costs.

``plan_mission`` is the one call the CLI, the benchmark and the closed loop share::

    plan = plan_mission(read_mission("survey.plan"), PlanningOptions(tolerance_m=2.0))
    write_timed_mission(plan.timed, "survey-timed.plan")

A solve that does not converge, or leaves a waypoint further than ``WAYPOINT_TOLERANCE_M`` from its node, is a
``PlanningError`` naming the run's items and the solver's reason: a plan is never returned half-met.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Optional

import numpy as np

from gcs_planner.missions import Mission
from gcs_planner.planning.errors import PlanningError
from gcs_planner.planning.options import PlanningOptions
from gcs_planner.planning.runs import MissionRoute, PlannedRun, VehicleStart, route_mission
from gcs_planner.planning.timed_mission import TimedMission, build_timed_mission
import solver
from solver.wind import ground_speed_along

if TYPE_CHECKING:
    from solver import IterationRecord, Solution

WAYPOINT_TOLERANCE_M = 0.01
"""Largest accepted distance (m) of a waypoint from its node in the solution."""

RunCallback = Callable[[int, "IterationRecord"], None]
"""Progress: (run index, the solver's record of one iteration)."""


@dataclass(frozen=True)
class MissionPlan:
    """A planned mission: its route (runs and items), the runs' solutions (same order) and the timed mission."""

    route: MissionRoute
    solutions: list[Solution]
    timed: TimedMission

    @property
    def mission(self) -> Mission:
        """The mission as given."""
        return self.route.mission

    @property
    def runs(self) -> tuple[PlannedRun, ...]:
        """The planned runs, in mission order."""
        return self.route.runs

    @property
    def options(self) -> PlanningOptions:
        """What it was planned with."""
        return self.route.options


@dataclass(frozen=True)
class LegSummary:
    """One leg of a run, optimized and as drawn.

    Attributes:
        to_item: Mission.items index of the waypoint ending the leg.
        planned_time_s: optimized flight time of the leg (s).
        path_length_m: optimized path length (m).
        waypoint_error_m: distance of the leg's end waypoint from the optimized path's node (m).
        energy: lateral-acceleration energy sum 1/2 a^2 dt over the leg (m^2/s^3).
        drawn_time_s: the straight leg's length at the ground speed along it (s).
        drawn_length_m: the straight leg's length (m).
        ground_speed_m_s: the optimized leg's mean ground speed, length / time (m/s).
        wind_along_m_s: the planning wind's component along the straight leg (m/s, + tailwind).
    """

    to_item: int
    planned_time_s: float
    path_length_m: float
    waypoint_error_m: float
    energy: float
    drawn_time_s: float
    drawn_length_m: float
    ground_speed_m_s: float = math.nan
    wind_along_m_s: float = 0.0


def solve_run(run: PlannedRun, callback: Optional[Callable[[IterationRecord], None]] = None,
              mission: Mission | None = None) -> Solution:
    """Solve ``run.problem`` with C-PDDP; PlanningError naming the run's items (numbered as ``mission`` numbers
    them) unless every waypoint is met."""
    solution = solver.solve(run.problem, method="cpddp", callback=callback)
    number = mission.number if mission is not None else (lambda index: index)
    items = ", ".join(str(number(i)) for i in run.waypoint_items)
    if not solution.converged:
        raise PlanningError(
            f"items {items} (from {run.start_label}): no feasible turn-limited path found "
            f"({solution.status}); the waypoints may be too close for a {run.speed_m_s:g} m/s fixed-wing",
            run.waypoint_items)
    errors = solution.waypoint_errors_m
    if errors.size and float(errors.max()) > WAYPOINT_TOLERANCE_M:
        worst = int(np.argmax(errors))
        raise PlanningError(
            f"item {number(run.waypoint_items[worst])}: the optimized path misses it by {errors[worst]:.3f} m",
            [run.waypoint_items[worst]])
    return solution


def plan_mission(mission: Mission, options: PlanningOptions = PlanningOptions(), *,
                 start: VehicleStart = VehicleStart(), callback: Optional[RunCallback] = None) -> MissionPlan:
    """The route of ``mission``, each run solved and checked, and the timed mission.

    ``options``: the vehicle and the planner's choices; ``start``: plan from the vehicle's live state instead
    of home; ``callback(run index, record)``: the solver's progress. Raises PlanningError for anything that
    cannot be planned.
    """
    route = route_mission(mission, options, start)
    solutions = []
    for index, run in enumerate(route.runs):
        per_iteration = None if callback is None else (lambda record, i=index: callback(i, record))
        solutions.append(solve_run(run, per_iteration, mission))
    return MissionPlan(route=route, solutions=solutions, timed=build_timed_mission(route, solutions))


def leg_summaries(run: PlannedRun, solution: Solution) -> list[LegSummary]:
    """Per leg of ``run``: optimized time, length, ground speed, waypoint error and energy beside the straight leg
    as drawn (flown at the ground speed along it in the planning wind)."""
    points = run.problem.segment_endpoints
    wind = run.problem.wind_m_s
    legs = []
    for leg in range(run.num_legs):
        first, last = run.leg_nodes(leg)
        steps = np.diff(solution.states[first:last + 1, :2], axis=0)
        dt = np.diff(solution.times[first:last + 1])
        drawn = math.dist(points[leg], points[leg + 1])
        course = math.atan2(points[leg + 1][1] - points[leg][1], points[leg + 1][0] - points[leg][0])
        ground = ground_speed_along(course, run.speed_m_s, wind) if drawn > 0.0 else run.speed_m_s
        length = float(np.hypot(steps[:, 0], steps[:, 1]).sum())
        legs.append(LegSummary(
            to_item=run.waypoint_items[leg],
            planned_time_s=float(solution.segment_times[leg]),
            path_length_m=length,
            waypoint_error_m=float(solution.waypoint_errors_m[leg]),
            energy=float(0.5 * np.sum(solution.controls[first:last] ** 2 * dt)),
            drawn_time_s=drawn / ground,
            drawn_length_m=drawn,
            ground_speed_m_s=length / float(solution.segment_times[leg]),
            wind_along_m_s=float(wind[0] * math.cos(course) + wind[1] * math.sin(course)),
        ))
    return legs
