"""Guidance: L1 leg following, waypoint acceptance, mission flow, loiters, takeoff/land, speed changes."""
import math

import pytest
from pymavlink.dialects.v20 import common as m2

from sitl_bridge.flight_model import FlightCommand, FlightParams, FlightState, step
from mavlink_mission.autopilots import ARDUPLANE, PX4_FIXED_WING
from sitl_bridge.guidance import (CurrentChanged, GuidanceParams, ItemReached, MissionComplete, MissionFollower,
                                  l1_distance, l1_track_accel, leg_complete)
from mavlink_mission.geodesy import enu_to_geodetic, EnuOrigin
from mavlink_mission.item import MissionItem

HOME = EnuOrigin(47.397742, 8.545594, 488.0)
SQUARE = [(600.0, 0.0), (600.0, 600.0), (0.0, 600.0), (0.0, 0.0)]
DT = 0.02


def wp(seq, e, n, alt=100.0, command=m2.MAV_CMD_NAV_WAYPOINT, **params):
    lat, lon, _ = enu_to_geodetic(e, n, alt, HOME)
    return MissionItem(seq, m2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, x=round(lat * 1e7),
                              y=round(lon * 1e7), z=alt, **params)


def do(seq, command, **params):
    return MissionItem(seq, m2.MAV_FRAME_MISSION, command, **params)


def fly(items, seconds, flight=FlightParams(), state=None, guidance=GuidanceParams(), autopilot=ARDUPLANE):
    """Fly ``items`` as the autopilot stores them (no home row: the follower starts at item 0)."""
    stored = tuple(autopilot.store(item, len(items) + 1) for item in items)
    follower = MissionFollower(stored, HOME, autopilot, guidance, flight)
    state = state or FlightState(z=100.0)
    follower.start(state)
    track, events = [state], []
    for _ in range(int(seconds / DT)):
        command, ev = follower.update(state)
        events += ev
        state = step(state, command, DT, flight)
        track.append(state)
    return follower, track, events


def fly_timed(items, seconds, flight=FlightParams(), state=None, guidance=GuidanceParams(), autopilot=ARDUPLANE):
    """As ``fly``, with every event paired with the state the vehicle was in when the event was raised."""
    stored = tuple(autopilot.store(item, len(items) + 1) for item in items)
    follower = MissionFollower(stored, HOME, autopilot, guidance, flight)
    state = state or FlightState(z=100.0)
    follower.start(state)
    track, timed = [state], []
    for _ in range(int(seconds / DT)):
        command, ev = follower.update(state)
        timed += [(state, e) for e in ev]
        state = step(state, command, DT, flight)
        track.append(state)
    return follower, track, timed


def miss(track, point):
    return min(math.hypot(s.x - point[0], s.y - point[1]) for s in track)


def test_l1_distance_matches_documented_tuning():
    assert l1_distance(30.0, GuidanceParams()) == pytest.approx(0.75 * 7.0 * 30.0 / math.pi)


def test_l1_signs():
    p = GuidanceParams()
    # flying east along the x axis, the leg is y = 10 (to the left): turn left (CCW, positive)
    assert l1_track_accel((0.0, 0.0), (30.0, 0.0), (0.0, 10.0), (500.0, 10.0), p) > 0
    assert l1_track_accel((0.0, 0.0), (30.0, 0.0), (0.0, -10.0), (500.0, -10.0), p) < 0
    assert l1_track_accel((0.0, 0.0), (30.0, 0.0), (0.0, 0.0), (500.0, 0.0), p) == pytest.approx(0.0)


def test_leg_complete_by_radius_or_finish_line():
    assert leg_complete((95.0, 3.0), (0.0, 0.0), (100.0, 0.0), 10.0)
    assert not leg_complete((80.0, 30.0), (0.0, 0.0), (100.0, 0.0), 10.0)
    assert leg_complete((100.5, 40.0), (0.0, 0.0), (100.0, 0.0), 10.0)  # crossed the perpendicular


def test_square_without_wind_passes_every_waypoint_closely():
    # a 2 m acceptance radius (param2): ArduPlane turns only at the finish line, so each corner is flown
    items = [wp(i, e, n, param2=2.0) for i, (e, n) in enumerate(SQUARE)]
    follower, track, events = fly(items, 100.0)
    assert follower.complete
    assert [e.seq for e in events if isinstance(e, ItemReached)] == [0, 1, 2, 3]
    for point in SQUARE:
        assert miss(track, point) < 3.0
    assert max(abs(s.lateral_accel) for s in track) <= 30.0 + 1e-9


