"""Recording a flight from telemetry: what a ground station sees of a mission being flown.

``record_flight(link, timeout_s=...)`` arms the vehicle, switches to its mission mode, starts the mission
(``start=False`` when the caller already did) and records, until the mission is complete:

- GLOBAL_POSITION_INT -> positions (converted once, at the end, to the local ENU frame of ``origin``, the
  vehicle's HOME_POSITION by default) and ground velocity, stamped with the vehicle's ``time_boot_ms``;
- ATTITUDE -> roll (rad), stamped with ``time_boot_ms``;
- VFR_HUD -> airspeed (m/s), stamped with the latest vehicle time seen (VFR_HUD carries none);
- MISSION_CURRENT and MISSION_ITEM_REACHED -> events stamped with the latest vehicle time seen;
- FENCE_STATUS (#162: breached now, breach count, type, time of the last breach) and STATUSTEXT (severity, text)
  -> what the vehicle says of its fence, stamped with the latest vehicle time seen.

All times are vehicle seconds since boot, so with the simulated vehicle they are simulated time whatever the
speedup. Messages are taken through the pymavlink connection's ``message_hooks``, so telemetry that arrives
while the link waits for a COMMAND_ACK (arming, mode change, start) is recorded too.

A vehicle that disarms once airborne before its mission is complete has crashed (the simulated vehicle does so
below home altitude, after a STATUSTEXT saying "Impact"); recording stops there, the log says ``crashed`` and
its end reason quotes the vehicle's last critical STATUSTEXT.

The mission is complete when the vehicle reports MISSION_STATE_COMPLETE in MISSION_CURRENT, or has reached
item ``until_seq`` (mission numbering, home excluded; default the last item). Recording goes on for ``tail_s``
more vehicle seconds so that the closest approach to the last waypoint (which a fly-through autopilot
reports a few metres early) is in the log. The loop is bounded by ``timeout_s`` of wall time.

The launch instant is estimated from the telemetry: the first sample moving faster than
``MOVING_SPEED_M_S``, moved back along its ground velocity to the last stationary sample
(``t_move - |p_move - p_still| / v_move``); a vehicle already moving when recording starts is taken to
have launched at its first sample.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.geodesy import EnuOrigin, geodetic_to_enu

if TYPE_CHECKING:
    from gcs_planner.flight.schedule_hold import ScheduleHold

MOVING_SPEED_M_S = 0.5
"""Ground speed (m/s) above which a position sample counts as moving (launch detection)."""
_RECORDED = frozenset({"GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "MISSION_CURRENT", "MISSION_ITEM_REACHED",
                       "HOME_POSITION", "FENCE_STATUS", "HEARTBEAT", "STATUSTEXT"})

ProgressCallback = Callable[[str], None]


@dataclass(frozen=True)
class FlightEvent:
    """A mission event: ``seq`` (mission numbering, home excluded) at vehicle time ``time_s`` (s since boot)."""

    time_s: float
    seq: int


@dataclass(frozen=True)
class FenceReport:
    """One FENCE_STATUS at vehicle time ``time_s``: ``breached`` now, ``breach_count`` so far, ``breach_type``
    (FENCE_BREACH), ``breach_time_s`` of the last breach (vehicle s since boot)."""

    time_s: float
    breached: bool
    breach_count: int
    breach_type: int
    breach_time_s: float


@dataclass(frozen=True)
class StatusText:
    """One STATUSTEXT at vehicle time ``time_s``: MAV_SEVERITY ``severity`` and its ``text``."""

    time_s: float
    severity: int
    text: str


@dataclass(frozen=True)
class FlightLog:
    """The recorded flight. Times are vehicle seconds since boot; positions ENU metres about ``origin``.

    Attributes:
        origin: geodetic origin of the ENU frame (the vehicle's home unless the caller gave one).
        position_time_s: (N,) sample times.
        position_enu_m: (N, 3) east, north, up (m).
        ground_velocity_m_s: (N, 2) ground velocity east, north (m/s).
        attitude_time_s: (M,) ATTITUDE times.
        roll_rad: (M,) roll (rad, MAVLink convention: right wing down positive).
        airspeed_time_s: (H,) VFR_HUD times (latest vehicle time at reception).
        airspeed_m_s: (H,) airspeed.
        reached: MISSION_ITEM_REACHED events in order of arrival.
        current: MISSION_CURRENT changes in order of arrival.
        launch_time_s: estimated launch instant (s since boot), NaN if the vehicle never moved.
        complete: whether the mission completed before the wall-clock timeout.
        crashed: the vehicle disarmed in flight before the mission was complete.
        end_reason: why recording stopped, in words.
        wall_time_s: wall-clock duration of the recording.
        messages: number of messages recorded.
        fence_reports: FENCE_STATUS messages in order of arrival.
        status_texts: STATUSTEXT messages in order of arrival.
        lost_messages: messages lost on the link while recording (gaps in the MAVLink sequence numbers): 0 on a
            link that delivered everything, so a measurement from a log with losses can be told apart.
    """

    origin: EnuOrigin
    position_time_s: np.ndarray
    position_enu_m: np.ndarray
    ground_velocity_m_s: np.ndarray
    attitude_time_s: np.ndarray
    roll_rad: np.ndarray
    airspeed_time_s: np.ndarray
    airspeed_m_s: np.ndarray
    reached: tuple[FlightEvent, ...]
    current: tuple[FlightEvent, ...]
    launch_time_s: float
    complete: bool
    end_reason: str
    wall_time_s: float
    messages: int
    fence_reports: tuple[FenceReport, ...] = ()
    status_texts: tuple[StatusText, ...] = ()
    lost_messages: int = 0
    crashed: bool = False

    @property
    def last_time_s(self) -> float:
        """Time of the last position sample (s since boot), NaN without samples."""
        return float(self.position_time_s[-1]) if self.position_time_s.size else math.nan


@dataclass
class _Recorder:
    """Accumulates telemetry from one vehicle (message hook); converted into a FlightLog by ``log``."""

    system_id: int
    component_id: int
    seq_offset: int  # 1 for a vehicle that keeps home at seq 0 (ArduPilot)
    origin: EnuOrigin | None
    geo: list = field(default_factory=list)  # (t, lat_deg, lon_deg, alt_m, ve, vn)
    attitude: list = field(default_factory=list)  # (t, roll)
    airspeed: list = field(default_factory=list)  # (t, airspeed)
    reached: list = field(default_factory=list)
    current: list = field(default_factory=list)
    fence: list = field(default_factory=list)
    texts: list = field(default_factory=list)
    vehicle_time_s: float = math.nan
    mission_state_complete: bool = False
    messages: int = 0
    airborne: bool = False
    armed: bool | None = None
    armed_seen: bool = False  # a HEARTBEAT said armed: a later disarmed one is a change, not a stale report
    alarm: str | None = None  # the vehicle's last STATUSTEXT of severity CRITICAL or worse

    def __call__(self, _conn: object, msg: object) -> None:
        kind = msg.get_type()
        if kind not in _RECORDED or msg.get_srcSystem() != self.system_id \
                or msg.get_srcComponent() != self.component_id:
            return
        self.messages += 1
        if kind == "GLOBAL_POSITION_INT":
            t = msg.time_boot_ms * 1e-3
            self.vehicle_time_s = t
            _add_sample(self.geo, (t, msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, msg.vy * 1e-2, msg.vx * 1e-2))
            self.airborne = self.airborne or math.hypot(msg.vx, msg.vy) * 1e-2 > MOVING_SPEED_M_S
        elif kind == "ATTITUDE":
            t = msg.time_boot_ms * 1e-3
            self.vehicle_time_s = t
            _add_sample(self.attitude, (t, float(msg.roll)))
        elif kind == "VFR_HUD":
            self.airspeed.append((self.vehicle_time_s, float(msg.airspeed)))
        elif kind == "MISSION_ITEM_REACHED":
            self.reached.append(FlightEvent(self.vehicle_time_s, int(msg.seq) - self.seq_offset))
        elif kind == "MISSION_CURRENT":
            seq = int(msg.seq) - self.seq_offset
            if not self.current or self.current[-1].seq != seq:
                self.current.append(FlightEvent(self.vehicle_time_s, seq))
            state = getattr(msg, "mission_state", 0)
            self.mission_state_complete = state == mavlink2.MISSION_STATE_COMPLETE
        elif kind == "FENCE_STATUS":
            self.fence.append(FenceReport(self.vehicle_time_s, bool(msg.breach_status), int(msg.breach_count),
                                          int(msg.breach_type), msg.breach_time * 1e-3))
        elif kind == "HEARTBEAT":
            self.armed = bool(msg.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
            self.armed_seen = self.armed_seen or self.armed
        elif kind == "STATUSTEXT":
            text = (msg.text.decode("ascii", "replace") if isinstance(msg.text, bytes) else str(msg.text)).rstrip("\x00")
            self.texts.append(StatusText(self.vehicle_time_s, int(msg.severity), text))
            if msg.severity <= mavlink2.MAV_SEVERITY_CRITICAL:
                self.alarm = text
        elif kind == "HOME_POSITION" and self.origin is None:
            self.origin = EnuOrigin(msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)

    def crashed(self) -> bool:
        """Disarmed after it was seen armed and airborne, with the mission not complete."""
        return self.airborne and self.armed_seen and self.armed is False and not self.mission_state_complete

    def launched(self) -> bool:
        return any(math.hypot(row[4], row[5]) > MOVING_SPEED_M_S for row in self.geo[-3:])

    def log(self, complete: bool, end_reason: str, wall_time_s: float, lost_messages: int = 0,
            crashed: bool = False) -> FlightLog:
        geo = np.asarray(self.geo, dtype=float).reshape(-1, 6)
        origin = self.origin
        if origin is None:
            origin = EnuOrigin(*geo[0, 1:4]) if geo.size else EnuOrigin(0.0, 0.0, 0.0)
        east, north, up = geodetic_to_enu(geo[:, 1], geo[:, 2], geo[:, 3], origin)
        enu = np.column_stack([east, north, up]).reshape(-1, 3)
        att = np.asarray(self.attitude, dtype=float).reshape(-1, 2)
        hud = np.asarray(self.airspeed, dtype=float).reshape(-1, 2)
        return FlightLog(
            origin=origin, position_time_s=geo[:, 0].copy(), position_enu_m=enu,
            ground_velocity_m_s=geo[:, 4:6].copy(), attitude_time_s=att[:, 0].copy(), roll_rad=att[:, 1].copy(),
            airspeed_time_s=hud[:, 0].copy(), airspeed_m_s=hud[:, 1].copy(), reached=tuple(self.reached),
            current=tuple(self.current), launch_time_s=launch_time(geo[:, 0], enu[:, :2], geo[:, 4:6]),
            complete=complete, end_reason=end_reason, wall_time_s=wall_time_s, messages=self.messages,
            fence_reports=tuple(self.fence), status_texts=tuple(self.texts),
            lost_messages=lost_messages, crashed=crashed,
        )


def _add_sample(samples: list, row: tuple) -> None:
    """Append ``row`` (time first) to ``samples``; a row stamped with the same time as the last one replaces it
    (the state changed within that millisecond: a launch's first sample after the tube's last)."""
    if samples and samples[-1][0] == row[0]:
        samples[-1] = row
    else:
        samples.append(row)


def launch_time(times_s: np.ndarray, positions_m: np.ndarray, velocities_m_s: np.ndarray) -> float:
    """Launch instant (s) from position samples: times (N,), positions (N, 2) m, ground velocities (N, 2) m/s.

    The first sample faster than MOVING_SPEED_M_S, moved back to the last stationary sample before it at its
    own ground speed (and not before that sample); the first sample's time if the vehicle was already moving;
    NaN if it never moved.
    """
    speed = np.hypot(velocities_m_s[:, 0], velocities_m_s[:, 1]) if len(times_s) else np.zeros(0)
    moving = np.flatnonzero(speed > MOVING_SPEED_M_S)
    if moving.size == 0:
        return math.nan
    i = int(moving[0])
    if i == 0:
        return float(times_s[0])
    travelled = float(np.hypot(*(positions_m[i] - positions_m[i - 1])))
    return float(max(times_s[i] - travelled / speed[i], times_s[i - 1]))


def _done(rec: _Recorder, until_seq: int | None, until_count: int = 1) -> bool:
    if not rec.launched() and not rec.reached:
        return False
    if rec.mission_state_complete:
        return True
    if until_seq is None:
        return False
    if until_count > 1:
        return sum(1 for ev in rec.reached if ev.seq == until_seq) >= until_count
    return any(ev.seq >= until_seq for ev in rec.reached)


def record_flight(link, *, timeout_s: float, until_seq: int | None = None, until_count: int = 1,
                  start: bool = True, origin: EnuOrigin | None = None, tail_s: float = 2.0,
                  endless: str | None = None, progress: ProgressCallback | None = None,
                  hold: "ScheduleHold | None" = None) -> FlightLog:
    """Arm, set the mission mode and start (unless ``start`` is False), then record until the mission is complete.

    ``link`` is a :class:`gcs_planner.link.VehicleLink` with the mission already uploaded. ``until_seq``: the
    item (mission numbering, home excluded) whose MISSION_ITEM_REACHED ends the mission, default the last one
    (from MISSION_CURRENT's total), its ``until_count``-th report for an item flown in a DO_JUMP loop; a
    MISSION_STATE_COMPLETE report also ends it. ``tail_s``: vehicle seconds
    recorded after completion. ``endless``: why the mission never ends (a loop forever, a LOITER_UNLIM): the
    flight is then recorded for its scheduled first pass and the log says so. ``timeout_s``: wall-clock bound
    of the whole call (the log then says ``complete=False``). Link errors (a refused arm, a lost link) propagate.
    ``hold``: a ``schedule_hold.ScheduleHold`` that steers the airspeed to the schedule while the mission runs.
    """
    conn = link.connection
    info = link.info
    rec = _Recorder(info.system_id, info.component_id, 1 if info.home_at_seq0 else 0, origin)
    started = time.monotonic()
    deadline = started + timeout_s
    lost_before = getattr(conn, "mav_loss", 0)
    conn.message_hooks.append(rec)
    steer = None
    if hold is not None:
        conn.message_hooks.append(hold)
        steer = _holding(rec, hold, conn, info.system_id, info.component_id)
    try:
        _pump(conn, rec, until=lambda: bool(rec.geo), deadline=min(deadline, started + 5.0))
        if start:
            link.arm()
            link.set_auto_mode()
            link.start_mission()
            if progress:
                progress("armed, AUTO, mission started")

        def finished() -> bool:
            last = until_seq
            if last is None:
                total = _mission_total(conn, info.system_id)
                last = None if total is None else total - 1
            return rec.crashed() or _done(rec, last, until_count if until_seq is not None else 1)

        complete = _pump(conn, rec, until=finished, deadline=deadline, tick=steer)
        crashed = rec.crashed()
        complete = complete and not crashed
        if crashed:
            said = f": vehicle said {rec.alarm!r}" if rec.alarm else ""
            reason = f"crashed (disarmed in flight before the mission was complete){said}"
        elif not complete:
            reason = f"timed out after {timeout_s:.1f} s (wall)"
        elif endless is not None:
            reason = f"scheduled first pass flown; the mission never ends ({endless})"
        else:
            reason = "mission complete"
        if complete:
            end_vehicle_time = rec.vehicle_time_s + tail_s
            _pump(conn, rec, until=lambda: rec.vehicle_time_s >= end_vehicle_time, deadline=deadline)
        if progress:
            progress(reason)
        return rec.log(complete, reason, time.monotonic() - started, getattr(conn, "mav_loss", 0) - lost_before,
                       crashed=crashed)
    finally:
        conn.message_hooks.remove(rec)
        if hold is not None:
            conn.message_hooks.remove(hold)


def _holding(rec: _Recorder, hold: "ScheduleHold", conn, system_id: int, component_id: int) -> Callable[[], None]:
    """The recording loop's look at the flight for ``hold``: the launch instant (once the vehicle moves), the
    latest position in ENU, its ground speed and the item flown to."""
    launch = [math.nan]

    def tick() -> None:  # after every message: nothing is worked out until a command could be due
        if not rec.geo or rec.origin is None or not hold.due(rec.geo[-1][0]):
            return
        if not math.isfinite(launch[0]):
            if not rec.launched():
                return
            geo = np.asarray(rec.geo, dtype=float)
            enu = np.array([rec.origin.point_to_enu(lat, lon, alt)[:2] for _, lat, lon, alt, _, _ in rec.geo])
            launch[0] = launch_time(geo[:, 0], enu, geo[:, 4:6])
        t, lat, lon, alt, ve, vn = rec.geo[-1]
        east, north, _ = rec.origin.point_to_enu(lat, lon, alt)
        seq = rec.current[-1].seq if rec.current else None
        hold.step(conn, system_id, component_id, t, launch[0], seq, (east, north), math.hypot(ve, vn))

    return tick


def _mission_total(conn, system_id: int) -> int | None:
    """The item count the vehicle last reported in MISSION_CURRENT, or None.

    The MAVLink spec (MISSION_CURRENT.total) excludes a home the autopilot keeps at seq 0, so the last item is
    ``total - 1`` in mission numbering on every autopilot (ArduPilot: wire seq ``total``; PX4: ``total - 1``).
    """
    state = conn.sysid_state.get(system_id)
    msg = state.messages.get("MISSION_CURRENT") if state is not None else None
    total = getattr(msg, "total", 0) if msg is not None else 0
    return int(total) if total and total != 0xFFFF else None


def _pump(conn, rec: _Recorder, *, until: Callable[[], bool], deadline: float,
          tick: Callable[[], None] | None = None) -> bool:
    """Read messages (recorded by the hook) until ``until()`` or ``deadline`` (monotonic s); True if ``until``.

    Sends the ground station's 1 Hz HEARTBEAT meanwhile, and calls ``tick()`` after each read.
    """
    next_heartbeat = 0.0
    while True:
        if until():
            return True
        now = time.monotonic()
        if now >= deadline:
            return False
        if now >= next_heartbeat:
            conn.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                                    mavlink2.MAV_STATE_ACTIVE)
            next_heartbeat = now + 1.0
        conn.recv_match(blocking=True, timeout=min(0.05, max(deadline - now, 0.001)))
        if tick is not None:
            tick()
