"""From a MAVLink mission to solver problems: one ``WaypointProblem`` per run of consecutive NAV_WAYPOINT items.

What a run is
    A run is a maximal sequence of NAV_WAYPOINT items between other navigation items (takeoff, loiter, land,
    RTL, any ``MAV_CMD_NAV_*`` but NAV_WAYPOINT) or the start of the mission. Two DO items also end a run,
    because a constant-speed problem cannot hold what they do: DO_CHANGE_SPEED (the next run flies at the new
    speed) and DO_JUMP (after the jump the vehicle flies straight to the jump target, not to the next item).
    Every other DO/condition item inside a run is transparent (kept in order by ``timed_mission``).

Start state
    Where and on what course the vehicle is when the run begins, as its autopilot flies what comes before
    (``gcs_planner.planning.passages``, one model per kind of item): home or the vehicle's live position
    (:class:`VehicleStart`); the end of a takeoff's straight climb-out (ArduPlane climbs on its heading and
    ignores the takeoff's position, PX4 climbs toward it; V * altitude / ``climb_rate_m_s`` on); the point
    where the vehicle leaves a loiter circle, on its tangent (ArduPlane once lined up with the next waypoint);
    home after an RTL; a land or other positioned item's position; the previous run's last waypoint, on its
    final course, when a DO item split the runs. Without a known course (home, no takeoff) the run starts
    toward its first waypoint.

Autopilot
    Items are read as the options' autopilot stores them (``MissionRoute.stored``): its loiter radius where an
    item gives none, its reading of DO_CHANGE_SPEED (ArduPlane's ground-speed type is a minimum ground speed:
    max(airspeed, that) in still air), its loiter exit. An item the autopilot would refuse is a PlanningError.

Target
    The target must be *met*, not approached by the soft terminal cost. The run's last waypoint is therefore
    appended to the problem's waypoints (an exact constraint of C-PDDP, met to the solver's 1 mm tolerance) and the
    problem's soft terminal target is put ``EXTENSION_S`` seconds of flight beyond it along the last leg's
    course. The short extension segment makes the path arrive at the last waypoint nearly along the last leg's
    course (what the issue asks for), without the ill-conditioning of a huge terminal weight and without
    forcing the heading exactly. The extension is not part of the mission: ``timed_mission`` drops it.

Time bounds and discretization (per segment j of straight length d_j, speed V, lateral limit a)
    lower d_j / V (nothing is faster than the straight line); upper d_j / V + 2 pi V / a + ``TIME_MARGIN_S``
    (room for one full turn); guess d_j / V + |turn| V / a (the turn into the leg at the maximum turn rate).
    One node count n for all segments (the solver's contract): n = ceil(max guess / time_step_s), so that no
    segment's step exceeds about ``time_step_s`` at its guess.

Fence
    The mission's fence (``gcs_planner.planning.fencing``) is a constraint of every run's problem, with the
    options' margin; a waypoint outside it or within the margin, or a run starting outside it, is refused
    (PlanningError naming the item and the zone), and the soft terminal target is brought back toward the last
    waypoint until the stretch to it keeps the margin.

Refused, never changed
    Consecutive positions (start included) closer than ``MIN_SEPARATION_M``, waypoints without a usable global
    position, a run with no known start position: ``PlanningError`` naming the items as the user's file numbers
    them (``Mission.number``: a .plan's or a WPL file's home row is 0).

The route
    ``route_mission`` returns a :class:`MissionRoute`: the runs and, for every item of the mission, what the
    timed mission and its schedule need to know of it (a :class:`RoutedItem`: whether it is navigation, where
    the vehicle flies for it, the airspeed in effect, how the autopilot flies it outside the runs (its
    motion, and the passage of the mission's first pass), which run and leg it ends). The conversion back to a
    mission and its schedule read only the route and the solutions.

Units: SI inside (m, s, rad); degrees only where the mission carries them. Geodesy by
``gcs_planner.planning.geodesy`` with the origin at home (or, without home, the vehicle position or the first
positioned item).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_planner.missions import Mission, MissionItem
from gcs_planner.planning.errors import PlanningError
from gcs_planner.planning.fencing import (PlannedFence, check_waypoint, fenced_extension, mission_fence,
                                          solver_zones, start_margins, unplanned_notes)
from gcs_planner.planning.geodesy import geodetic_to_xy, item_xy
from gcs_planner.planning.options import DEFAULT_SPEED_M_S, PlanningOptions
from gcs_planner.planning.passages import Circle, GoTo, Loiter, Motion, Passage, Takeoff, fly_passage
from mavlink_mission.autopilots import ARDUPLANE, Autopilot, ItemRefused
from mavlink_mission.frames import AMSL_FRAMES, RELATIVE_ALT_FRAMES, TERRAIN_FRAMES
from mavlink_mission.geodesy import EnuOrigin, wrap_angle
from mavlink_mission.item import MAV_CMD
from solver import WaypointProblem
from solver.problem import MAX_WIND_FRACTION
from solver.wind import air_heading_for_course, ground_speed_along

MIN_SEPARATION_M = 1.0
"""Consecutive positions closer than this (m) are refused: no fixed-wing turns through them sensibly."""
EXTENSION_S = 1.0
"""The soft terminal target lies this many seconds of flight beyond the run's last waypoint."""
TIME_MARGIN_S = 2.0
"""Added to each segment's upper time bound beyond the straight flight plus one full turn (s)."""
LAND_ACCEPTANCE_M = 5.0
"""A NAV_LAND's approach point counts as reached this close (m), before the descent."""

