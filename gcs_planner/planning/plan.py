"""Plan a mission end to end: runs -> solved trajectories (checked) -> timed mission, and what each leg costs.

``plan_mission`` is the one call the CLI, the benchmark and the closed loop share::

    plan = plan_mission(read_mission("survey.plan"), PlanningOptions(tolerance_m=2.0))
    write_timed_mission(plan.timed, "survey-timed.plan")

A solve that does not converge, or leaves a waypoint further than ``WAYPOINT_TOLERANCE_M`` from its node, is a
``PlanningError`` naming the run's items and the solver's reason: a plan is never returned half-met.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Optional

import numpy as np

from gcs_planner.missions import Mission
from gcs_planner.planning.errors import PlanningError
from gcs_planner.planning.fencing import PlannedFence, worst_zone
from gcs_planner.planning.options import PlanningOptions
from gcs_planner.planning.runs import MissionRoute, PlannedRun, VehicleStart, route_mission
from gcs_planner.planning.decimation import point_segment_distances
from gcs_planner.planning.item_budget import fit_item_budget
from gcs_planner.planning.timed_mission import TimedMission
from mavlink_mission.fence import FenceZone, polyline_clearance
import solver
from solver.wind import ground_speed_along

if TYPE_CHECKING:
    from solver import IterationRecord, Solution

WAYPOINT_TOLERANCE_M = 0.01
"""Largest accepted distance (m) of a waypoint from its node in the solution."""
ZONE_TOLERANCE_M = 0.01
"""Largest accepted shortfall (m) of a node's clearance from a fence zone against the margin."""

RunCallback = Callable[[int, "IterationRecord"], None]
"""Progress: (run index, the solver's record of one iteration)."""


@dataclass(frozen=True)
class MissionPlan:
    """A planned mission: its route (runs and items), the runs' solutions (same order) and the timed mission.

    ``unfenced``: with a fence, each run solved again without it (None where that solve did not converge), what
    ``fence_summary`` prices the fence against; () without a fence or when not asked for.
    """

    route: MissionRoute
    solutions: list[Solution]
    timed: TimedMission
    unfenced: tuple[Solution | None, ...] = ()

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
        off_leg_m: the optimized path's largest distance from the straight leg (m). Only the waypoints are
            constraints: between them the optimum spreads each turn over the leg (the survey lawnmower's
            400 m lines bow 30-45 m), which a survey's swaths may not allow.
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
    off_leg_m: float = 0.0


def _fence_refusal(run: PlannedRun, solution: Solution, fence: PlannedFence, items: str) -> PlanningError | None:
    """The PlanningError of a run whose best path still breaks a zone's margin (naming the zone), else None."""
    if not fence or not run.problem.zones or solution.zone_violation_m <= ZONE_TOLERANCE_M:
        return None
    margins = [zone.margin_m for zone in run.problem.zones]
    found = worst_zone(fence, solution.states[1:, :2], margins)
    if found is None:
        return None
    zone, short, point = found
    side = "inside" if zone.inclusion else "outside"
    return PlanningError(
        f"items {items} (from {run.start_label}): no turn-limited path at {run.speed_m_s:g} m/s keeps "
        f"{margins[zone.number - 1]:g} m {side} {zone.describe()}: the best path found keeps only "
        f"{margins[zone.number - 1] - short:.1f} m (at {point[0]:.0f} m east, {point[1]:.0f} m north of home); widen "
        "the fence, move the waypoints or lower --fence-margin", run.waypoint_items)


FALLBACK_OPTIONS = ({"long_mission_segments": 1}, {"initial_penalty": 1.0})
"""C-PDDP options tried, in order, when the default solve of a run does not converge: the per-step
regularization of long-mission mode, then a gentler first penalty. A 1000-run survey campaign found runs whose
start lies a few metres past their first waypoint (a climb-out ended beyond it in a tailwind) where the default
attempt stops at its regularization limit and each of these converges; every attempt must still meet every
waypoint exactly, so a fallback changes how the optimum is found, not what is accepted."""


