"""Closed loop: plan a mission, fly it on a vehicle, record the flight and measure it against the plan.

``fly_mission(path)`` is what ``gcs-planner fly`` does:

1. plan: ``gcs_planner.planning.plan_mission`` (runs -> C-PDDP solutions -> timed mission). With the embedded
   vehicle the first run starts from its launch state (home, course ``launch_heading_rad``, east by default:
   the paper's start state), so plan and flight start alike;
2. turn anticipation (``anticipate_turns``, on by default, done by the timed mission): the waypoints it
   inserts accept at the vehicle's minimum turn radius, so an L1 autopilot does not overshoot each corner of
   the decimated path (see ``gcs_planner.timed_mission``);
3. fly: start the embedded simulated vehicle at the mission's home (no ``connect_url``) or connect to a
   running one, upload and verify, arm, AUTO, start, record telemetry until the mission is complete
   (``gcs_planner.flight_recording``);
4. measure: ``gcs_planner.flight_metrics`` against the plan;
5. with ``compare_as_drawn``: the original mission flown the same way (a fresh embedded vehicle, or a
   re-upload and restart on a connected one) and measured against its straight legs flown at the same speed.

``run_fly(args)`` is the CLI handler: a terminal table, an optional JSON report, one-line errors, exit codes
0 (flown and complete), 1 (error), 3 (a flight did not complete in time).
"""
from __future__ import annotations

import json
import math
import socket
import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from gcs_planner.flight_metrics import FlightReport, PlannedFlight, PlannedRun as PlannedPath, flight_metrics
from gcs_planner.flight_recording import FlightLog, record_flight
from gcs_planner.geodesy import EnuOrigin
from gcs_planner.mission import Mission, MissionItem
from gcs_planner.timed_mission import turn_radius_m

__all__ = [
    "FlightRun", "FlyResult", "PlanSummary", "as_drawn_plan", "fly_mission", "format_report", "optimized_plan",
    "record_flight", "flight_metrics", "run_fly",
]

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_INCOMPLETE = 3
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


def optimized_plan(plan, label: str = "optimized") -> PlannedFlight:
    """The PlannedFlight of a ``gcs_planner.planning.MissionPlan``: every run waypoint, timed by the schedule.

    Each run's dense path (solution nodes up to its last waypoint; the soft-target extension is dropped) is
    shifted to schedule time: the schedule's planned time of the run's first waypoint minus that node's time.
    """
    seqs, item_seqs, points, times, paths = [], [], [], [], []
    schedule = plan.timed.schedule
    for run, solution in zip(plan.runs, plan.solutions):
        nodes = run.problem.waypoint_nodes[:run.num_legs]
        first_row = schedule[plan.timed.new_seq[run.waypoint_items[0]]]
        offset = (first_row.planned_time_s if first_row.planned_time_s is not None else math.nan) \
            - float(solution.times[nodes[0]])
        indices = []
        for j, index in enumerate(run.waypoint_items):
            row = schedule[plan.timed.new_seq[index]]
            indices.append(len(seqs))
            seqs.append(index)
            item_seqs.append(row.seq)
            points.append(run.problem.waypoints[j])
            times.append(math.nan if row.planned_time_s is None else row.planned_time_s)
        last = run.last_waypoint_node
        paths.append(PlannedPath(path_enu_m=np.asarray(solution.states[:last + 1, :2], dtype=float),
                                 path_time_s=np.asarray(solution.times[:last + 1], dtype=float) + offset,
                                 waypoint_indices=tuple(indices),
                                 first_item_seq=_run_first_seq(schedule, plan.timed.new_seq[run.waypoint_items[0]])))
    energy = float(sum(_energy_to(run, sol) for run, sol in zip(plan.runs, plan.solutions)))
    return PlannedFlight(label=label, waypoint_seqs=tuple(seqs), item_seqs=tuple(item_seqs),
                         waypoints_enu_m=np.asarray(points, dtype=float).reshape(-1, 2),
                         planned_arrival_s=np.asarray(times, dtype=float), runs=tuple(paths), planned_energy=energy)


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
    """The original mission's straight legs (run start -> waypoints) flown at each run's speed.

    The first run starts at t = 0; a later run at the time the optimized schedule gives its start (flight
    between runs as the timed mission times it). No planned energy (a polyline's corners have none defined).
    """
    seqs, points, times, paths = [], [], [], []
    schedule = plan.timed.schedule
    for r, run in enumerate(plan.runs):
        corners = np.asarray(run.problem.segment_endpoints[:run.num_legs + 1], dtype=float)
        if r == 0:
            t0 = 0.0
        else:
            first = schedule[plan.timed.new_seq[run.waypoint_items[0]]].planned_time_s
            t0 = math.nan if first is None else first - float(np.hypot(*(corners[1] - corners[0]))) / run.speed_m_s
        cumulative = t0 + np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(corners, axis=0).T))]) / run.speed_m_s
        indices = []
        for j, index in enumerate(run.waypoint_items):
            indices.append(len(seqs))
            seqs.append(index)
            points.append(corners[j + 1])
            times.append(cumulative[j + 1])
        paths.append(PlannedPath(path_enu_m=corners, path_time_s=cumulative, waypoint_indices=tuple(indices),
                                 first_item_seq=run.waypoint_items[0]))
    return PlannedFlight(label=label, waypoint_seqs=tuple(seqs), item_seqs=tuple(seqs),
                         waypoints_enu_m=np.asarray(points, dtype=float).reshape(-1, 2),
                         planned_arrival_s=np.asarray(times, dtype=float), runs=tuple(paths))


