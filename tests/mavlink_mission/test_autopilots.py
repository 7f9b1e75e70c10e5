"""The autopilot tables against values worked out by hand from the firmware's C code (not against themselves)."""
import math
from dataclasses import replace

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as m

from mavlink_mission.autopilots import ARDUPLANE, PX4_FIXED_WING, FlightMode, ItemRefused, autopilot_named
from mavlink_mission.autopilots.ardupilot import stored_altitude_m
from mavlink_mission.autopilots.model import c_signed, c_unsigned
from mavlink_mission.item import MissionItem

WP = MissionItem(seq=1, frame=m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=m.MAV_CMD_NAV_WAYPOINT, current=1,
                 param1=3.0, param2=20.8, param3=0.0, param4=math.nan, x=-353632610, y=1491652300, z=42.23)


def test_c_conversions_truncate_and_keep_the_low_bits():
    assert c_unsigned(20.8, 16) == 20 and c_unsigned(255.9, 8) == 255 and c_unsigned(256.0, 8) == 0
    assert c_unsigned(-3.0, 16) == 0 and c_unsigned(math.nan, 16) == 0 and c_unsigned(70000.0, 16) == 70000 - 65536
    assert c_signed(-1.0, 16) == -1 and c_signed(-1.9, 16) == -1 and c_signed(40000.0, 16) == 40000 - 65536


def test_ardupilot_altitude_is_a_truncated_float32_centimetre():
    # 42.23f * 100.0f rounds (in float32) to 4223.0 -> 4223 cm -> 4223 / 100.0f
    assert stored_altitude_m(42.23) == float(np.float32(4223) / np.float32(100))
    # 0.53f is 0.52999997; times 100.0f it is 52.999996 in float32, truncated to 52 cm
    assert stored_altitude_m(0.53) == float(np.float32(52) / np.float32(100))
    assert stored_altitude_m(-0.03) == float(np.float32(-3) / np.float32(100))


def test_storable_items_are_what_a_download_returns():
    """The planner sends items that read back as themselves: 0.53 m has no such float32 (it is stored 0.52 m)
    and is moved to the nearest centimetre that has one; everything else to its stored form."""
    for autopilot in (ARDUPLANE, PX4_FIXED_WING):
        for z in (0.53, 42.23, 50.0, 584.09, 1.17):
            item = autopilot.storable(replace(WP, z=z, param4=-90.0), 5)
            assert autopilot.store(item, 5) == replace(item, current=0), (autopilot, z)
            assert abs(item.z - z) <= 0.0101
    assert ARDUPLANE.storable(replace(WP, z=50.0), 5).z == 50.0


def test_ardupilot_waypoint_keeps_its_radii_as_bytes_and_drops_hold_and_yaw():
    stored = ARDUPLANE.store(WP, count=5)
    assert (stored.param1, stored.param2, stored.param3, stored.param4) == (0.0, 20.0, 0.0, 0.0)
    assert stored.frame == m.MAV_FRAME_GLOBAL_RELATIVE_ALT and stored.current == 0 and stored.autocontinue == 1
    assert (stored.x, stored.y) == (WP.x, WP.y) and stored.z == stored_altitude_m(42.23)
    assert ARDUPLANE.store(replace(WP, param2=400.0, param3=300.7), 5).param2 == 255.0  # MIN(0xFF, ...)
    assert ARDUPLANE.store(replace(WP, frame=m.MAV_FRAME_GLOBAL_INT), 5).frame == m.MAV_FRAME_GLOBAL
    assert ARDUPLANE.store(replace(WP, frame=m.MAV_FRAME_MISSION), 5).frame == m.MAV_FRAME_GLOBAL  # absolute
    assert ARDUPLANE.store(replace(WP, frame=m.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT), 5).frame == \
        m.MAV_FRAME_GLOBAL_TERRAIN_ALT


