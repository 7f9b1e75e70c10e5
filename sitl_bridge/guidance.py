"""Mission following like ArduPlane: L1 path following along each leg, waypoint acceptance, loiters.

The L1 law is ArduPilot's ``AP_L1_Control`` (Park, Deyst & How, 2004) written in ENU with counter-clockwise
positive turns: with ground speed ``Vg``, L1 distance ``L1 = damping * period * Vg / pi`` and
``K_L1 = 4 * damping^2`` the lateral acceleration demand is ``K_L1 * Vg^2 / L1 * sin(eta)``, ``eta`` the
angle from the ground velocity to the L1 reference point (clamped to +-90 deg).

Tuning. ArduPlane's defaults (``NAVL1_PERIOD`` 17-20 s, damping 0.75) suit a ~20 m/s aircraft limited to
~45 deg of bank (~10 m/s^2), whose minimum turn radius is ~40 m and L1 distance ~60 m (L1 / R_min ~ 1.5).
This vehicle flies 30 m/s with 30 m/s^2 (R_min = 30 m); keeping L1 / R_min ~ 1.7 gives L1 ~ 50 m, i.e.
``period = pi * L1 / (damping * V) ~ 7 s``. At that period a 90 deg heading error saturates the 30 m/s^2
limit, so the whole turn capability is used, and the response stays well damped (see tests).

Items are stored and flown as the vehicle's autopilot personality says (``mavlink_mission.autopilots``):

- NAV_WAYPOINT/SPLINE_WAYPOINT: reached inside the autopilot's acceptance distance (ArduPlane: param2, else
  the L1 turn distance for the turn onto the next leg; PX4: max(NAV_ACC_RAD, L1 distance), whatever the item
  says) or once past the finish line (the perpendicular to the leg through the waypoint); an ArduPlane pass-by
  distance (param3) moves the aim point that far on along the leg. The next leg starts at the waypoint
  (ArduPlane's cross-tracking from the previous waypoint).
- NAV_TAKEOFF: climb to the item's altitude on the vehicle's heading (ArduPlane ignores the item's lat/lon), or
  toward its position (PX4); the next leg starts where the climb ended.
- NAV_LOITER_UNLIM/TURNS/TIME/TO_ALT: circle at the autopilot's radius for the item (0: its default loiter
  radius), negative = counter-clockwise; a finished loiter is left when the heading points at the next
  waypoint where the autopilot does that (ArduPlane; PX4 with force-heading only).
- NAV_RETURN_TO_LAUNCH (fly home, loiter there, mission complete); NAV_LAND (fly to the point, circle down to the
  landing altitude, touch down).
- DO_CHANGE_SPEED: what the autopilot makes of it (an airspeed target; ArduPlane's ground-speed type is a
  minimum ground speed); DO_JUMP (param1 target, param2 repeats, -1 forever). Other DO/condition items are
  skipped. Only navigation items are reported reached (MISSION_ITEM_REACHED): a DO item never is.
- After the last item the vehicle loiters around the last navigation position.

Item 0 is the first item to fly; ``first_item`` 1 skips ArduPilot's home row. It never reads any planner
schedule: only mission items.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.autopilots import ARDUPLANE, Autopilot
from mavlink_mission.frames import GLOBAL_FRAMES, height_above_home_m
from mavlink_mission.geodesy import EnuOrigin, wrap_angle
from mavlink_mission.item import MissionItem
from sitl_bridge.flight_model import FlightCommand, FlightParams, FlightState, clamp, ground_velocity

Vec2 = tuple[float, float]

NAV_WAYPOINTS = frozenset({mavlink2.MAV_CMD_NAV_WAYPOINT, mavlink2.MAV_CMD_NAV_SPLINE_WAYPOINT})
LOITERS = frozenset({mavlink2.MAV_CMD_NAV_LOITER_UNLIM, mavlink2.MAV_CMD_NAV_LOITER_TURNS,
                     mavlink2.MAV_CMD_NAV_LOITER_TIME, mavlink2.MAV_CMD_NAV_LOITER_TO_ALT})
TIME_EPSILON_S = 1e-6
"""Durations compared with a stated time (LOITER_TIME) are within this of it: simulated times are step counts
times ``dt``, and the same number of steps from two launch instants can differ in the last bit."""


@dataclass(frozen=True)
class GuidanceParams:
    """Guidance tuning (SI). See the module docstring for the L1 choice."""

    l1_period: float = 7.0  # s
    l1_damping: float = 0.75
    landing_acceptance_radius: float = 5.0  # m, the landing point reached before the descent circle
    loiter_course_gain: float = 0.8  # 1/s, course-error gain of the circle follower
    loiter_field_gain: float = 2.0  # convergence gain of the circle vector field
    altitude_tolerance: float = 2.0  # m, landing altitude reached
    loiter_exit_tolerance_deg: float = 10.0  # ArduPlane leaves a loiter once lined up this close
    rtl_altitude: float = 100.0  # m above home, when returning home


# --------------------------------------------------------------------------------------- item positions
def item_altitude_enu(item: MissionItem, home: EnuOrigin) -> float:
    """Local z (m above home) of an item's altitude, whatever its position (used when lat = lon = 0)."""
    return float(height_above_home_m(float(item.z), item.frame, home.alt_m))