# ------------------------------------------------------------------------------------------- flying


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _home_of(mission: Mission) -> EnuOrigin:
    home = mission.home
    if home is None or not home.is_global or (home.x, home.y) == (0, 0):
        raise ValueError("the mission has no home position; the embedded vehicle needs one (or use --connect)")
    alt = float(home.z) if math.isfinite(home.z) else 0.0
    return EnuOrigin(home.x / 1e7, home.y / 1e7, alt)


@dataclass
class _Vehicle:
    """How to reach a vehicle: an embedded one (made fresh per flight) or a URL."""

    url: str | None
    home: EnuOrigin
    speedup: float
    wind_east_north: tuple[float, float]
    seed: int
    launch_heading_rad: float
    signing_key: bytes | None
    connect_timeout_s: float = 10.0

    def open(self, stack: ExitStack):
        """A connected VehicleLink (starting an embedded vehicle first when there is no URL), closed by ``stack``."""
        from gcs_planner.link import connect

        if self.url is not None:
            return stack.enter_context(connect(self.url, signing_key=self.signing_key,
                                                   timeout_s=self.connect_timeout_s))
        from sitl_bridge.flight_model import FlightParams
        from sitl_bridge.local_frame import Home
        from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

        port = _free_udp_port()
        config = VehicleConfig(
            home=Home(self.home.lat_deg, self.home.lon_deg, self.home.alt_m),
            endpoints=(f"udpout:127.0.0.1:{port}",), speedup=self.speedup, seed=self.seed,
            flight=FlightParams(wind_east=self.wind_east_north[0], wind_north=self.wind_east_north[1]),
            launch_heading=self.launch_heading_rad, signing_key=self.signing_key,
        )
        stack.enter_context(SimulatedVehicle(config))
        return stack.enter_context(connect(f"udpin:127.0.0.1:{port}", signing_key=self.signing_key,
                                               timeout_s=self.connect_timeout_s))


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
        log = record_flight(link, timeout_s=timeout_s, origin=origin, progress=lambda m: say(f"{label}: {m}"))
    finally:
        if telemetry_hook is not None:
            hooks.remove(telemetry_hook)
    return FlightRun(label=label, items=tuple(items), plan=plan, log=log, report=flight_metrics(plan, log))


def _timeout_s(planned_s: float, speedup: float) -> float:
    """Wall-clock bound (s) of one flight planned to last ``planned_s`` simulated seconds."""
    budget = 2.0 * (planned_s if math.isfinite(planned_s) else 300.0) + 60.0
    rate = speedup if speedup and math.isfinite(speedup) and speedup > 0 else 1000.0
    return budget / rate + 10.0


