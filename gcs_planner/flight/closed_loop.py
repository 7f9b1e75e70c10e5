"""Closed loop: plan a mission, fly it on a vehicle, record the flight and measure it against the plan.

``fly_mission(path)`` is what ``gcs-planner fly`` does:

1. plan: ``gcs_planner.planning.plan_mission`` (route -> C-PDDP solutions -> timed mission), the same plan
   ``gcs-planner plan`` makes: the embedded vehicle launches from home on the course the plan assumes (toward
   the first waypoint unless ``launch_heading_rad`` says otherwise); a connected vehicle is planned from its
   live position and course, as ``upload-optimized-mission --from-vehicle`` does;
2. the timed mission is for the vehicle's autopilot: its acceptance radii, frames and storage
   (``gcs_planner.planning.timed_mission``);
3. fly: start the embedded simulated vehicle (``gcs_planner.flight.vehicles``) or use the connected one,
   upload and verify, arm, AUTO, start, record telemetry until the schedule's last item is reached, loops
   included (``gcs_planner.flight.recording``);
4. measure: ``gcs_planner.flight.metrics`` against the plan;
5. with ``compare_as_drawn``: the original mission flown the same way (a fresh embedded vehicle, or a
   re-upload and restart on a connected one) and measured against its straight legs flown at the same speed.

``gcs_planner.flight.report.format_report(result)`` is the terminal table ``gcs-planner fly`` prints.
"""
from __future__ import annotations

import json
import math
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

from gcs_planner.flight.errors import FlightError
from gcs_planner.flight.metrics import FlightReport, PlannedFlight, PlannedPath, flight_metrics
from gcs_planner.flight.recording import FlightLog, record_flight
from gcs_planner.flight.schedule_hold import HoldOptions, HoldReport, ScheduleHold, hold_targets
from gcs_planner.flight.vehicles import ConnectedVehicle, EmbeddedVehicle, Vehicle
from gcs_planner.flight.verdict import DEFAULT_ARRIVAL_THRESHOLD_S, DEFAULT_MISS_THRESHOLD_M, Verdict, judge
from gcs_planner.missions import Mission, MissionItem
from gcs_planner.planning import PlanningError, PlanningOptions, VehicleStart, plan_mission, with_unfenced
from gcs_planner.planning.replan import read_for_planning, with_fence_of
from gcs_planner.planning.runs import origin_of
from solver.wind import air_heading_for_course
from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.wind import CALM, Wind

if TYPE_CHECKING:
    from gcs_planner.planning import MissionPlan

__all__ = ["ConnectedVehicle", "EmbeddedVehicle", "FlightPlan", "FlightRun", "FlyResult", "PlanSummary",
           "as_drawn_plan", "fly_mission", "fly_plan", "live_start", "optimized_plan", "plan_flight"]

Progress = Callable[[str], None]


# ------------------------------------------------------------------------------------------- results


@dataclass(frozen=True)
class PlanSummary:
    """How the optimized mission was planned. Times s, energy m^2/s^3, distances m.

    With a fence: its zones, the margin, the timed mission's closest approach to any zone, and what the fence
    costs against the plan without it (None when that plan is not known)."""

    runs: int
    converged: bool
    solve_time_s: float
    planned_time_s: float
    planned_energy: float
    timed_items: int
    inserted_waypoints: int
    tolerance_m: float
    anticipation_radius_m: float
    launch_heading_rad: float | None
    fence_zones: int = 0
    fence_margin_m: float = math.nan
    fence_clearance_m: float = math.nan
    fence_time_cost_s: float | None = None
    fence_energy_cost: float | None = None


@dataclass(frozen=True)
class FlightRun:
    """One flight: the mission uploaded, its plan, the recorded log and the measured report."""

    label: str
    items: tuple[MissionItem, ...]
    plan: PlannedFlight
    log: FlightLog
    report: FlightReport
    hold: HoldReport | None = None