def item_position_enu(item: MissionItem, home: EnuOrigin) -> tuple[float, float, float] | None:
    """Local ENU position (m) of a navigation item, or None if it has no usable position.

    Global frames: x/y degE7, altitude above home by frame (terrain frames as if the ground were flat at home).
    Local frames (LOCAL_ENU, LOCAL_NED): x/y metres * 1e4 from home. Global items at lat = lon = 0 mean "here".
    """
    if item.frame in GLOBAL_FRAMES:
        if item.x == 0 and item.y == 0:
            return None
        east, north, _ = home.point_to_enu(item.x * 1e-7, item.y * 1e-7, home.alt_m)
        return east, north, item_altitude_enu(item, home)
    if item.frame == mavlink2.MAV_FRAME_LOCAL_NED:
        return item.y * 1e-4, item.x * 1e-4, -item.z
    if item.frame == mavlink2.MAV_FRAME_LOCAL_ENU:
        return item.x * 1e-4, item.y * 1e-4, item.z
    return None


# --------------------------------------------------------------------------------------- vector helpers
def _sub(a: Vec2, b: Vec2) -> Vec2:
    return a[0] - b[0], a[1] - b[1]


def _dot(a: Vec2, b: Vec2) -> float:
    return a[0] * b[0] + a[1] * b[1]


def _cross(a: Vec2, b: Vec2) -> float:
    """z of a x b: positive when b is counter-clockwise of a."""
    return a[0] * b[1] - a[1] * b[0]


def _norm(a: Vec2) -> float:
    return math.hypot(a[0], a[1])


def _unit(a: Vec2) -> Vec2:
    n = _norm(a)
    return (a[0] / n, a[1] / n) if n > 1e-9 else (1.0, 0.0)


# --------------------------------------------------------------------------------------- control laws
def l1_distance(ground_speed: float, params: GuidanceParams) -> float:
    """L1 distance (m) at ``ground_speed`` (m/s): damping * period * Vg / pi, at least 1 m."""
    return max(params.l1_damping * params.l1_period * ground_speed / math.pi, 1.0)


def _l1_accel(eta: float, ground_speed: float, params: GuidanceParams) -> float:
    eta = clamp(eta, -math.pi / 2, math.pi / 2)
    k_l1 = 4.0 * params.l1_damping ** 2
    return k_l1 * ground_speed ** 2 / l1_distance(ground_speed, params) * math.sin(eta)