def test_ardupilot_do_items_keep_no_position_and_read_back_in_frame_0():
    speed = MissionItem(seq=2, frame=m.MAV_FRAME_MISSION, command=m.MAV_CMD_DO_CHANGE_SPEED, param1=0.0,
                        param2=22.5, param3=-1.0, param4=7.0, x=5, y=6, z=7.0)
    stored = ARDUPLANE.store(speed, 5)
    assert (stored.frame, stored.x, stored.y, stored.z) == (m.MAV_FRAME_GLOBAL, 0, 0, 0.0)
    assert (stored.param1, stored.param2, stored.param3, stored.param4) == (0.0, 22.5, -1.0, 0.0)
    jump = MissionItem(seq=3, frame=m.MAV_FRAME_MISSION, command=m.MAV_CMD_DO_JUMP, param1=1.0, param2=-1.0)
    assert (ARDUPLANE.store(jump, 5).param1, ARDUPLANE.store(jump, 5).param2) == (1.0, -1.0)  # int16 repeat
    with pytest.raises(ItemRefused) as refused:
        ARDUPLANE.store(replace(jump, param1=0.0), 5)
    assert refused.value.result == m.MAV_MISSION_ERROR
    with pytest.raises(ItemRefused):
        ARDUPLANE.store(replace(jump, param1=5.0), 5)


def test_ardupilot_loiters_pack_their_radius():
    turns = MissionItem(seq=1, frame=m.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=m.MAV_CMD_NAV_LOITER_TURNS,
                        param1=2.7, param3=-80.4, param4=1.0, x=WP.x, y=WP.y, z=50.0)
    stored = ARDUPLANE.store(turns, 5)
    assert (stored.param1, stored.param2, stored.param3, stored.param4) == (2.0, 0.0, -80.0, 1.0)
    assert ARDUPLANE.loiter_circle(stored) == (80.0, 1)  # negative radius: counter-clockwise
    # radii above 255 m are kept in tens of metres (LOITER_TURNS packs radius and turns in a uint16): 305 -> 300
    assert ARDUPLANE.store(replace(turns, param3=305.0), 5).param3 == 300.0
    assert ARDUPLANE.store(replace(turns, param1=0.5), 5).param1 == 0.5  # under one turn: kept in 256ths
    time_item = replace(turns, command=m.MAV_CMD_NAV_LOITER_TIME, param1=30.9, param3=100.0, param4=0.0)
    stored = ARDUPLANE.store(time_item, 5)
    assert (stored.param1, stored.param3) == (30.0, 1.0)  # no room for a radius: the sign only
    assert ARDUPLANE.loiter_circle(stored) == (60.0, -1)  # always WP_LOITER_RAD
    unlim = replace(turns, command=m.MAV_CMD_NAV_LOITER_UNLIM, param1=0.0, param3=0.0, param4=0.0)
    assert ARDUPLANE.loiter_circle(ARDUPLANE.store(unlim, 5)) == (60.0, -1)  # radius 0: WP_LOITER_RAD


def test_ardupilot_refusals_name_the_result():
    cases = [(replace(WP, x=95 * 10**7), m.MAV_MISSION_INVALID_PARAM5_X),
             (replace(WP, y=-181 * 10**7), m.MAV_MISSION_INVALID_PARAM6_Y),
             (replace(WP, z=math.nan), m.MAV_MISSION_INVALID_PARAM7),
             (replace(WP, param2=math.nan), m.MAV_MISSION_INVALID_PARAM2),
             (replace(WP, param1=math.inf), m.MAV_MISSION_INVALID_PARAM1),
             (replace(WP, frame=m.MAV_FRAME_LOCAL_NED), m.MAV_MISSION_UNSUPPORTED_FRAME),
             (replace(WP, command=m.MAV_CMD_NAV_SPLINE_WAYPOINT, param4=0.0), m.MAV_MISSION_UNSUPPORTED),  # plane
             (replace(WP, command=m.MAV_CMD_DO_SET_MODE, frame=m.MAV_FRAME_MISSION, param4=0.0),
              m.MAV_MISSION_UNSUPPORTED)]
    for item, result in cases:
        with pytest.raises(ItemRefused) as refused:
            ARDUPLANE.store(item, 5)
        assert refused.value.result == result, item