@dataclass(frozen=True)
class FlyResult:
    """Everything ``fly_mission`` did (SI units)."""

    mission_path: str
    home: EnuOrigin
    vehicle: str
    planning: PlanSummary
    optimized: FlightRun
    as_drawn: FlightRun | None
    wall_time_s: float
    notes: tuple[str, ...] = ()

    @property
    def complete(self) -> bool:
        return self.optimized.log.complete and (self.as_drawn is None or self.as_drawn.log.complete)

    @property
    def crashed(self) -> bool:
        """A flight ended in a crash (the vehicle disarmed in flight before its mission was complete)."""
        return self.optimized.log.crashed or (self.as_drawn is not None and self.as_drawn.log.crashed)

    def verdict(self, miss_threshold_m: float = DEFAULT_MISS_THRESHOLD_M,
                arrival_threshold_s: float = DEFAULT_ARRIVAL_THRESHOLD_S) -> Verdict:
        """Whether the optimized flight flew its plan (``gcs_planner.flight.verdict``)."""
        return judge(self.optimized.report, miss_threshold_m, arrival_threshold_s)

    def to_dict(self, miss_threshold_m: float = DEFAULT_MISS_THRESHOLD_M,
                arrival_threshold_s: float = DEFAULT_ARRIVAL_THRESHOLD_S) -> dict:
        """The JSON report, with the verdict against the thresholds."""
        verdict = self.verdict(miss_threshold_m, arrival_threshold_s)
        out = {
            "mission": self.mission_path,
            "home": {"lat_deg": self.home.lat_deg, "lon_deg": self.home.lon_deg, "alt_m": self.home.alt_m},
            "vehicle": self.vehicle,
            "planning": self.planning.__dict__,
            "optimized": self.optimized.report.to_dict(),
            "as_drawn": None if self.as_drawn is None else self.as_drawn.report.to_dict(),
            "wall_time_s": self.wall_time_s,
            "notes": list(self.notes),
            "verdict": {"on_plan": verdict.on_plan, "complete": verdict.complete, "text": verdict.text,
                        "miss_threshold_m": miss_threshold_m, "arrival_threshold_s": arrival_threshold_s},
        }
        out["optimized"]["uploaded_items"] = len(self.optimized.items)
        out["optimized"]["schedule_hold"] = None if self.optimized.hold is None else self.optimized.hold.__dict__
        if self.as_drawn is not None:
            out["as_drawn"]["uploaded_items"] = len(self.as_drawn.items)
        return json.loads(json.dumps(out, default=_json_default, allow_nan=True).replace("NaN", "null"))


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


# ------------------------------------------------------------------------------------------- plans


def _flight_end(plan, uploaded_seq_of_visit) -> tuple[int | None, int]:
    """(seq in the uploaded mission, visit) of the last navigation item the schedule times: the flight ends
    when the vehicle reports it reached that many times (a loop's last pass; a LOITER_UNLIM's capture)."""
    from gcs_planner.planning.runs import is_navigation

    timed = plan.timed
    for visit in reversed(timed.visits):
        if visit.planned_time_s is not None and is_navigation(timed.mission.items[visit.seq]):
            seq = uploaded_seq_of_visit(visit)
            if seq is not None:
                return seq, visit.visit
    return None, 1