def _angle_to(velocity: Vec2, direction: Vec2) -> float:
    """Signed angle (rad, CCW positive) from ``velocity`` to ``direction``."""
    return math.atan2(_cross(velocity, direction), _dot(velocity, direction))


def l1_track_accel(pos: Vec2, vel: Vec2, a: Vec2, b: Vec2, params: GuidanceParams) -> float:
    """Lateral acceleration demand (m/s^2, +CCW) to follow the leg a -> b (ENU m), ArduPlane's update_waypoint.

    ``pos``/``vel``: vehicle position (m) and ground velocity (m/s). Far behind ``a`` it flies to ``a``; well
    past ``b`` it flies back to ``b``; otherwise it captures and tracks the line.
    """
    gs = max(_norm(vel), 0.1)
    l1 = l1_distance(gs, params)
    ab = _sub(b, a)
    leg_len = _norm(ab)
    if leg_len < 1e-6:
        ab = _sub(b, pos)
    ab = _unit(ab)
    a_air = _sub(pos, a)
    along = _dot(a_air, ab)
    dist_a = _norm(a_air)
    if dist_a > l1 and along / max(dist_a, 1.0) < -0.7071:
        eta = _angle_to(vel, _sub(a, pos))
    elif along > leg_len + 3.0 * gs:
        eta = _angle_to(vel, _sub(b, pos))
    else:
        crosstrack = _cross(ab, a_air)  # positive: vehicle left of the leg
        nu1 = -math.asin(clamp(crosstrack / l1, -0.7071, 0.7071))
        eta = _angle_to(vel, ab) + nu1
    return _l1_accel(eta, gs, params)


def loiter_accel(pos: Vec2, vel: Vec2, center: Vec2, radius: float, direction: int,
                 params: GuidanceParams) -> float:
    """Lateral acceleration demand (m/s^2, +CCW) to circle ``center`` at ``radius`` (m).

    ``direction``: +1 counter-clockwise, -1 clockwise. A course vector field (tangent on the circle,
    straight at the centre from far away) with a course-error gain, plus the centripetal feed-forward
    ``Vg^2 / r`` near the circle.
    """
    gs = max(_norm(vel), 0.1)
    rel = _sub(pos, center)
    dist = _norm(rel)
    gamma = math.atan2(rel[1], rel[0])
    course_des = gamma + direction * (math.pi / 2 + math.atan(params.loiter_field_gain * (dist - radius) / radius))
    course = math.atan2(vel[1], vel[0])
    feed_forward = direction * gs ** 2 / radius * clamp(1.0 - abs(dist - radius) / radius, 0.0, 1.0)
    return feed_forward + params.loiter_course_gain * gs * wrap_angle(course_des - course)


def leg_complete(pos: Vec2, a: Vec2, b: Vec2, acceptance_radius: float) -> bool:
    """True when ``pos`` is within ``acceptance_radius`` (m) of ``b`` or past the finish line of leg a -> b."""
    if _norm(_sub(pos, b)) <= acceptance_radius:
        return True
    ab = _sub(b, a)
    return _norm(ab) > 1e-6 and _dot(_sub(pos, b), ab) >= 0.0


# --------------------------------------------------------------------------------------- mission follower
@dataclass(frozen=True)
class ItemReached:
    """Guidance event: mission item ``seq`` has been reached (MISSION_ITEM_REACHED)."""

    seq: int


@dataclass(frozen=True)
class CurrentChanged:
    """Guidance event: the current mission item is now ``seq`` (MISSION_CURRENT)."""

    seq: int


@dataclass(frozen=True)
class MissionComplete:
    """Guidance event: the mission has ended (the vehicle loiters, or has landed when ``landed``)."""

    landed: bool = False


@dataclass
class _Loiter:
    """A circle being flown: centre (m), radius (m), direction (+1 CCW), captured, angle flown (rad), time (s)."""

    center: Vec2
    radius: float
    direction: int
    altitude: float
    captured: bool = False
    angle: float = 0.0
    last_gamma: float = 0.0
    since: float = 0.0
    goal_met: bool = False


