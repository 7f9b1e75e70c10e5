"""The simulated vehicle: flight model + guidance + mission server behind one or more MAVLink endpoints.

Embedding (what ``gcs-planner fly`` does)::

    from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig
    from mavlink_mission.geodesy import EnuOrigin

    config = VehicleConfig(home=EnuOrigin(47.3977, 8.5456, 488.0), endpoints=("udpout:127.0.0.1:14550",),
                           speedup=100.0)
    with SimulatedVehicle(config) as vehicle:   # start() ... stop(): a background thread
        ...  # talk MAVLink to it on 127.0.0.1:14550

or, without sockets or threads (tests): ``SimulatedVehicle(config).run_for(seconds)`` advances the simulated
clock as fast as possible, after ``handle_message``/``command`` calls.

The vehicle sits in its launch tube at home until it is armed and in AUTO (MAV_CMD_MISSION_START, or
MAV_CMD_DO_SET_MODE to AUTO) with a mission; it then leaves the tube at home at cruise airspeed, heading
``launch_heading`` (rad, CCW from east) and altitude ``launch_altitude`` (m above home), and flies the
mission. The simulated clock advances in steps of ``dt``; with ``speedup`` N it is paced to N x wall time,
with ``speedup`` 0 or inf it runs as fast as it can. Telemetry rates are in simulated time (a 10 Hz stream
at 100x speedup is 1000 messages per wall second), mission-protocol timeouts in wall time.

A flight is repeatable: gusts are drawn from a generator seeded with ``seed``, only while flying, and every
telemetry stream restarts at the launch (a sample of each at the launch instant, then at its interval), so
the flight and what telemetry shows of it, in simulated seconds since the launch, are the same whenever the
ground station's commands happened to arrive in the tube (which depends on the wall clock).

``consumer_lead_s`` paces the vehicle by its ground station instead of (or on top of) the wall clock, with the
MAVLink timesync protocol: the vehicle sends TIMESYNC requests stamped with its simulated time, a ground
station answers each (tc1 = its clock, ts1 echoed) when it reads it, and the vehicle never runs more than
``consumer_lead_s`` simulated seconds past the last stamp echoed. What it has sent but the ground station has
not read is then at most that much telemetry (about 26 messages a simulated second), so a ground station that
falls behind (a loaded CPU, a vehicle at full speed) slows the vehicle down instead of losing telemetry in a
full socket buffer. The start counts as an echo; after ``consumer_timeout_s`` of wall time without one (a peer
that does not answer, or is gone) the vehicle runs free until the next.

MAV_CMD_DO_CHANGE_SPEED sent as a command sets the airspeed target as its mission item does, in the modes the
autopilot takes it in (``Autopilot.speed_command_modes``): what a ground station holding a schedule sends.

The stored fence (mission_type FENCE) is enforced while flying (``sitl_bridge.geofence``): a breach is
reported with FENCE_STATUS and STATUSTEXT as the autopilot reports it, then ``fence_action`` says what the
vehicle does (``report``, the default, or ``rtl``).

``flown_track`` is the vehicle's own record, for tests (``track_limit`` steps, none by default); a ground station
measures from telemetry. Nothing the vehicle receives and nothing it flies stops it: every message and every
simulation step is guarded, and an error is reported by STATUSTEXT. Below home altitude (the ground, taken as
flat at home's height) the vehicle reports the impact and disarms.
"""
from __future__ import annotations

import collections
import logging
import math
import select
import threading
import time
from dataclasses import dataclass, field, replace

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.autopilots import ARDUPLANE, Autopilot, FlightMode
from mavlink_mission.connection import local_port, open_connection
from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.item import MissionItem
from mavlink_mission.signing import ReplayGuard, require_signing
from sitl_bridge import telemetry
from sitl_bridge.flight_model import FlightCommand, FlightParams, FlightState, step
from sitl_bridge.geofence import FENCE_ACTIONS, FenceMonitor, statustext
from sitl_bridge.guidance import CurrentChanged, GuidanceParams, ItemReached, MissionComplete, MissionFollower
from sitl_bridge.mission_server import FENCE, MissionServer, Outgoing, Peer
from sitl_bridge.modes import base_mode

log = logging.getLogger(__name__)

FORCE_DISARM_MAGIC = 21196
_MISSION_MESSAGES = frozenset({"MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
                               "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_CLEAR_ALL",
                               "MISSION_SET_CURRENT"})