NAV_WAYPOINT = mavlink2.MAV_CMD_NAV_WAYPOINT
DO_CHANGE_SPEED = mavlink2.MAV_CMD_DO_CHANGE_SPEED
DO_JUMP = mavlink2.MAV_CMD_DO_JUMP
RETURN_TO_LAUNCH = mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH
TAKEOFF = mavlink2.MAV_CMD_NAV_TAKEOFF

POSITIONED_NAV_COMMANDS = frozenset({
    mavlink2.MAV_CMD_NAV_WAYPOINT, mavlink2.MAV_CMD_NAV_LOITER_UNLIM, mavlink2.MAV_CMD_NAV_LOITER_TURNS,
    mavlink2.MAV_CMD_NAV_LOITER_TIME, mavlink2.MAV_CMD_NAV_LAND, mavlink2.MAV_CMD_NAV_TAKEOFF,
    mavlink2.MAV_CMD_NAV_LOITER_TO_ALT, mavlink2.MAV_CMD_NAV_SPLINE_WAYPOINT, mavlink2.MAV_CMD_NAV_VTOL_TAKEOFF,
    mavlink2.MAV_CMD_NAV_VTOL_LAND, mavlink2.MAV_CMD_NAV_PAYLOAD_PLACE,
})
"""Navigation commands whose x/y (when not 0/0) is a place the vehicle flies to."""


@dataclass(frozen=True)
class VehicleStart:
    """The vehicle's live state the mission is planned from instead of home.

    ``position_deg``: (latitude, longitude) in degrees, None to start at home; ``course_rad``: course over
    ground (rad, CCW from east), None if unknown (then toward the first waypoint).
    """

    position_deg: tuple[float, float] | None = None
    course_rad: float | None = None


@dataclass(frozen=True)
class PlannedRun:
    """One run of NAV_WAYPOINT items and the solver problem that plans it.

    Attributes:
        problem: the WaypointProblem. Its waypoints are the run's waypoints in order, the last one being the
            run's target; its soft terminal target lies ``extension_m`` beyond (see the module docstring).
        waypoint_items: Mission.items indices of the run's waypoints, in order; the last is the target.
        start_item: index of the item the run starts at (a navigation item or the previous run's last
            waypoint), or None when it starts at home / the vehicle's position.
        start_label: the start in words ("home", "vehicle position", "item 4").
        origin: the ENU origin of every position in ``problem`` (home).
        leg_start_alts_m: altitude the vehicle holds at the start of each leg, in the frame of the waypoint
            ending that leg (m), shape (W,); None where it cannot be known in that frame (then the leg holds
            its end waypoint's altitude).
        waypoint_alts_m: altitude z of each waypoint item in its own frame (m), shape (W,).
        waypoint_frames: MAV_FRAME of each waypoint item.
        speed_m_s: airspeed of the run (m/s).
        speed_source: where the speed came from ("DO_CHANGE_SPEED item 3", "cruise speed", "default", ...).
        extension_m: distance of the soft terminal target beyond the last waypoint (m).
        final_course_rad: the ground course of the last leg's chord (rad), which the run ends on (the
            problem's target heading is the air heading that holds it in the wind).
        run_out: the timed mission adds a waypoint at the soft terminal target, after the last waypoint. For an
            autopilot that takes a waypoint at its controller's switch distance (PX4's fixed wing, whatever
            the item's radius) and a run that ends before a loiter, a land, an RTL, a DO_JUMP or the mission's end: the
            vehicle then flies on through the last waypoint, on the plan's course, instead of turning toward
            what follows an L1 distance early (on the paper's scenario 2 it missed the last waypoint by 28 m).
    """

    problem: WaypointProblem
    waypoint_items: tuple[int, ...]
    start_item: int | None
    start_label: str
    origin: EnuOrigin
    leg_start_alts_m: tuple[float | None, ...]
    waypoint_alts_m: tuple[float, ...]
    waypoint_frames: tuple[int, ...]
    speed_m_s: float
    speed_source: str
    extension_m: float
    final_course_rad: float = 0.0
    run_out: bool = False

    @property
    def start_alt_m(self) -> float | None:
        """Altitude of the run's start in the frame of its first waypoint (m), None if not known."""
        return self.leg_start_alts_m[0]

    @property
    def target_item(self) -> int:
        """Mission.items index of the run's target (its last waypoint)."""
        return self.waypoint_items[-1]

    @property
    def num_legs(self) -> int:
        """Legs of the run: start -> first waypoint, ..., -> target (the extension is not a leg)."""
        return len(self.waypoint_items)

    @property
    def turn_radius_m(self) -> float:
        """The vehicle's minimum turn radius V^2 / a_max on this run (m)."""
        return self.speed_m_s**2 / self.problem.accel_limit_m_s2

    def leg_nodes(self, leg: int) -> tuple[int, int]:
        """First and last node index of ``leg`` (0-based) in the solution's states."""
        n = self.problem.nodes_per_segment
        return leg * n, (leg + 1) * n

    @property
    def last_waypoint_node(self) -> int:
        """Node index of the target waypoint; nodes after it belong to the extension."""
        return self.num_legs * self.problem.nodes_per_segment


