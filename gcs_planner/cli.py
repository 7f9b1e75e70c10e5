"""``gcs-planner``: plan timed missions, upload them (verified), fly them, look at them.

    gcs-planner plan MISSION -o OUT [planning options]
    gcs-planner upload-optimized-mission [MISSION] --connect URL [--from-vehicle] [--save-timed OUT] [--dry-run]
                                         [--clear] [--signing-key-file PATH] [--timeout S] [planning options]
    gcs-planner fly MISSION [--connect URL] [--speedup N] [--wind SPEED,FROM_DEG] [--gust-rms M_S] [--seed S]
                            [--report PATH] [--compare-as-drawn] [--signing-key-file PATH] [planning options]
    gcs-planner campaign MISSION --runs N [--wind-max M_S] [--gust-rms M_S] [--seed S]
                                 [--workers K | --scheduler ADDRESS] [--out DIR] [--compare-as-drawn]
                                 [planning options]
    gcs-planner view RUN.rrd

Planning options (``--tolerance``, ``--speed``, ``--time-weight``, ``--climb-rate``, ``--airspeed-range``) become
one :class:`gcs_planner.planning.PlanningOptions`; ``--rerun spawn|serve|save PATH|off`` a :class:`RerunTarget`
handed to ``gcs_planner.viewer``. The planner, the simulated vehicle and rerun are imported only by the
commands that use them (they are large imports).

Errors: every user's mistake and every vehicle's refusal is a ``gcs_planner.errors.WayfinderError``, printed as
one line on stderr; anything else is a bug and keeps its traceback. Exit codes: 0 success, 1 a user's or
vehicle's error (nothing was changed on the vehicle), 2 bad command line, 3 a flight (for ``campaign``: any run)
that did not complete, 4 a flight off plan, 5-8 an upload that failed after its MISSION_COUNT, by what the vehicle
was then found to hold (5 its previous mission, 6 the new one but unverified, 7 neither, 8 unknown: link lost;
``gcs_planner.link.errors.VehicleHolds``), 9 a flight that ended in a crash, 130 interrupted.
"""
from __future__ import annotations

import argparse
import gc
import importlib
import json
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Optional, Sequence, TextIO

from gcs_planner.errors import WayfinderError
from gcs_planner.planning.options import (
    DEFAULT_AIRSPEED_RANGE_M_S,
    DEFAULT_CLIMB_RATE_M_S,
    DEFAULT_FENCE_MARGIN_M,
    DEFAULT_TIME_WEIGHT,
    DEFAULT_TOLERANCE_M,
    PlanningOptions,
)
from gcs_planner.flight.vehicles import VEHICLE_WIND
from gcs_planner.flight.verdict import DEFAULT_ARRIVAL_THRESHOLD_S, DEFAULT_MISS_THRESHOLD_M
from mavlink_mission.autopilots import AUTOPILOT_NAMES as AUTOPILOT_CHOICES
from mavlink_mission.geodesy import heading_deg_to_psi, psi_to_heading_deg
from mavlink_mission.wind import CALM, Wind, WindError
from mavlink_mission.wind import parse_wind as _parse_wind_text

if TYPE_CHECKING:
    from gcs_planner.missions import Mission
    from gcs_planner.planning import MissionPlan, TimedMission

PROG = "gcs-planner"
RERUN_MODES = ("spawn", "serve", "save", "off")
DEFAULT_TIMEOUT_S = 10.0
EXIT_OK = 0
EXIT_ERROR = 1
EXIT_USAGE = 2
EXIT_INCOMPLETE = 3
EXIT_OFF_PLAN = 4
EXIT_CRASHED = 9
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE: what a Unix tool whose reader went away exits with


class CliError(WayfinderError):
    """A command line that asks for something impossible: printed as one line, exit code 1."""


@dataclass(frozen=True)
class RerunTarget:
    """Where rerun logging goes: ``mode`` one of spawn, serve, save, off; ``path`` the .rrd file for save."""

    mode: str
    path: str | None = None

    @property
    def enabled(self) -> bool:
        """True unless the mode is off."""
        return self.mode != "off"


# --------------------------------------------------------------------------------------------- argument types


def parse_rerun(text: str) -> RerunTarget:
    """``spawn``, ``serve``, ``off`` or ``save=PATH`` (what ``--rerun save PATH`` is rewritten to) -> RerunTarget."""
    mode, _, path = text.partition("=")
    if mode not in RERUN_MODES:
        raise argparse.ArgumentTypeError(f"must be one of spawn, serve, save PATH, off; got {text!r}")
    if mode == "save" and not path:
        raise argparse.ArgumentTypeError("save needs a PATH: --rerun save RUN.rrd")
    if mode != "save" and path:
        raise argparse.ArgumentTypeError(f"{mode} takes no PATH")
    return RerunTarget(mode, path or None)


def join_rerun_save(argv: Sequence[str]) -> list[str]:
    """Rewrite ``--rerun save PATH`` (two values) into ``--rerun save=PATH`` (one) so that argparse can parse it."""
    out: list[str] = []
    i = 0
    args = list(argv)
    while i < len(args):
        token = args[i]
        if (token == "--rerun" and i + 2 < len(args) and args[i + 1] == "save"
                and not args[i + 2].startswith("-")):
            out += ["--rerun", f"save={args[i + 2]}"]
            i += 3
            continue
        if token == "--rerun=save" and i + 1 < len(args) and not args[i + 1].startswith("-"):
            out += ["--rerun", f"save={args[i + 1]}"]
            i += 2
            continue
        out.append(token)
        i += 1
    return out


def parse_wind(text: str) -> Wind:
    """``SPEED,FROM_DEG`` (m/s, compass degrees the wind blows from) -> Wind, for argparse."""
    try:
        return _parse_wind_text(text)
    except WindError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parse_wind_choice(text: str):
    """``SPEED,FROM_DEG``, ``none`` (still air) or ``vehicle`` (the wind the vehicle reports)."""
    if text.strip().lower() == VEHICLE_WIND:
        return VEHICLE_WIND
    if text.strip().lower() == "none":
        return CALM
    return parse_wind(text)


def parse_heading(text: str) -> float:
    """``--launch-heading DEG``: a compass heading, degrees true, in [0, 360)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--launch-heading must be a number of degrees, got {text!r}") from None
    if not (math.isfinite(value) and 0.0 <= value < 360.0):
        raise argparse.ArgumentTypeError(f"--launch-heading must be in [0, 360) degrees true, got {text}")
    return value


def parse_airspeed_range(text: str) -> tuple[float, float]:
    """``MIN,MAX`` airspeeds (m/s) the vehicle holds -> (min, max)."""
    try:
        low, high = (float(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected MIN,MAX in m/s such as 15,45; got {text!r}") from None
    if not (math.isfinite(low) and math.isfinite(high) and 0.0 < low <= high):
        raise argparse.ArgumentTypeError(f"airspeed range must be 0 < MIN <= MAX; got {text!r}")
    return low, high


def _count(what: str, minimum: int) -> Callable[[str], int]:
    """An argparse type: an integer of at least ``minimum``, else one line naming ``what``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{what} must be at least {minimum}, got {value}")
        return value
    return parse