def optimized_plan(plan, label: str = "optimized") -> PlannedFlight:
    """The PlannedFlight of a ``gcs_planner.planning.MissionPlan``: every visit of a run waypoint the schedule
    times (each pass of a DO_JUMP loop), in flight order, named as the mission file numbers it.

    Each run's dense path (solution nodes up to its last waypoint; the soft-target extension is dropped) is
    shifted to schedule time: the planned time of the run's first waypoint's first visit minus that node's
    time. A run the schedule cannot time (after a LOITER_UNLIM) is not checked: the vehicle never flies it.
    """
    timed, mission = plan.timed, plan.mission
    run_of = {index: (r, j) for r, run in enumerate(plan.runs) for j, index in enumerate(run.waypoint_items)}
    numbers, visits, item_seqs, points, times = [], [], [], [], []
    first_pass: dict[int, list[int]] = {}
    for visit in timed.visits:
        if visit.original_seq not in run_of or visit.planned_time_s is None:
            continue
        r, j = run_of[visit.original_seq]
        if visit.visit == 1:
            first_pass.setdefault(r, []).append(len(numbers))
        numbers.append(mission.number(visit.original_seq))
        visits.append(visit.visit)
        item_seqs.append(visit.seq)
        points.append(plan.runs[r].problem.waypoints[j])
        times.append(visit.planned_time_s)
    paths = []
    for r, (run, solution) in enumerate(zip(plan.runs, plan.solutions)):
        if r not in first_pass:
            continue
        nodes = run.problem.waypoint_nodes[:run.num_legs]
        offset = times[first_pass[r][0]] - float(solution.times[nodes[0]])
        last = run.last_waypoint_node
        paths.append(PlannedPath(path_enu_m=np.asarray(solution.states[:last + 1, :2], dtype=float),
                                 path_time_s=np.asarray(solution.times[:last + 1], dtype=float) + offset,
                                 waypoint_indices=tuple(first_pass[r]),
                                 first_item_seq=_run_first_seq(timed.schedule, timed.new_seq[run.waypoint_items[0]])))
    energy = float(sum(_energy_to(run, sol) for run, sol in zip(plan.runs, plan.solutions)))
    end_seq, end_visit = _flight_end(plan, lambda visit: visit.seq)
    return PlannedFlight(label=label, waypoint_seqs=tuple(numbers), item_seqs=tuple(item_seqs),
                         waypoints_enu_m=np.asarray(points, dtype=float).reshape(-1, 2),
                         planned_arrival_s=np.asarray(times, dtype=float), runs=tuple(paths), planned_energy=energy,
                         visits=tuple(visits), end_seq=end_seq, end_visit=end_visit, **_fence_of(plan))


def _fence_of(plan) -> dict:
    """The PlannedFlight fields of the plan's fence: its zones and how its autopilot reads inclusion zones."""
    return {"fence": plan.route.fence.zones,
            "fence_inclusion_union": plan.options.autopilot_model.fence_rules.inclusion_union}


def _run_first_seq(schedule, first_waypoint_seq: int) -> int:
    """Seq of a run's first item in the timed mission: its first waypoint, preceded by the items inserted for it."""
    seq = first_waypoint_seq
    while seq > 0 and schedule[seq - 1].original_seq is None:
        seq -= 1
    return seq


def _energy_to(run, solution) -> float:
    """Planned 1/2 sum a^2 dt up to the run's last waypoint (m^2/s^3), the extension excluded."""
    last = run.last_waypoint_node
    dt = np.diff(solution.times[:last + 1])
    return float(0.5 * np.sum(solution.controls[:last] ** 2 * dt))


def as_drawn_plan(plan, label: str = "as drawn") -> PlannedFlight:
    """The original mission's straight legs (run start -> waypoints) flown at each run's speed, first pass.

    The first run starts at t = 0; a later run at the time the optimized schedule gives its start (flight
    between runs as the timed mission times it). No planned energy (a polyline's corners have none defined).
    Runs the schedule cannot time are not checked.
    """
    numbers, seqs, points, times, paths = [], [], [], [], []
    schedule, mission = plan.timed.schedule, plan.mission
    for r, run in enumerate(plan.runs):
        corners = np.asarray(run.problem.segment_endpoints[:run.num_legs + 1], dtype=float)
        first = schedule[plan.timed.new_seq[run.waypoint_items[0]]].planned_time_s
        if first is None:
            continue
        t0 = 0.0 if r == 0 else first - float(np.hypot(*(corners[1] - corners[0]))) / run.speed_m_s
        cumulative = t0 + np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(corners, axis=0).T))]) / run.speed_m_s
        indices = []
        for j, index in enumerate(run.waypoint_items):
            indices.append(len(seqs))
            numbers.append(mission.number(index))
            seqs.append(index)
            points.append(corners[j + 1])
            times.append(cumulative[j + 1])
        paths.append(PlannedPath(path_enu_m=corners, path_time_s=cumulative, waypoint_indices=tuple(indices),
                                 first_item_seq=run.waypoint_items[0]))
    end_seq, end_visit = _flight_end(plan, lambda visit: visit.original_seq)
    return PlannedFlight(label=label, waypoint_seqs=tuple(numbers), item_seqs=tuple(seqs),
                         waypoints_enu_m=np.asarray(points, dtype=float).reshape(-1, 2),
                         planned_arrival_s=np.asarray(times, dtype=float), runs=tuple(paths),
                         end_seq=end_seq, end_visit=end_visit, **_fence_of(plan))