def fly_mission(mission_path: str | Path, *, connect_url: str | None = None, speedup: float = 100.0,
                wind: tuple[float, float] | None = None, signing_key: bytes | None = None,
                compare_as_drawn: bool = False, seed: int = 0, tolerance_m: float = 2.0,
                launch_heading_rad: float = 0.0, anticipate_turns: bool = True, timeout_s: float | None = None,
                speed_m_s: float | None = None, connect_timeout_s: float = 10.0,
                progress: Progress | None = None, time_weight: float | None = None, viewer=None,
                climb_rate_m_s: float | None = None,
                airspeed_range_m_s: tuple[float, float] | None = None) -> FlyResult:
    """Plan, fly and measure the mission at ``mission_path`` (see the module docstring).

    ``connect_url``: a running vehicle (pymavlink URL); None starts the embedded simulated vehicle at the
    mission's home with ``speedup``, ``wind`` = (speed m/s, from compass deg), ``seed`` and
    ``launch_heading_rad`` (CCW from east). ``tolerance_m``: the timed mission's decimation tolerance.
    ``timeout_s``: wall-clock bound of each flight (default from the planned duration and the speedup).
    ``speed_m_s``: cruise airspeed planned before any DO_CHANGE_SPEED (default: the mission's, else 30 m/s).
    ``connect_timeout_s``: how long to wait for the vehicle's heartbeat.
    ``time_weight``: the solver's price of a second of flight (default: the planner's DEFAULT_TIME_WEIGHT).
    ``climb_rate_m_s``: the takeoff climb rate the plan assumes (default: the planner's DEFAULT_CLIMB_RATE_M_S).
    ``airspeed_range_m_s``: the vehicle's (min, max) airspeed (default: the planner's DEFAULT_AIRSPEED_RANGE_M_S).
    ``viewer``: a ``gcs_planner.viewer.Viewer``: the plan, the solver's convergence and the optimized flight's
    telemetry, live (the as-drawn flight is not logged: one flight per recording).
    Raises MissionFileError / PlanningError / LinkError / ValueError for what cannot be done.
    """
    from gcs_planner.mission_files import read_mission
    from gcs_planner.planning import plan_mission
    from sitl_bridge.flight_model import wind_from_compass
    from solver import warm_up

    started = time.monotonic()
    say = progress or (lambda _msg: None)
    mission = read_mission(mission_path)
    embedded = connect_url is None
    home = _home_of(mission) if embedded else None
    say("loading the solver (the first run after installing compiles it, once)")
    warm_up()
    say("planning")
    t0 = time.perf_counter()
    planner_options = {} if time_weight is None else {"time_weight": time_weight}
    if climb_rate_m_s is not None:
        planner_options["climb_rate_m_s"] = climb_rate_m_s
    if airspeed_range_m_s is not None:
        planner_options["airspeed_range_m_s"] = airspeed_range_m_s
    plan = plan_mission(mission, tolerance_m=tolerance_m, speed_m_s=speed_m_s,
                        vehicle_course_rad=launch_heading_rad if embedded else None,
                        anticipate_turns=anticipate_turns, **planner_options)
    solve_time = time.perf_counter() - t0
    if viewer is not None:
        viewer.log_mission_plan(plan)
    if not plan.runs:
        raise ValueError(f"{Path(mission_path).name}: no NAV_WAYPOINT to optimize")
    origin = plan.runs[0].origin
    radius = max(turn_radius_m(run) for run in plan.runs) if anticipate_turns else 0.0
    items = list(plan.timed.mission.items)
    optimized = optimized_plan(plan)
    summary = PlanSummary(
        runs=len(plan.runs), converged=all(s.converged for s in plan.solutions), solve_time_s=solve_time,
        planned_time_s=optimized.planned_total_time_s, planned_energy=optimized.planned_energy,
        timed_items=len(items), inserted_waypoints=plan.timed.inserted_waypoints, tolerance_m=tolerance_m,
        anticipation_radius_m=radius, launch_heading_rad=launch_heading_rad if embedded else None,
    )
    wind_en = wind_from_compass(*wind) if wind is not None else (0.0, 0.0)
    vehicle = _Vehicle(url=connect_url, home=home or origin, speedup=speedup, wind_east_north=wind_en, seed=seed,
                       launch_heading_rad=launch_heading_rad, signing_key=signing_key,
                       connect_timeout_s=connect_timeout_s)
    bound = timeout_s if timeout_s is not None else _timeout_s(optimized.planned_total_time_s, speedup)
    notes = []
    if embedded:
        wind_text = "no wind" if wind is None else f"wind {wind[0]:g} m/s from {wind[1]:g} deg"
        description = f"embedded simulated vehicle, speedup {speedup:g}x, {wind_text}, seed {seed}"
    else:
        description = f"vehicle at {connect_url}"
    drawn = None
    drawn_plan = as_drawn_plan(plan) if compare_as_drawn else None
    with ExitStack() as stack:
        link = vehicle.open(stack)
        hook = None
        if viewer is not None and viewer.enabled:
            from gcs_planner.viewer import TelemetryLogger

            hook = TelemetryLogger.for_plan(viewer, plan, seq_offset=1 if link.info.home_at_seq0 else 0,
                                            system_id=link.info.system_id, component_id=link.info.component_id)
        flown = _fly_once(link, "optimized", items, mission.home, optimized, origin, bound, False, say, hook)
        if drawn_plan is not None and not embedded:
            notes.append("as drawn was flown by re-uploading to the connected vehicle: it starts where the "
                         "optimized flight ended, not from the launch point")
            drawn = _fly_once(link, "as drawn", list(mission.items), mission.home, drawn_plan, origin, bound, True,
                              say)
    if drawn_plan is not None and embedded:
        with ExitStack() as stack:  # a fresh vehicle in its launch tube at home
            link = vehicle.open(stack)
            drawn = _fly_once(link, "as drawn", list(mission.items), mission.home, drawn_plan, origin, bound, False,
                              say)
    return FlyResult(mission_path=str(mission_path), home=home or origin, vehicle=description, planning=summary,
                     optimized=flown, as_drawn=drawn, wall_time_s=time.monotonic() - started, notes=tuple(notes))