@pytest.mark.parametrize("wind", [(5.0, 0.0), (0.0, -5.0), (-3.5, 3.5)])
def test_square_with_5ms_wind_within_10m(wind):
    flight = FlightParams(wind_east=wind[0], wind_north=wind[1])
    items = [wp(i, e, n, param2=2.0) for i, (e, n) in enumerate(SQUARE)]
    follower, track, _ = fly(items, 110.0, flight=flight)
    assert follower.complete
    for point in SQUARE:
        assert miss(track, point) < 10.0


def test_cross_track_converges_on_a_long_leg():
    flight, guidance = FlightParams(), GuidanceParams()
    state = FlightState(x=0.0, y=-100.0, z=100.0, psi=0.0)
    track = [state]
    for _ in range(int(40.0 / DT)):
        accel = l1_track_accel((state.x, state.y), (30.0 * math.cos(state.psi), 30.0 * math.sin(state.psi)),
                               (0.0, 0.0), (2000.0, 0.0), guidance)
        state = step(state, FlightCommand(accel, 100.0, 30.0), DT, flight)
        track.append(state)
    late = [s for s in track if s.x > 800.0]
    assert max(abs(s.y) for s in late) < 0.5
    assert max(s.y for s in track) < 10.0  # the capture overshoots little (well damped)


@pytest.mark.parametrize("radius", [60.0, 0.0])
def test_acceptance_radius_from_param2(radius):
    items = [wp(0, 500.0, 0.0, param2=radius), wp(1, 500.0, 500.0)]
    _, track, events = fly_timed(items, 20.0)
    reached = [(s, e) for s, e in events if isinstance(e, ItemReached)]
    assert [e.seq for _, e in reached][:1] == [0]
    state, _ = reached[0]
    # 0: ArduPlane's default, turn_distance(WP_RADIUS 90 m, 90 deg turn) = min(90 m, L1 distance at 30 m/s)
    accept = radius or min(90.0, 0.75 * GuidanceParams().l1_period * 30.0 / math.pi)
    # flying east along y = 0 at 30 m/s from the origin: reached at the first step within the radius, on the leg
    to_corner = math.hypot(state.x - 500.0, state.y)
    assert accept - 30.0 * DT < to_corner <= accept + 1e-6
    assert abs(state.y) < 0.01
    assert state.time == pytest.approx((500.0 - accept) / 30.0, abs=DT)
    if radius == 60.0:
        # reached 60 m early: the turn starts early, so the vehicle does not come within 20 m of the corner
        assert miss(track, (500.0, 0.0)) > 20.0
    else:
        assert miss(track, (500.0, 0.0)) < accept


def test_without_param2_arduplane_turns_a_turn_distance_early():
    """param2 = 0: ArduPlane accepts at turn_distance(WP_RADIUS, turn) = min(90 m, L1 50 m) for a 90 deg turn,
    so the corner is cut: the track comes no closer than about L1 (1 - 1/sqrt 2) to it."""
    items = tuple(ARDUPLANE.store(item, 3) for item in (wp(0, 600.0, 0.0), wp(1, 600.0, 600.0)))
    follower = MissionFollower(items, HOME, ARDUPLANE)
    state = FlightState(z=100.0)
    follower.start(state)
    track, reached_at = [state], None
    for _ in range(int(40.0 / DT)):
        command, events = follower.update(state)
        if reached_at is None and any(isinstance(e, ItemReached) for e in events):
            reached_at = (state.x, state.y)
        state = step(state, command, DT, FlightParams())
        track.append(state)
    l1 = l1_distance(30.0, GuidanceParams())
    assert math.hypot(reached_at[0] - 600.0, reached_at[1]) == pytest.approx(l1, abs=1.0)  # at the L1 distance
    assert 0.2 * l1 < miss(track, (600.0, 0.0)) < l1


def test_do_change_speed_and_skipped_do_items_are_not_reported_reached():
    items = [do(0, m2.MAV_CMD_DO_CHANGE_SPEED, param1=0.0, param2=22.0), do(1, m2.MAV_CMD_DO_SET_SERVO),
             wp(2, 600.0, 0.0)]
    follower, track, events = fly(items, 10.0)
    assert [e.seq for e in events if isinstance(e, ItemReached)] == []  # DO items never are; the waypoint later
    assert follower.airspeed == 22.0
    assert track[-1].airspeed == pytest.approx(22.0)


def test_arduplane_ground_speed_type_is_a_minimum_not_a_target():
    """DO_CHANGE_SPEED type 1 (ground speed) 35 m/s into a 10 m/s headwind: the airspeed rises until the
    ground speed reaches 35; in still air (30 m/s ground speed at 30 m/s cruise) it rises to 35 as well, and
    with a 10 m/s tailwind (40 m/s over the ground) it stays at cruise."""
    for wind_east, expect_air in ((-10.0, 45.0), (10.0, 30.0)):
        flight = FlightParams(wind_east=wind_east)
        items = [do(0, m2.MAV_CMD_DO_CHANGE_SPEED, param1=1.0, param2=35.0), wp(1, 3000.0, 0.0, param2=2.0)]
        follower, track, _ = fly(items, 30.0, flight=flight)
        assert follower.min_groundspeed == 35.0 and follower.airspeed == 30.0
        assert track[-1].airspeed == pytest.approx(expect_air, abs=0.5)