@dataclass(frozen=True)
class RoutedItem:
    """What the planner knows of one item of the mission (index as Mission.items).

    Attributes:
        index: the item's index in Mission.items.
        navigation: a MAV_CMD_NAV_* item (the vehicle flies or executes it as a navigation step).
        position_xy: where the vehicle flies for it, ENU metres (its position; home for RTL), None otherwise.
        speed_m_s: airspeed in effect while flying toward it (m/s).
        motion: how the autopilot flies it when it is a navigation item outside the runs (a takeoff, loiter,
            straight approach; ``gcs_planner.planning.passages``), None otherwise.
        passage: that motion flown from where the vehicle is on the mission's first pass, None if unknown.
        run: index of the run whose waypoint it is, None if it is not a run waypoint.
        leg: index of the leg of that run it ends, None if it is not a run waypoint.
    """

    index: int
    navigation: bool
    position_xy: tuple[float, float] | None
    speed_m_s: float
    motion: Motion | None = None
    passage: Passage | None = None
    run: int | None = None
    leg: int | None = None


@dataclass(frozen=True)
class MissionRoute:
    """A mission read for planning: its runs and, item by item, what the schedule needs to know.

    Attributes:
        mission: the mission as given.
        stored: its items as the options' autopilot stores them (what the vehicle holds and flies).
        origin: the ENU origin (home, else the vehicle position, else the first positioned item); None when
            the mission has no position at all.
        start_xy: where the vehicle starts the mission (ENU m; home or its live position), None if unknown.
        start_course_rad: its course then (rad, CCW from east) as given, None if it was not.
        launch_course_rad: the course the plan assumes at the start: the given one, else the one it chose
            (toward the first waypoint, or a takeoff's climb-out toward what follows); None if it needed none.
        cruise_m_s: the airspeed the vehicle flies until a speed item changes it (its own cruise speed).
        items: one RoutedItem per Mission.items entry, in order.
        runs: the planned runs, in mission order.
        options: what it was planned with (the autopilot settled).
        notes: what the route changed to suit the autopilot (items moved to the frame it takes them in), and
            runs whose start lies within the fence margin.
        fence: the mission's fence in the ENU plane of ``origin`` and the margin the runs keep.
    """

    mission: Mission
    stored: tuple[MissionItem, ...]
    origin: EnuOrigin | None
    start_xy: tuple[float, float] | None
    start_course_rad: float | None
    launch_course_rad: float | None
    cruise_m_s: float
    items: tuple[RoutedItem, ...]
    runs: tuple[PlannedRun, ...]
    options: PlanningOptions
    notes: tuple[str, ...] = ()
    fence: PlannedFence = PlannedFence()


# --------------------------------------------------------------------------------------------- geometry


def origin_of(mission: Mission, vehicle_position: tuple[float, float] | None = None) -> EnuOrigin:
    """The ENU origin: home; without home the vehicle position, else the first positioned item.

    The origin's altitude is home's (0 if unknown); horizontal conversions are made at that height.
    """
    home = mission.home
    if home is not None and home.is_global and (home.x, home.y) != (0, 0):
        alt = home.z if math.isfinite(home.z) else 0.0
        return EnuOrigin(home.x / 1e7, home.y / 1e7, float(alt))
    if vehicle_position is not None:
        return EnuOrigin(float(vehicle_position[0]), float(vehicle_position[1]), 0.0)
    for item in mission.items:
        if has_position(item):
            return EnuOrigin(item.x / 1e7, item.y / 1e7, 0.0)
    raise PlanningError("mission has no home and no item with a position: nothing to plan from")


def has_position(item: MissionItem) -> bool:
    """True for a navigation item with a global position the vehicle flies to (x/y not both 0)."""
    return item.command in POSITIONED_NAV_COMMANDS and item.is_global and (item.x, item.y) != (0, 0)


def is_navigation(item: MissionItem) -> bool:
    """True for a MAV_CMD_NAV_* item (which the vehicle flies or executes as a navigation step)."""
    entry = MAV_CMD.get(item.command)
    return entry is not None and entry.name.startswith("MAV_CMD_NAV_")


