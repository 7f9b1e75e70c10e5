"""Closed-loop Monte Carlo campaigns: one mission flown many times in seeded winds and gusts.

A campaign is ``runs`` closed loops of one mission with one set of planning options. Each run is a whole
``fly``: plan, upload over MAVLink, verify, arm, start, record, measure, on a simulated vehicle of its own.
Its inputs (:class:`RunDraw`) come from a generator seeded with ``(seed, run)`` and nothing else:

- a steady wind, speed uniform in [0, ``wind_max_m_s``] m/s, blowing from a uniform compass direction;
- gusts of ``gust_rms_m_s`` RMS per horizontal component, from a vehicle seed drawn with them;

so run i is the same run whichever worker flies it, whenever, and however many workers there are. The wind
the planner is told is one field of the run's inputs (:attr:`RunSpec.planning_wind`): by default the wind the
run's vehicle reports (its WIND / WIND_COV estimate: the truth plus a seeded error), read over MAVLink before
the run is planned, as ``fly --plan-wind vehicle`` does; or a given wind, or still air.

:func:`fly_run` is the task a Dask worker runs (``gcs_planner.flight.campaign_engine``): it never raises for a
run that goes wrong, it returns a :class:`RunResult` whose flight says why (an exception, a vehicle timeout, a
flight that did not reach the end of its schedule, telemetry lost on the link). The mission travels inside the
task as text, so a worker on another machine needs no shared files.
"""
from __future__ import annotations

import math
import os
import socket
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from gcs_planner.flight.errors import FlightError
from gcs_planner.flight.vehicles import VEHICLE_WIND
from gcs_planner.planning.options import PlanningOptions
from mavlink_mission.wind import Wind

TRACK_POINTS = 600
"""At most this many points of each flown track come back from a run (for the summary's map), float32."""
DECIMALS = {"max_miss_m": 4, "max_arrival_error_s": 4, "xtrack_rms_m": 4, "energy_flown": 2, "flight_time_s": 3}
"""Each measure of a flight is rounded to these decimals (0.1 mm, 0.1 ms, 0.01 m^2/s^3): far finer than telemetry
resolves (positions in 1e-7 deg, about 1 cm; times in ms), and coarse enough that the last bits of times since
the launch, which depend on the simulated time the launch fell at, never show: a run measures the same wherever
and whenever it is flown."""


class CampaignError(FlightError):
    """A campaign that cannot be run as asked (its inputs, its engine): one line, nothing flown."""


# ------------------------------------------------------------------------------------------- inputs


@dataclass(frozen=True)
class MissionText:
    """A mission file's content and name (the name gives the format when the content does not, and the
    messages). Parsed where the run is flown."""

    text: str
    name: str

    @classmethod
    def read(cls, path: str | Path) -> "MissionText":
        """The file at ``path``; CampaignError if it cannot be read as UTF-8 text."""
        path = Path(path)
        try:
            return cls(path.read_bytes().decode("utf-8-sig"), path.name)
        except OSError as exc:
            raise CampaignError(f"{path}: {exc.strerror or exc}") from None
        except UnicodeDecodeError as exc:
            raise CampaignError(f"{path.name}: not UTF-8 text (byte {exc.start})") from None

    def parse(self):
        """The Mission (``gcs_planner.missions``); MissionFileError if it is not a mission file."""
        from gcs_planner.missions.files import parse_mission_text

        mission = parse_mission_text(self.text, self.name, Path(self.name).suffix)
        mission.source = self.name
        return mission


@dataclass(frozen=True)
class RunDraw:
    """What run ``run`` of a campaign flies in, drawn from ``(campaign seed, run)``.

    Attributes:
        run: the run's index, 0..N-1.
        seed: the simulated vehicle's seed (its gusts).
        wind: the steady wind (speed m/s, compass direction it blows from, deg), rounded to 1 mm/s and 0.01 deg
            so that the row in runs.csv is exactly what was flown.
        gust_rms_m_s: RMS of each horizontal gust component (m/s).
    """

    run: int
    seed: int
    wind: Wind
    gust_rms_m_s: float