def _positive(kind: type, what: str, *, allow_zero: bool = False) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be a number, got {text!r}") from None
        if not (math.isfinite(value) and (value >= 0 if allow_zero else value > 0)):
            raise argparse.ArgumentTypeError(f"{what} must be {'non-negative' if allow_zero else 'positive'}, "
                                             f"got {text!r}")
        return value
    return parse


# --------------------------------------------------------------------------------------------- parser


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (usage stays available with --help)."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def _planning_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--tolerance", type=_positive(float, "--tolerance"), default=DEFAULT_TOLERANCE_M,
                        metavar="M", help=f"largest distance of the optimized path from the timed mission's "
                                          f"polyline, metres (default {DEFAULT_TOLERANCE_M:g})")
    parser.add_argument("--speed", type=_positive(float, "--speed"), default=None, metavar="M_S",
                        help="cruise airspeed before any DO_CHANGE_SPEED in the mission (default: the mission's "
                             "cruise speed, else 30 m/s)")
    parser.add_argument("--time-weight", type=_positive(float, "--time-weight", allow_zero=True),
                        default=DEFAULT_TIME_WEIGHT, metavar="W",
                        help="price of one second of flight against lateral-acceleration energy, (m/s^2)^2: a "
                             "second of flight costs as much as a second of turning at sqrt(2 W) m/s^2; 0 is the "
                             f"paper's energy-only cost (default {DEFAULT_TIME_WEIGHT:g})")
    parser.add_argument("--climb-rate", type=_positive(float, "--climb-rate"), default=DEFAULT_CLIMB_RATE_M_S,
                        metavar="M_S", help="the vehicle's takeoff climb rate, which sets the length and duration "
                                            f"of a takeoff's climb-out (default {DEFAULT_CLIMB_RATE_M_S:g} m/s)")
    parser.add_argument("--airspeed-range", type=parse_airspeed_range, default=DEFAULT_AIRSPEED_RANGE_M_S,
                        metavar="MIN,MAX", help="airspeeds the vehicle holds, m/s; mission speeds outside are "
                                                "planned at the nearest one, and the plan says so (default "
                                                f"{DEFAULT_AIRSPEED_RANGE_M_S[0]:g},{DEFAULT_AIRSPEED_RANGE_M_S[1]:g})")
    parser.add_argument("--launch-heading", type=parse_heading, default=None, metavar="DEG",
                        help="the vehicle's course at the start, degrees true (compass); default: toward the first "
                             "waypoint. fly's embedded vehicle launches on it")
    parser.add_argument("--autopilot", choices=AUTOPILOT_CHOICES, default=None,
                        help="the firmware the timed mission is for: how it stores, numbers and flies the items "
                             "(default: the connected vehicle's; else a .plan's firmwareType; else ardupilot). "
                             "fly's embedded vehicle simulates it")
    parser.add_argument("--fence", metavar="FILE", default=None,
                        help="plan inside the geoFence of this .plan (polygons and circles, inclusion and exclusion) "
                             "instead of the mission's own: for QGC WPL missions, which cannot hold one")
    parser.add_argument("--fence-margin", type=_positive(float, "--fence-margin", allow_zero=True),
                        default=DEFAULT_FENCE_MARGIN_M, metavar="M",
                        help="clearance the plan keeps from every fence boundary, metres (default "
                             f"{DEFAULT_FENCE_MARGIN_M:g})")
    parser.add_argument("--max-items", type=_count("--max-items", 2), default=None, metavar="N",
                        help="items the timed mission may use, the vehicle's home row included (default: the "
                             "autopilot's capacity, ArduPlane 724, PX4 2000); beyond, the tolerance is loosened "
                             "and the plan says by how much")
    parser.add_argument("--rerun", type=parse_rerun, default=RerunTarget("off"), metavar="spawn|serve|save PATH|off",
                        help="show the plan in rerun: spawn a viewer, serve a web viewer, save to PATH, or off "
                             "(default)")


def _signing_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--signing-key-file", metavar="PATH", default=None,
                        help="sign everything sent with this MAVLink 2 key (64 hex digits, 32 raw bytes, or a "
                             "passphrase hashed with SHA-256, as sitl-bridge and MAVProxy)")