# ------------------------------------------------------------------------------------------- flying


def _home_of(mission: Mission) -> EnuOrigin | None:
    """The mission's home as an ENU origin, None if it has none (or one without a position)."""
    home = mission.home
    if home is None or not home.is_global or (home.x, home.y) == (0, 0):
        return None
    alt = float(home.z) if math.isfinite(home.z) else 0.0
    return EnuOrigin(home.x / 1e7, home.y / 1e7, alt)


def launch_point(mission: Mission) -> EnuOrigin:
    """Where the embedded vehicle launches for ``mission``: its home, else its first positioned item (QGroundControl
    and MAVSDK missions without a home put the takeoff where the vehicle stands)."""
    home = _home_of(mission)
    return home if home is not None else origin_of(mission)


def _fly_once(link, label: str, items: Sequence[MissionItem], home: MissionItem | None,
              plan: PlannedFlight, origin: EnuOrigin, timeout_s: float, restart: bool,
              progress: Progress | None, telemetry_hook=None, endless: str | None = None,
              fence: Sequence[MissionItem] = (), rally: Sequence[MissionItem] = (),
              hold: ScheduleHold | None = None) -> FlightRun:
    """Upload and verify ``items``, then ``fence`` and ``rally`` (mission_type FENCE, RALLY; each verified), fly
    them, record and measure against ``plan``.

    ``telemetry_hook``: a pymavlink message hook (the live viewer's) attached for the flight only; ``hold``: the
    schedule hold steering the airspeed in flight (``schedule_hold``)."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    say = progress or (lambda _msg: None)
    say(f"{label}: uploading {len(items)} items")
    link.upload_and_verify(list(items), home=home)
    for extra, mission_type in ((fence, mavlink2.MAV_MISSION_TYPE_FENCE), (rally, mavlink2.MAV_MISSION_TYPE_RALLY)):
        if extra:
            link.upload_and_verify(list(extra), mission_type=mission_type)
    if restart:
        link.set_current(0)
    say(f"{label}: verified; arming and starting")
    hooks = link.connection.message_hooks
    if telemetry_hook is not None:
        hooks.append(telemetry_hook)
    try:
        log = record_flight(link, timeout_s=timeout_s, origin=origin, progress=lambda m: say(f"{label}: {m}"),
                            until_seq=plan.end_seq, until_count=plan.end_visit, endless=endless, hold=hold)
    finally:
        if telemetry_hook is not None:
            hooks.remove(telemetry_hook)
    say(f"{label}: measuring the flight ({len(log.position_time_s)} samples)")
    return FlightRun(label=label, items=tuple(items), plan=plan, log=log, report=flight_metrics(plan, log),
                     hold=None if hold is None else hold.report())


@dataclass(frozen=True)
class FlightPlan:
    """Everything decided before the vehicle moves: the plan, what each flight is measured against, the vehicle.

    Attributes:
        mission_path: the mission file.
        plan: the MissionPlan (route, solutions, timed mission).
        summary: how it was planned (printed before the flight).
        home: where the embedded vehicle starts (the mission's home), or the plan's origin for a connected one.
        optimized: what the optimized flight is measured against.
        as_drawn: what the mission as drawn is measured against, None unless compared.
        vehicle: the vehicle in words ("embedded simulated vehicle, speedup 20x, ...").
        notes: what the plan and the flight set-up tell the operator (a loop scheduled for its first pass, ...).
        setup: the vehicle it flies on (``gcs_planner.flight.vehicles``).
        launch_heading_rad: the embedded vehicle's launch course (rad, CCW from east): the plan's.
    """

    mission_path: str
    plan: "MissionPlan"
    summary: PlanSummary
    home: EnuOrigin
    optimized: PlannedFlight
    as_drawn: PlannedFlight | None
    vehicle: str
    notes: tuple[str, ...] = ()
    setup: Vehicle = EmbeddedVehicle()
    launch_heading_rad: float = 0.0

    @property
    def timeout_s(self) -> float:
        """Wall-clock bound of one flight: from the schedule's last planned time, loops unrolled."""
        end = self.plan.timed.planned_end_s
        return self.setup.flight_timeout_s(end if end is not None else math.nan)


def _fence_summary_fields(plan) -> dict:
    """The PlanSummary fence fields of ``plan`` ({} without a fence)."""
    from gcs_planner.planning import fence_summary

    summary = fence_summary(plan)
    if summary is None:
        return {}
    known = summary.unfenced_time_s is not None
    return {"fence_zones": len(summary.zones), "fence_margin_m": summary.margin_m,
            "fence_clearance_m": min(zone.timed_m for zone in summary.zones),
            "fence_time_cost_s": summary.time_s - summary.unfenced_time_s if known else None,
            "fence_energy_cost": summary.energy - summary.unfenced_energy if known else None}


MAX_WIND_FRACTION = 0.9
"""A wind above this fraction of the slowest planned airspeed is refused: the vehicle could not hold its track
upwind (it would make less than a tenth of its airspeed of progress)."""


def _check_wind(wind: Wind, plan) -> None:
    """FlightError when ``wind`` is too strong for the airspeeds ``plan`` flies (see MAX_WIND_FRACTION)."""
    slowest = min(run.speed_m_s for run in plan.runs)
    if wind.speed_m_s >= MAX_WIND_FRACTION * slowest:
        raise FlightError(f"a {wind.speed_m_s:g} m/s wind is more than {MAX_WIND_FRACTION:.0%} of the {slowest:g} m/s "
                          "the vehicle flies: it cannot hold its track upwind; nothing was flown")


def plan_flight(mission_path: str | Path | Mission, options: PlanningOptions = PlanningOptions(),
                vehicle: Vehicle = EmbeddedVehicle(), *, start: VehicleStart | None = None,
                compare_as_drawn: bool = False, progress: Progress | None = None,
                fence_path: str | Path | None = None) -> FlightPlan:
    """Read and plan ``mission_path`` (a file, or a Mission already read) for a flight on ``vehicle`` (the first
    half of ``fly_mission``); nothing is sent yet.

    The embedded vehicle launches at home on the course the plan assumes (its ``launch_heading_rad`` if given,
    else toward the first waypoint: the plan ``gcs-planner plan`` makes); a mission without home launches it at
    its first positioned item. ``start``: a connected vehicle's live state (``VehicleStart``), else home.
    ``fence_path``: a .plan whose geoFence replaces the mission's fence (``--fence``); the fence (and the rally
    points) are uploaded with each flight. Raises a WayfinderError for what cannot be planned.
    """
    from solver import warm_up

    say = progress or (lambda _msg: None)
    if isinstance(mission_path, Mission):
        mission, replanned = with_fence_of(mission_path, fence_path), None
        source = mission.source or "<mission>"
    else:
        (mission, replanned), source = read_for_planning(mission_path, fence_path), str(mission_path)
    embedded = isinstance(vehicle, EmbeddedVehicle)
    home = None
    notes: tuple[str, ...] = () if replanned is None else (replanned,)
    if embedded:
        home = launch_point(mission)
        start = VehicleStart(course_rad=vehicle.launch_heading_rad)
        if _home_of(mission) is None:
            start = VehicleStart(position_deg=(home.lat_deg, home.lon_deg), course_rad=vehicle.launch_heading_rad)
            notes += ("the mission has no home: the embedded vehicle launches at its first positioned item",)
    say("loading the solver (the first run after installing compiles it, once)")
    warm_up()
    say("planning")
    t0 = time.perf_counter()
    plan = plan_mission(mission, options, start=start or VehicleStart(), unfenced=False)
    solve_time = time.perf_counter() - t0
    plan = with_unfenced(plan)  # the price of the fence, not part of the planning time
    if not plan.runs:
        raise PlanningError(f"{Path(source).name}: no NAV_WAYPOINT to optimize")
    if embedded:
        _check_wind(vehicle.wind, plan)
    launch = plan.route.launch_course_rad if plan.route.launch_course_rad is not None else 0.0
    if any(options.wind_m_s) and plan.route.launch_course_rad is not None:  # the nose points where it holds the course
        launch = air_heading_for_course(launch, plan.route.cruise_m_s, options.wind_m_s)
    optimized = optimized_plan(plan)
    summary = PlanSummary(
        runs=len(plan.runs), converged=all(s.converged for s in plan.solutions), solve_time_s=solve_time,
        planned_time_s=optimized.planned_total_time_s, planned_energy=optimized.planned_energy,
        timed_items=len(plan.timed.mission.items), inserted_waypoints=plan.timed.inserted_waypoints,
        tolerance_m=plan.timed.tolerance_m,
        anticipation_radius_m=max(run.turn_radius_m for run in plan.runs) if options.anticipate_turns else 0.0,
        launch_heading_rad=launch if embedded else None, **_fence_summary_fields(plan),
    )
    return FlightPlan(mission_path=source, plan=plan, summary=summary, home=home or plan.runs[0].origin,
                      optimized=optimized, as_drawn=as_drawn_plan(plan) if compare_as_drawn else None,
                      vehicle=vehicle.describe(), notes=notes + plan.timed.notes, setup=vehicle,
                      launch_heading_rad=launch)


def fly_plan(flight: FlightPlan, *, link=None, timeout_s: float | None = None, progress: Progress | None = None,
             viewer=None, hold: HoldOptions | None = None) -> FlyResult:
    """Fly a FlightPlan (the second half of ``fly_mission``): upload, verify, arm, start, record, measure.

    On the embedded vehicle the optimized flight and the mission as drawn fly at the same time, each on a fresh
    vehicle of its own in its launch tube (they are measured in vehicle time, so the wall clock they share
    does not matter); a connected vehicle (``link``, else opened from ``flight.setup``) flies them one after the
    other, as drawn by re-uploading. ``timeout_s``: wall-clock bound of each flight (default
    ``flight.timeout_s``, from the schedule with its loops). ``hold``: hold the optimized flight to its schedule
    with airspeed commands (``schedule_hold``); None flies the timed mission alone.
    """
    started = time.monotonic()
    say = progress or (lambda _msg: None)
    plan, mission = flight.plan, flight.plan.mission
    origin = plan.runs[0].origin
    items = list(plan.timed.mission.items)
    setup = flight.setup
    bound = timeout_s if timeout_s is not None else flight.timeout_s
    if viewer is not None:
        viewer.log_mission_plan(plan)

    def open_vehicle(stack: ExitStack):
        if isinstance(setup, EmbeddedVehicle):
            return setup.open(stack, flight.home, plan.timed.autopilot, flight.launch_heading_rad)
        return link if link is not None else setup.open(stack)

    def optimized_flight(stack: ExitStack) -> tuple[Any, FlightRun]:
        vehicle_link = open_vehicle(stack)
        hook = None if viewer is None else viewer.telemetry_hook(
            plan, seq_offset=1 if vehicle_link.info.home_at_seq0 else 0, system_id=vehicle_link.info.system_id,
            component_id=vehicle_link.info.component_id)
        steer = None if hold is None else ScheduleHold(hold_targets(plan.timed, origin, plan.route.cruise_m_s), hold)
        return vehicle_link, _fly_once(vehicle_link, "optimized", items, mission.home, flight.optimized, origin, bound,
                                       False, say, hook, plan.timed.endless, mission.fence, mission.rally, steer)

    def drawn_flight(vehicle_link, restart: bool) -> FlightRun:
        return _fly_once(vehicle_link, "as drawn", list(mission.items), mission.home, flight.as_drawn, origin, bound,
                         restart, say, endless=plan.timed.endless, fence=mission.fence, rally=mission.rally)

    notes = list(flight.notes)
    drawn = None
    if not isinstance(setup, EmbeddedVehicle):
        with ExitStack() as stack:
            vehicle_link, flown = optimized_flight(stack)
            if flight.as_drawn is not None:
                notes.append("as drawn was flown by re-uploading to the connected vehicle: it starts where the "
                             "optimized flight ended, not from the launch point")
                drawn = drawn_flight(vehicle_link, True)
    elif flight.as_drawn is None:
        with ExitStack() as stack:
            _, flown = optimized_flight(stack)
    else:
        def fresh_drawn_flight() -> FlightRun:
            with ExitStack() as stack:
                return drawn_flight(open_vehicle(stack), False)

        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="as-drawn") as pool:
            pending = pool.submit(fresh_drawn_flight)
            with ExitStack() as stack:
                _, flown = optimized_flight(stack)
            drawn = pending.result()
    return FlyResult(mission_path=flight.mission_path, home=flight.home, vehicle=flight.vehicle,
                     planning=flight.summary, optimized=flown, as_drawn=drawn,
                     wall_time_s=time.monotonic() - started, notes=tuple(notes))