# ------------------------------------------------------------------------------------------- terminal


def _f(value: float, fmt: str) -> str:
    return format(value, fmt) if value is not None and math.isfinite(value) else "-"


def format_report(result: FlyResult) -> str:
    """The terminal table: per original waypoint miss and arrival times, then totals, optimized beside as drawn."""
    opt = result.optimized.report
    drawn = result.as_drawn.report if result.as_drawn is not None else None
    p = result.planning
    lines = [
        f"mission  {result.mission_path}",
        f"home     {result.home.lat_deg:.6f}, {result.home.lon_deg:.6f}, {result.home.alt_m:g} m",
        f"vehicle  {result.vehicle}",
        f"plan     {p.runs} run(s), {p.planned_time_s:.2f} s, energy {p.planned_energy:.1f} m^2/s^3, planned in "
        f"{p.solve_time_s * 1e3:.1f} ms; timed mission {p.timed_items} items ({p.inserted_waypoints} inserted, "
        f"tolerance {p.tolerance_m:g} m, turn anticipation {p.anticipation_radius_m:g} m)",
        "",
    ]
    cols = "   miss m  planned s  flown s  error s"
    head = f"{'':>4} {'item':>4} |{'optimized':^38}|"
    sub = f"{'wp':>4} {'seq':>4} |{cols} |"
    if drawn is not None:
        head += f"{'as drawn':^38}|"
        sub += f"{cols} |"
    lines += [head, sub, "-" * len(sub)]

    def cells(w) -> str:
        return (f" {_f(w.miss_m, '8.2f')} {_f(w.planned_arrival_s, '10.2f')} {_f(w.flown_arrival_s, '8.2f')} "
                f"{_f(w.arrival_error_s, '+8.2f')} |")

    for k, w in enumerate(opt.waypoints):
        line = f"{k + 1:>4} {w.seq:>4} |{cells(w)}"
        if drawn is not None and k < len(drawn.waypoints):
            line += cells(drawn.waypoints[k])
        lines.append(line)
    lines.append("-" * len(sub))

    def total_rows(label: str, get) -> None:
        line = f"{label:<10}|{get(opt):>38} |"
        if drawn is not None:
            line += f"{get(drawn):>38} |"
        lines.append(line)

    total_rows("total s", lambda r: f"planned {_f(r.planned_total_time_s, '.2f')}  flown {_f(r.flown_total_time_s, '.2f')}")
    total_rows("max miss", lambda r: f"{_f(r.max_miss_m, '.2f')} m, arrival {_f(r.max_arrival_error_s, '.2f')} s")
    total_rows("xtrack m", lambda r: f"RMS {_f(r.cross_track_rms_m, '.2f')}  max {_f(r.cross_track_max_m, '.2f')}")
    total_rows("energy", lambda r: f"planned {_f(r.planned_energy, '.0f')}  flown {_f(r.flown_energy, '.0f')}")
    total_rows("complete", lambda r: f"{'yes' if r.mission_complete else 'NO: ' + r.end_reason}, "
                                     f"{r.samples} samples, {r.wall_time_s:.2f} s wall")
    lines.append(f"energy = 1/2 integral a^2 dt in m^2/s^3 from {opt.energy_source}, over the planned runs")
    if drawn is not None:
        faster = opt.flown_total_time_s < drawn.flown_total_time_s
        lower = opt.flown_energy < drawn.flown_energy
        lines.append(f"optimized vs as drawn: time {opt.flown_total_time_s - drawn.flown_total_time_s:+.2f} s "
                     f"({'faster' if faster else 'slower'}), energy {opt.flown_energy - drawn.flown_energy:+.0f} "
                     f"({'lower' if lower else 'higher'})")
    lines += list(result.notes)
    lines.append(f"wall time {result.wall_time_s:.2f} s")
    return "\n".join(lines)