# streams: MAVLink message id -> default interval (s, simulated time)
_DEFAULT_INTERVALS = {
    mavlink2.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink2.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE: 0.1,
    mavlink2.MAVLINK_MSG_ID_VFR_HUD: 0.25,
    mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    mavlink2.MAVLINK_MSG_ID_HOME_POSITION: 5.0,
    mavlink2.MAVLINK_MSG_ID_WIND: 1.0,
    mavlink2.MAVLINK_MSG_ID_WIND_COV: 1.0,
    mavlink2.MAVLINK_MSG_ID_FENCE_STATUS: 1.0,  # sent only while a fence is stored, by an autopilot that sends it
}
_TIMESYNC = mavlink2.MAVLINK_MSG_ID_TIMESYNC
TIMESYNC_REQUESTS_PER_LEAD = 4
"""With consumer pacing, TIMESYNC requests are sent this many times per ``consumer_lead_s`` (simulated)."""
TIMESYNC_RETRY_S = 0.05
"""A vehicle held by its ground station repeats its TIMESYNC request this often (wall s): a request sent before
the ground station was known (an ``udpin:`` endpoint learns its peer from the first message) or lost is
answered all the same."""
_ON_REQUEST = frozenset(_DEFAULT_INTERVALS) | {mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION}
# the commands that ask for one message, from before MAV_CMD_REQUEST_MESSAGE, and the message each asks for. Both
# firmwares still answer them: MAV_CMD_GET_HOME_POSITION (which MAVProxy's wp module sends every 2 s until it has
# a HOME_POSITION) is GCS_MAVLINK::handle_command_get_home_position on ArduPilot (HOME_POSITION, ACCEPTED) and
# handle_request_message_command(HOME_POSITION) in PX4's mavlink_receiver.
_LEGACY_REQUESTS = {
    mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    mavlink2.MAV_CMD_GET_HOME_POSITION: mavlink2.MAVLINK_MSG_ID_HOME_POSITION,
}


@dataclass(frozen=True)
class VehicleConfig:
    """Everything that defines a simulated vehicle. Units SI; ``launch_heading`` rad CCW from east.

    ``endpoints``: pymavlink connection strings (udpout:, udpin:, tcp:, tcpin:), all served at once.
    ``signing_key``: 32-byte MAVLink 2 secret key; when set only messages signed with it are accepted.
    ``autopilot``: the firmware personality (``mavlink_mission.autopilots``: ArduPlane by default, or PX4): how
    items are stored, numbered, read back and flown, the HEARTBEAT and the custom modes.
    ``mission_capacity``: items the flight plan holds (None: the personality's default).
    ``wind_estimate_error``: (m/s, deg) standard deviations of the seeded error of the wind the vehicle reports
    (WIND on ArduPilot, WIND_COV on both): its estimate is the steady wind plus that error, drawn once per
    vehicle from ``seed``, never the truth itself; the gusts are not in it.
    ``fence_action``: what a new fence breach makes the vehicle do: ``report`` (only report it) or ``rtl``.
    ``consumer_lead_s``: at most this many simulated seconds ahead of the last TIMESYNC stamp a ground station
    echoed (None: paced by the wall clock alone); ``consumer_timeout_s``: wall seconds without an echo after
    which the vehicle runs free again.
    ``mission_rerequest_s``/``mission_upload_timeout_s``: the mission protocol's re-request and cancel times
    (s; None: the personality's, as its firmware has them).
    ``track_limit``: most steps ``flown_track`` keeps (the newest; 0: none). The track is for tests: a vehicle
    flying for hours keeps none by default, so its memory stays flat.
    """

    home: EnuOrigin
    endpoints: tuple[str, ...] = ()
    speedup: float = 1.0
    seed: int = 0
    flight: FlightParams = field(default_factory=FlightParams)
    guidance: GuidanceParams = field(default_factory=GuidanceParams)
    dt: float = 0.02
    system_id: int = 1
    component_id: int = 1
    autopilot: Autopilot = ARDUPLANE
    signing_key: bytes | None = None
    launch_heading: float = 0.0
    launch_altitude: float = 0.0
    mission_capacity: int | None = None
    wind_estimate_error: tuple[float, float] = (0.5, 5.0)
    fence_action: str = "report"
    consumer_lead_s: float | None = None
    consumer_timeout_s: float = 5.0
    mission_rerequest_s: float | None = None
    mission_upload_timeout_s: float | None = None
    max_messages_per_poll: int = 200
    track_limit: int = 0


@dataclass(frozen=True)
class TrackPoint:
    """One simulated step of the flown track: time (s), ENU position (m), heading (rad), airspeed (m/s),
    lateral acceleration (m/s^2)."""

    time: float
    x: float
    y: float
    z: float
    psi: float
    airspeed: float
    lateral_accel: float


@dataclass
class _Link:
    """One MAVLink endpoint."""

    index: int
    url: str
    conn: object


def open_link(url: str, system_id: int, component_id: int, signing_key: bytes | None,
              replay_guard: ReplayGuard | None = None):
    """A pymavlink connection for ``url`` speaking MAVLink 2 as (system_id, component_id), signed if a key is given.

    The connection gets its own MAVLink 2 codec (``mavlink_mission.connection``), whatever dialect pymavlink
    was globally set to. With a key, only frames signed with it and not replayed (``replay_guard``, one table
    the vehicle shares between its endpoints) are accepted.
    """
    conn = open_connection(url, system_id=system_id, component_id=component_id)
    if signing_key is not None:
        require_signing(conn, signing_key, replay_guard)
    return conn


def estimated_wind(east_m_s: float, north_m_s: float, error: tuple[float, float], rng: np.random.Generator
                   ) -> tuple[float, float]:
    """The wind a vehicle's estimator reports for the steady wind (east, north) m/s: its speed off by a normal
    draw of ``error[0]`` m/s (never below 0) and its direction by one of ``error[1]`` degrees."""
    speed_error, direction_error = rng.normal(0.0, 1.0, 2) * np.array(error, dtype=float)
    speed = math.hypot(east_m_s, north_m_s)
    if speed == 0.0 and speed_error <= 0.0:
        return 0.0, 0.0
    bearing = math.atan2(north_m_s, east_m_s) if speed > 0.0 else 0.0
    estimate = max(speed + float(speed_error), 0.0)
    angle = bearing - math.radians(float(direction_error))
    return estimate * math.cos(angle), estimate * math.sin(angle)