def draw_run(campaign_seed: int, run: int, wind_max_m_s: float, gust_rms_m_s: float) -> RunDraw:
    """Run ``run``'s draw: a function of its arguments only (numpy's PCG64 seeded with ``(campaign_seed, run)``).

    Raises CampaignError for a negative seed or run, or a wind or gust that is not a finite non-negative number.
    """
    if campaign_seed < 0 or run < 0:
        raise CampaignError(f"the seed and the run index must be non-negative, got {campaign_seed} and {run}")
    for name, value in (("wind max", wind_max_m_s), ("gust RMS", gust_rms_m_s)):
        if not (math.isfinite(value) and value >= 0.0):
            raise CampaignError(f"{name} must be a non-negative number of m/s, got {value!r}")
    rng = np.random.default_rng([campaign_seed, run])
    speed = round(float(rng.uniform(0.0, wind_max_m_s)), 3) if wind_max_m_s > 0.0 else 0.0
    from_deg = round(float(rng.uniform(0.0, 360.0)), 2) % 360.0
    vehicle_seed = int(rng.integers(0, 2**31 - 1))
    return RunDraw(run=run, seed=vehicle_seed, wind=Wind(speed, from_deg), gust_rms_m_s=float(gust_rms_m_s))


@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs (pickled to a worker).

    Attributes:
        mission: the mission file's text.
        options: the planning options (the autopilot among them: the simulated vehicle is that autopilot).
        draw: the run's wind, gusts and vehicle seed.
        planning_wind: the wind the planner is told: a Wind, or ``VEHICLE_WIND`` (the one the vehicle reports).
        compare_as_drawn: fly the mission as drawn too, in the same draws, on a vehicle of its own.
        speedup: the vehicle's speedup (0: as fast as it can, paced only by the ground station).
        launch_heading_rad: the launch course (rad, CCW from east); None: the plan's.
        timeout_s: wall-clock bound of each flight; None: from the schedule and the speedup.
    """

    mission: MissionText
    options: PlanningOptions
    draw: RunDraw
    planning_wind: Wind | str = VEHICLE_WIND
    compare_as_drawn: bool = False
    speedup: float = 0.0
    launch_heading_rad: float | None = None
    timeout_s: float | None = None


def planning_options_for(options: PlanningOptions, planning_wind: Wind) -> PlanningOptions:
    """The options a run is planned with: ``options`` told the steady ``planning_wind``."""
    return replace(options, wind_m_s=planning_wind.east_north_m_s)


# ------------------------------------------------------------------------------------------- results


@dataclass(frozen=True)
class FlightOutcome:
    """One flight of a run, measured (SI units; NaN where nothing was measured).

    Attributes:
        completed: the flight reached the end of its schedule, with no telemetry lost.
        max_miss_m: the largest miss distance of a checked waypoint (m).
        max_arrival_error_s: the largest |flown - planned| arrival time of a checked waypoint (s).
        xtrack_rms_m: cross-track RMS over the run windows (m).
        energy_flown: 1/2 integral a^2 dt of the flown lateral acceleration (m^2/s^3).
        flight_time_s: flown arrival at the last checked waypoint, from the launch (s).
        failure: why it is not completed, in one line ("" when completed).
        track_enu_m: (K, 2) the flown track from the launch, east/north metres of home, at most TRACK_POINTS.
    """

    completed: bool
    max_miss_m: float = math.nan
    max_arrival_error_s: float = math.nan
    xtrack_rms_m: float = math.nan
    energy_flown: float = math.nan
    flight_time_s: float = math.nan
    failure: str = ""
    track_enu_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.float32), compare=False)

    @classmethod
    def failed(cls, reason: str) -> "FlightOutcome":
        """A flight that could not be measured, and why."""
        return cls(completed=False, failure=reason)

    def same_measures(self, other: "FlightOutcome") -> bool:
        """Whether ``other`` completed or not as this one did, with the same measures (NaN equal to NaN)."""
        def same(a: float, b: float) -> bool:
            return a == b or (math.isnan(a) and math.isnan(b))

        return self.completed == other.completed and all(same(getattr(self, k), getattr(other, k)) for k in DECIMALS)

    @classmethod
    def of(cls, flown) -> "FlightOutcome":
        """The outcome of a ``gcs_planner.flight.FlightRun`` (its report and log)."""
        report, log = flown.report, flown.log
        failure = ""
        if not report.mission_complete:
            failure = f"incomplete: {report.end_reason}"
        elif log.lost_messages:
            failure = f"telemetry lost on the link ({log.lost_messages} messages): the measures are not trusted"
        measures = {"max_miss_m": report.max_miss_m, "max_arrival_error_s": report.max_arrival_error_s,
                    "xtrack_rms_m": report.cross_track_rms_m, "energy_flown": report.flown_energy,
                    "flight_time_s": report.flown_total_time_s}
        return cls(completed=not failure, failure=failure,
                   track_enu_m=decimated_track(log.position_time_s, log.position_enu_m, log.launch_time_s),
                   **{name: _rounded(value, DECIMALS[name]) for name, value in measures.items()})


def _rounded(value: float, decimals: int) -> float:
    """``value`` rounded to ``decimals`` (NaN stays NaN)."""
    value = float(value)
    return round(value, decimals) if math.isfinite(value) else math.nan


def decimated_track(times_s: np.ndarray, enu_m: np.ndarray, launch_s: float, points: int = TRACK_POINTS
                    ) -> np.ndarray:
    """The track (east, north) from ``launch_s`` on, every k-th sample so that at most ``points`` remain (the
    last kept), float32; (0, 2) if there is none."""
    after = enu_m[times_s >= launch_s, :2] if math.isfinite(launch_s) else enu_m[:, :2]
    if len(after) == 0:
        return np.zeros((0, 2), dtype=np.float32)
    step = max(1, math.ceil(len(after) / points))
    kept = after[::step]
    if len(after) > 1 and (len(after) - 1) % step:
        kept = np.vstack([kept[: points - 1], after[-1:]])
    return kept.astype(np.float32)


@dataclass(frozen=True)
class RunResult:
    """One run: its draw and what each of its flights gave.

    ``where`` (host and process id) and ``wall_time_s`` describe the execution, not the run: they are not in
    runs.csv, whose rows depend on the draw alone.
    """

    draw: RunDraw
    optimized: FlightOutcome
    as_drawn: FlightOutcome | None = None
    wall_time_s: float = math.nan
    where: str = ""

    @classmethod
    def failed(cls, spec: RunSpec, reason: str, wall_time_s: float = math.nan, where: str = "") -> "RunResult":
        """A run none of whose flights could be measured."""
        return cls(draw=spec.draw, optimized=FlightOutcome.failed(reason),
                   as_drawn=FlightOutcome.failed(reason) if spec.compare_as_drawn else None,
                   wall_time_s=wall_time_s, where=where)


@dataclass(frozen=True)
class CampaignRun:
    """What the engine did. Times are wall seconds.

    Attributes:
        results: one per run, in run order.
        engine: the cluster in words.
        cores: worker threads (one per worker process) when the runs were submitted.
        startup_s: starting (or reaching) the cluster and loading the solver on its workers.
        flying_s: from the first run submitted to the last result.
        workers_lost: workers that left the cluster while the runs were flying.
    """

    results: tuple[RunResult, ...]
    engine: str
    cores: int
    startup_s: float
    flying_s: float
    workers_lost: int = 0

    @property
    def runs_per_minute(self) -> float:
        return len(self.results) / self.flying_s * 60.0 if self.flying_s > 0 else math.nan

    @property
    def runs_per_minute_per_core(self) -> float:
        return self.runs_per_minute / self.cores if self.cores else math.nan


def one_line(exc: BaseException) -> str:
    """An exception as one line: a WayfinderError's message as it is, anything else prefixed with its type."""
    from gcs_planner.errors import WayfinderError

    text = " ".join(str(exc).split())
    if isinstance(exc, WayfinderError):
        return text or type(exc).__name__
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