def build_parser() -> argparse.ArgumentParser:
    """The gcs-planner argument parser."""
    parser = _Parser(prog=PROG, description="Ground station of wayfinder: optimal timed missions for fixed-wing "
                                             "UAVs, planned, uploaded and verified over MAVLink.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    plan = sub.add_parser("plan", help="plan a mission file into a timed mission file and its schedule",
                          description="Plan MISSION (.plan or QGC WPL 110) into a timed mission OUT (format from "
                                      "its extension: .plan, .waypoints, .txt) and OUT.schedule.csv.")
    plan.add_argument("mission", metavar="MISSION", help="mission file (.plan, .waypoints, .txt)")
    plan.add_argument("-o", "--output", metavar="OUT", required=True, help="timed mission file to write")
    plan.add_argument("--force", action="store_true",
                      help="write OUT even when it is the MISSION file itself (the mission as drawn is then replaced)")
    plan.add_argument("--wind", type=parse_wind, default=CALM, metavar="SPEED,FROM_DEG",
                      help="plan for a steady wind: m/s and the compass direction it blows from (default still air)")
    _planning_options(plan)

    upload = sub.add_parser("upload-optimized-mission", help="plan a mission and upload it, verified by read-back",
                            description="Plan MISSION and upload the timed mission to the vehicle at --connect; "
                                        "success only when the read-back matches item by item.")
    upload.add_argument("mission", metavar="MISSION", nargs="?", default=None,
                        help="mission file; may be left out with --from-vehicle (then the vehicle's mission is "
                             "downloaded and optimized)")
    upload.add_argument("--connect", metavar="URL", default=None,
                        help="MAVLink connection (udpin:, udpout:, tcp:, tcpin:, serial device)")
    upload.add_argument("--from-vehicle", action="store_true",
                        help="plan from the vehicle's live position and course (GLOBAL_POSITION_INT); without "
                             "MISSION, download and optimize the vehicle's own mission")
    upload.add_argument("--save-timed", metavar="OUT", default=None,
                        help="also write the timed mission (and OUT.schedule.csv)")
    upload.add_argument("--dry-run", action="store_true", help="plan (and save) but do not upload")
    upload.add_argument("--wind", type=parse_wind_choice, default=CALM, metavar="SPEED,FROM_DEG|vehicle",
                        help="plan for a steady wind (m/s, compass direction it blows from), or for the wind the "
                             "vehicle reports (WIND / WIND_COV) with 'vehicle' (default still air)")
    upload.add_argument("--clear", action="store_true",
                        help="erase the vehicle's mission (MISSION_CLEAR_ALL) and upload nothing; the only way "
                             "this command empties a vehicle")
    upload.add_argument("--no-fence", action="store_true",
                        help="upload the mission only: leave the vehicle's fence and rally points as they are (by "
                             "default the mission's fence and rally points are uploaded after it, each verified)")
    upload.add_argument("--timeout", type=_positive(float, "--timeout"), default=DEFAULT_TIMEOUT_S, metavar="S",
                        help=f"seconds to wait for the vehicle's heartbeat and position (default "
                             f"{DEFAULT_TIMEOUT_S:g})")
    upload.add_argument("--upload-timeout", type=_positive(float, "--upload-timeout"), default=None, metavar="S",
                        help="deadline of the whole upload: reading the vehicle's mission, sending, verifying "
                             "(default 60 s + 1 s an item)")
    _signing_option(upload)
    _planning_options(upload)

    fly = sub.add_parser("fly", help="plan, upload, fly and report a mission (simulated vehicle by default)",
                         description="Plan MISSION, upload and verify it, arm, start, record the flight and "
                                     "report plan against flown track.")
    fly.add_argument("mission", metavar="MISSION", help="mission file")
    fly.add_argument("--connect", metavar="URL", default=None,
                     help="fly a vehicle already running at URL (default: start the embedded simulated vehicle)")
    fly.add_argument("--speedup", type=_positive(float, "--speedup"), default=None, metavar="N",
                     help="embedded vehicle: run N times faster than real time (default 1)")
    fly.add_argument("--wind", type=parse_wind, default=None, metavar="SPEED,FROM_DEG",
                     help="embedded vehicle: steady wind, m/s and the compass direction it blows from; planned for "
                          "too, unless --plan-wind says otherwise")
    fly.add_argument("--plan-wind", type=parse_wind_choice, default=None, metavar="SPEED,FROM_DEG|none|vehicle",
                     help="the wind to plan for: a steady wind, none (still air: what a still-air plan does in "
                          "--wind), or vehicle (the wind the vehicle reports). Default: --wind on the embedded "
                          "vehicle, still air on a connected one")
    fly.add_argument("--gust-rms", type=_positive(float, "--gust-rms", allow_zero=True), default=None, metavar="M_S",
                     help="embedded vehicle: RMS of each horizontal gust component, m/s (default 0: no gusts)")
    fly.add_argument("--seed", type=_count("--seed", 0), default=None, metavar="S",
                     help="embedded vehicle: the seed of its gusts (default 0); with a row of a campaign's runs.csv "
                          "(its seed, wind and gusts) it flies that run again, at any --speedup")
    fly.add_argument("--miss-threshold", type=_positive(float, "--miss-threshold"), default=DEFAULT_MISS_THRESHOLD_M,
                     metavar="M", help="the verdict: a waypoint farther than this from the flown track is off plan "
                                       f"(default {DEFAULT_MISS_THRESHOLD_M:g} m)")
    fly.add_argument("--arrival-threshold", type=_positive(float, "--arrival-threshold"),
                     default=DEFAULT_ARRIVAL_THRESHOLD_S, metavar="S",
                     help="the verdict: a waypoint reached more than this off its schedule is off plan "
                          f"(default {DEFAULT_ARRIVAL_THRESHOLD_S:g} s)")
    fly.add_argument("--hold-schedule", action="store_true",
                     help="hold the schedule in flight: airspeed commands (MAV_CMD_DO_CHANGE_SPEED) that bring the "
                          "vehicle to each waypoint at its planned time, within 15 %% of the planned airspeed")
    fly.add_argument("--report", metavar="PATH", default=None, help="write the flight report as JSON")
    fly.add_argument("--compare-as-drawn", action="store_true",
                     help="also fly the mission as drawn and show both side by side")
    fly.add_argument("--timeout", type=_positive(float, "--timeout"), default=DEFAULT_TIMEOUT_S, metavar="S",
                     help=f"seconds to wait for the vehicle (default {DEFAULT_TIMEOUT_S:g})")
    _signing_option(fly)
    _planning_options(fly)

    campaign = sub.add_parser(
        "campaign", help="fly a mission many times in seeded winds and gusts (Monte Carlo, on Dask)",
        description="Fly MISSION --runs times, each run a whole closed loop (plan, upload, verify, fly, measure) on "
                    "a simulated vehicle of its own, in a steady wind drawn uniform in [0, --wind-max] m/s from a "
                    "uniform direction plus gusts; run i's draws depend on (--seed, i) only. Each run is planned for "
                    "the wind its vehicle reports (--plan-wind). Runs run on Dask: a LocalCluster of --workers processes, or the cluster at "
                    "--scheduler. Prints percentiles of miss, arrival error and cross-track; --out DIR also gets "
                    "runs.csv, summary.json and summary.png. --rerun records the worst run, flown again.")
    campaign.add_argument("mission", metavar="MISSION", help="mission file")
    campaign.add_argument("--runs", type=_count("--runs", 1), required=True, metavar="N", help="how many runs")
    campaign.add_argument("--wind-max", type=_positive(float, "--wind-max", allow_zero=True), default=0.0,
                          metavar="M_S", help="steady winds are drawn uniform in [0, M_S] m/s (default 0)")
    campaign.add_argument("--gust-rms", type=_positive(float, "--gust-rms", allow_zero=True), default=0.0,
                          metavar="M_S", help="RMS of each horizontal gust component, m/s (default 0: no gusts)")
    campaign.add_argument("--seed", type=_count("--seed", 0), default=0, metavar="S",
                          help="campaign seed: run i's draws depend on (S, i) only (default 0)")
    campaign.add_argument("--plan-wind", type=parse_wind_choice, default=VEHICLE_WIND,
                          metavar="vehicle|none|SPEED,FROM_DEG",
                          help="the wind each run is planned for: vehicle (default: the estimate its vehicle reports, "
                               "read over MAVLink before planning), none (still air) or a steady wind")
    engine = campaign.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=_count("--workers", 1), default=None, metavar="K",
                        help="worker processes of the local Dask cluster (default: the machine's cores)")
    engine.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="run on the Dask cluster whose scheduler is at ADDRESS (tcp://HOST:8786), started with "
                             "dask scheduler and dask worker")
    campaign.add_argument("--speedup", type=_positive(float, "--speedup", allow_zero=True), default=0.0,
                          metavar="N", help="the simulated vehicles' speedup (default 0: as fast as each ground "
                                            "station reads)")
    campaign.add_argument("--miss-threshold", type=_positive(float, "--miss-threshold"),
                          default=DEFAULT_MISS_THRESHOLD_M, metavar="M",
                          help=f"a run missing a waypoint by more than this is beyond (default "
                               f"{DEFAULT_MISS_THRESHOLD_M:g} m)")
    campaign.add_argument("--arrival-threshold", type=_positive(float, "--arrival-threshold"),
                          default=DEFAULT_ARRIVAL_THRESHOLD_S, metavar="S",
                          help=f"a run reaching a waypoint more than this off its schedule is beyond (default "
                               f"{DEFAULT_ARRIVAL_THRESHOLD_S:g} s)")
    campaign.add_argument("--out", metavar="DIR", default=None,
                          help="write runs.csv, summary.json and summary.png here (made if missing)")
    campaign.add_argument("--compare-as-drawn", action="store_true",
                          help="fly every run's draws with the mission as drawn too, side by side in the summary")
    campaign.add_argument("--timeout", type=_positive(float, "--timeout"), default=DEFAULT_TIMEOUT_S, metavar="S",
                          help=f"seconds to wait for the --scheduler to answer (default {DEFAULT_TIMEOUT_S:g})")
    _planning_options(campaign)

    view = sub.add_parser("view", help="open a saved rerun recording", description="Open RUN.rrd in rerun.")
    view.add_argument("recording", metavar="RUN.rrd", help="a recording saved with --rerun save PATH")
    return parser