def test_end_of_mission_loiter_around_last_waypoint():
    items = [wp(0, 300.0, 0.0)]
    follower, track, events = fly(items, 120.0)
    assert any(isinstance(e, MissionComplete) for e in events)
    late = track[-2000:]
    d = [math.hypot(s.x - 300.0, s.y) for s in late]
    r = ARDUPLANE.loiter_radius_m
    assert max(d) < r + 8.0 and min(d) > r - 8.0


def test_loiter_turns_then_continue():
    items = [wp(0, 0.0, 400.0, command=m2.MAV_CMD_NAV_LOITER_TURNS, param1=2.0, param3=-80.0),
             wp(1, 800.0, 400.0)]
    follower, track, events = fly(items, 90.0)
    reached = [e.seq for e in events if isinstance(e, ItemReached)]
    assert reached[:1] == [0]
    assert follower.complete
    d = [math.hypot(s.x, s.y - 400.0) for s in track[1000:2200]]
    assert all(70.0 < x < 90.0 for x in d)


def test_takeoff_climbs_then_flies_on():
    items = [wp(0, 0.0, 0.0, alt=60.0, command=m2.MAV_CMD_NAV_TAKEOFF), wp(1, 900.0, 0.0, alt=60.0)]
    follower, track, events = fly(items, 40.0, state=FlightState(z=0.0))
    reached = [(e.seq, i) for i, e in enumerate(events) if isinstance(e, ItemReached)]
    assert reached[0][0] == 0
    assert max(s.z for s in track) == pytest.approx(60.0, abs=0.5)
    assert follower.complete


def test_land_touches_down_at_the_point():
    items = [wp(0, 600.0, 0.0, alt=30.0), wp(1, 1200.0, 0.0, alt=0.0, command=m2.MAV_CMD_NAV_LAND)]
    follower, track, events = fly_timed(items, 120.0, state=FlightState(z=30.0))
    assert follower.landed and follower.complete
    touchdowns = [s for s, e in events if isinstance(e, MissionComplete)]
    assert len(touchdowns) == 1 and all(e.landed for _, e in events if isinstance(e, MissionComplete))
    (down,) = touchdowns
    # at the land point (within the 5 m acceptance radius and one step), on the ground (within the 2 m
    # altitude tolerance, not below it), after the 1195 m to it at 30 m/s
    params = GuidanceParams()
    assert math.hypot(down.x - 1200.0, down.y) <= params.landing_acceptance_radius + 30.0 * DT
    assert -0.5 <= down.z <= params.altitude_tolerance
    assert down.time == pytest.approx((1200.0 - params.landing_acceptance_radius) / 30.0, abs=2 * DT)
    # it descended on the final leg (from 30 m after the first waypoint), not circling down over the point
    before = [s for s in track if s.time <= down.time]
    assert max(abs(s.y) for s in before) < 1.0 and max(s.x for s in before) <= 1200.0
    assert min(s.z for s in before if s.x < 590.0) >= 29.5


def test_do_jump_repeats_and_is_never_reported_reached():
    items = [wp(0, 400.0, 0.0), wp(1, 400.0, 400.0), do(2, m2.MAV_CMD_DO_JUMP, param1=0.0, param2=1.0)]
    follower, _, events = fly(items, 200.0, autopilot=PX4_FIXED_WING)  # PX4: no home row, a jump to 0 is stored
    reached = [e.seq for e in events if isinstance(e, ItemReached)]
    assert reached == [0, 1, 0, 1]
    current = [e.seq for e in events if isinstance(e, CurrentChanged)]
    assert current == [0, 1, 2, 0, 1, 2]  # the jump is the current item, then it hands over
    assert follower.complete


def test_current_changed_events_follow_progress():
    items = [wp(i, e, n) for i, (e, n) in enumerate(SQUARE[:2])]
    _, _, events = fly(items, 60.0)
    assert [e.seq for e in events if isinstance(e, CurrentChanged)] == [0, 1]


def test_home_row_skipped_for_ardupilot_style():
    items = [wp(0, 0.0, 0.0), wp(1, 500.0, 0.0)]
    follower = MissionFollower(tuple(items), HOME, ARDUPLANE, first_item=1)
    follower.start(FlightState(z=100.0))
    assert follower.current == 1
