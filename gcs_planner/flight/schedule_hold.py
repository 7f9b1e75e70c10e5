"""Holding the schedule in flight: airspeed commands that bring the vehicle to each item at its planned time.

The timed mission tells the autopilot where to fly and at what airspeed; nothing on board knows the schedule.
The autopilot's own turns (its L1 guidance, its acceptance radii) take a little longer or shorter than the
plan's, and the wind is not the forecast, so the vehicle drifts off the schedule: on the 100-waypoint survey
ArduPlane arrives 5.6 s late at the end of 17 minutes, PX4 14.9 s early. A ground station that
sees the vehicle can take that back, as a time-on-target controller does:

* from the vehicle's position and ground speed (GLOBAL_POSITION_INT) and the item it flies to (MISSION_CURRENT)
  it predicts the arrival there (distance / ground speed) and compares it with the item's planned time
  (seconds since the launch, ``TimedMission.schedule``): the lateness;
* it asks for the airspeed the mission planned there scaled by ``1 + lateness / horizon_s`` (within
  +-``max_change``), with MAV_CMD_DO_CHANGE_SPEED (COMMAND_LONG, airspeed, throttle unchanged), at most once
  every ``period_s`` of vehicle time and only when the ask moves by ``min_step_m_s``;
* only on NAV_WAYPOINT items of the first pass that have a planned time: a loiter, a takeoff climb, an RTL, a
  DO_JUMP loop's second pass fly the mission's own airspeed again (asked for once on leaving).

ArduPlane takes the command in AUTO (``GCS_MAVLINK_Plane::handle_command_DO_CHANGE_SPEED``), PX4 in any mode
(``Navigator::run``); the mission's own DO_CHANGE_SPEED items still set the airspeed when they are flown, and
the next ask follows. A command lost on the link is replaced by the next one; after ``max_refusals`` refused
(COMMAND_ACK not ACCEPTED) the hold stops and says so.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.geodesy import EnuOrigin

if TYPE_CHECKING:
    from gcs_planner.planning import TimedMission


@dataclass(frozen=True)
class HoldOptions:
    """How the schedule is held (see the module docstring): s, fraction of the planned airspeed, m/s."""

    horizon_s: float = 10.0
    max_change: float = 0.15
    period_s: float = 1.0
    min_step_m_s: float = 0.1
    max_refusals: int = 3


@dataclass(frozen=True)
class HoldTarget:
    """One item the hold steers to: its planned time (s since the launch), ENU position (m) and the airspeed
    the mission flies there (m/s)."""

    planned_time_s: float
    xy: tuple[float, float]
    airspeed_m_s: float


@dataclass(frozen=True)
class HoldReport:
    """What the hold did in one flight: commands sent and refused, the largest change asked for (m/s, signed),
    and why it stopped holding (None if it held to the end)."""

    commands: int
    refused: int
    largest_change_m_s: float
    stopped: str | None = None


def hold_targets(timed: "TimedMission", origin: EnuOrigin, cruise_m_s: float) -> dict[int, HoldTarget]:
    """The items of ``timed`` (by index in its mission) the hold steers to, each with its target.

    ``cruise_m_s``: the airspeed before the first speed item. The airspeed at an item is the last DO_CHANGE_SPEED
    airspeed before it (as ``Autopilot.speed_request`` reads it)."""
    from mavlink_mission.autopilots import autopilot_named

    autopilot = autopilot_named(timed.autopilot)
    visits: dict[int, int] = {}
    for row in timed.visits:
        visits[row.seq] = max(visits.get(row.seq, 0), row.visit)
    airspeed = cruise_m_s
    targets = {}
    for row, item in zip(timed.schedule, timed.mission.items):
        request = autopilot.speed_request(item)
        if request is not None:
            airspeed = cruise_m_s if request.to_default else (request.airspeed_m_s or airspeed)
        if (item.command == mavlink2.MAV_CMD_NAV_WAYPOINT and row.planned_time_s is not None
                and row.lat_deg is not None and visits.get(row.seq, 1) == 1):
            east, north, _ = origin.point_to_enu(row.lat_deg, row.lon_deg, origin.alt_m)
            targets[row.seq] = HoldTarget(float(row.planned_time_s), (east, north), airspeed)
    return targets


def airspeed_ask(target: HoldTarget, since_launch_s: float, xy: tuple[float, float],
                 ground_speed_m_s: float, options: HoldOptions) -> tuple[float, float]:
    """(airspeed m/s to ask for, lateness s) for a vehicle at ``xy`` (ENU m) flying to ``target`` at
    ``ground_speed_m_s``, ``since_launch_s`` after the launch. Lateness > 0: late, so faster."""
    arrival = since_launch_s + math.dist(xy, target.xy) / max(ground_speed_m_s, 1.0)
    late = arrival - target.planned_time_s
    scale = 1.0 + max(-options.max_change, min(options.max_change, late / options.horizon_s))
    return round(target.airspeed_m_s * scale, 1), late


class ScheduleHold:
    """The in-flight controller (module docstring): ``step`` from the recording loop, ``__call__`` a message
    hook that counts refused speed commands. ``report()`` says what it did."""

    def __init__(self, targets: dict[int, HoldTarget], options: HoldOptions = HoldOptions()) -> None:
        self.targets = targets
        self.options = options
        self._next_s = -math.inf
        self._asked: float | None = None
        self._mission_airspeed: float | None = None
        self._commands = 0
        self._refused = 0
        self._largest = 0.0
        self._stopped: str | None = None

    def __call__(self, _conn: object, msg: object) -> None:
        if msg.get_type() == "COMMAND_ACK" and msg.command == mavlink2.MAV_CMD_DO_CHANGE_SPEED \
                and msg.result != mavlink2.MAV_RESULT_ACCEPTED:
            self._refused += 1
            if self._refused >= self.options.max_refusals and self._stopped is None:
                name = mavlink2.enums["MAV_RESULT"][msg.result].name if msg.result in \
                    mavlink2.enums["MAV_RESULT"] else str(msg.result)
                self._stopped = f"the vehicle refused {self._refused} speed commands ({name})"

    def due(self, now_s: float) -> bool:
        """Whether a command could be sent at vehicle time ``now_s`` (a period after the last; not stopped)."""
        return self._stopped is None and now_s >= self._next_s

    def step(self, conn, target_system: int, target_component: int, now_s: float, launch_s: float,
             seq: int | None, xy: tuple[float, float] | None, ground_speed_m_s: float) -> None:
        """One look at the flight at vehicle time ``now_s`` (launched at ``launch_s``), flying to item ``seq`` of
        the timed mission, at ``xy`` (ENU m) and ``ground_speed_m_s``; sends a command when one is due."""
        if not self.due(now_s) or seq is None or xy is None or not math.isfinite(launch_s):
            return
        target = self.targets.get(seq)
        if target is None:  # not an item the hold steers to: give back the mission's own airspeed, once
            if self._asked is not None and self._mission_airspeed is not None:
                self._send(conn, target_system, target_component, self._mission_airspeed, now_s)
                self._asked = None
            return
        ask, _ = airspeed_ask(target, now_s - launch_s, xy, ground_speed_m_s, self.options)
        self._mission_airspeed = target.airspeed_m_s
        flown = target.airspeed_m_s if self._asked is None else self._asked  # what the vehicle is asked now
        if abs(ask - flown) < self.options.min_step_m_s:
            return
        self._largest = max(self._largest, ask - target.airspeed_m_s, key=abs)
        self._send(conn, target_system, target_component, ask, now_s)
        self._asked = ask

    def _send(self, conn, target_system: int, target_component: int, airspeed_m_s: float, now_s: float) -> None:
        conn.mav.command_long_send(target_system, target_component, mavlink2.MAV_CMD_DO_CHANGE_SPEED, 0,
                                   0.0, float(airspeed_m_s), -1.0, 0.0, 0.0, 0.0, 0.0)
        self._commands += 1
        self._next_s = now_s + self.options.period_s

    def report(self) -> HoldReport:
        return HoldReport(commands=self._commands, refused=self._refused, largest_change_m_s=self._largest,
                          stopped=self._stopped)