# --------------------------------------------------------------------------------------------- helpers


def planning_options(args: argparse.Namespace, wind: Wind = CALM) -> PlanningOptions:
    """The PlanningOptions of a parsed command line, planned for ``wind``."""
    return PlanningOptions(tolerance_m=args.tolerance, speed_m_s=args.speed, time_weight=args.time_weight,
                           climb_rate_m_s=args.climb_rate, airspeed_range_m_s=args.airspeed_range,
                           autopilot=args.autopilot, wind_m_s=wind.east_north_m_s, fence_margin_m=args.fence_margin,
                           max_items=args.max_items)


def _vehicle_wind(link, timeout_s: float, out: TextIO, option: str = "--wind") -> Wind:
    """The wind the connected vehicle reports (WIND or WIND_COV), printed; CliError when it reports none."""
    from gcs_planner.link.vehicle_wind import read_vehicle_wind

    return _planning_for_reported(read_vehicle_wind(link.connection, link.info.system_id, timeout_s), timeout_s,
                                  option, out)


def _planning_for_reported(wind: Wind | None, timeout_s: float, option: str, out: TextIO) -> Wind:
    """``wind``, the one a vehicle reported, said on ``out``; CliError naming ``option`` when it reported none."""
    if wind is None:
        raise CliError(f"the vehicle reported no wind (WIND or WIND_COV) within {timeout_s:g} s; give "
                       f"{option} SPEED,FROM_DEG instead")
    print(f"planning for the vehicle's wind estimate: {wind.describe()}", file=out)
    return wind


def _autopilot_of_vehicle(args: argparse.Namespace, link) -> None:
    """Plan for the connected vehicle's autopilot (from its HEARTBEAT); CliError if --autopilot says another."""
    detected = link.info.model.name
    if detected not in AUTOPILOT_CHOICES:
        return  # an autopilot we have no table for: --autopilot, else the default, is what is planned for
    if args.autopilot is not None and args.autopilot != detected:
        raise CliError(f"--autopilot {args.autopilot}, but the vehicle is {link.info.model.label}; nothing was sent")
    args.autopilot = detected


def _viewer_for(rerun: RerunTarget):
    """The viewer module when ``rerun`` asks for logging (imported only then: rerun is a large import)."""
    if not rerun.enabled:
        return None
    return importlib.import_module("gcs_planner.viewer")


def _read(path: str, fence_path: str | None = None, out: TextIO | None = None) -> Mission:
    """The mission file to plan (a timed mission's inserted items taken out, and said so on ``out``), with the
    fence of ``fence_path`` (``--fence``) in place of its own if given."""
    from gcs_planner.planning.replan import read_for_planning

    mission, note = read_for_planning(path, fence_path)
    if note is not None and out is not None:
        print(f"note: {note}", file=out)
    return mission


def _signing_key(path: str | None) -> bytes | None:
    """The 32-byte key of ``--signing-key-file`` (the key-file format sitl-bridge and MAVProxy read), or None."""
    if path is None:
        return None
    from mavlink_mission.signing import SigningKeyError, load_signing_key

    try:
        return load_signing_key(path)
    except SigningKeyError as exc:
        raise CliError(str(exc)) from None


def _solver_progress(out: TextIO):
    """A tqdm bar of solver iterations on ``out`` (hidden when it is not a terminal) and its callback."""
    from tqdm import tqdm

    bar = tqdm(desc="solving", unit="iter", file=out, disable=None, leave=False)

    def callback(run_index: int, record) -> None:
        bar.update(1)
        bar.set_postfix(run=run_index + 1, miss_m=f"{record.constraint_violation_m:.2g}", refresh=False)

    return bar, (None if bar.disable else callback)


def _freeze_startup_objects() -> None:
    """Move every object alive now (modules, the solver's loaded kernels) out of the cyclic garbage collector.

    A command is a short-lived process; without this the interpreter's last collection walks numba's object graph
    at exit, about 0.3 s of a 3 s main job (bench/main_job.py). Objects made later are collected as usual.
    """
    gc.freeze()


def _warm_up(err: TextIO) -> None:
    from solver import warm_up

    seconds = warm_up()
    if seconds > 2.0 and err.isatty():  # a progress notice, shown like the bars: on a terminal only
        print(f"compiled the solver kernels in {seconds:.0f} s (once after installing; cached from now on)",
              file=err)
    _freeze_startup_objects()


def _plan(mission: Mission, args: argparse.Namespace, err: TextIO, start=None, wind: Wind | None = None
          ) -> MissionPlan:
    """Plan ``mission`` from ``start`` (the vehicle's live state), else home on ``--launch-heading`` (else the
    planner's default: toward the first waypoint, as ``fly``'s embedded vehicle launches)."""
    from gcs_planner.planning import VehicleStart, plan_mission

    if start is not None and args.launch_heading is not None:
        raise CliError("--launch-heading cannot apply: the plan starts from the vehicle's live course")
    if start is None:
        course = None if args.launch_heading is None else float(heading_deg_to_psi(args.launch_heading))
        start = VehicleStart(course_rad=course)
    _warm_up(err)
    bar, callback = _solver_progress(err)
    try:
        wind = wind if wind is not None else (args.wind if isinstance(args.wind, Wind) else CALM)
        return plan_mission(mission, planning_options(args, wind), start=start, callback=callback)
    finally:
        bar.close()


# --------------------------------------------------------------------------------------------- report