class SimulatedVehicle:
    """A fixed-wing vehicle that speaks MAVLink 2 on its endpoints; start()/stop() or use as a context manager."""

    def __init__(self, config: VehicleConfig):
        if config.fence_action not in FENCE_ACTIONS:
            raise ValueError(f"fence_action must be one of {', '.join(FENCE_ACTIONS)}, got {config.fence_action!r}")
        self.config = config
        capacity = config.mission_capacity if config.mission_capacity is not None else config.autopilot.mission_capacity
        self.server = MissionServer(autopilot=config.autopilot, home_row=self._home_row,
                                    mission_running=self._mission_running, capacity=capacity,
                                    rerequest_s=config.mission_rerequest_s,
                                    upload_timeout_s=config.mission_upload_timeout_s, system_id=config.system_id,
                                    component_id=config.component_id)
        self._rng = np.random.default_rng(config.seed)
        self._wind_estimate = estimated_wind(config.flight.wind_east, config.flight.wind_north,
                                             config.wind_estimate_error, np.random.default_rng([config.seed, 168]))
        self._state = FlightState(psi=config.launch_heading, airspeed=config.flight.cruise_airspeed)
        self._flying = False
        self._armed = False
        self._mode = FlightMode.MANUAL
        self._steps = 0
        self._follower = self._new_follower(())
        self._override: MissionFollower | None = None  # LOITER / RTL modes
        self._seen_revision = self.server.revision
        self._seen_current_revision = self.server.current_revision
        self._intervals = dict(_DEFAULT_INTERVALS)
        if config.consumer_lead_s is not None:
            self._intervals[_TIMESYNC] = max(config.consumer_lead_s / TIMESYNC_REQUESTS_PER_LEAD, config.dt)
        self._next_due = {msg_id: 0.0 for msg_id in self._intervals}
        self._consumer_time_s = 0.0  # the latest TIMESYNC stamp echoed (simulated s); boot counts as one
        self._consumer_wall_s = time.monotonic()  # when it was echoed (monotonic s)
        self._timesync_retry_wall_s = 0.0  # when a held vehicle last repeated its request (monotonic s)
        self._track: collections.deque[TrackPoint] = collections.deque(maxlen=config.track_limit)
        self._reached: list[int] = []
        self._fence_items: tuple[MissionItem, ...] = ()
        self._fence: FenceMonitor | None = None
        self._links: list[_Link] = []
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.RLock()
        self.bad_frames = 0
        self.errors = 0
        self.crashed = False
        self.replay_guard: ReplayGuard | None = None
        self._last_error_report = -math.inf
        self._steps_started = 0

    # ------------------------------------------------------------------------------------------ accessors
    @property
    def state(self) -> FlightState:
        """The current flight state (ENU, SI)."""
        return self._state

    @property
    def sim_time(self) -> float:
        """Simulated seconds since boot."""
        return self._steps * self.config.dt

    @property
    def _sim_time(self) -> float:
        return self._steps * self.config.dt

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def flying(self) -> bool:
        return self._flying

    @property
    def mode(self) -> FlightMode:
        return self._mode

    @property
    def mission_complete(self) -> bool:
        """True once the mission in flight has ended (loitering or landed)."""
        return self._follower.complete

    @property
    def reached(self) -> list[int]:
        """Sequence numbers of MISSION_ITEM_REACHED sent, in order."""
        return list(self._reached)

    @property
    def fence_breaches(self) -> int:
        """Fence breaches counted so far (FENCE_STATUS.breach_count), 0 without a fence."""
        return self._fence.breach_count if self._fence is not None else 0

    @property
    def fence_breached(self) -> bool:
        """Whether the vehicle is outside its fence now (as of its last fence check)."""
        return self._fence is not None and self._fence.breached

    @property
    def flown_track(self) -> list[TrackPoint]:
        """The newest ``config.track_limit`` simulated steps flown (for tests; ground stations record telemetry)."""
        with self._lock:
            return list(self._track)

    @property
    def local_ports(self) -> tuple[int, ...]:
        """The local port of each open endpoint, in order (an ``udpin:127.0.0.1:0`` endpoint gets a free one)."""
        return tuple(local_port(link.conn) for link in self._links)

    @property
    def mission_items(self) -> tuple[MissionItem, ...]:
        return self.server.items()

    # ------------------------------------------------------------------------------------------ lifecycle
    def open(self) -> None:
        """Open every endpoint (done by start(); for a synchronous ``run_for`` loop call it yourself)."""
        if self._links:
            return
        if self.config.signing_key is not None:
            self.replay_guard = ReplayGuard()  # started now: nothing signed before this start is accepted
        for i, url in enumerate(self.config.endpoints):
            conn = open_link(url, self.config.system_id, self.config.component_id, self.config.signing_key,
                             self.replay_guard)
            self._links.append(_Link(i, url, conn))
        self._send_all(telemetry.autopilot_version(self._uid()))

    def close(self) -> None:
        """Close every endpoint."""
        for link in self._links:
            try:
                link.conn.close()
            except Exception:  # noqa: BLE001 - closing must not fail
                pass
        self._links = []

    def start(self) -> "SimulatedVehicle":
        """Open the endpoints and run the simulation in a background (daemon) thread."""
        if self._thread is not None:
            return self
        self.open()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="sitl-bridge", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the thread (waits at most ``timeout`` s) and close the endpoints."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None
        self.close()

    def request_stop(self) -> None:
        """Ask the running loop to end (safe from signal handlers and other threads)."""
        self._stop.set()

    def __enter__(self) -> "SimulatedVehicle":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def run_until_stopped(self, duration: float | None = None) -> None:
        """Run in the calling thread until stop() (another thread), or ``duration`` wall seconds."""
        self.open()
        self._run(duration)

    def run_for(self, sim_seconds: float, poll_network: bool = True) -> None:
        """Advance the simulated clock by ``sim_seconds`` as fast as possible, in the calling thread."""
        n = int(round(sim_seconds / self.config.dt))
        for k in range(n):
            if poll_network and k % 10 == 0:
                self._poll_links()
            self._guarded_step()

    def _run(self, duration: float | None = None) -> None:
        """The paced loop: poll endpoints, run the steps that are due, then wait for the next step or a datagram.

        The simulated clock is paced by the wall clock alone (steps of ``dt``, ``speedup`` times real time), never
        by the traffic: a message is handled as soon as it arrives (``select`` on the endpoints' sockets wakes the
        loop), between two steps, and the steps go on at the same pace however much arrives.
        """
        cfg = self.config
        fast = cfg.speedup <= 0 or math.isinf(cfg.speedup)
        wall0 = time.monotonic()
        sim0 = self._sim_time
        self._consumer_time_s, self._consumer_wall_s = max(self._consumer_time_s, sim0), wall0
        while not self._stop.is_set():
            now = time.monotonic()
            if duration is not None and now - wall0 >= duration:
                break
            try:
                self._poll_links()
            except Exception:  # noqa: BLE001 - the loop must survive anything a peer sends
                self.errors += 1
                log.exception("sitl-bridge: error while polling links")
            if fast:
                steps = 25
            else:
                due = int((now - wall0) * cfg.speedup / cfg.dt) - int(round((self._sim_time - sim0) / cfg.dt))
                steps = max(0, min(due, 500))
            allowed = self._steps_the_consumer_allows(now)
            held = allowed is not None and allowed < steps
            for _ in range(steps if allowed is None else min(steps, allowed)):
                self._guarded_step()
            if held:
                self._repeat_timesync(now)
                self._wait_for_traffic(0.0005)  # the ground station is behind: let it read
            elif fast:
                self._wait_for_traffic(0.0)
            else:
                next_wall = wall0 + (self._sim_time - sim0 + cfg.dt) / cfg.speedup
                self._wait_for_traffic(min(max(next_wall - time.monotonic(), 0.0), 0.05))

    def _wait_for_traffic(self, timeout_s: float) -> None:
        """Sleep up to ``timeout_s`` (s), waking as soon as an endpoint has something to read."""
        sockets = [link.conn.port for link in self._links if hasattr(getattr(link.conn, "port", None), "fileno")]
        if not sockets:
            time.sleep(timeout_s)
            return
        try:
            select.select(sockets, [], [], timeout_s)
        except (OSError, ValueError):  # a socket closed under us: the next poll reports it
            time.sleep(min(timeout_s, 0.005))

    def _steps_the_consumer_allows(self, now: float) -> int | None:
        """Steps the ground station's last TIMESYNC echo allows from here (``consumer_lead_s``; the start of the
        loop counts as an echo of the time then), None: no limit (no pacing, or no echo for ``consumer_timeout_s``
        of wall time)."""
        cfg = self.config
        if cfg.consumer_lead_s is None or now - self._consumer_wall_s > cfg.consumer_timeout_s:
            return None
        return max(0, int((self._consumer_time_s + cfg.consumer_lead_s - self._sim_time) / cfg.dt + 1e-9))

    def _repeat_timesync(self, now: float) -> None:
        """Held by the ground station: repeat the TIMESYNC request (our time now) every TIMESYNC_RETRY_S."""
        if now - self._timesync_retry_wall_s >= TIMESYNC_RETRY_S:
            self._timesync_retry_wall_s = now
            with self._lock:
                self._send_all(mavlink2.MAVLink_timesync_message(0, _sim_ns(self._sim_time)))

    def _timesync(self, msg, peer: Peer) -> list[Outgoing]:
        """TIMESYNC: answer a request (tc1 == 0) with our simulated time, as ArduPilot and PX4 answer; take a
        reply to ours (tc1 != 0, ts1 our stamp) as what the ground station has read so far."""
        if msg.tc1 == 0:
            return [Outgoing(peer, mavlink2.MAVLink_timesync_message(_sim_ns(self._sim_time), msg.ts1))]
        stamp = msg.ts1 * 1e-9
        if self.config.consumer_lead_s is not None and stamp <= self._sim_time + 1e-9:
            self._consumer_time_s = max(stamp, self._consumer_time_s)
            self._consumer_wall_s = time.monotonic()
        return []

    # ------------------------------------------------------------------------------------------ simulation
    def _guarded_step(self) -> None:
        """``_step``, surviving any error in it: the error is counted, logged and reported (STATUSTEXT, at most
        once a second of wall time); a vehicle whose guidance failed loiters where it is; the clock goes on."""
        try:
            self._step()
        except Exception as exc:  # noqa: BLE001 - no item, command or state may stop the vehicle
            self.errors += 1
            log.exception("sitl-bridge: error in a simulation step")
            with self._lock:
                if self._steps == self._steps_started:  # the step failed before the clock moved
                    self._steps += 1
                    self._state = _with_time(self._state, self._sim_time)
                if self._flying and self._mode != FlightMode.LOITER:
                    try:
                        self._set_mode(FlightMode.LOITER)
                    except Exception:  # noqa: BLE001
                        log.exception("sitl-bridge: cannot switch to LOITER")
            now = time.monotonic()
            if now - self._last_error_report >= 1.0:
                self._last_error_report = now
                self.status_text(mavlink2.MAV_SEVERITY_ERROR,
                                 f"step error: {type(exc).__name__}: {exc}; loitering")

    def _step(self) -> None:
        """One simulated step: guidance, flight model, events, telemetry."""
        cfg = self.config
        with self._lock:
            self._steps_started = self._steps
            self._sync_server()
            if self._flying:
                command, events = self._guide()
                noise = tuple(self._rng.standard_normal(2)) if cfg.flight.gust_sigma > 0 else (0.0, 0.0)
                self._state = step(self._state, command, cfg.dt, cfg.flight, noise)
                if cfg.track_limit > 0:
                    self._track.append(TrackPoint(self._sim_time + cfg.dt, self._state.x, self._state.y,
                                                  self._state.z, self._state.psi, self._state.airspeed,
                                                  self._state.lateral_accel))
                self._handle_events(events)
                self._check_fence()
                if self._state.z < 0.0:
                    self._impact()
                elif self._follower.landed and self._mode == FlightMode.AUTO:
                    self._touchdown()
            self._steps += 1
            self._state = _with_time(self._state, self._sim_time)
            self._emit_streams()

    def _impact(self) -> None:
        """Below home altitude (the ground everywhere: terrain is flat at home's height): the vehicle has hit the
        ground. It reports the impact (STATUSTEXT, MAV_SEVERITY_CRITICAL), stops where it is and disarms."""
        s = self._state
        lat, lon, _ = self.config.home.point_to_geodetic(s.x, s.y, 0.0)
        self.crashed = True
        self.status_text(mavlink2.MAV_SEVERITY_CRITICAL,
                         f"Impact: crashed into the ground at {lat:.6f},{lon:.6f} ({s.airspeed:.0f} m/s)")
        self._touchdown()
        self._state = replace(self._state, z=0.0)

    def _mission_running(self) -> bool:
        """The stored mission is being flown: airborne in AUTO and not complete (AP_Mission's MISSION_RUNNING)."""
        return self._flying and self._mode == FlightMode.AUTO and not self._follower.complete

    def status_text(self, severity: int, text: str) -> None:
        """Send STATUSTEXT ``text`` (MAV_SEVERITY ``severity``; cut to the 50 characters the message holds)."""
        self._send_all(mavlink2.MAVLink_statustext_message(severity, text.encode("utf-8", "replace")[:50]))

    def _guide(self) -> tuple[FlightCommand, list]:
        if self._mode == FlightMode.AUTO:
            return self._follower.update(self._state)
        if self._mode in (FlightMode.LOITER, FlightMode.RTL) and self._override is not None:
            command, _ = self._override.update(self._state)
            return command, []
        return FlightCommand(0.0, self._state.z, self._follower.airspeed), []

    def _handle_events(self, events: list) -> None:
        for ev in events:
            if isinstance(ev, ItemReached):
                self._reached.append(ev.seq)
                self._send_all(mavlink2.MAVLink_mission_item_reached_message(ev.seq))
            elif isinstance(ev, CurrentChanged):
                if ev.seq < len(self.server.items()):
                    self.server.current_seq = ev.seq
                self._send_all(self._mission_current())
            elif isinstance(ev, MissionComplete):
                self._send_all(self._mission_current())

    def _sync_fence(self) -> None:
        """Pick up a newly stored fence (its monitor starts unbreached, count 0)."""
        items = self.server.items(FENCE)
        if items is self._fence_items:
            return
        self._fence_items = items
        self._fence, problem = FenceMonitor.from_items(items, self.config.home, self.config.autopilot.fence_rules)
        if problem is not None:
            self._send_all(statustext(problem, mavlink2.MAV_SEVERITY_WARNING))

    def _check_fence(self) -> None:
        """Check the position against the fence when due; report a change and act on a new breach."""
        self._sync_fence()
        if self._fence is None:
            return
        change = self._fence.check(self._sim_time + self.config.dt, self._state.x, self._state.y)
        if change is None:
            return
        if change.text is not None:
            self._send_all(statustext(change.text, change.severity))
        if change.notify:
            self._send_all(self._fence.status())
        if change.breached and self.config.fence_action == "rtl" and self._mode == FlightMode.AUTO:
            self._set_mode(FlightMode.RTL)  # ArduPlane Plane::fence_check: set_mode(mode_rtl, FENCE_BREACHED)

    def _touchdown(self) -> None:
        """Landed: stop on the ground where we are and disarm, as ArduPlane does after landing."""
        self._flying = False
        self._armed = False
        self._state = FlightState(x=self._state.x, y=self._state.y, z=self._state.z, psi=self._state.psi,
                                  airspeed=self._state.airspeed, time=self._state.time)

    def _new_follower(self, items: tuple[MissionItem, ...]) -> MissionFollower:
        """A follower for ``items``; an ArduPilot-type vehicle keeps home at seq 0 and flies from seq 1."""
        first = 1 if self.config.autopilot.home_at_seq0 else 0
        return MissionFollower(items, self.config.home, self.config.autopilot, self.config.guidance,
                               self.config.flight, first_item=first)

    def _sync_server(self) -> None:
        """Pick up a newly stored mission or an externally set current item."""
        srv = self.server
        if srv.revision != self._seen_revision:
            self._seen_revision = srv.revision
            self._seen_current_revision = srv.current_revision
            if not srv.items() and self.config.autopilot.empty_upload_keeps_flying and self._mission_running():
                self._follower.verify = False  # ArduPlane: truncated to nothing, the loaded nav command flies on
            else:
                self._follower = self._new_follower(srv.items())
                if self._flying and self._mode == FlightMode.AUTO and srv.items():
                    self._follower.start(self._state, srv.current_seq)
            self._send_all(self._mission_current())
        if srv.current_revision != self._seen_current_revision:
            self._seen_current_revision = srv.current_revision
            if self._flying and self._mode == FlightMode.AUTO:
                self._follower.start(self._state, srv.current_seq)
            self._send_all(self._mission_current())

    def _maybe_launch(self) -> None:
        """Leave the tube when armed, in AUTO, with a mission."""
        if self._flying or not self._armed or self._mode != FlightMode.AUTO or not self.server.items():
            return
        cfg = self.config
        self._state = FlightState(x=0.0, y=0.0, z=cfg.launch_altitude, psi=cfg.launch_heading,
                                  airspeed=cfg.flight.cruise_airspeed, time=self._sim_time)
        self._flying = True
        self._follower = self._new_follower(self.server.items())
        self._seen_revision = self.server.revision
        self._follower.start(self._state, self.server.current_seq)
        # every stream restarts now, with a sample at the launch instant: what telemetry shows of the flight, in
        # simulated seconds since the launch, does not depend on when in the tube the start command came
        self._next_due = {msg_id: self._sim_time for msg_id in self._intervals}
        self._emit_streams()

    def _set_mode(self, mode: FlightMode) -> None:
        previous = self._mode
        self._mode = mode
        if mode in (FlightMode.LOITER, FlightMode.RTL):
            command = (mavlink2.MAV_CMD_NAV_LOITER_UNLIM if mode == FlightMode.LOITER
                       else mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH)
            item = MissionItem(0, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command)
            self._override = MissionFollower((item,), self.config.home, self.config.autopilot, self.config.guidance,
                                             self.config.flight)
            self._override.start(self._state)
        elif mode == FlightMode.AUTO and previous != FlightMode.AUTO and self._flying:
            self._follower.start(self._state, self.server.current_seq)
        self._maybe_launch()

    # ------------------------------------------------------------------------------------------ telemetry
    def _home_row(self) -> MissionItem:
        """What a download returns at seq 0 on a home-at-seq-0 autopilot: the vehicle's own home."""
        home = self.config.home
        return self.config.autopilot.home_row(int(round(home.lat_deg * 1e7)), int(round(home.lon_deg * 1e7)),
                                              home.alt_m)

    def _uid(self) -> int:
        return (0x5B1D << 48) | (self.config.seed & 0xFFFFFFFFFFFF)

    def _snapshot(self) -> telemetry.Snapshot:
        return telemetry.Snapshot(self._state, self.config.flight, self.config.home, self._flying)

    def _mission_current(self) -> mavlink2.MAVLink_mission_current_message:
        """MISSION_CURRENT: the current item (wire seq) and the item count, home excluded (ArduPilot's
        ``send_mission_current`` sends ``num_commands() - 1``; PX4 has no home row)."""
        items = self.server.items()
        autopilot = self.config.autopilot
        home_rows = 1 if autopilot.home_at_seq0 and not autopilot.mission_current_counts_home and items else 0
        total = len(items) - home_rows
        if total <= 0:
            state = mavlink2.MISSION_STATE_NO_MISSION
        elif self._follower.complete:
            state = mavlink2.MISSION_STATE_COMPLETE
        elif self._flying and self._mode == FlightMode.AUTO:
            state = mavlink2.MISSION_STATE_ACTIVE
        elif self._flying:
            state = mavlink2.MISSION_STATE_PAUSED
        else:
            state = mavlink2.MISSION_STATE_NOT_STARTED
        seq = min(self.server.current_seq, max(len(items) - 1, 0))
        mission_mode = 1 if self._mode == FlightMode.AUTO else 2
        return mavlink2.MAVLink_mission_current_message(seq, max(total, 0), state, mission_mode)

    def _build(self, msg_id: int):
        """The message with id ``msg_id`` as of now, or None if this vehicle does not produce it."""
        cfg = self.config
        if msg_id == mavlink2.MAVLINK_MSG_ID_HEARTBEAT:
            return telemetry.heartbeat(mavlink2.MAV_TYPE_FIXED_WING, cfg.autopilot.mav_autopilot,
                                       base_mode(self._mode, self._armed), cfg.autopilot.custom_mode(self._mode),
                                       self._armed)
        if msg_id == mavlink2.MAVLINK_MSG_ID_SYS_STATUS:
            self._sync_fence()
            reports = cfg.autopilot.geofence_healthy_unless_breached  # ArduPilot's AC_Fence::sys_status_*
            present = reports and self._fence is not None
            return telemetry.sys_status(geofence_present=present,
                                        geofence_enabled=present and cfg.fence_action != "report",
                                        geofence_healthy=reports and not self.fence_breached)
        if msg_id == mavlink2.MAVLINK_MSG_ID_FENCE_STATUS:
            self._sync_fence()
            if self._fence is None or not cfg.autopilot.fence_rules.sends_fence_status:
                return None
            return self._fence.status()
        if msg_id == mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            return telemetry.global_position_int(self._snapshot(), self._sim_time)
        if msg_id == mavlink2.MAVLINK_MSG_ID_ATTITUDE:
            return telemetry.attitude(self._snapshot(), self._sim_time)
        if msg_id == mavlink2.MAVLINK_MSG_ID_VFR_HUD:
            return telemetry.vfr_hud(self._snapshot())
        if msg_id == mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT:
            return self._mission_current()
        if msg_id == mavlink2.MAVLINK_MSG_ID_HOME_POSITION:
            return telemetry.home_position(cfg.home, self._sim_time)
        if msg_id == mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return telemetry.autopilot_version(self._uid())
        if msg_id == mavlink2.MAVLINK_MSG_ID_WIND:  # ArduPilot's own message; PX4 sends only WIND_COV
            return telemetry.wind(*self._wind_estimate) if cfg.autopilot.sends_wind else None
        if msg_id == mavlink2.MAVLINK_MSG_ID_WIND_COV:
            return telemetry.wind_cov(*self._wind_estimate, self._sim_time, cfg.wind_estimate_error[0])
        if msg_id == _TIMESYNC:
            return mavlink2.MAVLink_timesync_message(0, _sim_ns(self._sim_time))
        return None

    def _emit_streams(self) -> None:
        if not self._links:
            return
        t = self._sim_time + 1e-9
        for msg_id, interval in self._intervals.items():
            if interval <= 0 or t < self._next_due[msg_id]:
                continue
            self._next_due[msg_id] = max(self._next_due[msg_id] + interval, t - interval)
            msg = self._build(msg_id)
            if msg is not None:
                self._send_all(msg)

    # ------------------------------------------------------------------------------------------ network
    def _send(self, link: _Link, msg) -> None:
        try:
            link.conn.mav.send(msg)
        except Exception:  # noqa: BLE001 - a dead peer must not stop the vehicle
            self.errors += 1

    def _send_all(self, msg) -> None:
        for link in self._links:
            self._send(link, msg)

    def _send_outgoing(self, outs: list[Outgoing]) -> None:
        for out in outs:
            if 0 <= out.peer.link < len(self._links):
                self._send(self._links[out.peer.link], out.message)

    def _poll_links(self) -> None:
        """Read what every endpoint has (at most ``max_messages_per_poll`` each), then protocol timeouts."""
        for link in self._links:
            for _ in range(self.config.max_messages_per_poll):
                try:
                    msg = link.conn.recv_msg()
                except Exception:  # noqa: BLE001 - socket errors, broken frames
                    self.errors += 1
                    break
                if msg is None:
                    break
                self._receive(msg, link.index)
        with self._lock:
            self._send_outgoing(self.server.poll(time.monotonic()))

    def _receive(self, msg, link_index: int) -> None:
        """Validate one received message and dispatch it."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.bad_frames += 1
            return
        if self.config.signing_key is not None and not msg.get_signed():
            self.bad_frames += 1
            return
        if msg.get_srcSystem() == self.config.system_id and msg.get_srcComponent() == self.config.component_id:
            return  # our own echo
        try:
            with self._lock:
                self.handle_message(msg, Peer(msg.get_srcSystem(), msg.get_srcComponent(), link_index,
                                              getattr(msg, "link_source", None)))
        except Exception:  # noqa: BLE001 - a malformed message must not stop the vehicle
            self.errors += 1
            log.exception("sitl-bridge: error handling %s", kind)

    def handle_message(self, msg, peer: Peer) -> list[Outgoing]:
        """Handle one (already validated) message from ``peer``; replies are sent and returned."""
        kind = msg.get_type()
        outs: list[Outgoing] = []
        if kind in _MISSION_MESSAGES:
            outs = self.server.handle(msg, time.monotonic(), peer)
            self._sync_server()
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            if msg.target_system in (0, self.config.system_id) and msg.target_component in (0, self.config.component_id):
                outs = self._command(msg, peer)
        elif kind == "TIMESYNC":
            outs = self._timesync(msg, peer)
        self._send_outgoing(outs)
        return outs

    # ------------------------------------------------------------------------------------------ commands
    def _command(self, msg, peer: Peer) -> list[Outgoing]:
        cmd = int(msg.command)
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        extra: list[Outgoing] = []
        result = self.command(cmd, p, peer, extra)
        ack = mavlink2.MAVLink_command_ack_message(cmd, result, 0, 0, peer.system, peer.component)
        return [Outgoing(peer, ack)] + extra

    def command(self, cmd: int, p: list[float], peer: Peer | None = None, extra: list | None = None) -> int:
        """Execute MAV_CMD ``cmd`` with params ``p`` (param1..4); returns a MAV_RESULT.

        Messages the command asks for (REQUEST_MESSAGE) are appended to ``extra`` for ``peer``.
        """
        extra = extra if extra is not None else []
        R = mavlink2
        if cmd == R.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] >= 0.5:
                self._armed = True
                self._maybe_launch()
                return R.MAV_RESULT_ACCEPTED
            if self._flying and int(p[1]) != FORCE_DISARM_MAGIC:
                return R.MAV_RESULT_DENIED
            self._armed = False
            if self._flying:
                self._touchdown()
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_MISSION_START:
            items = self.server.items()
            if not items or not self._armed:
                return R.MAV_RESULT_DENIED
            first = int(p[0])
            if 0 < first < len(items):
                self.server.set_current(first)
                self._seen_current_revision = self.server.current_revision
            running = self._flying and self._mode == FlightMode.AUTO and not self._follower.complete
            self._mode = FlightMode.AUTO
            # a mission already running in AUTO goes on as it is (ArduPilot's AP_Mission::resume() returns at once
            # when running): restarting its guidance would make the flight depend on how long after the switch to
            # AUTO, in the tube, the start command came
            if self._flying and not (running and first == 0):
                self._follower.start(self._state, self.server.current_seq)
            self._maybe_launch()
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_DO_SET_MODE:
            mode = self.config.autopilot.mode_of(p[0], p[1], p[2])
            if mode is None:
                return R.MAV_RESULT_DENIED
            self._set_mode(mode)
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._set_mode(FlightMode.RTL)
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_DO_SET_MISSION_CURRENT:
            if not self.server.set_current(int(p[0])):
                return R.MAV_RESULT_DENIED
            self._sync_server()
            return R.MAV_RESULT_ACCEPTED
        if cmd in _LEGACY_REQUESTS or cmd == R.MAV_CMD_REQUEST_MESSAGE:
            msg_id = int(p[0]) if cmd == R.MAV_CMD_REQUEST_MESSAGE else _LEGACY_REQUESTS[cmd]
            msg = self._build(msg_id) if msg_id in _ON_REQUEST else None
            if msg is None:
                return R.MAV_RESULT_DENIED
            if peer is not None:
                extra.append(Outgoing(peer, msg))
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_DO_CHANGE_SPEED:
            return self._change_speed_command(p)
        if cmd == R.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = int(p[0]), p[1]
            if msg_id not in _DEFAULT_INTERVALS:
                return R.MAV_RESULT_DENIED
            if interval_us == 0:
                self._intervals[msg_id] = _DEFAULT_INTERVALS[msg_id]
            elif interval_us < 0:
                self._intervals[msg_id] = 0.0
            else:
                self._intervals[msg_id] = max(interval_us * 1e-6, self.config.dt)
            self._next_due[msg_id] = self._sim_time
            return R.MAV_RESULT_ACCEPTED
        return R.MAV_RESULT_UNSUPPORTED


    def _change_speed_command(self, p: list[float]) -> int:
        """MAV_CMD_DO_CHANGE_SPEED as a command: the speed item's request, taken in the autopilot's
        ``speed_command_modes`` (ArduPlane: AUTO; PX4: any), FAILED otherwise or, where the autopilot says so, when
        it asks for no change; the mission's own DO_CHANGE_SPEED items still override it when flown."""
        autopilot = self.config.autopilot
        if self._mode not in autopilot.speed_command_modes:
            return mavlink2.MAV_RESULT_FAILED
        item = MissionItem(seq=0, frame=mavlink2.MAV_FRAME_MISSION, command=mavlink2.MAV_CMD_DO_CHANGE_SPEED,
                           param1=float(p[0]), param2=float(p[1]), param3=float(p[2]), param4=float(p[3]))
        if autopilot.speed_request(item) is None:
            return mavlink2.MAV_RESULT_FAILED if autopilot.refuses_idle_speed_command else \
                mavlink2.MAV_RESULT_ACCEPTED
        self._follower.change_speed(item)
        return mavlink2.MAV_RESULT_ACCEPTED


def _sim_ns(sim_time_s: float) -> int:
    """Simulated seconds as TIMESYNC's nanoseconds (never 0: a 0 tc1 would read as a request)."""
    return max(int(round(sim_time_s * 1e9)), 1)


def _with_time(state: FlightState, t: float) -> FlightState:
    """``state`` stamped with simulated time ``t`` (s)."""
    return state if state.time == t else replace(state, time=t)