# ------------------------------------------------------------------------------------------- the task


def run_vehicle(spec: RunSpec):
    """The embedded simulated vehicle of ``spec``: its draw's wind, gusts and seed at its speedup."""
    from gcs_planner.flight.vehicles import EmbeddedVehicle

    draw = spec.draw
    return EmbeddedVehicle(speedup=spec.speedup, wind=draw.wind, seed=draw.seed, gust_rms_m_s=draw.gust_rms_m_s,
                           launch_heading_rad=spec.launch_heading_rad)


def fly_spec(spec: RunSpec, viewer=None):
    """Plan and fly ``spec`` (a ``gcs_planner.flight.FlyResult``); raises what ``fly`` raises.

    ``viewer``: a ``gcs_planner.viewer`` viewer logging the plan and the optimized flight (the worst run's
    recording)."""
    from gcs_planner.flight.closed_loop import fly_plan, launch_point, plan_flight

    mission, vehicle = spec.mission.parse(), run_vehicle(spec)
    wind = spec.planning_wind
    if wind == VEHICLE_WIND:
        wind = vehicle.reported_wind(launch_point(mission), spec.options.autopilot or "ardupilot",
                                     vehicle.connect_timeout_s)
        if wind is None:
            raise CampaignError(f"the vehicle reported no wind (WIND or WIND_COV) within "
                                f"{vehicle.connect_timeout_s:g} s")
    options = planning_options_for(spec.options, wind)
    flight = plan_flight(mission, options, vehicle, compare_as_drawn=spec.compare_as_drawn)
    return fly_plan(flight, timeout_s=spec.timeout_s, viewer=viewer)


