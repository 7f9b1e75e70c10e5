"""``sitl-bridge``: run the simulated fixed-wing on one or more MAVLink endpoints.

    sitl-bridge --connect udpout:127.0.0.1:14550 [--connect ...] --home LAT,LON,ALT [--speedup N]
                [--wind SPEED,FROM_DEG] [--gust SIGMA] [--seed N] [--signing-key-file PATH] [--duration S]
                [--autopilot ardupilot|px4] [--mission-capacity N] [--fence-action report|rtl]

User mistakes give one line on stderr and exit status 2; no traceback.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
import threading

from mavlink_mission.autopilots import AUTOPILOT_NAMES, autopilot_named
from mavlink_mission.connection import check_url
from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.signing import SigningKeyError, load_signing_key
from mavlink_mission.wind import WindError, parse_wind
from sitl_bridge.flight_model import FlightParams
from sitl_bridge.geofence import FENCE_ACTIONS
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

_SCHEMES = ("udpout:", "udpin:", "udp:", "tcp:", "tcpin:")


class UsageError(Exception):
    """A user mistake, reported as one line."""


def _floats(text: str, n: int, what: str) -> list[float]:
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise UsageError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return values


def parse_home(text: str) -> EnuOrigin:
    """LAT,LON,ALT (deg, deg, m AMSL) -> the home the vehicle's local frame is centred on."""
    lat, lon, alt = _floats(text, 3, "--home")
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise UsageError(f"--home latitude/longitude out of range: {text!r}")
    return EnuOrigin(lat, lon, alt)


def _endpoint(text: str) -> str:
    if not text.startswith(_SCHEMES) or text.count(":") != 2:
        raise UsageError(f"--connect must look like udpout:HOST:PORT, udpin:, tcp: or tcpin:, got {text!r}")
    try:
        return check_url(text)
    except ValueError as exc:
        raise UsageError(f"--connect {text}: {exc}") from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sitl-bridge", description="Simulated fixed-wing vehicle speaking MAVLink 2.")
    p.add_argument("--connect", action="append", required=True, metavar="URL",
                   help="endpoint (repeatable): udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT")
    p.add_argument("--home", required=True, metavar="LAT,LON,ALT", help="home: degrees, degrees, metres AMSL")
    p.add_argument("--speedup", type=float, default=1.0, help="simulated/wall time ratio (0 = as fast as possible)")
    p.add_argument("--wind", default="0,0", metavar="SPEED,FROM_DEG", help="steady wind, m/s and compass degrees")
    p.add_argument("--gust", type=float, default=0.0, metavar="SIGMA", help="gust standard deviation, m/s")
    p.add_argument("--wind-estimate-error", default="0.5,5", metavar="SPEED,DEG",
                   help="standard deviations of the error of the wind the vehicle reports (WIND, WIND_COV): m/s "
                        "and degrees, drawn once from --seed (default 0.5,5)")
    p.add_argument("--seed", type=int, default=0, help="random seed (gusts)")
    p.add_argument("--signing-key-file", metavar="PATH", help="accept only MAVLink 2 messages signed with this key")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S wall-clock seconds")
    p.add_argument("--launch-heading", type=float, default=90.0, metavar="DEG",
                   help="compass heading when leaving the launch tube (default 90 = east)")
    p.add_argument("--launch-altitude", type=float, default=0.0, metavar="M", help="metres above home at launch")
    p.add_argument("--autopilot", choices=AUTOPILOT_NAMES, default="ardupilot",
                   help="firmware personality: how items are stored, numbered, read back and flown, the HEARTBEAT "
                        "and the flight modes (default ardupilot: ArduPlane)")
    p.add_argument("--mission-capacity", type=int, default=None, metavar="N",
                   help="items the flight plan holds (default: the personality's, ArduPlane 724, PX4 2000)")
    p.add_argument("--fence-action", choices=FENCE_ACTIONS, default="report",
                   help="what a breach of the uploaded fence makes the vehicle do after reporting it (FENCE_STATUS "
                        "and STATUSTEXT): report only (default, so a flight is measured whole) or rtl")
    return p


