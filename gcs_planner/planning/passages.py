"""How an autopilot flies the navigation items the optimizer does not plan: takeoff, loiters, RTL, land.

Pure plane geometry (ENU metres, seconds, courses in rad CCW from east) of what ArduPlane and PX4 do with such
an item, as read from their sources (cited in ``mavlink_mission.autopilots``), so that the route starts the
next optimized run where and on the course the vehicle really leaves the item, and the schedule times it.
A :class:`Passage` is measured from the moment the item becomes the current one.

Takeoff (ArduPlane ``do_takeoff``/``verify_takeoff``; PX4 ``Mission`` takeoff)
    The vehicle climbs at ``climb_rate`` and its cruise airspeed; the takeoff completes at its altitude, after
    ``climb_s``, wherever the vehicle then is. ArduPlane holds the course it started on and ignores the item's
    latitude/longitude; PX4 tracks the line toward the item's position. Either way the climb-out is straight:
    the vehicle leaves the takeoff V * ``climb_s`` further on, on that course.

Loiters (ArduPlane ``verify_loiter_*`` and ``AP_L1_Control::update_loiter``; PX4 ``Loiter``/``mission_block``)
    The vehicle flies straight at the circle's centre until it joins the circle, which counts as arriving
    (L1's "capture" mode aims at the centre and hands over to circling at the circle). It then circles for
    the item's hold: the turns (2 pi r N of arc), the loiter time, or until the loiter altitude is reached
    (the climb starts with the item, so the approach counts toward it).
    ArduPlane leaves only once its course is within ``EXIT_TOLERANCE_RAD`` of the bearing to the next
    waypoint (``isHeadingLinedUp``: 10 deg at first), at once when that waypoint lies within the radius plus
    5 %; PX4 leaves where the hold ends. The vehicle leaves on the circle's tangent there.

Straight items (LAND's approach, RTL's return, an unplanned positioned item)
    Toward the item's position at the airspeed, reached within ``reach_radius_m``.

In a steady wind every straight is flown at the ground speed along it (the vehicle crabs to hold the track)
and a circle is flown over the ground, faster downwind than upwind (``circle_time_s``); turns are flown in
the air at the airspeed.

Every approach (to a loiter's centre, to a point) starts with the turn from the vehicle's course onto the
bearing to its aim at the minimum turn radius V^2 / a_max (the L1 law's demand saturates at the lateral
limit in a large heading error), then flies straight: :func:`turn_then_straight`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavlink_mission.geodesy import wrap_angle
from solver.wind import ground_speed_along

XY = tuple[float, float]

EXIT_TOLERANCE_RAD = math.radians(10.0)
"""ArduPlane's ``isHeadingLinedUp`` tolerance on the first circle (10 deg; it grows by 10 deg per circle)."""
EXIT_SEARCH_STEP_RAD = math.radians(0.25)
"""Resolution of the search for the loiter exit along the circle."""


@dataclass(frozen=True)
class Passage:
    """How the vehicle flies one item, from the moment it becomes current.

    Attributes:
        reach_s: seconds until the item is reached (its position, the circle, the takeoff altitude).
        leave_s: seconds until the next item becomes current; None if never (a loiter without end).
        leave_xy: where the vehicle is then (m); None if unknown.
        leave_course_rad: its course then (rad, CCW from east); None if unknown.
    """

    reach_s: float
    leave_s: float | None
    leave_xy: XY | None
    leave_course_rad: float | None


@dataclass(frozen=True)
class Circle:
    """A loiter circle: centre (m), radius (m), direction (+1 counter-clockwise, -1 clockwise)."""

    center: XY
    radius_m: float
    direction: int


@dataclass(frozen=True)
class Takeoff:
    """A NAV_TAKEOFF: climb for ``climb_s`` seconds, toward ``toward_xy`` (PX4) or on the start course.

    ``launch_xy``: the item's own position, taken as where the vehicle launches when nothing else says (a
    mission without home: QGroundControl puts the takeoff where the vehicle stands)."""

    climb_s: float
    toward_xy: XY | None = None
    launch_xy: XY | None = None