def solve_run(run: PlannedRun, callback: Optional[Callable[[IterationRecord], None]] = None,
              mission: Mission | None = None, fence: PlannedFence = PlannedFence()) -> Solution:
    """Solve ``run.problem`` with C-PDDP (then with each of FALLBACK_OPTIONS while it does not converge);
    PlanningError naming the run's items (numbered as ``mission`` numbers them) unless every waypoint is met and
    every node keeps the ``fence`` margin (the error then names the zone the best attempt breaks)."""
    solution = solver.solve(run.problem, method="cpddp", callback=callback)
    work = solution.step_iterations
    for options in FALLBACK_OPTIONS:
        if solution.converged:
            break
        again = solver.solve(run.problem, method="cpddp", callback=callback, **options)
        work += again.step_iterations
        if again.converged:
            solution = again
    if work != solution.step_iterations:
        solution = replace(solution, step_iterations=work)
    number = mission.number if mission is not None else (lambda index: index)
    items = ", ".join(str(number(i)) for i in run.waypoint_items)
    refused = _fence_refusal(run, solution, fence, items)
    if refused is not None:
        raise refused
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
                 start: VehicleStart = VehicleStart(), callback: Optional[RunCallback] = None,
                 unfenced: bool = True) -> MissionPlan:
    """The route of ``mission``, each run solved and checked, and the timed mission.

    ``options``: the vehicle and the planner's choices; ``start``: plan from the vehicle's live state instead
    of home; ``callback(run index, record)``: the solver's progress; ``unfenced``: with a fence, also solve each
    run without it (``MissionPlan.unfenced``, the price of the fence). Raises PlanningError for anything that
    cannot be planned, its message led by the mission file's name.
    """
    try:
        route = route_mission(mission, options, start)
        solutions = []
        for index, run in enumerate(route.runs):
            per_iteration = None if callback is None else (lambda record, i=index: callback(i, record))
            solutions.append(solve_run(run, per_iteration, mission, route.fence))
        plan = MissionPlan(route=route, solutions=solutions, timed=fit_item_budget(route, solutions))
    except PlanningError as exc:
        raise exc.in_file(Path(mission.source).name if mission.source else None) from None
    return with_unfenced(plan) if unfenced else plan


def with_unfenced(plan: MissionPlan) -> MissionPlan:
    """``plan`` with ``unfenced`` filled in: each run solved again without its fence zones (None where that does
    not converge); ``plan`` itself without a fence."""
    if not plan.route.fence:
        return plan
    free = []
    for run in plan.runs:
        solution = solver.solve(replace(run.problem, zones=()), method="cpddp")
        free.append(solution if solution.converged else None)
    return replace(plan, unfenced=tuple(free))


def _to_last_waypoint(run: PlannedRun, solution: Solution) -> tuple[float, float, np.ndarray]:
    """(time s, energy m^2/s^3, path (M, 2) m) of ``solution`` up to the run's last waypoint (no extension)."""
    last = run.last_waypoint_node
    dt = np.diff(solution.times[:last + 1])
    energy = float(0.5 * np.sum(solution.controls[:last] ** 2 * dt))
    return float(solution.times[last]), energy, np.asarray(solution.states[:last + 1, :2])


@dataclass(frozen=True)
class ZoneClearance:
    """The closest approach to one fence zone (m, on the side it allows; negative: the path crosses it).

    ``planned_m``: the optimized path (its straight steps, up to each run's last waypoint); ``timed_m``: the
    timed mission's polyline (``TimedMission.run_paths``); ``unfenced_m``: the plan made without the fence,
    None when there is none.
    """

    zone: FenceZone
    planned_m: float
    timed_m: float
    unfenced_m: float | None


@dataclass(frozen=True)
class FenceSummary:
    """What the fence does to a plan: clearances per zone and its cost against the unfenced plan.

    Times s, energies m^2/s^3 (1/2 sum a^2 dt), both up to each run's last waypoint, summed over the runs;
    ``unfenced_*`` None when a run has no unfenced plan.
    """

    margin_m: float
    zones: tuple[ZoneClearance, ...]
    time_s: float
    energy: float
    unfenced_time_s: float | None
    unfenced_energy: float | None


def fence_summary(plan: MissionPlan) -> FenceSummary | None:
    """The FenceSummary of ``plan``, None without a fence."""
    fence = plan.route.fence
    if not fence:
        return None
    fenced = [_to_last_waypoint(run, sol) for run, sol in zip(plan.runs, plan.solutions)]
    free = [None if sol is None else _to_last_waypoint(run, sol) for run, sol in zip(plan.runs, plan.unfenced)]
    complete = len(free) == len(plan.runs) and all(f is not None for f in free)
    zones = []
    for zone in fence.zones:
        planned = min((polyline_clearance(zone, path) for _, _, path in fenced), default=math.inf)
        timed = min((polyline_clearance(zone, path) for path in plan.timed.run_paths), default=math.inf)
        unfenced = min(polyline_clearance(zone, f[2]) for f in free) if complete and free else None
        zones.append(ZoneClearance(zone, planned, timed, unfenced))
    return FenceSummary(
        margin_m=fence.margin_m, zones=tuple(zones), time_s=sum(f[0] for f in fenced),
        energy=sum(f[1] for f in fenced), unfenced_time_s=sum(f[0] for f in free) if complete else None,
        unfenced_energy=sum(f[1] for f in free) if complete else None)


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
            off_leg_m=float(point_segment_distances(solution.states[first:last + 1, :2],
                                                    np.asarray(points[leg], dtype=float),
                                                    np.asarray(points[leg + 1], dtype=float)).max()),
        ))
    return legs