def config_from_args(args: argparse.Namespace) -> VehicleConfig:
    """A VehicleConfig from parsed arguments (raises UsageError)."""
    home = parse_home(args.home)
    try:
        wind_e, wind_n = parse_wind(args.wind).east_north_m_s
    except WindError as exc:
        raise UsageError(f"--wind: {exc}") from None
    if math.isnan(args.speedup) or args.speedup < 0:
        raise UsageError(f"--speedup must be >= 0, got {args.speedup}")
    if args.gust < 0:
        raise UsageError("--gust must not be negative")
    try:
        estimate_error = tuple(float(v) for v in args.wind_estimate_error.split(","))
    except ValueError:
        estimate_error = ()
    if len(estimate_error) != 2 or not all(math.isfinite(v) and v >= 0.0 for v in estimate_error):
        raise UsageError(f"--wind-estimate-error must be SPEED,DEG with both >= 0, got {args.wind_estimate_error!r}")
    if args.duration is not None and args.duration <= 0:
        raise UsageError("--duration must be positive")
    if not (math.isfinite(args.launch_altitude) and args.launch_altitude >= 0.0):
        raise UsageError(f"--launch-altitude must be at least 0 m above home (the vehicle cannot start below the "
                         f"ground), got {args.launch_altitude}")
    if not (math.isfinite(args.launch_heading) and 0.0 <= args.launch_heading < 360.0):
        raise UsageError(f"--launch-heading must be a compass heading in [0, 360), got {args.launch_heading}")
    if args.mission_capacity is not None and args.mission_capacity < 1:
        raise UsageError(f"--mission-capacity must be at least 1, got {args.mission_capacity}")
    key = None
    if args.signing_key_file:
        try:
            key = load_signing_key(args.signing_key_file)
        except SigningKeyError as exc:
            raise UsageError(str(exc)) from None
    flight = FlightParams(wind_east=wind_e, wind_north=wind_n, gust_sigma=args.gust)
    return VehicleConfig(home=home, endpoints=tuple(_endpoint(c) for c in args.connect), speedup=args.speedup,
                         seed=args.seed, flight=flight, signing_key=key,
                         launch_heading=math.radians(90.0 - args.launch_heading),
                         launch_altitude=args.launch_altitude, autopilot=autopilot_named(args.autopilot),
                         mission_capacity=args.mission_capacity, wind_estimate_error=estimate_error,
                         fence_action=args.fence_action)


COORDINATE_OPTIONS = ("--home", "--wind")


def join_negative_values(argv: list[str]) -> list[str]:
    """``--home -35.36,149.16,584`` as ``--home=-35.36,149.16,584``: argparse takes a value starting with '-'
    for an option, and southern latitudes (or western longitudes first) start with one."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        value = argv[i + 1] if i + 1 < len(argv) else ""
        if argv[i] in COORDINATE_OPTIONS and len(value) > 1 and value[0] == "-" and (value[1].isdigit() or value[1] == "."):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
            continue
        out.append(argv[i])
        i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``sitl-bridge``; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(join_negative_values(sys.argv[1:] if argv is None else list(argv)))
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return int(exc.code or 0)
    try:
        config = config_from_args(args)
        vehicle = SimulatedVehicle(config)
        try:
            vehicle.open()
        except OSError as exc:
            raise UsageError(f"cannot open endpoint: {exc.strerror or exc}") from None
    except UsageError as exc:
        print(f"sitl-bridge: error: {exc}", file=sys.stderr)
        return 2
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, lambda *_: vehicle.request_stop())
    print(f"sitl-bridge: {config.autopilot.label} vehicle at {config.home.lat_deg:.7f},{config.home.lon_deg:.7f},"
          f"{config.home.alt_m:.1f} on {', '.join(config.endpoints)} (speedup {config.speedup:g})", file=sys.stderr)
    try:
        vehicle.run_until_stopped(args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        vehicle.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
