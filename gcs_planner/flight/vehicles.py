"""The vehicle a flight flies on: the embedded simulated vehicle, or one already running at a MAVLink URL.

``EmbeddedVehicle`` is started fresh for every flight at the mission's home, of the autopilot personality the
plan is for, on a loopback port the system picks (so no two vehicles ever race for a port); ``speedup``,
``wind``, gusts and ``seed`` are its simulation's. It is paced by the ground station too (``PACING_LEAD_S``):
at any speedup, 0 (as fast as it can) included, it never runs further ahead of what the ground station has
read than a socket buffer holds, so no telemetry is lost to a busy CPU and a seeded flight measures the same
at every speedup. ``ConnectedVehicle`` is whatever answers at ``url``: its own wind, its own clock, its own
position (the flight is planned from its live state).
"""
from __future__ import annotations

import math
from contextlib import ExitStack
from dataclasses import dataclass

from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.wind import CALM, Wind

VEHICLE_WIND = "vehicle"
"""The planning wind that is the one the vehicle reports (``--wind vehicle``, ``--plan-wind vehicle``)."""
PACING_LEAD_S = 1.0
"""The embedded vehicle runs at most this many simulated seconds ahead of the last TIMESYNC stamp the ground
station echoed (``sitl_bridge.vehicle.VehicleConfig.consumer_lead_s``): about 26 telemetry messages, far less
than a default loopback socket buffer holds (about 200 datagrams)."""
DEFAULT_GUST_TAU_S = 5.0
"""Correlation time (s) of the embedded vehicle's gusts (first-order Gauss-Markov, ``sitl_bridge.flight_model``)."""


@dataclass(frozen=True)
class EmbeddedVehicle:
    """The simulated vehicle started for each flight.

    ``launch_heading_rad`` (CCW from east): the course it leaves the launch tube on; None: the course the plan
    assumes (toward the first waypoint, as ``gcs-planner plan`` plans it). ``signing_key``: MAVLink 2 signing.
    ``speedup``: simulated seconds per wall second; 0 is as fast as it can (paced only by the ground station).
    ``gust_rms_m_s``: RMS (m/s) of each horizontal gust component, east and north, added to the steady
    ``wind``: a first-order Gauss-Markov process of correlation time ``gust_tau_s`` (s), drawn from ``seed``.
    """

    speedup: float = 100.0
    wind: Wind = CALM
    seed: int = 0
    launch_heading_rad: float | None = None
    signing_key: bytes | None = None
    connect_timeout_s: float = 10.0
    gust_rms_m_s: float = 0.0
    gust_tau_s: float = DEFAULT_GUST_TAU_S

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gust_rms_m_s) and self.gust_rms_m_s >= 0.0):
            raise ValueError(f"gust RMS must be a non-negative number of m/s, got {self.gust_rms_m_s!r}")
        if not (math.isfinite(self.gust_tau_s) and self.gust_tau_s > 0.0):
            raise ValueError(f"gust correlation time must be a positive number of seconds, got {self.gust_tau_s!r}")

    def describe(self) -> str:
        speed = "as fast as it can" if not self.speedup or not math.isfinite(self.speedup) else f"{self.speedup:g}x"
        gusts = f", gusts {self.gust_rms_m_s:g} m/s RMS" if self.gust_rms_m_s > 0 else ""
        return f"embedded simulated vehicle, speedup {speed}, {self.wind.describe()}{gusts}, seed {self.seed}"

    def open(self, stack: ExitStack, home: EnuOrigin, autopilot: str, launch_heading_rad: float):
        """Start a vehicle at ``home`` (closed by ``stack``) and return a connected VehicleLink to it."""
        from gcs_planner.link import connect
        from mavlink_mission.autopilots import autopilot_named
        from sitl_bridge.flight_model import FlightParams
        from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

        east, north = self.wind.east_north_m_s
        config = VehicleConfig(
            home=home, endpoints=("udpin:127.0.0.1:0",), speedup=self.speedup, seed=self.seed,
            flight=FlightParams(wind_east=east, wind_north=north, gust_sigma=self.gust_rms_m_s,
                                gust_tau=self.gust_tau_s),
            launch_heading=launch_heading_rad, signing_key=self.signing_key, autopilot=autopilot_named(autopilot),
            consumer_lead_s=PACING_LEAD_S,
        )
        vehicle = stack.enter_context(SimulatedVehicle(config))
        return stack.enter_context(connect(f"udpout:127.0.0.1:{vehicle.local_ports[0]}",
                                           signing_key=self.signing_key, timeout_s=self.connect_timeout_s))

    def reported_wind(self, home: EnuOrigin, autopilot: str, timeout_s: float) -> Wind | None:
        """The wind this vehicle reports (WIND or WIND_COV, ``gcs_planner.link.vehicle_wind``), read from one
        started at ``home`` for the purpose: the same wind and seed, so the same estimate its flights' vehicles
        report (the truth plus a seeded error, never the truth). None if it reports none within ``timeout_s``."""
        from gcs_planner.link.vehicle_wind import read_vehicle_wind

        with ExitStack() as stack:
            link = self.open(stack, home, autopilot, 0.0)
            return read_vehicle_wind(link.connection, link.info.system_id, timeout_s)

    def flight_timeout_s(self, planned_s: float) -> float:
        """Wall-clock bound (s) of one flight scheduled to last ``planned_s`` simulated seconds."""
        budget = 2.0 * (planned_s if math.isfinite(planned_s) else 300.0) + 60.0
        rate = self.speedup if self.speedup and math.isfinite(self.speedup) and self.speedup > 0 else 1000.0
        return budget / rate + 10.0


@dataclass(frozen=True)
class ConnectedVehicle:
    """A vehicle already running at ``url`` (pymavlink connection string)."""

    url: str
    signing_key: bytes | None = None
    connect_timeout_s: float = 10.0

    def describe(self) -> str:
        return f"vehicle at {self.url}"

    def open(self, stack: ExitStack):
        """A connected VehicleLink to it, closed by ``stack``."""
        from gcs_planner.link import connect

        return stack.enter_context(connect(self.url, signing_key=self.signing_key, timeout_s=self.connect_timeout_s))

    def flight_timeout_s(self, planned_s: float) -> float:
        """Wall-clock bound (s) of one flight scheduled to last ``planned_s`` seconds (real time)."""
        return 2.0 * (planned_s if math.isfinite(planned_s) else 300.0) + 60.0


Vehicle = EmbeddedVehicle | ConnectedVehicle