def _iterations_text(run, solution) -> str:
    """The solve's iterations, and its work in whole-run iterations when it ran more than the returned attempt
    (fallback starts, or a long run's windows: ``Solution.step_iterations``)."""
    text = f"{solution.iterations} iterations"
    steps = run.problem.num_steps
    if solution.step_iterations > solution.iterations * steps:
        text += f" ({solution.step_iterations / steps:.0f} in all, over every attempt and window)"
    return text


def format_plan_report(plan: MissionPlan) -> str:
    """The per-run tables ``plan`` prints: optimized legs beside the mission as drawn (straight legs); items
    numbered as the mission file numbers them."""
    from gcs_planner.planning import leg_summaries

    number_of = plan.mission.number
    lines: list[str] = []
    if not plan.runs:
        lines.append("no run of NAV_WAYPOINT items to optimize: the mission is kept as it is")
    windy = any(plan.options.wind_m_s)
    wind_head = f" {'gs m/s':>7} {'wind m/s':>8}" if windy else ""
    header = (f"  {'leg':>3} {'to item':>7} {'time s':>8} {'length m':>9}{wind_head} {'wp err m':>9} {'energy':>9}"
              f" {'off leg m':>9}  | {'drawn s':>8} {'drawn m':>9} {'drawn energy':>12}")
    for number, (run, solution) in enumerate(zip(plan.runs, plan.solutions), start=1):
        legs = leg_summaries(run, solution)
        items = run.waypoint_items
        span = (f"item {number_of(items[0])}" if len(items) == 1
                else f"items {number_of(items[0])}-{number_of(items[-1])}")
        lines.append(f"run {number}/{len(plan.runs)}: {span} ({len(items)} waypoints) from {run.start_label}, "
                     f"{run.speed_m_s:g} m/s ({run.speed_source}), {_iterations_text(run, solution)}, "
                     f"{solution.status.split(':')[0]}")
        lines.append(header)
        for k, leg in enumerate(legs, start=1):
            wind_cells = f" {leg.ground_speed_m_s:>7.1f} {leg.wind_along_m_s:>+8.1f}" if windy else ""
            lines.append(f"  {k:>3} {number_of(leg.to_item):>7} {leg.planned_time_s:>8.2f} {leg.path_length_m:>9.1f}"
                         f"{wind_cells} {leg.waypoint_error_m:>9.5f} {leg.energy:>9.1f} {leg.off_leg_m:>9.1f}  | "
                         f"{leg.drawn_time_s:>8.2f} {leg.drawn_length_m:>9.1f} {'n/a':>12}")
        total_t = sum(leg.planned_time_s for leg in legs)
        total_l = sum(leg.path_length_m for leg in legs)
        total_e = sum(leg.energy for leg in legs)
        worst = max(leg.waypoint_error_m for leg in legs)
        drawn_t = sum(leg.drawn_time_s for leg in legs)
        drawn_l = sum(leg.drawn_length_m for leg in legs)
        blank = f" {'':>7} {'':>8}" if windy else ""
        widest = max(leg.off_leg_m for leg in legs)
        lines.append(f"  {'all':>3} {'':>7} {total_t:>8.2f} {total_l:>9.1f}{blank} {worst:>9.5f} {total_e:>9.1f} "
                     f"{widest:>9.1f}  | {drawn_t:>8.2f} {drawn_l:>9.1f} {'n/a':>12}")
    if plan.runs:
        wind = Wind.from_east_north(*plan.options.wind_m_s)
        planned_for = f"planned for {wind.describe()}; times are ground time" if windy else "planned for still air"
        lines.append(f"{planned_for}. gs: the leg's mean ground speed; wind: its tailwind component.")
        lines.append("time s / length m: optimized (left) and straight legs at the same airspeed (right; no "
                     "vehicle flies the corners of those). energy: sum 1/2 a^2 dt of the lateral acceleration, m^2/s^3; "
                     "as drawn it depends on how the autopilot turns at each corner, unknown at plan time (n/a). "
                     "off leg m: how far the optimized path strays from the straight leg (only the waypoints are "
                     "held; a survey line may need more).")
    lines += format_fence_report(plan)
    timed = plan.timed
    end_s = timed.planned_end_s
    end = f", planned time {end_s:.1f} s" if end_s is not None else ""
    lines.append(f"timed mission for {plan.options.autopilot_model.label}: {len(timed.mission.items)} items "
                 f"({len(plan.mission.items)} original, {timed.inserted_waypoints} inserted waypoints, "
                 f"{timed.inserted_speed_items} speed item{'' if timed.inserted_speed_items == 1 else 's'}), "
                 f"path within {timed.tolerance_m:g} m{end}")
    lines += [f"note: {note}" for note in timed.notes]
    return "\n".join(lines)


def _percent(change: float, base: float) -> str:
    return f" ({100.0 * change / base:+.1f} %)" if base else ""


def format_fence_report(plan: MissionPlan) -> list[str]:
    """The fence lines of the plan table: each zone's closest approach (planned path, timed mission, the plan
    made without the fence) and what the fence costs in time and energy; [] without a fence."""
    from gcs_planner.planning import fence_summary

    summary = fence_summary(plan)
    if summary is None:
        return []
    width = max(len(c.zone.describe()) for c in summary.zones)
    lines = [f"fence: {len(summary.zones)} zone{'s' if len(summary.zones) > 1 else ''}, margin {summary.margin_m:g} m; "
             "closest approach to each, m (negative: across it)",
             f"  {'zone':<{width}} {'planned':>8} {'timed':>8} {'unfenced':>9}"]
    for c in summary.zones:
        unfenced = "-" if c.unfenced_m is None else f"{c.unfenced_m:.2f}"
        lines.append(f"  {c.zone.describe():<{width}} {c.planned_m:>8.2f} {c.timed_m:>8.2f} {unfenced:>9}")
    if summary.unfenced_time_s is None:
        lines.append("fence cost: unknown (the runs planned without the fence did not all converge)")
    else:
        dt = summary.time_s - summary.unfenced_time_s
        de = summary.energy - summary.unfenced_energy
        lines.append(f"fence cost: time {dt:+.2f} s{_percent(dt, summary.unfenced_time_s)}, energy {de:+.1f} m^2/s^3"
                     f"{_percent(de, summary.unfenced_energy)} against the plan without it "
                     f"({summary.unfenced_time_s:.2f} s, {summary.unfenced_energy:.1f} m^2/s^3)")
    lines.append("planned: the optimized path; timed: the timed mission's polyline; unfenced: the same runs planned "
                 "without the fence")
    return lines


def _save(timed: TimedMission, output: str, out: TextIO) -> None:
    from gcs_planner.planning import write_timed_mission

    csv_path = write_timed_mission(timed, output)
    print(f"wrote {output} and {csv_path}", file=out)


# --------------------------------------------------------------------------------------------- commands