@dataclass(frozen=True)
class Loiter:
    """A loiter item: its circle, how long it circles once joined, how it leaves.

    ``hold_s``: seconds circled after joining (a loiter time), None for a loiter without end; ``hold_turns``:
    turns circled after joining (a LOITER_TURNS; timed over the ground, so the wind counts). ``climb_s``: a
    loiter to altitude's climb, which starts when the item does (the approach climbs too): it holds until the
    climb is over. ``exit_on_heading``: ArduPlane's heading exit. ``next_xy``: the next waypoint's position,
    which the heading exit points at (None: none).
    """

    circle: Circle
    hold_s: float | None
    exit_on_heading: bool
    next_xy: XY | None
    climb_s: float = 0.0
    hold_turns: float = 0.0


@dataclass(frozen=True)
class GoTo:
    """Straight to ``target_xy``, reached within ``reach_radius_m``; ``final``: nothing follows (land, RTL)."""

    target_xy: XY
    reach_radius_m: float = 0.0
    final: bool = False


Motion = Takeoff | Loiter | GoTo


Wind = tuple[float, float]
STILL: Wind = (0.0, 0.0)
CIRCLE_STEP_RAD = math.radians(0.5)
"""Resolution of the time integral around a loiter circle in the wind."""


def _ground(course_rad: float | None, speed_m_s: float, wind_m_s: Wind) -> float:
    """Ground speed along ``course_rad`` (``solver.wind.ground_speed_along``); the airspeed where the course is
    unknown or cannot be held (the route refuses such a wind before it gets here)."""
    if course_rad is None or wind_m_s == STILL:
        return speed_m_s
    try:
        return ground_speed_along(course_rad, speed_m_s, wind_m_s)
    except ValueError:
        return speed_m_s


def circle_time_s(circle: Circle, from_rad: float, to_rad: float, speed_m_s: float, wind_m_s: Wind = STILL) -> float:
    """Seconds to fly ``circle`` over the ground from polar angle ``from_rad`` on to ``to_rad`` (in its direction):
    the integral of r / g(theta), g the ground speed along the tangent."""
    sweep = abs(to_rad - from_rad)
    if wind_m_s == STILL or sweep == 0.0:
        return sweep * circle.radius_m / speed_m_s
    steps = max(int(math.ceil(sweep / CIRCLE_STEP_RAD)), 1)
    angles = from_rad + circle.direction * (np.arange(steps) + 0.5) * (sweep / steps)
    ground = np.array([_ground(tangent_course(circle, float(a)), speed_m_s, wind_m_s) for a in angles])
    return float(np.sum(circle.radius_m * (sweep / steps) / ground))


def advance_on_circle(circle: Circle, from_rad: float, seconds: float, speed_m_s: float,
                      wind_m_s: Wind = STILL) -> float:
    """The polar angle reached after flying ``circle`` for ``seconds`` from ``from_rad`` (over the ground)."""
    if wind_m_s == STILL:
        return from_rad + circle.direction * speed_m_s * seconds / circle.radius_m
    angle, left = from_rad, seconds
    while left > 0.0:
        g = _ground(tangent_course(circle, angle + circle.direction * CIRCLE_STEP_RAD / 2.0), speed_m_s, wind_m_s)
        dt = circle.radius_m * CIRCLE_STEP_RAD / g
        if dt >= left:
            return angle + circle.direction * CIRCLE_STEP_RAD * left / dt
        angle += circle.direction * CIRCLE_STEP_RAD
        left -= dt
    return angle


def _course(a: XY, b: XY) -> float | None:
    dx, dy = b[0] - a[0], b[1] - a[1]
    return math.atan2(dy, dx) if math.hypot(dx, dy) > 1e-9 else None


@dataclass(frozen=True)
class Approach:
    """A turn at radius r from the start course onto the bearing to the aim, then straight at it.

    ``turn_m``/``straight_m``: lengths of the arc and of the straight to the aim (m); ``line_start``: where the
    straight begins (m); ``course_rad``: the straight's course.
    """

    turn_m: float
    straight_m: float
    line_start: XY
    course_rad: float | None