def live_start(vehicle_link, timeout_s: float) -> VehicleStart:
    """The connected vehicle's live position and course (GLOBAL_POSITION_INT), to plan the flight from.

    Raises FlightError when the vehicle sends no position within ``timeout_s``."""
    from gcs_planner.link.vehicle_state import read_vehicle_state

    state = read_vehicle_state(vehicle_link.connection, vehicle_link.info.system_id, vehicle_link.info.component_id,
                               timeout_s)
    if state is None:
        raise FlightError(f"no GLOBAL_POSITION_INT from the vehicle within {timeout_s:g} s: its position is unknown")
    return VehicleStart(position_deg=(state.lat_deg, state.lon_deg), course_rad=state.course_rad)


def fly_mission(mission_path: str | Path, options: PlanningOptions = PlanningOptions(), *,
                connect_url: str | None = None, speedup: float = 100.0, wind: Wind = CALM,
                signing_key: bytes | None = None, compare_as_drawn: bool = False, seed: int = 0,
                launch_heading_rad: float | None = None, timeout_s: float | None = None,
                connect_timeout_s: float = 10.0, progress: Progress | None = None, viewer=None,
                fence_path: str | Path | None = None, hold: HoldOptions | None = None) -> FlyResult:
    """Plan ``mission_path`` with ``options``, fly it and measure it: ``plan_flight`` then ``fly_plan``.

    ``connect_url``: a running vehicle (pymavlink URL), planned from its live position and course; None starts
    the embedded simulated vehicle at the mission's home with ``speedup``, ``wind``, ``seed`` and
    ``launch_heading_rad`` (CCW from east; None: the course the plan assumes).
    ``timeout_s``: wall-clock bound of each flight (default from the schedule and the speedup).
    ``connect_timeout_s``: how long to wait for the vehicle's heartbeat and position.
    ``viewer``: a ``gcs_planner.viewer.Viewer``: the plan, the solver's convergence and the optimized flight's
    telemetry, live (the as-drawn flight is not logged: one flight per recording). ``fence_path``: a .plan whose
    geoFence replaces the mission's (see ``plan_flight``). ``hold``: hold the schedule in flight (``fly_plan``).
    Raises a WayfinderError (MissionFileError, PlanningError, LinkError, FlightError) for what cannot be done.
    """
    started = time.monotonic()
    if connect_url is None:
        vehicle = EmbeddedVehicle(speedup=speedup, wind=wind, seed=seed, launch_heading_rad=launch_heading_rad,
                                  signing_key=signing_key, connect_timeout_s=connect_timeout_s)
        flight = plan_flight(mission_path, options, vehicle, compare_as_drawn=compare_as_drawn, progress=progress,
                             fence_path=fence_path)
        result = fly_plan(flight, timeout_s=timeout_s, progress=progress, viewer=viewer, hold=hold)
    else:
        vehicle = ConnectedVehicle(connect_url, signing_key=signing_key, connect_timeout_s=connect_timeout_s)
        with ExitStack() as stack:
            vehicle_link = vehicle.open(stack)
            flight = plan_flight(mission_path, options, vehicle, start=live_start(vehicle_link, connect_timeout_s),
                                 compare_as_drawn=compare_as_drawn, progress=progress, fence_path=fence_path)
            result = fly_plan(flight, link=vehicle_link, timeout_s=timeout_s, progress=progress, viewer=viewer,
                              hold=hold)
    return replace(result, wall_time_s=time.monotonic() - started)
