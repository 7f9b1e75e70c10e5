"""Closed loop: plan a mission, fly it on a vehicle, record the flight and measure it against the plan.

``fly_mission(path)`` is what ``gcs-planner fly`` does:

1. plan: ``gcs_planner.planning.plan_mission`` (route -> C-PDDP solutions -> timed mission). With the embedded
   vehicle the first run starts from its launch state (home, course ``launch_heading_rad``, east by default:
   the paper's start state), so plan and flight start alike;
2. turn anticipation (``anticipate_turns``, on by default, done by the timed mission): the waypoints it
   inserts accept at the vehicle's minimum turn radius, so an L1 autopilot does not overshoot each corner of
   the decimated path (see ``gcs_planner.planning.timed_mission``);
3. fly: start the embedded simulated vehicle at the mission's home (no ``connect_url``) or connect to a
   running one, upload and verify, arm, AUTO, start, record telemetry until the mission is complete
   (``gcs_planner.flight.recording``);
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

from gcs_planner.flight.metrics import FlightReport, PlannedFlight, PlannedPath, flight_metrics
from gcs_planner.flight.recording import FlightLog, record_flight
from gcs_planner.missions import Mission, MissionItem, read_mission
from gcs_planner.planning import PlanningError, PlanningOptions, VehicleStart, plan_mission
from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.wind import CALM, Wind

if TYPE_CHECKING:
    from gcs_planner.planning import MissionPlan

__all__ = ["FlightPlan", "FlightRun", "FlyResult", "PlanSummary", "as_drawn_plan", "fly_mission", "fly_plan",
           "optimized_plan", "plan_flight"]

Progress = Callable[[str], None]


# ------------------------------------------------------------------------------------------- results


@dataclass(frozen=True)
class PlanSummary:
    """How the optimized mission was planned. Times s, energy m^2/s^3, distances m."""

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


@dataclass(frozen=True)
class FlightRun:
    """One flight: the mission uploaded, its plan, the recorded log and the measured report."""

    label: str
    items: tuple[MissionItem, ...]
    plan: PlannedFlight
    log: FlightLog
    report: FlightReport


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

    def to_dict(self) -> dict:
        """The JSON report."""
        out = {
            "mission": self.mission_path,
            "home": {"lat_deg": self.home.lat_deg, "lon_deg": self.home.lon_deg, "alt_m": self.home.alt_m},
            "vehicle": self.vehicle,
            "planning": self.planning.__dict__,
            "optimized": self.optimized.report.to_dict(),
            "as_drawn": None if self.as_drawn is None else self.as_drawn.report.to_dict(),
            "wall_time_s": self.wall_time_s,
            "notes": list(self.notes),
        }
        out["optimized"]["uploaded_items"] = len(self.optimized.items)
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
                         visits=tuple(visits), end_seq=end_seq, end_visit=end_visit)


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
                         end_seq=end_seq, end_visit=end_visit)


# ------------------------------------------------------------------------------------------- flying


def _home_of(mission: Mission) -> EnuOrigin:
    home = mission.home
    if home is None or not home.is_global or (home.x, home.y) == (0, 0):
        raise PlanningError("the mission has no home position; the embedded vehicle needs one (or use --connect)")
    alt = float(home.z) if math.isfinite(home.z) else 0.0
    return EnuOrigin(home.x / 1e7, home.y / 1e7, alt)


@dataclass
class _Vehicle:
    """How to reach a vehicle: an embedded one (made fresh per flight, of the autopilot the plan is for) or a URL."""

    url: str | None
    home: EnuOrigin
    speedup: float
    wind: Wind
    seed: int
    launch_heading_rad: float
    signing_key: bytes | None
    connect_timeout_s: float = 10.0
    autopilot: str = "ardupilot"

    def open(self, stack: ExitStack):
        """A connected VehicleLink (starting an embedded vehicle first when there is no URL), closed by ``stack``.

        The embedded vehicle listens on a loopback port the system picks (``udpin:127.0.0.1:0``), so no two
        vehicles ever race for a port; the ground station then sends to that port.
        """
        from gcs_planner.link import connect

        if self.url is not None:
            return stack.enter_context(connect(self.url, signing_key=self.signing_key,
                                               timeout_s=self.connect_timeout_s))
        from mavlink_mission.autopilots import autopilot_named
        from sitl_bridge.flight_model import FlightParams
        from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

        east, north = self.wind.east_north_m_s
        config = VehicleConfig(
            home=self.home, endpoints=("udpin:127.0.0.1:0",), speedup=self.speedup, seed=self.seed,
            flight=FlightParams(wind_east=east, wind_north=north),
            launch_heading=self.launch_heading_rad, signing_key=self.signing_key,
            autopilot=autopilot_named(self.autopilot),
        )
        vehicle = stack.enter_context(SimulatedVehicle(config))
        return stack.enter_context(connect(f"udpout:127.0.0.1:{vehicle.local_ports[0]}",
                                           signing_key=self.signing_key, timeout_s=self.connect_timeout_s))


def _fly_once(link, label: str, items: Sequence[MissionItem], home: MissionItem | None,
              plan: PlannedFlight, origin: EnuOrigin, timeout_s: float, restart: bool,
              progress: Progress | None, telemetry_hook=None) -> FlightRun:
    """Upload and verify ``items``, fly them, record and measure against ``plan``.

    ``telemetry_hook``: a pymavlink message hook (the live viewer's) attached for the flight only."""
    say = progress or (lambda _msg: None)
    say(f"{label}: uploading {len(items)} items")
    link.upload_and_verify(list(items), home=home)
    if restart:
        link.set_current(0)
    say(f"{label}: verified; arming and starting")
    hooks = link.connection.message_hooks
    if telemetry_hook is not None:
        hooks.append(telemetry_hook)
    try:
        log = record_flight(link, timeout_s=timeout_s, origin=origin, progress=lambda m: say(f"{label}: {m}"),
                            until_seq=plan.end_seq, until_count=plan.end_visit)
    finally:
        if telemetry_hook is not None:
            hooks.remove(telemetry_hook)
    return FlightRun(label=label, items=tuple(items), plan=plan, log=log, report=flight_metrics(plan, log))


def _timeout_s(planned_s: float, speedup: float) -> float:
    """Wall-clock bound (s) of one flight planned to last ``planned_s`` simulated seconds."""
    budget = 2.0 * (planned_s if math.isfinite(planned_s) else 300.0) + 60.0
    rate = speedup if speedup and math.isfinite(speedup) and speedup > 0 else 1000.0
    return budget / rate + 10.0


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
    """

    mission_path: str
    plan: "MissionPlan"
    summary: PlanSummary
    home: EnuOrigin
    optimized: PlannedFlight
    as_drawn: PlannedFlight | None
    vehicle: str


def plan_flight(mission_path: str | Path, options: PlanningOptions = PlanningOptions(), *,
                connect_url: str | None = None, speedup: float = 100.0, wind: Wind = CALM, seed: int = 0,
                launch_heading_rad: float = 0.0, compare_as_drawn: bool = False,
                progress: Progress | None = None) -> FlightPlan:
    """Read and plan ``mission_path`` for a flight (the first half of ``fly_mission``); nothing is sent yet.

    With the embedded vehicle (no ``connect_url``) the plan starts from its launch state: home, course
    ``launch_heading_rad`` (CCW from east). Raises a WayfinderError for what cannot be planned.
    """
    from solver import warm_up

    say = progress or (lambda _msg: None)
    mission = read_mission(mission_path)
    embedded = connect_url is None
    home = _home_of(mission) if embedded else None
    say("loading the solver (the first run after installing compiles it, once)")
    warm_up()
    say("planning")
    t0 = time.perf_counter()
    plan = plan_mission(mission, options, start=VehicleStart(course_rad=launch_heading_rad if embedded else None))
    solve_time = time.perf_counter() - t0
    if not plan.runs:
        raise PlanningError(f"{Path(mission_path).name}: no NAV_WAYPOINT to optimize")
    optimized = optimized_plan(plan)
    summary = PlanSummary(
        runs=len(plan.runs), converged=all(s.converged for s in plan.solutions), solve_time_s=solve_time,
        planned_time_s=optimized.planned_total_time_s, planned_energy=optimized.planned_energy,
        timed_items=len(plan.timed.mission.items), inserted_waypoints=plan.timed.inserted_waypoints,
        tolerance_m=options.tolerance_m,
        anticipation_radius_m=max(run.turn_radius_m for run in plan.runs) if options.anticipate_turns else 0.0,
        launch_heading_rad=launch_heading_rad if embedded else None,
    )
    if embedded:
        description = f"embedded simulated vehicle, speedup {speedup:g}x, {wind.describe()}, seed {seed}"
    else:
        description = f"vehicle at {connect_url}"
    return FlightPlan(mission_path=str(mission_path), plan=plan, summary=summary, home=home or plan.runs[0].origin,
                      optimized=optimized, as_drawn=as_drawn_plan(plan) if compare_as_drawn else None,
                      vehicle=description)


def fly_plan(flight: FlightPlan, *, connect_url: str | None = None, speedup: float = 100.0, wind: Wind = CALM,
             signing_key: bytes | None = None, seed: int = 0, launch_heading_rad: float = 0.0,
             timeout_s: float | None = None, connect_timeout_s: float = 10.0, progress: Progress | None = None,
             viewer=None) -> FlyResult:
    """Fly a FlightPlan (the second half of ``fly_mission``): upload, verify, arm, start, record, measure.

    On the embedded vehicle the optimized flight and the mission as drawn fly at the same time, each on a fresh
    vehicle of its own in its launch tube (they are measured in vehicle time, so the wall clock they share
    does not matter); a connected vehicle flies them one after the other, as drawn by re-uploading.
    """
    started = time.monotonic()
    say = progress or (lambda _msg: None)
    plan, mission = flight.plan, flight.plan.mission
    origin = plan.runs[0].origin
    items = list(plan.timed.mission.items)
    vehicle = _Vehicle(url=connect_url, home=flight.home, speedup=speedup, wind=wind, seed=seed,
                       launch_heading_rad=launch_heading_rad, signing_key=signing_key,
                       connect_timeout_s=connect_timeout_s, autopilot=plan.timed.autopilot)
    bound = timeout_s if timeout_s is not None else _timeout_s(flight.optimized.planned_total_time_s, speedup)
    if viewer is not None:
        viewer.log_mission_plan(plan)

    def optimized_flight(stack: ExitStack) -> tuple[Any, FlightRun]:
        link = vehicle.open(stack)
        hook = None if viewer is None else viewer.telemetry_hook(
            plan, seq_offset=1 if link.info.home_at_seq0 else 0, system_id=link.info.system_id,
            component_id=link.info.component_id)
        return link, _fly_once(link, "optimized", items, mission.home, flight.optimized, origin, bound, False, say,
                               hook)

    def drawn_flight(link, restart: bool) -> FlightRun:
        return _fly_once(link, "as drawn", list(mission.items), mission.home, flight.as_drawn, origin, bound,
                         restart, say)

    notes = []
    drawn = None
    if connect_url is not None:
        with ExitStack() as stack:
            link, flown = optimized_flight(stack)
            if flight.as_drawn is not None:
                notes.append("as drawn was flown by re-uploading to the connected vehicle: it starts where the "
                             "optimized flight ended, not from the launch point")
                drawn = drawn_flight(link, True)
    elif flight.as_drawn is None:
        with ExitStack() as stack:
            _, flown = optimized_flight(stack)
    else:
        def fresh_drawn_flight() -> FlightRun:
            with ExitStack() as stack:
                return drawn_flight(vehicle.open(stack), False)

        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="as-drawn") as pool:
            pending = pool.submit(fresh_drawn_flight)
            with ExitStack() as stack:
                _, flown = optimized_flight(stack)
            drawn = pending.result()
    return FlyResult(mission_path=flight.mission_path, home=flight.home, vehicle=flight.vehicle,
                     planning=flight.summary, optimized=flown, as_drawn=drawn,
                     wall_time_s=time.monotonic() - started, notes=tuple(notes))


def fly_mission(mission_path: str | Path, options: PlanningOptions = PlanningOptions(), *,
                connect_url: str | None = None, speedup: float = 100.0, wind: Wind = CALM,
                signing_key: bytes | None = None, compare_as_drawn: bool = False, seed: int = 0,
                launch_heading_rad: float = 0.0, timeout_s: float | None = None, connect_timeout_s: float = 10.0,
                progress: Progress | None = None, viewer=None) -> FlyResult:
    """Plan ``mission_path`` with ``options``, fly it and measure it: ``plan_flight`` then ``fly_plan``.

    ``connect_url``: a running vehicle (pymavlink URL); None starts the embedded simulated vehicle at the
    mission's home with ``speedup``, ``wind``, ``seed`` and ``launch_heading_rad`` (CCW from east).
    ``timeout_s``: wall-clock bound of each flight (default from the planned duration and the speedup).
    ``connect_timeout_s``: how long to wait for the vehicle's heartbeat.
    ``viewer``: a ``gcs_planner.viewer.Viewer``: the plan, the solver's convergence and the optimized flight's
    telemetry, live (the as-drawn flight is not logged: one flight per recording).
    Raises a WayfinderError (MissionFileError, PlanningError, LinkError, FlightError) for what cannot be done.
    """
    started = time.monotonic()
    flight = plan_flight(mission_path, options, connect_url=connect_url, speedup=speedup, wind=wind, seed=seed,
                         launch_heading_rad=launch_heading_rad, compare_as_drawn=compare_as_drawn, progress=progress)
    result = fly_plan(flight, connect_url=connect_url, speedup=speedup, wind=wind, signing_key=signing_key, seed=seed,
                      launch_heading_rad=launch_heading_rad, timeout_s=timeout_s,
                      connect_timeout_s=connect_timeout_s, progress=progress, viewer=viewer)
    return replace(result, wall_time_s=time.monotonic() - started)