def turn_then_straight(start_xy: XY, course_rad: float | None, aim_xy: XY, radius_m: float) -> Approach:
    """The shortest turn-then-straight path from ``start_xy`` on ``course_rad`` to ``aim_xy``: the turn to the
    aim's side on a circle of ``radius_m``, left on the tangent through the aim. Without a known course, or
    with the aim inside the turn circle, the straight line."""
    straight = Approach(0.0, math.dist(start_xy, aim_xy), start_xy, _course(start_xy, aim_xy))
    if course_rad is None or radius_m <= 0.0 or straight.course_rad is None:
        return straight
    ux, uy = math.cos(course_rad), math.sin(course_rad)
    dx, dy = aim_xy[0] - start_xy[0], aim_xy[1] - start_xy[1]
    side = 1.0 if ux * dy - uy * dx >= 0.0 else -1.0  # +1: the aim is to the left, turn counter-clockwise
    centre = (start_xy[0] - side * radius_m * uy, start_xy[1] + side * radius_m * ux)
    to_aim = math.dist(centre, aim_xy)
    if to_aim <= radius_m:
        return straight
    start_angle = math.atan2(start_xy[1] - centre[1], start_xy[0] - centre[0])
    bearing = math.atan2(aim_xy[1] - centre[1], aim_xy[0] - centre[0])
    leave_angle = bearing - side * math.acos(radius_m / to_aim)
    arc = (side * (leave_angle - start_angle)) % (2.0 * math.pi)
    leave = (centre[0] + radius_m * math.cos(leave_angle), centre[1] + radius_m * math.sin(leave_angle))
    return Approach(radius_m * arc, math.sqrt(to_aim**2 - radius_m**2), leave, _course(leave, aim_xy))


def goto_passage(motion: GoTo, start_xy: XY, start_course_rad: float | None, speed_m_s: float,
                 turn_radius_m: float = 0.0, wind_m_s: Wind = STILL) -> Passage:
    """From ``start_xy`` to within ``reach_radius_m`` of the target at ``speed_m_s``, turning first; the
    straight at the ground speed along it in ``wind_m_s``."""
    approach = turn_then_straight(start_xy, start_course_rad, motion.target_xy, turn_radius_m)
    straight = max(approach.straight_m - motion.reach_radius_m, 0.0)
    seconds = approach.turn_m / speed_m_s + straight / _ground(approach.course_rad, speed_m_s, wind_m_s)
    course = approach.course_rad if approach.course_rad is not None else start_course_rad
    return Passage(reach_s=seconds, leave_s=None if motion.final else seconds, leave_xy=motion.target_xy,
                   leave_course_rad=course)


def takeoff_passage(motion: Takeoff, start_xy: XY, start_course_rad: float | None, speed_m_s: float,
                    wind_m_s: Wind = STILL) -> Passage:
    """The straight climb-out: ``climb_s`` at the ground speed along the course (see the module docstring)."""
    course = start_course_rad
    if motion.toward_xy is not None:
        course = _course(start_xy, motion.toward_xy) if _course(start_xy, motion.toward_xy) is not None else course
    if course is None:
        return Passage(reach_s=motion.climb_s, leave_s=motion.climb_s, leave_xy=None, leave_course_rad=None)
    run = _ground(course, speed_m_s, wind_m_s) * motion.climb_s
    end = (start_xy[0] + run * math.cos(course), start_xy[1] + run * math.sin(course))
    return Passage(reach_s=motion.climb_s, leave_s=motion.climb_s, leave_xy=end, leave_course_rad=course)


def point_on(circle: Circle, angle_rad: float) -> XY:
    """The point of ``circle`` at polar angle ``angle_rad`` from its centre."""
    return (circle.center[0] + circle.radius_m * math.cos(angle_rad),
            circle.center[1] + circle.radius_m * math.sin(angle_rad))


def tangent_course(circle: Circle, angle_rad: float) -> float:
    """Course (rad) of a vehicle circling ``circle`` in its direction at polar angle ``angle_rad``."""
    return float(wrap_angle(angle_rad + circle.direction * math.pi / 2.0))