def _read_key(path) -> bytes | None:
    """A MAVLink 2 signing key file (64 hex digits, 32 raw bytes, or a passphrase hashed with SHA-256)."""
    if path is None:
        return None
    from sitl_bridge.signing import load_signing_key

    return load_signing_key(path)


def run_fly(args) -> int:
    """``gcs-planner fly`` handler; returns the exit code.

    ``args``: mission, connect (None: embedded vehicle), speedup, wind ((m/s, from deg), "SPEED,FROM_DEG" or None),
    report (JSON path), compare_as_drawn, signing_key_file, and when present tolerance (m), speed (m/s),
    timeout (s to wait for the vehicle's heartbeat), rerun (the CLI's RerunTarget).
    """
    from argparse import ArgumentTypeError

    from gcs_planner.cli import parse_wind
    from gcs_planner.file_errors import MissionFileError
    from gcs_planner.link_errors import LinkError

    def progress(message: str) -> None:
        print(f"  {message}", file=sys.stderr, flush=True)

    from gcs_planner import viewer as viewer_module

    viewer = None
    try:
        wind = getattr(args, "wind", None)
        if isinstance(wind, str):  # not parsed yet by the CLI: the same parser
            wind = parse_wind(wind)
        key = _read_key(getattr(args, "signing_key_file", None))
        speedup = float(getattr(args, "speedup", None) or 1.0)
        viewer = viewer_module.open_viewer_for(getattr(args, "rerun", None))
        result = fly_mission(args.mission, connect_url=getattr(args, "connect", None), speedup=speedup, wind=wind,
                             signing_key=key, compare_as_drawn=bool(getattr(args, "compare_as_drawn", False)),
                             tolerance_m=float(getattr(args, "tolerance", None) or 2.0),
                             speed_m_s=getattr(args, "speed", None), time_weight=getattr(args, "time_weight", None),
                             climb_rate_m_s=getattr(args, "climb_rate", None),
                             airspeed_range_m_s=getattr(args, "airspeed_range", None),
                             connect_timeout_s=float(getattr(args, "timeout", None) or 10.0), progress=progress,
                             viewer=viewer)
    except (MissionFileError, LinkError, ValueError, OSError, ArgumentTypeError) as error:
        print(f"gcs-planner fly: error: {error}", file=sys.stderr)
        if viewer is not None:
            viewer.close()
        return EXIT_ERROR
    viewer_module.finish(viewer)
    print(format_report(result))
    report_path = getattr(args, "report", None)
    if report_path:
        try:
            Path(report_path).write_text(json.dumps(result.to_dict(), indent=2) + "\n", encoding="utf-8")
        except OSError as error:
            print(f"gcs-planner fly: error: cannot write report {report_path}: {error}", file=sys.stderr)
            return EXIT_ERROR
        print(f"report written to {report_path}")
    return EXIT_OK if result.complete else EXIT_INCOMPLETE