def test_ardupilot_keeps_camera_commands_and_their_non_location_fields():
    """Modern AP_Mission stores the camera commands; DIGICAM_CONTROL keeps x and y as bytes, not a location;
    an altitude reads back ``alt * 0.01f``: 5 cm as 0.049999997."""
    capture = MissionItem(seq=1, frame=m.MAV_FRAME_MISSION, command=m.MAV_CMD_IMAGE_START_CAPTURE, param1=0.0,
                          param2=2.5, param3=10.0, param4=0.0)
    stored = ARDUPLANE.store(capture, 5)
    assert (stored.param2, stored.param3, stored.frame) == (2.5, 10.0, m.MAV_FRAME_GLOBAL)
    control = MissionItem(seq=1, frame=m.MAV_FRAME_MISSION, command=m.MAV_CMD_DO_DIGICAM_CONTROL, param1=1.0,
                          param2=2.0, param3=3.0, param4=4.0, x=300, y=-1, z=7.5)
    stored = ARDUPLANE.store(control, 5)
    assert (stored.x, stored.y, stored.z) == (300 & 0xFF, (-1) & 0xFF, 0.0)  # uint8_t fields, no z kept
    low = ARDUPLANE.store(replace(WP, z=0.05), 5)
    assert low.z == float(np.float32(np.float32(5) * np.float32(0.01))) != float(np.float32(0.05))


def test_ardupilot_acceptance_is_param2_else_the_l1_turn_distance():
    stored = ARDUPLANE.store(WP, 5)
    assert ARDUPLANE.waypoint_acceptance_m(stored, 45.0, 50.0) == 20.0
    plain = ARDUPLANE.store(replace(WP, param2=0.0), 5)
    assert ARDUPLANE.waypoint_acceptance_m(plain, 120.0, 50.0) == 50.0  # min(WP_RADIUS 90, L1 50)
    assert ARDUPLANE.waypoint_acceptance_m(plain, 45.0, 50.0) == pytest.approx(25.0)  # scaled by 45 / 90
    assert ARDUPLANE.waypoint_acceptance_m(plain, 45.0, 200.0) == pytest.approx(45.0)  # WP_RADIUS 90 * 45 / 90


def test_px4_keeps_what_mission_item_s_has():
    stored = PX4_FIXED_WING.store(WP, 5)
    assert stored.frame == m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and stored.z == float(np.float32(42.23))
    assert stored.param1 == 3.0 and stored.param2 == float(np.float32(20.8)) and stored.param3 == 0.0
    assert math.isnan(stored.param4)  # NaN survives
    assert PX4_FIXED_WING.store(replace(WP, param4=-90.0), 5).param4 == pytest.approx(270.0, abs=1e-4)
    assert PX4_FIXED_WING.store(replace(WP, frame=m.MAV_FRAME_GLOBAL_RELATIVE_ALT), 5).frame == \
        m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    jump = MissionItem(seq=3, frame=m.MAV_FRAME_MISSION, command=m.MAV_CMD_DO_JUMP, param1=1.0, param2=-1.0)
    assert PX4_FIXED_WING.store(jump, 5).param2 == 0.0  # uint16: "forever" does not survive
    for item, result in [(replace(WP, command=m.MAV_CMD_NAV_LOITER_TURNS), m.MAV_MISSION_UNSUPPORTED),
                         (replace(WP, frame=m.MAV_FRAME_GLOBAL_TERRAIN_ALT), m.MAV_MISSION_UNSUPPORTED_FRAME),
                         (replace(WP, command=m.MAV_CMD_NAV_RETURN_TO_LAUNCH), m.MAV_MISSION_UNSUPPORTED)]:
        with pytest.raises(ItemRefused) as refused:
            PX4_FIXED_WING.store(item, 5)
        assert refused.value.result == result
    assert PX4_FIXED_WING.waypoint_acceptance_m(stored, 90.0, 50.0) == 50.0  # the item's radius is ignored
    assert PX4_FIXED_WING.waypoint_acceptance_m(stored, 90.0, 4.0) == 10.0  # NAV_ACC_RAD


def test_modes_round_trip_per_autopilot():
    for name in ("ardupilot", "px4"):
        autopilot = autopilot_named(name)
        for mode in FlightMode:
            base, custom, sub = autopilot.set_mode_params(mode)
            assert autopilot.mode_of(base, custom, sub) == mode
    assert ARDUPLANE.custom_mode(FlightMode.AUTO) == 10 and PX4_FIXED_WING.custom_mode(FlightMode.AUTO) == (4 << 16) | (4 << 24)
    with pytest.raises(ValueError, match="ardupilot, px4"):
        autopilot_named("betaflight")


def _one_by_one(autopilot, items):
    """storable_mission without its memo: every item through storable on its own (the reference)."""
    return autopilot._each(items, autopilot.storable)