def cmd_plan(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """``plan``: read, plan, write the timed mission and its schedule, print the tables."""
    if not args.force and _same_file(args.mission, args.output):
        raise CliError(f"-o {args.output} is the mission file itself: the mission as drawn would be replaced by its "
                       "timed mission; write elsewhere, or give --force")
    viewer = _viewer_for(args.rerun)
    mission = _read(args.mission, args.fence, out)
    _require_something_to_fly(mission)
    plan = _plan(mission, args, err)
    _save(plan.timed, args.output, out)
    print(format_plan_report(plan), file=out)
    if viewer is not None:
        viewer.log_plan(plan, args.rerun)
    return EXIT_OK


def _upload_progress(err: TextIO):
    from tqdm import tqdm

    bar = tqdm(desc="uploading", unit="item", file=err, disable=None, leave=False)

    def progress(sent: int, total: int) -> None:
        bar.total = total
        bar.n = sent
        bar.refresh()

    def stage(text: str) -> None:
        bar.set_description_str(text)
        bar.n = 0
        bar.refresh()

    return bar, progress, stage


def _require_something_to_fly(mission: Mission) -> None:
    """CliError unless ``mission`` has a navigation item: an empty upload would erase the vehicle's mission."""
    from gcs_planner.planning.runs import is_navigation

    if not any(is_navigation(item) for item in mission.items):
        name = Path(mission.source).name if mission.source else "the mission"
        what = "no items" if not mission.items else "no navigation item"
        raise CliError(f"{name} has nothing to fly ({what}); nothing was sent. To erase the vehicle's mission, "
                       "use --clear")


def _clear(args: argparse.Namespace, out: TextIO) -> int:
    """``upload-optimized-mission --connect URL --clear``: MISSION_CLEAR_ALL, then a read-back of 0 items."""
    if args.mission is not None or args.from_vehicle or args.dry_run:
        raise CliError("--clear uploads nothing: give it no MISSION, --from-vehicle or --dry-run")
    if args.connect is None:
        raise CliError("--clear needs --connect URL")
    from gcs_planner.link import connect

    with connect(args.connect, signing_key=_signing_key(args.signing_key_file), timeout_s=args.timeout) as link:
        link.clear_mission()
        left = len(link.download().items)
    if left:
        raise CliError(f"the vehicle acknowledged the clear but still holds {left} items")
    print(f"cleared the mission of system {link.info.system_id} at {args.connect} (read back: 0 items)", file=out)
    return EXIT_OK


def cmd_upload(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """``upload-optimized-mission``: plan (from the vehicle if asked), upload, verify, report."""
    if args.clear:
        return _clear(args, out)
    if args.connect is None and not args.dry_run:
        raise CliError("--connect URL is required (or --dry-run to plan only)")
    if args.mission is None and not args.from_vehicle:
        raise CliError("give a MISSION file, or --from-vehicle to optimize the mission the vehicle holds")
    if args.from_vehicle and args.connect is None:
        raise CliError("--from-vehicle needs --connect URL")
    if args.wind == VEHICLE_WIND and args.connect is None:
        raise CliError("--wind vehicle needs --connect URL (the wind is the one the vehicle reports)")
    viewer = _viewer_for(args.rerun)
    mission = _read(args.mission, args.fence, out) if args.mission is not None else None
    if mission is not None:
        _require_something_to_fly(mission)
    key = _signing_key(args.signing_key_file)
    if args.connect is None:  # dry run from a file: no vehicle needed
        plan = _plan(mission, args, err)
        return _finish_upload(plan, args, out, viewer, link=None, err=err)

    from gcs_planner.link import connect

    with connect(args.connect, signing_key=key, timeout_s=args.timeout) as link:
        print(f"connected to system {link.info.system_id} ({link.info.autopilot_name}) at {args.connect}", file=out)
        _autopilot_of_vehicle(args, link)
        start = None
        fence_on_vehicle = False
        if args.from_vehicle:
            mission, start = _from_vehicle(link, mission, args.timeout, out)
            if args.fence is not None:
                from gcs_planner.planning.replan import with_fence_of

                mission = with_fence_of(mission, args.fence)
            elif not mission.fence:
                mission.fence = _vehicle_fence(link, out)
                fence_on_vehicle = bool(mission.fence)
        wind = _vehicle_wind(link, args.timeout, out) if args.wind == VEHICLE_WIND else args.wind
        plan = _plan(mission, args, err, start, wind)
        return _finish_upload(plan, args, out, viewer, link=link, err=err, fence_on_vehicle=fence_on_vehicle)


def _vehicle_fence(link, out: TextIO) -> list:
    """The fence the vehicle holds (a MISSION_REQUEST_LIST of mission_type FENCE), [] if it has none or keeps
    no fence plan (MAV_MISSION_UNSUPPORTED)."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    from gcs_planner.link import MissionRejected

    try:
        fence = list(link.download(mavlink2.MAV_MISSION_TYPE_FENCE).items)
    except MissionRejected:
        return []
    if fence:
        print(f"downloaded the vehicle's fence ({len(fence)} items): the plan keeps to it", file=out)
    return fence


def _from_vehicle(link, mission: Mission | None, timeout_s: float, out: TextIO):
    """The mission to plan (downloaded if not given) and the vehicle's live state as a VehicleStart."""
    from gcs_planner.link.vehicle_state import read_vehicle_state
    from gcs_planner.missions import Mission
    from gcs_planner.planning import VehicleStart

    downloaded = None
    if mission is None:
        downloaded = link.download()
        print(f"downloaded {len(downloaded.items)} items from the vehicle", file=out)
    state = read_vehicle_state(link.connection, link.info.system_id, link.info.component_id, timeout_s)
    if state is None:
        raise CliError(f"no GLOBAL_POSITION_INT from the vehicle within {timeout_s:g} s: its position is unknown")
    if downloaded is not None:
        home = downloaded.home if downloaded.home is not None and (downloaded.home.x, downloaded.home.y) != (0, 0) \
            else state.home
        mission = Mission(items=list(downloaded.items), home=home, first_number=1 if link.info.home_at_seq0 else 0)
    course = "course unknown" if state.course_rad is None else \
        f"course {float(psi_to_heading_deg(state.course_rad)):.1f} deg true"
    print(f"vehicle at {state.lat_deg:.7f}, {state.lon_deg:.7f} ({course})", file=out)
    _require_something_to_fly(mission)
    return mission, VehicleStart(position_deg=(state.lat_deg, state.lon_deg), course_rad=state.course_rad)


def _finish_upload(plan, args: argparse.Namespace, out: TextIO, viewer, *, link, err: TextIO,
                   fence_on_vehicle: bool = False) -> int:
    print(format_plan_report(plan), file=out)
    if args.save_timed is not None:
        _save(plan.timed, args.save_timed, out)
    if viewer is not None:
        viewer.log_plan(plan, args.rerun)
    items = plan.timed.mission.items
    if args.dry_run:
        print(f"dry run: {len(items)} items planned, nothing uploaded", file=out)
        return EXIT_OK
    bar, progress, stage = _upload_progress(err)
    try:
        verified = link.upload_and_verify(items, progress=progress, stage=stage, home=plan.timed.mission.home,
                                          deadline_s=args.upload_timeout)
    finally:
        bar.close()
    print(f"uploaded {verified.upload.items} items ({verified.upload.sent_count} on the wire) and verified them by "
          f"read-back in {verified.duration_s:.2f} s", file=out)
    _upload_fence_and_rally(plan.mission, link, out, skip=args.no_fence, fence_on_vehicle=fence_on_vehicle)
    return EXIT_OK


def _upload_fence_and_rally(mission: Mission, link, out: TextIO, *, skip: bool, fence_on_vehicle: bool) -> None:
    """After the mission, upload its fence, then its rally points (mission_type FENCE, RALLY), each verified by
    read-back: QGroundControl's order (``PlanMasterController::_sendMissionComplete`` starts the geofence,
    ``_sendGeoFenceComplete`` the rally points). ``skip`` (``--no-fence``) leaves the vehicle's as they are; a
    fence that came from the vehicle is not sent back."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    from gcs_planner.link import LinkError

    if skip:
        if mission.fence or mission.rally:
            print("--no-fence: the vehicle's fence and rally points were left as they are", file=out)
        return
    plans = (("fence", [] if fence_on_vehicle else mission.fence, mavlink2.MAV_MISSION_TYPE_FENCE),
             ("rally points", mission.rally, mavlink2.MAV_MISSION_TYPE_RALLY))
    for label, items, mission_type in plans:
        if not items:
            continue
        try:
            verified = link.upload_and_verify(list(items), mission_type=mission_type)
        except LinkError as exc:
            raise CliError(f"the mission is uploaded and verified, but the {label} upload failed: {exc}") from None
        print(f"uploaded the {label} ({len(items)} items) and verified them by read-back in "
              f"{verified.duration_s:.2f} s", file=out)


def _same_file(a: str, b: str) -> bool:
    """Whether paths ``a`` and ``b`` name one file (through links and relative parts)."""
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet): not the same file
        return False


def _writable(path: str, what: str) -> None:
    """CliError unless a file can be written at ``path`` (its directory exists and is writable): checked before
    any work starts, so a flight is not lost to a mistyped report path."""
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise CliError(f"{what} {path}: is a directory")
    if not folder.is_dir():
        raise CliError(f"{what} {path}: no such directory {folder}")
    if not os.access(folder, os.W_OK) or (target.exists() and not os.access(target, os.W_OK)):
        raise CliError(f"{what} {path}: not writable")


def _embedded_vehicle_wind(vehicle, args: argparse.Namespace, out: TextIO) -> Wind:
    """The wind the embedded vehicle will report, read from one started for the purpose (same wind, same seed:
    the same estimate the flight's vehicles report)."""
    from gcs_planner.missions import read_mission
    from gcs_planner.flight.closed_loop import launch_point

    wind = vehicle.reported_wind(launch_point(read_mission(args.mission)), args.autopilot or "ardupilot",
                                 args.timeout)
    return _planning_for_reported(wind, args.timeout, "--plan-wind", out)


def cmd_fly(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """``fly``: plan, print the plan, fly on the embedded simulated vehicle (or ``--connect``), print the table
    and the verdict. Exit 0 on plan, 3 when the flight did not reach the end of its schedule, 4 off plan."""
    def progress(message: str) -> None:  # shown like the progress bars: on a terminal only
        if err.isatty():
            print(f"  {message}", file=err, flush=True)

    if args.report:
        _writable(args.report, "--report")
    if args.connect is not None:
        given = [name for name, value in (("--wind", args.wind), ("--speedup", args.speedup),
                                          ("--gust-rms", args.gust_rms), ("--seed", args.seed)) if value is not None]
        if given:
            raise CliError(f"{' and '.join(given)} apply to the embedded simulated vehicle only; the vehicle at "
                           f"{args.connect} flies in its own wind and time (plan for a wind with --plan-wind)")
        if args.launch_heading is not None:
            raise CliError("--launch-heading is for the embedded vehicle; a connected vehicle is planned from its "
                           "live position and course")
    progress("loading the planner")
    from gcs_planner.flight import (ConnectedVehicle, EmbeddedVehicle, HoldOptions, fly_plan, format_flight_header,
                                    format_report, live_start, plan_flight)
    from gcs_planner.viewer import finish, open_viewer_for

    key = _signing_key(args.signing_key_file)
    launch = None if args.launch_heading is None else float(heading_deg_to_psi(args.launch_heading))

    def plan_and_fly(vehicle, wind: Wind, link=None, start=None):
        flight = plan_flight(args.mission, planning_options(args, wind), vehicle, start=start,
                             compare_as_drawn=args.compare_as_drawn, progress=progress, fence_path=args.fence)
        _freeze_startup_objects()
        print(format_flight_header(flight), file=out, flush=True)
        viewer = open_viewer_for(args.rerun)
        try:
            result = fly_plan(flight, link=link, progress=progress, viewer=viewer,
                              hold=HoldOptions() if args.hold_schedule else None)
        except BaseException:
            viewer.close()
            raise
        finish(viewer)
        return result

    if args.connect is None:
        vehicle = EmbeddedVehicle(speedup=args.speedup or 1.0, wind=args.wind or CALM, launch_heading_rad=launch,
                                  signing_key=key, connect_timeout_s=args.timeout, seed=args.seed or 0,
                                  gust_rms_m_s=args.gust_rms or 0.0)
        wind = args.plan_wind if args.plan_wind is not None else vehicle.wind
        if wind == VEHICLE_WIND:
            wind = _embedded_vehicle_wind(vehicle, args, out)
        result = plan_and_fly(vehicle, wind)
    else:
        from gcs_planner.link import connect

        vehicle = ConnectedVehicle(args.connect, signing_key=key, connect_timeout_s=args.timeout)
        with connect(args.connect, signing_key=key, timeout_s=args.timeout) as link:
            _autopilot_of_vehicle(args, link)
            wind = args.plan_wind if args.plan_wind is not None else CALM
            if wind == VEHICLE_WIND:
                wind = _vehicle_wind(link, args.timeout, out, "--plan-wind")
            result = plan_and_fly(vehicle, wind, link, live_start(link, args.timeout))
    thresholds = {"miss_threshold_m": args.miss_threshold, "arrival_threshold_s": args.arrival_threshold}
    print(format_report(result, header=False, **thresholds), file=out)
    if args.report:
        try:
            Path(args.report).write_text(json.dumps(result.to_dict(**thresholds), indent=2) + "\n",
                                         encoding="utf-8")
        except OSError as exc:
            raise CliError(f"cannot write report {args.report}: {exc.strerror or exc}") from None
        print(f"report written to {args.report}", file=out)
    if result.crashed:
        return EXIT_CRASHED
    verdict = result.verdict(**thresholds)
    if not verdict.complete:
        return EXIT_INCOMPLETE
    return EXIT_OK if verdict.on_plan else EXIT_OFF_PLAN


def _writable_folder(path: str, what: str) -> None:
    """CliError unless ``path`` is a directory that can be written, or can be made: checked before any work."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise CliError(f"{what} {path}: not a directory")
    existing = next((p for p in (folder, *folder.parents) if p.exists()), Path("."))
    if not os.access(existing, os.W_OK):
        raise CliError(f"{what} {path}: not writable")


def _campaign_bar(err: TextIO, total: int):
    """A tqdm bar of runs done (failures in its postfix, ETA) on ``err``, hidden when it is not a terminal."""
    from tqdm import tqdm

    bar = tqdm(total=total, desc="campaign", unit="run", file=err, disable=None, leave=False)
    failed = 0

    def on_result(result, done: int, _total: int) -> None:
        nonlocal failed
        failed += not result.optimized.completed or (result.as_drawn is not None and not result.as_drawn.completed)
        bar.update(1)
        bar.set_postfix(failed=failed, refresh=False)

    return bar, on_result


def cmd_campaign(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """``campaign``: plan once here (every mistake is found before a cluster starts), fly the runs on Dask, print
    the percentile table, write the files, record the worst run if asked. Exit 0 when every run completed, 3
    otherwise."""
    from dataclasses import replace

    if args.out is not None:
        _writable_folder(args.out, "--out")
    from gcs_planner.flight import EmbeddedVehicle, FlightError, plan_flight
    from gcs_planner.planning import PlanningError
    from gcs_planner.flight.campaign import Campaign, FlightOutcome, MissionText, fly_spec
    from gcs_planner.flight.campaign_engine import Engine, run_campaign
    from gcs_planner.flight.campaign_outputs import PlanOutline, write_outputs
    from gcs_planner.flight.campaign_summary import format_summary, summarize

    launch = None if args.launch_heading is None else float(heading_deg_to_psi(args.launch_heading))
    campaign = Campaign(mission=MissionText.read(args.mission), options=planning_options(args), runs=args.runs,
                        seed=args.seed, wind_max_m_s=args.wind_max, gust_rms_m_s=args.gust_rms,
                        planning_wind=args.plan_wind,
                        compare_as_drawn=args.compare_as_drawn, speedup=args.speedup, launch_heading_rad=launch)
    engine = Engine(workers=args.workers, scheduler=args.scheduler, connect_timeout_s=args.timeout)
    mission = campaign.mission.parse()
    _require_something_to_fly(mission)
    _warm_up(err)
    strongest = EmbeddedVehicle(wind=Wind(args.wind_max, 0.0), launch_heading_rad=launch)
    checked = strongest.wind if args.plan_wind == VEHICLE_WIND else args.plan_wind  # the strongest wind planned for
    try:
        flight = plan_flight(mission, planning_options(args, checked), strongest,
                             compare_as_drawn=args.compare_as_drawn)
    except (FlightError, PlanningError) as exc:
        raise CliError(f"--wind-max {args.wind_max:g}: {exc}") from None
    where = f"the Dask cluster at {args.scheduler}" if args.scheduler else \
        f"a local Dask cluster of {engine.local_workers} worker process{'es' if engine.local_workers > 1 else ''}"
    print(f"campaign: {campaign.runs} runs of {campaign.mission.name} (planned {flight.summary.planned_time_s:.1f} s, "
          f"{flight.summary.timed_items} timed items) on {where}", file=out, flush=True)
    bar, on_result = _campaign_bar(err, campaign.runs)
    try:
        run = run_campaign(campaign.specs(), engine, on_result=on_result)
    finally:
        bar.close()
    thresholds = (args.miss_threshold, args.arrival_threshold)
    summary = summarize(campaign, run, *thresholds)
    print(format_summary(summary), file=out)
    if args.out is not None:
        written = write_outputs(args.out, summary, run.results, PlanOutline.of(flight))
        print(f"wrote {', '.join(str(p) for p in written)}", file=out)
    if args.rerun.enabled and summary.worst_run is not None:
        from gcs_planner.viewer import finish, open_viewer_for

        worst = campaign.spec(summary.worst_run)
        viewer = open_viewer_for(args.rerun)
        try:
            again = FlightOutcome.of(fly_spec(replace(worst, compare_as_drawn=False), viewer=viewer).optimized)
        finally:
            finish(viewer, out=out)
        same = again.same_measures(run.results[summary.worst_run].optimized)
        print(f"worst run {summary.worst_run} flown again for the recording: "
              f"{'the same measures as its row' if same else 'its measures differ from its row (see runs.csv)'}",
              file=out)
    every = all(r.optimized.completed and (r.as_drawn is None or r.as_drawn.completed) for r in run.results)
    return EXIT_OK if every else EXIT_INCOMPLETE


def cmd_view(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """``view``: ``gcs_planner.viewer.run_view(args)``."""
    if not Path(args.recording).is_file():
        raise CliError(f"{args.recording}: no such file")
    return int(importlib.import_module("gcs_planner.viewer").run_view(args))


COMMANDS = {"plan": cmd_plan, "upload-optimized-mission": cmd_upload, "fly": cmd_fly, "campaign": cmd_campaign,
            "view": cmd_view}


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def main(argv: Optional[Sequence[str]] = None, *, out: TextIO | None = None, err: TextIO | None = None) -> int:
    """Run gcs-planner with ``argv`` (default sys.argv[1:]); returns the exit code."""
    out = sys.stdout if out is None else out
    err = sys.stderr if err is None else err
    argv = join_rerun_save(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if not argv:  # a bare gcs-planner: what it takes, and where to read more
        print(parser.format_usage().rstrip(), file=err)
        print(f"{PROG}: give a command; {PROG} --help lists them, {PROG} COMMAND --help explains one", file=err)
        return EXIT_USAGE
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or a bad command line (already reported by argparse)
        return int(exc.code or 0)
    try:
        return COMMANDS[args.command](args, out, err)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=err)
        return EXIT_INTERRUPTED
    except WayfinderError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=err)
        return exc.exit_code
    except BrokenPipeError:  # stdout closed by its reader (| head): stop quietly, as Unix tools do
        _silence_stdout()
        return EXIT_BROKEN_PIPE


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush does not fail again on the closed pipe."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # no real stdout (tests): nothing to flush
        pass


if __name__ == "__main__":
    sys.exit(main())