def course_between(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Course angle (rad, CCW from east) from point a to point b (metres)."""
    return math.atan2(b[1] - a[1], b[0] - a[0])


def ground_speed_or_refuse(course_rad: float, speed_m_s: float, wind_m_s: tuple[float, float], what: str) -> float:
    """Ground speed (m/s) along ``course_rad`` at airspeed ``speed_m_s`` in ``wind_m_s``
    (``solver.wind.ground_speed_along``); PlanningError naming ``what`` when the wind does not let the vehicle
    hold that course or make progress along it."""
    try:
        return ground_speed_along(course_rad, speed_m_s, wind_m_s)
    except ValueError:
        wind = math.hypot(*wind_m_s)
        raise PlanningError(f"{what}: a {wind:.1f} m/s wind leaves no ground speed along it at {speed_m_s:g} m/s "
                            "airspeed; fly faster or another day") from None


def segment_timing(
    points: np.ndarray, start_course_rad: float, speed_m_s: float, accel_limit_m_s2: float,
    wind_m_s: tuple[float, float] = (0.0, 0.0), labels: Sequence[str] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-segment time guess (S,) and bounds (S, 2), seconds, for the polyline ``points`` (S+1, 2) metres.

    With g the ground speed along the chord in ``wind_m_s`` (V in still air): lower = d/g; upper = d/g +
    (2 pi V/a + TIME_MARGIN_S) V / (V - |w|) (one full turn in the air, with room for the drift it adds);
    guess = d/g + |turn into the segment| V/a. ``labels`` name the segments' ends in a refusal.
    """
    legs = np.diff(points, axis=0)
    dist = np.hypot(legs[:, 0], legs[:, 1])
    courses = np.arctan2(legs[:, 1], legs[:, 0])
    previous = np.concatenate([[start_course_rad], courses[:-1]])
    turns = np.abs(wrap_angle(courses - previous))
    turn_time = speed_m_s / accel_limit_m_s2
    ground = np.array([
        ground_speed_or_refuse(float(c), speed_m_s, wind_m_s,
                               f"the leg from {labels[k]} to {labels[k + 1]}" if labels is not None and
                               k + 1 < len(labels) else f"segment {k}")
        for k, c in enumerate(courses)])
    lower = dist / ground
    drift = speed_m_s / (speed_m_s - math.hypot(*wind_m_s))
    upper = lower + (2.0 * math.pi * turn_time + TIME_MARGIN_S) * drift
    guess = np.minimum(lower + turns * turn_time, upper)
    return guess, np.column_stack([lower, upper])


# --------------------------------------------------------------------------------------------- speed


def speed_change(item: MissionItem, default_speed_m_s: float, autopilot: Autopilot = ARDUPLANE,
                 airspeed_m_s: float | None = None) -> float | None:
    """The speed (m/s) flown after a DO_CHANGE_SPEED ``item`` (as ``autopilot`` stores it), None if unchanged.

    The autopilot's reading of the request (``Autopilot.speed_request``): an airspeed target, back to the
    default (speed -2), or ArduPlane's ground-speed type, a *minimum* ground speed: in still air the vehicle
    then flies max(airspeed, that minimum), ``airspeed_m_s`` being the airspeed target in effect.
    """
    request = autopilot.speed_request(item)
    if request is None:
        return None
    if request.to_default:
        return default_speed_m_s
    if request.airspeed_m_s is not None:
        return float(request.airspeed_m_s)
    if request.min_groundspeed_m_s is not None:
        current = default_speed_m_s if airspeed_m_s is None else airspeed_m_s
        return max(float(request.min_groundspeed_m_s), current)
    return None


def default_speed(mission: Mission, speed_m_s: float | None) -> tuple[float, str]:
    """The speed flown before any DO_CHANGE_SPEED: ``speed_m_s``, else the mission's cruise speed, else 30 m/s."""
    if speed_m_s is not None:
        return float(speed_m_s), "given speed"
    if mission.cruise_speed is not None and math.isfinite(mission.cruise_speed) and mission.cruise_speed > 0.0:
        return float(mission.cruise_speed), "mission cruise speed"
    return DEFAULT_SPEED_M_S, "vehicle default"


def flyable_speed(speed_m_s: float, source: str, airspeed_range_m_s: tuple[float, float]) -> tuple[float, str]:
    """``speed_m_s`` clamped into the vehicle's ``airspeed_range_m_s``, with ``source`` saying so if it was."""
    low, high = airspeed_range_m_s
    if speed_m_s < low:
        return low, f"{source} asks {speed_m_s:g} m/s, raised to the vehicle's minimum airspeed"
    if speed_m_s > high:
        return high, f"{source} asks {speed_m_s:g} m/s, lowered to the vehicle's maximum airspeed"
    return speed_m_s, source


def speeds_in_effect(mission: Mission, options: PlanningOptions = PlanningOptions(),
                     stored: Sequence[MissionItem] | None = None) -> list[float]:
    """Airspeed (m/s) in effect while flying towards each item (index as Mission.items), in mission order.

    ``stored``: the items as the options' autopilot stores them (default: stored here). DO jumps are not
    followed: the speed after a DO_CHANGE_SPEED holds for every later item. Speeds are those the vehicle
    flies (clamped into the options' airspeed range).
    """
    autopilot = options.autopilot_model
    items = stored if stored is not None else autopilot.stored_mission(mission.items)
    base, _ = default_speed(mission, options.speed_m_s)
    speed, _ = flyable_speed(base, "", options.airspeed_range_m_s)
    speeds = []
    for item in items:
        speeds.append(speed)
        change = speed_change(item, base, autopilot, speed)
        if change is not None:
            speed, _ = flyable_speed(change, "", options.airspeed_range_m_s)
    return speeds


# --------------------------------------------------------------------------------------------- timing of items


def takeoff_climb_s(item: MissionItem, home: MissionItem | None, climb_rate_m_s: float) -> float:
    """Seconds a NAV_TAKEOFF ``item`` climbs from the ground: its altitude above home / ``climb_rate_m_s``.

    0 when its altitude above home cannot be known (an AMSL takeoff without a home)."""
    height = altitude_in_frame((float(item.z), item.frame), mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT, home)
    if height is None or not math.isfinite(height):
        return 0.0
    return max(height, 0.0) / climb_rate_m_s


def loiter_motion(stored: MissionItem, center_xy: tuple[float, float], speed_m_s: float, autopilot: Autopilot,
                  next_xy: tuple[float, float] | None, climb_s: float = 0.0) -> Loiter:
    """How ``autopilot`` flies the loiter ``stored`` (as it stores it) centred at ``center_xy``.

    The circle is the autopilot's (``Autopilot.loiter_circle``: radius 0 is its default, WP_LOITER_RAD 60 m
    on ArduPlane, NAV_LOITER_RAD 80 m on PX4); the hold is the turns (param1, 2 pi r N of arc at
    ``speed_m_s`` over the ground), the time (param1 s), None for LOITER_UNLIM; a loiter to altitude holds until its climb of
    ``climb_s`` is over.
    """
    radius, direction = autopilot.loiter_circle(stored)
    circle = Circle(center=center_xy, radius_m=radius, direction=direction)
    command = stored.command
    turns = 0.0
    if command == mavlink2.MAV_CMD_NAV_LOITER_UNLIM:
        hold: float | None = None
    elif command == mavlink2.MAV_CMD_NAV_LOITER_TURNS:
        turns = max(float(stored.param1), 0.0) if math.isfinite(stored.param1) else 0.0
        hold = 0.0
    elif command == mavlink2.MAV_CMD_NAV_LOITER_TIME:
        hold = max(float(stored.param1), 0.0) if math.isfinite(stored.param1) else 0.0
    else:
        hold = 0.0
    return Loiter(circle=circle, hold_s=hold, exit_on_heading=autopilot.loiter_exit_on_heading(stored),
                  next_xy=next_xy, climb_s=max(climb_s, 0.0) if command == mavlink2.MAV_CMD_NAV_LOITER_TO_ALT else 0.0,
                  hold_turns=turns)


LOITER_COMMANDS = frozenset({mavlink2.MAV_CMD_NAV_LOITER_UNLIM, mavlink2.MAV_CMD_NAV_LOITER_TURNS,
                             mavlink2.MAV_CMD_NAV_LOITER_TIME, mavlink2.MAV_CMD_NAV_LOITER_TO_ALT})
"""The loiters: flown as :class:`gcs_planner.planning.passages.Loiter`."""


# --------------------------------------------------------------------------------------------- runs


@dataclass
class _Cursor:
    """Where the vehicle is before the next item: ENU position, known course, altitude reference, label."""

    xy: tuple[float, float] | None
    course: float | None
    alt: tuple[float, int] | None  # (z, frame) of the last altitude set
    item: int | None
    label: str
    speed: float
    speed_source: str
    vehicle_speed: float  # what the vehicle flies here: the mission's DO_CHANGE_SPEEDs and ours, else its own cruise
    launch_course: float | None = None  # the course assumed at the start when none was given (set once)


def altitude_in_frame(alt: tuple[float, int] | None, frame: int, home: MissionItem | None) -> float | None:
    """Altitude reference ``alt`` = (z metres, MAV_FRAME) expressed in ``frame`` (m), or None when it cannot be.

    Same frame family: z itself; relative <-> AMSL through home's AMSL altitude; terrain frames: only to themselves.
    """
    if alt is None:
        return None
    z, alt_frame = alt
    if alt_frame == frame or (alt_frame in RELATIVE_ALT_FRAMES and frame in RELATIVE_ALT_FRAMES) or (
            alt_frame in AMSL_FRAMES and frame in AMSL_FRAMES):
        return z if math.isfinite(z) else None
    if home is not None and math.isfinite(home.z):
        if alt_frame in RELATIVE_ALT_FRAMES and frame in AMSL_FRAMES:
            return z + home.z
        if alt_frame in AMSL_FRAMES and frame in RELATIVE_ALT_FRAMES:
            return z - home.z
    return None


def height_above_home(item: MissionItem, home: MissionItem | None) -> float | None:
    """An item's altitude above home (m) from its frame: relative and terrain frames as given (terrain as if the
    ground were flat at home), AMSL through home's altitude; None when it cannot be known."""
    if item.frame in RELATIVE_ALT_FRAMES or item.frame in TERRAIN_FRAMES:
        return float(item.z)
    if item.frame in AMSL_FRAMES and home is not None and math.isfinite(home.z):
        return float(item.z) - float(home.z)
    return None


def _check_above_ground(mission: Mission, index: int) -> None:
    """PlanningError for a positioned navigation item (a landing aside) below home's altitude."""
    item = mission.items[index]
    if item.command == mavlink2.MAV_CMD_NAV_LAND or not (has_position(item) or item.command == TAKEOFF):
        return
    height = height_above_home(item, mission.home)
    if height is not None and height < 0.0:
        raise PlanningError(f"item {mission.number(index)}: {item.command_name} at {height:.2f} m above home is "
                            "below the ground; raise it", [index])


def _check_waypoint(mission: Mission, index: int) -> None:
    item = mission.items[index]
    if not item.is_global:
        raise PlanningError(f"item {mission.number(index)}: NAV_WAYPOINT in {item.frame_name}; only global frames can be planned",
                            [index])
    if (item.x, item.y) == (0, 0):
        raise PlanningError(f"item {mission.number(index)}: NAV_WAYPOINT at latitude/longitude 0/0 has no position to plan", [index])


CLIMB_OUT_LEAD_M = 2.0
"""A climb-out that ends on the first waypoint starts its run this far before the waypoint, on its line."""


def _start_clear_of_the_first_waypoint(mission: Mission, cursor: _Cursor, start: tuple[float, float],
                                       first: tuple[float, float]) -> tuple[float, float]:
    """``start``, or the point CLIMB_OUT_LEAD_M before the first waypoint on the climb-out line when ``start`` is
    the end of a takeoff's climb-out within MIN_SEPARATION_M of that waypoint. The climb-out's ground length
    depends on the wind, so in some wind it ends on the waypoint; the vehicle flies the climb-out line straight on
    either side of its end, so a run starting a few metres earlier flies the same path (its times shift by that
    distance over the ground speed: hundredths of a second). Two waypoints the user placed that close are still
    refused: nothing the vehicle flies straight joins them.

    A climb-out that ends further past the waypoint is planned as any run: the path turns back through it. (Taking
    the waypoint as passed at its finish line, as ArduPlane's ``verify_nav_wp`` could, was tried and measured
    worse on the embedded vehicle: a 1000-run survey campaign's cross-track p90 went from 3.4 to 6.7 m.)"""
    if cursor.item is None or mission.items[cursor.item].command != TAKEOFF or cursor.course is None:
        return start
    if math.dist(start, first) >= MIN_SEPARATION_M:
        return start
    return (first[0] - CLIMB_OUT_LEAD_M * math.cos(cursor.course), first[1] - CLIMB_OUT_LEAD_M * math.sin(cursor.course))


def _make_run(mission: Mission, indices: list[int], cursor: _Cursor, origin: EnuOrigin,
              options: PlanningOptions, fence: PlannedFence = PlannedFence(),
              notes: list[str] | None = None) -> PlannedRun:
    """The PlannedRun of waypoint ``indices`` flown from ``cursor``, inside ``fence`` (notes appended to
    ``notes``)."""
    if cursor.xy is None:
        raise PlanningError(f"item {mission.number(indices[0])}: no start position (mission has no home and nothing positioned "
                            "before this waypoint)", [indices[0]])
    points = [cursor.xy] + [item_xy(mission.items[i], origin) for i in indices]
    labels = [cursor.label] + [f"item {mission.number(i)}" for i in indices]
    owners = [cursor.item] + indices
    points[0] = _start_clear_of_the_first_waypoint(mission, cursor, points[0], points[1])
    for k in range(len(points) - 1):
        gap = math.dist(points[k], points[k + 1])
        if gap < MIN_SEPARATION_M:
            named = [i for i in owners[k:k + 2] if i is not None]
            raise PlanningError(
                f"{labels[k]} and {labels[k + 1]} are {math.floor(gap * 1000.0) / 1000.0:.3f} m apart (less than "
                f"{MIN_SEPARATION_M:g} m): "
                "a fixed-wing cannot turn through them; merge or move them", named)
    margins = [fence.margin_m] * len(fence.zones)
    if fence:
        for index, xy in zip(indices, points[1:]):
            check_waypoint(fence, xy, f"item {mission.number(index)}", [index])
        margins, start_notes = start_margins(fence, points[0], cursor.label,
                                             [cursor.item] if cursor.item is not None else [])
        if notes is not None:
            notes += start_notes
    speed = cursor.speed
    accel = options.accel_limit_m_s2
    wind = (float(options.wind_m_s[0]), float(options.wind_m_s[1]))
    if math.hypot(*wind) >= MAX_WIND_FRACTION * speed:
        raise PlanningError(f"{labels[1]}-{labels[-1]}: a {math.hypot(*wind):.1f} m/s wind is at least "
                            f"{MAX_WIND_FRACTION:.0%} of the {speed:g} m/s airspeed they are flown at: the vehicle "
                            "cannot hold its track", [i for i in owners if i is not None])
    start_course = cursor.course if cursor.course is not None else course_between(points[0], points[1])
    if cursor.course is None and cursor.item is None and cursor.launch_course is None:
        cursor.launch_course = start_course  # the mission starts with this run: the vehicle points at it
    final_course = course_between(points[-2], points[-1])
    final_ground = ground_speed_or_refuse(final_course, speed, wind, f"the leg into {labels[-1]}")
    extension = final_ground * EXTENSION_S
    if fence:
        extension = fenced_extension(fence, margins, points[-1], final_course, extension)
    # the solver's heading is the air heading: the ground courses are turned into the headings that hold them
    target = (points[-1][0] + extension * math.cos(final_course),
              points[-1][1] + extension * math.sin(final_course), air_heading_for_course(final_course, speed, wind))
    all_points = np.array(points + [target[:2]], dtype=float)
    guess, bounds = segment_timing(all_points, start_course, speed, accel, wind, labels + ["its run-out"])
    nodes = max(int(math.ceil(float(guess.max()) / options.time_step_s)), 4)
    problem = WaypointProblem(
        start=(points[0][0], points[0][1], air_heading_for_course(start_course, speed, wind)),
        target=target,
        waypoints=[tuple(p) for p in points[1:]],
        segment_time_guess_s=guess.tolist(),
        segment_time_bounds_s=[tuple(b) for b in bounds.tolist()],
        nodes_per_segment=nodes,
        speed_m_s=speed,
        accel_limit_m_s2=accel,
        time_weight=options.time_weight,
        wind_m_s=wind,
        zones=solver_zones(fence, margins) if fence else (),
    )
    waypoints = [mission.items[i] for i in indices]
    starts = [cursor.alt] + [(float(w.z), w.frame) for w in waypoints[:-1]]
    return PlannedRun(
        problem=problem,
        waypoint_items=tuple(indices),
        start_item=cursor.item,
        start_label=cursor.label,
        origin=origin,
        leg_start_alts_m=tuple(altitude_in_frame(alt, w.frame, mission.home) for alt, w in zip(starts, waypoints)),
        waypoint_alts_m=tuple(float(w.z) for w in waypoints),
        waypoint_frames=tuple(w.frame for w in waypoints),
        speed_m_s=speed,
        speed_source=cursor.speed_source,
        extension_m=extension,
        final_course_rad=final_course,
    )


def _next_position(mission: Mission, index: int, origin: EnuOrigin) -> tuple[float, float] | None:
    """ENU position of the first positioned navigation item after ``index``, if any."""
    for item in mission.items[index + 1:]:
        if has_position(item) and is_navigation(item):
            return item_xy(item, origin)
    return None


def _motion_of(stored: MissionItem, index: int, mission: Mission, cursor: _Cursor, origin: EnuOrigin | None,
               home_xy: tuple[float, float] | None, options: PlanningOptions) -> Motion | None:
    """How the options' autopilot flies navigation item ``index`` (``stored``: as it holds it) from ``cursor``."""
    autopilot = options.autopilot_model
    position = item_xy(stored, origin) if has_position(stored) and origin is not None else None
    if stored.command == TAKEOFF:
        climb = takeoff_climb_s(stored, mission.home, options.climb_rate_m_s)
        toward = None
        if autopilot.takeoff_uses_position and position is not None and cursor.xy is not None and (
                math.dist(cursor.xy, position) > autopilot.takeoff_min_distance_m):
            toward = position  # a takeoff placed where the vehicle stands (QGC's default) gives no direction
        return Takeoff(climb_s=climb, toward_xy=toward, launch_xy=position)
    if stored.command in LOITER_COMMANDS:
        center = position if position is not None else cursor.xy
        if center is None:
            return None
        climb = 0.0
        if stored.command == mavlink2.MAV_CMD_NAV_LOITER_TO_ALT:
            held = altitude_in_frame(cursor.alt, stored.frame, mission.home)
            if held is not None and math.isfinite(stored.z):  # reached within the autopilot's tolerance
                change = abs(float(stored.z) - held) - autopilot.loiter_altitude_tolerance_m
                climb = max(change, 0.0) / options.climb_rate_m_s
        ahead = _next_position(mission, index, origin) if origin is not None else None
        return loiter_motion(stored, center, cursor.vehicle_speed, autopilot, ahead, climb)
    if stored.command == RETURN_TO_LAUNCH:
        return None if home_xy is None else GoTo(home_xy, reach_radius_m=autopilot.loiter_radius_m)
    if position is not None:
        final = stored.command == mavlink2.MAV_CMD_NAV_LAND  # the mission ends on the touchdown
        return GoTo(position, reach_radius_m=LAND_ACCEPTANCE_M if final else 0.0, final=final)
    return None


def _pass_nav_item(cursor: _Cursor, index: int, motion: Motion | None, mission: Mission,
                   origin: EnuOrigin | None, options: PlanningOptions) -> Passage | None:
    """Fly ``motion`` from ``cursor`` and move the cursor to where the vehicle leaves the item."""
    item = mission.items[index]
    if item.command in POSITIONED_NAV_COMMANDS and item.is_global:
        cursor.alt = (float(item.z), item.frame)
    if motion is None:
        return None
    turn_radius = cursor.vehicle_speed**2 / options.accel_limit_m_s2
    course = cursor.course
    launch = cursor.xy if cursor.xy is not None else (motion.launch_xy if isinstance(motion, Takeoff) else None)
    if isinstance(motion, Takeoff) and course is None and launch is not None and motion.toward_xy is None:
        ahead = _next_position(mission, index, origin) if origin is not None else None
        if ahead is not None and math.dist(ahead, launch) >= MIN_SEPARATION_M:
            course = course_between(launch, ahead)  # ArduPlane climbs on its heading: toward what comes next
            if cursor.item is None and cursor.launch_course is None:
                cursor.launch_course = course
    wind = options.wind_m_s
    passage = fly_passage(motion, cursor.xy, course, cursor.vehicle_speed, turn_radius, wind)
    leave = passage
    if isinstance(motion, Loiter) and motion.hold_s is None and cursor.xy is not None:
        # a loiter without end: should the operator move the mission on, the vehicle leaves on its heading exit
        leave = fly_passage(replace(motion, hold_s=0.0), cursor.xy, course, cursor.vehicle_speed, turn_radius, wind)
    if leave is None or leave.leave_xy is None:
        return passage
    number = mission.number(index)
    cursor.xy = leave.leave_xy
    cursor.course = leave.leave_course_rad
    cursor.item = index
    if isinstance(motion, Takeoff):
        distance = math.dist(launch, leave.leave_xy) if launch is not None else cursor.vehicle_speed * motion.climb_s
        cursor.label = f"item {number} (end of the takeoff climb-out, {distance:.0f} m on)"
    elif isinstance(motion, Loiter):
        cursor.label = f"item {number} (where the vehicle leaves the loiter circle)"
    elif item.command == RETURN_TO_LAUNCH:
        cursor.label = f"item {number} (home)"
    else:
        cursor.label = f"item {number}"
    return passage


def _home_xy(mission: Mission, origin: EnuOrigin | None) -> tuple[float, float] | None:
    home = mission.home
    if origin is None or home is None or not home.is_global or (home.x, home.y) == (0, 0):
        return None
    return item_xy(home, origin)


def _origin_or_none(mission: Mission, vehicle_position: tuple[float, float] | None) -> EnuOrigin | None:
    try:
        return origin_of(mission, vehicle_position)
    except PlanningError:
        return None


def route_mission(mission: Mission, options: PlanningOptions = PlanningOptions(),
                  start: VehicleStart = VehicleStart()) -> MissionRoute:
    """The route of ``mission``: one PlannedRun per run of NAV_WAYPOINT items, and what every item is.

    ``options``: the vehicle, its autopilot and the planner's choices; ``start``: plan from the vehicle's live
    state instead of home. Raises PlanningError naming the items (as the user's file numbers them) for what
    cannot be planned, an item the autopilot would refuse among them; a mission without any NAV_WAYPOINT has
    no runs (nothing to optimize).
    """
    options.validate()
    options = options.for_mission(mission.plan_info.firmware_type if mission.plan_info is not None else None)
    autopilot = options.autopilot_model
    own_frames = [autopilot.in_own_frame(item) for item in mission.items]
    reframed = [mission.number(i) for i, (a, b) in enumerate(zip(mission.items, own_frames)) if a != b]
    notes = []
    if reframed:
        listed = ", ".join(str(n) for n in reframed)
        notes.append(f"item{'s' if len(reframed) > 1 else ''} {listed}: written in MAV_FRAME_MISSION, the frame "
                     f"{autopilot.label} takes {'these commands' if len(reframed) > 1 else 'this command'} in")
    try:
        stored = autopilot.stored_mission(own_frames)
    except ItemRefused as refused:
        index = refused.seq if refused.seq is not None else 0
        raise PlanningError(f"item {mission.number(index)}: {autopilot.label} refuses it ({refused})",
                            [index]) from None
    runs: list[PlannedRun] = []
    has_waypoints = any(item.command == NAV_WAYPOINT for item in mission.items)
    origin = origin_of(mission, start.position_deg) if has_waypoints else _origin_or_none(mission, start.position_deg)
    base_speed, base_source = default_speed(mission, options.speed_m_s)
    home_xy = _home_xy(mission, origin)
    fence = mission_fence(mission, origin, options.fence_margin_m)
    if start.position_deg is not None and origin is not None:
        start_xy = geodetic_to_xy(float(start.position_deg[0]), float(start.position_deg[1]), origin)
        label, alt = "vehicle position", None
    elif home_xy is not None:
        start_xy, label = home_xy, "home"
        alt = (0.0, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT)
    else:
        start_xy, label, alt = None, "start", None
    airspeeds = options.airspeed_range_m_s
    flown_speed, flown_source = flyable_speed(base_speed, base_source, airspeeds)
    # Until a speed item reaches it (the mission's, or the one each run starts with), the vehicle flies its own
    # cruise speed: the given one, else the default; a .plan's cruiseSpeed is QGroundControl's, not the vehicle's.
    own_cruise, _ = flyable_speed(options.speed_m_s if options.speed_m_s is not None else DEFAULT_SPEED_M_S, "",
                                  airspeeds)
    cursor = _Cursor(xy=start_xy, course=start.course_rad, alt=alt, item=None, label=label,
                     speed=flown_speed, speed_source=flown_source, vehicle_speed=own_cruise)
    speeds = speeds_in_effect(mission, options, stored)
    pending: list[int] = []
    routed: list[RoutedItem] = []

    def close_run(before_navigation: bool) -> None:
        """Plan the pending waypoints; what follows continues from the last one (or the run-out point), on its
        final course. ``before_navigation``: the run ends before a navigation item or the mission's end."""
        if not pending:
            return
        run = _make_run(mission, pending, cursor, origin, options, fence, notes)
        if before_navigation and not autopilot.uses_item_acceptance:
            run = replace(run, run_out=True)
        for leg, index in enumerate(pending):
            routed[index] = RoutedItem(index=index, navigation=True, position_xy=tuple(run.problem.waypoints[leg]),
                                       speed_m_s=speeds[index], run=len(runs), leg=leg)
        runs.append(run)
        last = pending[-1]
        cursor.xy = tuple(run.problem.target[:2]) if run.run_out else run.problem.waypoints[-1]
        cursor.course = run.final_course_rad
        cursor.item = last
        cursor.label = f"item {mission.number(last)}"
        cursor.alt = (float(mission.items[last].z), mission.items[last].frame)
        cursor.vehicle_speed = run.speed_m_s  # the timed mission starts each run with a speed item
        pending.clear()

    for index, item in enumerate(mission.items):
        routed.append(RoutedItem(index=index, navigation=is_navigation(item), position_xy=None,
                                 speed_m_s=speeds[index]))
        _check_above_ground(mission, index)
        if item.command == NAV_WAYPOINT:
            _check_waypoint(mission, index)
            pending.append(index)
        elif item.command == DO_JUMP:
            close_run(True)  # after the jump the vehicle turns for the jump target
        elif item.command == DO_CHANGE_SPEED:
            change = speed_change(stored[index], base_speed, autopilot, cursor.vehicle_speed)
            if change is not None:
                close_run(False)
                cursor.speed, cursor.speed_source = flyable_speed(
                    change, f"DO_CHANGE_SPEED item {mission.number(index)}", airspeeds)
                cursor.vehicle_speed = cursor.speed
        elif is_navigation(item):
            close_run(True)
            position = item_xy(item, origin) if has_position(item) and origin is not None else (
                home_xy if item.command == RETURN_TO_LAUNCH else None)
            motion = _motion_of(stored[index], index, mission, cursor, origin, home_xy, options)
            passage = _pass_nav_item(cursor, index, motion, mission, origin, options)
            routed[index] = RoutedItem(index=index, navigation=True, position_xy=position, speed_m_s=speeds[index],
                                       motion=motion, passage=passage)
    close_run(True)
    notes += unplanned_notes(fence, routed, runs, mission, start_xy)
    return MissionRoute(mission=mission, stored=tuple(stored), origin=origin, start_xy=start_xy,
                        start_course_rad=start.course_rad,
                        launch_course_rad=start.course_rad if start.course_rad is not None else cursor.launch_course,
                        cruise_m_s=own_cruise, items=tuple(routed),
                        runs=tuple(runs), options=options, notes=tuple(notes), fence=fence)