def _outcome(call):
    try:
        return call()
    except ItemRefused as exc:
        return ("refused", exc.seq, exc.result, exc.reason)


@pytest.mark.parametrize("autopilot", [ARDUPLANE, PX4_FIXED_WING], ids=lambda a: a.name)
@pytest.mark.parametrize("seed", range(12))
def test_storable_mission_works_out_a_shape_once_and_gives_what_each_item_gives_alone(autopilot, seed):
    rng = np.random.default_rng(seed)
    frames = [m.MAV_FRAME_GLOBAL_RELATIVE_ALT, m.MAV_FRAME_GLOBAL_INT, m.MAV_FRAME_GLOBAL_TERRAIN_ALT,
              m.MAV_FRAME_MISSION, m.MAV_FRAME_LOCAL_NED]
    commands = [m.MAV_CMD_NAV_WAYPOINT, m.MAV_CMD_NAV_LOITER_TURNS, m.MAV_CMD_NAV_LOITER_TIME, m.MAV_CMD_NAV_LAND,
                m.MAV_CMD_DO_CHANGE_SPEED, m.MAV_CMD_DO_JUMP, m.MAV_CMD_NAV_TAKEOFF, m.MAV_CMD_DO_SET_ROI]
    params = [0.0, 1.0, 20.8, 300.0, -2.0, math.nan, 0.53]
    shapes = [dict(frame=int(rng.choice(frames)), command=int(rng.choice(commands)),
                   param1=float(rng.choice(params)), param2=float(rng.choice(params)),
                   param3=float(rng.choice(params[:-2])), param4=float(rng.choice(params)),
                   z=float(rng.choice([0.0, 80.0, 42.23, 0.53, math.nan]))) for _ in range(6)]
    items = []
    for seq in range(60):
        shape = shapes[int(rng.integers(len(shapes)))]
        lat = int(rng.choice([-353632610, 900000001, -353632610 + int(rng.integers(1000))]))
        altitude = rng.choice([shape["z"], float(rng.uniform(-50.0, 500.0)), round(float(rng.uniform(0, 300)), 2),
                               0.004, 0.53, 9e4, 82999.99, math.nan])
        items.append(MissionItem(seq=seq, x=lat, y=1491652300 + int(rng.integers(1000)),
                                 **{**shape, "z": float(altitude)}))
    valid = [item for item in items if _outcome(lambda: _one_by_one(autopilot, [replace(item, seq=0)]))[0] !=
             "refused"]
    valid = [replace(item, seq=k) for k, item in enumerate(valid)]
    assert _outcome(lambda: autopilot.storable_mission(valid)) == _outcome(lambda: _one_by_one(autopilot, valid))
    # with refused items in: the same first refusal (index, result and reason)
    assert _outcome(lambda: autopilot.storable_mission(items)) == _outcome(lambda: _one_by_one(autopilot, items))
    for k in range(0, len(items), 7):
        tail = [replace(item, seq=j) for j, item in enumerate(items[k:])]
        assert _outcome(lambda: autopilot.storable_mission(tail)) == _outcome(lambda: _one_by_one(autopilot, tail))


@pytest.mark.parametrize("autopilot", [ARDUPLANE, PX4_FIXED_WING], ids=lambda a: a.name)
def test_stored_shapes_kept_from_earlier_missions_give_what_each_item_gives_alone(autopilot):
    """The memo of stored shapes outlives a mission: missions of the same shapes at other positions, altitudes
    and counts, stored one after another, each give what their items give one by one, refusals included."""
    autopilot.__dict__.pop("_stored_shapes", None)
    rng = np.random.default_rng(7)
    shapes = [dict(frame=m.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=m.MAV_CMD_NAV_WAYPOINT, param2=float(r))
              for r in (0.0, 5.0, 20.0)] + [dict(frame=m.MAV_FRAME_GLOBAL, command=m.MAV_CMD_NAV_LOITER_TIME,
                                                 param1=10.0, param3=1.0)]
    for mission in range(8):
        count = int(rng.integers(1, 40))
        altitudes = [0.0, 42.23, 120.0, 0.004, 82999.99] if mission % 2 else [80.0, 42.23, 0.53]
        items = [MissionItem(seq=k, x=-353632610 + int(rng.integers(10**5)), y=1491652300 + int(rng.integers(10**5)),
                             z=float(rng.choice(altitudes)), **shapes[int(rng.integers(len(shapes)))])
                 for k in range(count)]
        assert _outcome(lambda: autopilot.storable_mission(items)) == _outcome(lambda: _one_by_one(autopilot, items))
    assert autopilot.__dict__["_stored_shapes"]