def heading_exit_angle(circle: Circle, from_angle_rad: float, target_xy: XY,
                       tolerance_rad: float = EXIT_TOLERANCE_RAD) -> float:
    """Polar angle, ``from_angle_rad`` or further on in the circle's direction, at which the course first points
    within ``tolerance_rad`` of the bearing to ``target_xy`` (ArduPlane's heading exit); ``from_angle_rad``
    itself when the target lies within the radius plus 5 % (``isHeadingLinedUp`` then exits at once)."""
    if math.dist(circle.center, target_xy) < 1.05 * circle.radius_m:
        return from_angle_rad
    steps = np.arange(0.0, 2.0 * math.pi + EXIT_SEARCH_STEP_RAD, EXIT_SEARCH_STEP_RAD)
    angles = from_angle_rad + circle.direction * steps
    x = circle.center[0] + circle.radius_m * np.cos(angles)
    y = circle.center[1] + circle.radius_m * np.sin(angles)
    bearing = np.arctan2(target_xy[1] - y, target_xy[0] - x)
    course = angles + circle.direction * math.pi / 2.0
    error = np.abs(wrap_angle(bearing - course))
    lined_up = np.flatnonzero(error <= tolerance_rad)
    return float(angles[lined_up[0]]) if lined_up.size else from_angle_rad


def loiter_passage(motion: Loiter, start_xy: XY, start_course_rad: float | None, speed_m_s: float,
                   turn_radius_m: float = 0.0, wind_m_s: Wind = STILL) -> Passage:
    """Approach, circle and exit of a loiter (see the module docstring)."""
    circle = motion.circle
    approach = turn_then_straight(start_xy, start_course_rad, circle.center, turn_radius_m)
    line = approach.line_start
    offset = (line[0] - circle.center[0], line[1] - circle.center[1])
    if math.hypot(*offset) > 1e-9:
        join = math.atan2(offset[1], offset[0])
    elif start_course_rad is not None:
        join = start_course_rad - circle.direction * math.pi / 2.0
    else:
        join = 0.0
    reach_s = (approach.turn_m / speed_m_s
               + abs(approach.straight_m - circle.radius_m) / _ground(approach.course_rad, speed_m_s, wind_m_s))
    if motion.hold_s is None:
        return Passage(reach_s=reach_s, leave_s=None, leave_xy=None, leave_course_rad=None)
    turned = join + circle.direction * 2.0 * math.pi * motion.hold_turns
    turns_s = circle_time_s(circle, join, turned, speed_m_s, wind_m_s)
    hold_s = max(motion.hold_s + turns_s, motion.climb_s - reach_s)
    done = advance_on_circle(circle, join, hold_s, speed_m_s, wind_m_s)
    leave = done
    if motion.exit_on_heading and motion.next_xy is not None:
        leave = heading_exit_angle(circle, done, motion.next_xy)
    arc_s = circle_time_s(circle, done, leave, speed_m_s, wind_m_s)
    return Passage(reach_s=reach_s, leave_s=reach_s + hold_s + arc_s, leave_xy=point_on(circle, leave),
                   leave_course_rad=tangent_course(circle, leave))


def fly_passage(motion: Motion, start_xy: XY | None, start_course_rad: float | None, speed_m_s: float,
                turn_radius_m: float = 0.0, wind_m_s: Wind = STILL) -> Passage | None:
    """The passage of ``motion`` flown from ``start_xy`` on ``start_course_rad`` at ``speed_m_s`` in the
    steady ``wind_m_s`` (east, north m/s), approaches turning at ``turn_radius_m``; None without a start."""
    if start_xy is None and isinstance(motion, Takeoff):
        start_xy = motion.launch_xy
        if start_xy is None:
            return Passage(reach_s=motion.climb_s, leave_s=motion.climb_s, leave_xy=None, leave_course_rad=None)
    if start_xy is None:
        return None
    if isinstance(motion, Takeoff):
        return takeoff_passage(motion, start_xy, start_course_rad, speed_m_s, wind_m_s)
    if isinstance(motion, Loiter):
        return loiter_passage(motion, start_xy, start_course_rad, speed_m_s, turn_radius_m, wind_m_s)
    return goto_passage(motion, start_xy, start_course_rad, speed_m_s, turn_radius_m, wind_m_s)