def is_navigation_command(command: int) -> bool:
    """A navigation command (AP_Mission::is_nav_cmd: ids up to MAV_CMD_NAV_LAST, and NAV_SET_YAW_SPEED)."""
    return command <= mavlink2.MAV_CMD_NAV_LAST or command == mavlink2.MAV_CMD_NAV_SET_YAW_SPEED


@dataclass
class MissionFollower:
    """Flies a list of mission items; call ``update`` every step.

    ``current`` is the index of the item being flown; ``complete`` once the mission has ended; ``landed``
    after a NAV_LAND touchdown (the vehicle then stops). ``airspeed`` is the commanded airspeed (m/s).
    ``first_item`` 1 skips ArduPilot's home row at seq 0. ``verify`` False: the navigation item being flown
    never completes (ArduPlane after its mission was truncated to nothing in flight, see
    ``mavlink_mission.autopilots.ardupilot``): the vehicle goes on flying it.
    """

    items: tuple[MissionItem, ...]
    home: EnuOrigin
    autopilot: Autopilot = ARDUPLANE
    params: GuidanceParams = field(default_factory=GuidanceParams)
    flight: FlightParams = field(default_factory=FlightParams)
    current: int = 0
    complete: bool = False
    landed: bool = False
    airspeed: float = 30.0
    min_groundspeed: float = 0.0
    first_item: int = 0
    verify: bool = True
    _prev: Vec2 | None = None
    _loiter: _Loiter | None = None
    _altitude: float | None = None
    _jumps: dict[int, int] = field(default_factory=dict)
    _positions: list = field(default_factory=list)
    _events: list = field(default_factory=list)
    _landing_descent: bool = False
    _takeoff_line: tuple | None = None

    def __post_init__(self) -> None:
        self.airspeed = self.flight.cruise_airspeed
        self._positions = [item_position_enu(it, self.home) for it in self.items]

    # ------------------------------------------------------------------------------------ control
    def start(self, state: FlightState, seq: int = 0) -> None:
        """(Re)start at item ``seq`` from the vehicle's present position."""
        self.current = max(seq, self.first_item)
        self.complete = False
        self._prev = (state.x, state.y)
        self._loiter = None
        self._landing_descent = False
        self._events.append(CurrentChanged(self.current))

    def update(self, state: FlightState) -> tuple[FlightCommand, list]:
        """The command for this step, and the events (ItemReached, CurrentChanged, MissionComplete) it caused."""
        if self._prev is None:
            self._prev = (state.x, state.y)
        if self._altitude is None:
            self._altitude = state.z
        command = None
        for _ in range(len(self.items) + 2):  # bounded: each pass finishes at least one item or returns
            if self.complete or self.current >= len(self.items):
                command = self._end_loiter(state)
                break
            command = self._fly_item(state)
            if command is not None:
                break
        events, self._events = self._events, []
        if command is None:
            command = FlightCommand(0.0, self._altitude, self.airspeed)
        return command, events

    def _advance(self, reached: int) -> None:
        if is_navigation_command(self.items[reached].command):
            self._events.append(ItemReached(reached))
        self._loiter = None
        self.current += 1
        if self.current >= len(self.items):
            self._finish(landed=False)
        else:
            self._events.append(CurrentChanged(self.current))

    def _finish(self, landed: bool) -> None:
        if not self.complete:
            self.complete = True
            self.landed = landed
            self._events.append(MissionComplete(landed))

    # ------------------------------------------------------------------------------------ per item
    def _fly_item(self, state: FlightState) -> FlightCommand | None:
        """Command for the current item, or None after finishing an item that needs no flying."""
        item = self.items[self.current]
        cmd = item.command
        target = self._positions[self.current]
        pos, vel = (state.x, state.y), ground_velocity(state, self.flight)
        if cmd == mavlink2.MAV_CMD_DO_CHANGE_SPEED:
            self.change_speed(item)
            self._advance(self.current)
            return None
        if cmd == mavlink2.MAV_CMD_DO_JUMP:
            return self._jump(item)
        if cmd == mavlink2.MAV_CMD_NAV_TAKEOFF:
            return self._fly_takeoff(state, pos, vel, item, target)
        if cmd in NAV_WAYPOINTS:
            if target is None:
                self._advance(self.current)
                return None
            return self._fly_leg(state, pos, vel, target, item)
        if cmd in LOITERS:
            return self._fly_loiter(state, pos, vel, item, target)
        if cmd == mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            alt = max(state.z, self.params.rtl_altitude)
            return self._fly_to_then_loiter(state, pos, vel, (0.0, 0.0, alt), 0.0, final=True)
        if cmd == mavlink2.MAV_CMD_NAV_LAND:
            return self._fly_land(state, pos, vel, item, target)
        # any other command (DO_*, CONDITION_*, unsupported NAV_*) is skipped
        self._advance(self.current)
        return None

    def change_speed(self, item: MissionItem) -> None:
        """What a DO_CHANGE_SPEED item (flown, or sent as a command) asks of the airspeed target."""
        request = self.autopilot.speed_request(item)
        if request is None:
            return
        if request.to_default:
            self.airspeed, self.min_groundspeed = self.flight.cruise_airspeed, 0.0
        if request.airspeed_m_s is not None:
            self.airspeed = clamp(request.airspeed_m_s, self.flight.min_airspeed, self.flight.max_airspeed)
        if request.min_groundspeed_m_s is not None:
            self.min_groundspeed = request.min_groundspeed_m_s

    def _airspeed_for(self, vel: Vec2, state: FlightState) -> float:
        """The airspeed command: the target, raised where the ground speed would fall below the minimum."""
        shortfall = self.min_groundspeed - _norm(vel)
        if shortfall <= 0.0:
            return self.airspeed
        return clamp(state.airspeed + shortfall, self.airspeed, self.flight.max_airspeed)

    def _jump(self, item: MissionItem) -> FlightCommand | None:
        target_seq = int(item.param1) if math.isfinite(item.param1) else -1
        repeats = int(item.param2) if math.isfinite(item.param2) else 0
        done = self._jumps.get(self.current, 0)
        if self.first_item <= target_seq < len(self.items) and (repeats < 0 or done < repeats):
            self._jumps[self.current] = done + 1
            self.current = target_seq
            self._events.append(CurrentChanged(self.current))
            return None
        self._advance(self.current)
        return None

    def _next_position(self, after: int) -> tuple | None:
        """Position of the next item after ``after`` that has one (the next leg's end), following no jumps."""
        for seq in range(after + 1, len(self.items)):
            if self._positions[seq] is not None and is_navigation_command(self.items[seq].command):
                return self._positions[seq]
        return None

    def _turn_deg(self, b: Vec2) -> float:
        """The turn (deg) at ``b`` from the leg into it onto the next leg; 90 when there is no next leg."""
        ahead = self._next_position(self.current)
        if ahead is None or self._prev is None:
            return 90.0
        into, out = _sub(b, self._prev), _sub((ahead[0], ahead[1]), b)
        if _norm(into) < 1e-6 or _norm(out) < 1e-6:
            return 90.0
        return abs(math.degrees(_angle_to(into, out)))

    def _fly_takeoff(self, state, pos, vel, item, target) -> FlightCommand | None:
        """Climb at the maximum rate along the takeoff line until the takeoff altitude, then the takeoff is done.

        ArduPlane's takeoff flight stage climbs at full throttle on the heading it started with and
        ``verify_takeoff`` completes once the height exceeds the takeoff altitude. PX4's fixed wing
        (``FixedWingModeManager::control_auto_takeoff``) tracks the line from the launch point on the bearing to
        the takeoff waypoint when that lies more than ``takeoff_min_distance_m`` away, else on its heading at
        launch, and completes once past the altitude. The altitude demand is put a climb-time-constant's worth
        above the target so that the first-order altitude response keeps the full climb rate up to it."""
        alt = target[2] if target is not None else item_altitude_enu(item, self.home)
        self._altitude = alt
        if self.verify and state.z >= alt - 0.01:
            self._prev = pos  # the next leg starts where the climb-out ended
            self._takeoff_line = None
            self._advance(self.current)
            return None
        if self._takeoff_line is None:
            # the launch's ground course: holding the heading in a steady wind keeps that track (ArduPlane)
            course = math.atan2(vel[1], vel[0]) if _norm(vel) > 0.1 else state.psi
            if (self.autopilot.takeoff_uses_position and target is not None
                    and _norm(_sub(target[:2], pos)) > self.autopilot.takeoff_min_distance_m):
                course = math.atan2(target[1] - pos[1], target[0] - pos[0])
            far = (pos[0] + 1e5 * math.cos(course), pos[1] + 1e5 * math.sin(course))
            self._takeoff_line = (pos, far)
        demand = alt + self.flight.max_climb_rate * self.flight.altitude_time_constant
        a, b = self._takeoff_line
        return FlightCommand(l1_track_accel(pos, vel, a, b, self.params), demand, self.airspeed)

    def _fly_leg(self, state: FlightState, pos: Vec2, vel: Vec2, target: tuple, item: MissionItem
                 ) -> FlightCommand | None:
        b = (target[0], target[1])
        self._altitude = target[2]
        pass_by = self.autopilot.waypoint_pass_by_m(item)
        aim = b
        if pass_by > 0.0 and _norm(_sub(b, self._prev)) > 1e-6:
            u = _unit(_sub(b, self._prev))
            aim = (b[0] + pass_by * u[0], b[1] + pass_by * u[1])
        accept = self.autopilot.waypoint_acceptance_m(item, self._turn_deg(b), l1_distance(max(_norm(vel), 0.1),
                                                                                            self.params))
        if self.verify and leg_complete(pos, self._prev, aim, accept):
            self._prev = b
            self._advance(self.current)
            return None
        return FlightCommand(l1_track_accel(pos, vel, self._prev, aim, self.params), target[2],
                             self._airspeed_for(vel, state))

    def _circle(self, state: FlightState, pos: Vec2, vel: Vec2, loiter: _Loiter) -> FlightCommand:
        """Fly ``loiter``; maintain capture and the angle flown since capture."""
        dist = _norm(_sub(pos, loiter.center))
        gamma = math.atan2(pos[1] - loiter.center[1], pos[0] - loiter.center[0])
        if not loiter.captured and abs(dist - loiter.radius) <= max(5.0, 0.1 * loiter.radius):
            loiter.captured, loiter.last_gamma, loiter.since = True, gamma, state.time
        elif loiter.captured:
            loiter.angle += loiter.direction * wrap_angle(gamma - loiter.last_gamma)
            loiter.last_gamma = gamma
        accel = loiter_accel(pos, vel, loiter.center, loiter.radius, loiter.direction, self.params)
        return FlightCommand(accel, loiter.altitude, self.airspeed)

    def _fly_loiter(self, state, pos, vel, item, target) -> FlightCommand | None:
        if self._loiter is None:
            r, d = self.autopilot.loiter_circle(item)
            center = (target[0], target[1]) if target is not None else pos
            alt = target[2] if target is not None else state.z
            self._loiter = _Loiter(center, r, d, alt)
        lo = self._loiter
        self._altitude = lo.altitude
        was_captured = lo.captured
        command = self._circle(state, pos, vel, lo)
        cmd = item.command
        if cmd == mavlink2.MAV_CMD_NAV_LOITER_UNLIM:
            if lo.captured and not was_captured:
                self._events.append(ItemReached(self.current))
            return command
        if lo.captured and not lo.goal_met:
            if cmd == mavlink2.MAV_CMD_NAV_LOITER_TURNS:
                lo.goal_met = lo.angle >= max(item.param1, 0.0) * 2.0 * math.pi
            elif cmd == mavlink2.MAV_CMD_NAV_LOITER_TIME:
                # within TIME_EPSILON_S: the elapsed time of the same steps must not depend on when the flight began
                lo.goal_met = state.time - lo.since >= max(item.param1, 0.0) - TIME_EPSILON_S
            else:  # LOITER_TO_ALT: ArduPlane verify_loiter_to_alt (5 m), PX4 NAV_FW_ALT_RAD (10 m)
                lo.goal_met = abs(state.z - lo.altitude) <= self.autopilot.loiter_altitude_tolerance_m
        if self.verify and lo.goal_met and (not self.autopilot.loiter_exit_on_heading(item)
                                            or self._heading_lined_up(pos, vel)):
            self._prev = pos  # the next leg starts from the circle, where the vehicle leaves it
            self._advance(self.current)
            return None
        return command

    def _heading_lined_up(self, pos: Vec2, vel: Vec2) -> bool:
        """ArduPlane's ``isHeadingLinedUp``: the course is within LOITER_EXIT_TOLERANCE_DEG of the bearing to the
        next waypoint (true when there is none)."""
        ahead = self._next_position(self.current)
        if ahead is None:
            return True
        error = abs(math.degrees(_angle_to(vel, _sub((ahead[0], ahead[1]), pos))))
        return error <= self.params.loiter_exit_tolerance_deg

    def _fly_to_then_loiter(self, state, pos, vel, target, radius, final: bool) -> FlightCommand:
        """Fly to ``target`` then circle it forever (RTL); the mission completes on arrival when ``final``."""
        if self._loiter is None:
            b = (target[0], target[1])
            self._altitude = target[2]
            if not leg_complete(pos, self._prev, b, self.autopilot.loiter_radius_m):
                return FlightCommand(l1_track_accel(pos, vel, self._prev, b, self.params), target[2], self.airspeed)
            self._loiter = _Loiter(b, self.autopilot.loiter_radius_m, -1, target[2])
            self._events.append(ItemReached(self.current))
            if final:
                self._finish(landed=False)
        return self._circle(state, pos, vel, self._loiter)

    def _fly_land(self, state, pos, vel, item, target) -> FlightCommand | None:
        if target is None:
            target = (pos[0], pos[1], item_altitude_enu(item, self.home))
        b = (target[0], target[1])
        if not self._landing_descent:
            self._altitude = target[2]
            if not leg_complete(pos, self._prev, b, self.params.landing_acceptance_radius):
                return FlightCommand(l1_track_accel(pos, vel, self._prev, b, self.params), target[2], self.airspeed)
            self._landing_descent = True
        if state.z - target[2] <= self.params.altitude_tolerance:
            self._events.append(ItemReached(self.current))
            self.current = len(self.items)
            self._finish(landed=True)
            return FlightCommand(0.0, target[2], self.airspeed)
        if self._loiter is None:
            self._loiter = _Loiter(b, self.autopilot.loiter_radius_m, -1, target[2])
        return self._circle(state, pos, vel, self._loiter)

    def _end_loiter(self, state: FlightState) -> FlightCommand:
        """After the mission: keep circling (around the last navigation position) unless landed."""
        pos, vel = (state.x, state.y), ground_velocity(state, self.flight)
        if self.landed:
            return FlightCommand(0.0, state.z, self.airspeed)
        if self._loiter is None:
            center = self._prev if self._prev is not None else pos
            alt = self._altitude if self._altitude is not None else state.z
            self._loiter = _Loiter(center, self.autopilot.loiter_radius_m, -1, alt)
        return self._circle(state, pos, vel, self._loiter)