def test_a_shape_worked_out_once_still_refuses_an_altitude_its_centimetre_puts_past_the_limit():
    """82999.99 m is stored, but its centimetre that reads back as itself is 83000 m, which ArduPilot refuses
    (LOCATION_ALT_MAX_M): the second of two waypoints of one shape is refused as it is on its own."""
    first = replace(WP, seq=0, current=0, z=80.0)
    second = replace(first, seq=1, x=first.x + 1000, z=82999.99)
    alone = _outcome(lambda: _one_by_one(ARDUPLANE, [first, second]))
    assert alone[:3] == ("refused", 1, m.MAV_MISSION_INVALID_PARAM7)
    assert _outcome(lambda: ARDUPLANE.storable_mission([first, second])) == alone


@pytest.mark.parametrize("autopilot", [ARDUPLANE, PX4_FIXED_WING], ids=lambda a: a.name)
def test_positions_stored_as_arrays_are_those_stored_one_by_one(autopilot):
    """``storable_positions`` gives each altitude ``storable_position`` gives, and None exactly when
    ``storable_position`` refuses one of them: latitudes and longitudes at and past their limits, altitudes that
    are not numbers, past float32, and ArduPilot's 83 km limit before and after the centimetre."""
    waypoint = MissionItem(seq=0, frame=m.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=m.MAV_CMD_NAV_WAYPOINT)
    lats = [-353632610, 900000000, -900000000, 900000001, -900000001, 2**40]
    lons = [1491652300, 1800000000, -1800000000, 1800000001, -1800000001]
    altitudes = [80.0, 42.23, 0.004, -0.0, 82999.99, 82999.999, 83000.0, -83000.0, 1e39, math.inf, math.nan]
    rng = np.random.default_rng(5)
    for _ in range(400):
        size = int(rng.integers(1, 5))
        items = [waypoint.with_fields(x=int(rng.choice(lats[:3] if rng.random() < 0.7 else lats)),
                                      y=int(rng.choice(lons[:3] if rng.random() < 0.7 else lons)),
                                      z=float(rng.choice(altitudes[:5] if rng.random() < 0.6 else altitudes)))
                 for _ in range(size)]
        one_by_one = []
        for item in items:
            try:
                one_by_one.append(autopilot.storable_position(item)[2])
            except ItemRefused:
                one_by_one = None
                break
        at_once = autopilot.storable_positions(np.array([i.x for i in items], dtype=np.int64),
                                               np.array([i.y for i in items], dtype=np.int64),
                                               np.array([i.z for i in items], dtype=float))
        if one_by_one is None:
            assert at_once is None, items
        else:
            assert at_once is not None and repr(at_once.tolist()) == repr(one_by_one), items


@pytest.mark.parametrize("autopilot", [ARDUPLANE, PX4_FIXED_WING], ids=lambda a: a.name)
def test_items_stored_on_their_own_are_remembered_field_for_field(autopilot):
    """``storable_mission`` remembers an item stored on its own by every field: a speed item with a throttle of
    -0.0 after one of 0.0 (equal items), and the same DO_JUMP in missions of other counts, each give what they
    give one by one."""
    speed = MissionItem(seq=0, frame=m.MAV_FRAME_MISSION, command=m.MAV_CMD_DO_CHANGE_SPEED, param2=20.0)
    jump = MissionItem(seq=2, frame=m.MAV_FRAME_MISSION, command=m.MAV_CMD_DO_JUMP, param1=1.0, param2=3.0)
    for throttle in (0.0, -0.0, 0.0):
        items = [speed.with_fields(param3=throttle), replace(WP, seq=1, current=0), jump]
        assert repr(autopilot.storable_mission(items)) == repr(_one_by_one(autopilot, items))
    for count in (3, 5, 4):
        items = [speed, replace(WP, seq=1, current=0), jump] + [replace(WP, seq=k, current=0) for k in range(3, count)]
        assert _outcome(lambda: autopilot.storable_mission(items)) == _outcome(lambda: _one_by_one(autopilot, items))