def fly_run(spec: RunSpec) -> RunResult:
    """The campaign's task: fly ``spec`` and measure it. Never raises for the run itself: an exception is the
    run's failure, with its reason."""
    started = time.monotonic()
    where = f"{socket.gethostname()}:{os.getpid()}"
    try:
        result = fly_spec(spec)
    except Exception as exc:  # noqa: BLE001 - any failure of one run is that run's result, never the campaign's
        return RunResult.failed(spec, one_line(exc), time.monotonic() - started, where)
    as_drawn = FlightOutcome.of(result.as_drawn) if result.as_drawn is not None else None
    return RunResult(draw=spec.draw, optimized=FlightOutcome.of(result.optimized), as_drawn=as_drawn,
                     wall_time_s=time.monotonic() - started, where=where)


@dataclass(frozen=True)
class Campaign:
    """A campaign's inputs: ``runs`` flights of ``mission`` planned with ``options``.

    Attributes:
        mission: the mission file's text.
        options: planning options (``autopilot`` among them: the simulated vehicle is that autopilot).
        runs: how many runs.
        seed: the campaign seed; run i's draws depend on (seed, i) only.
        wind_max_m_s: steady winds are drawn uniform in [0, wind_max_m_s] m/s, from a uniform direction.
        gust_rms_m_s: RMS of each horizontal gust component (m/s), every run.
        planning_wind: the wind the planner is told: a Wind, or ``VEHICLE_WIND`` (each run's vehicle's estimate).
        compare_as_drawn: every run also flies the mission as drawn, in the same draws.
        speedup: the vehicles' speedup (0: as fast as they can, paced only by their ground stations).
        launch_heading_rad: the launch course (rad, CCW from east); None: the plan's.
        timeout_s: wall-clock bound of each flight; None: from the schedule and the speedup.
    """

    mission: MissionText
    options: PlanningOptions
    runs: int
    seed: int = 0
    wind_max_m_s: float = 0.0
    gust_rms_m_s: float = 0.0
    planning_wind: Wind | str = VEHICLE_WIND
    compare_as_drawn: bool = False
    speedup: float = 0.0
    launch_heading_rad: float | None = None
    timeout_s: float | None = None

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise CampaignError(f"--runs must be at least 1, got {self.runs}")
        if self.seed < 0:
            raise CampaignError(f"--seed must be a non-negative integer, got {self.seed}")
        draw_run(self.seed, 0, self.wind_max_m_s, self.gust_rms_m_s)  # CampaignError for a bad wind or gust

    def spec(self, run: int) -> RunSpec:
        """Run ``run``'s RunSpec."""
        return RunSpec(mission=self.mission, options=self.options,
                       draw=draw_run(self.seed, run, self.wind_max_m_s, self.gust_rms_m_s),
                       planning_wind=self.planning_wind, compare_as_drawn=self.compare_as_drawn,
                       speedup=self.speedup, launch_heading_rad=self.launch_heading_rad, timeout_s=self.timeout_s)

    def specs(self) -> list[RunSpec]:
        """Every run's RunSpec, in run order."""
        return [self.spec(i) for i in range(self.runs)]
