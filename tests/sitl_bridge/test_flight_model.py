"""Flight model: turn radius, bank angle, wind drift, climb limit, gust determinism."""
import math

import numpy as np
import pytest

from sitl_bridge.flight_model import (
    bank_angle,
    FlightCommand,
    FlightParams,
    FlightState,
    GRAVITY,
    ground_velocity,
    step,
)
from mavlink_mission.wind import wind_from_compass


def fly(state, command, seconds, params, dt=0.02, rng=None):
    track = [state]
    for _ in range(int(round(seconds / dt))):
        noise = tuple(rng.standard_normal(2)) if rng is not None else (0.0, 0.0)
        state = step(state, command, dt, params, noise)
        track.append(state)
    return track


def test_full_turn_radius_is_v2_over_a():
    params = FlightParams()
    v, a = 30.0, 30.0
    period = 2 * math.pi * v / a
    track = fly(FlightState(airspeed=v), FlightCommand(a, 0.0, v), period, params)
    xs = np.array([s.x for s in track])
    ys = np.array([s.y for s in track])
    # circle centre is (0, R) for a CCW turn starting east from the origin
    r = np.hypot(xs - 0.0, ys - v * v / a)
    assert r == pytest.approx(np.full_like(r, v * v / a), abs=0.05)
    assert math.hypot(track[-1].x, track[-1].y) < 0.5  # back at the start after one full circle


def test_lateral_accel_is_limited():
    params = FlightParams()
    s = step(FlightState(), FlightCommand(100.0, 0.0, 30.0), 0.02, params)
    assert s.lateral_accel == pytest.approx(30.0)
    s = step(FlightState(), FlightCommand(-100.0, 0.0, 30.0), 0.02, params)
    assert s.lateral_accel == pytest.approx(-30.0)


def test_bank_angle():
    assert bank_angle(GRAVITY) == pytest.approx(math.radians(45.0))
    assert bank_angle(30.0) == pytest.approx(math.atan(30.0 / GRAVITY))
    assert bank_angle(0.0) == 0.0


def test_wind_drift_ground_track_differs_from_air_track():
    we, wn = wind_from_compass(5.0, 0.0)  # from the north: air moves south
    assert (we, wn) == pytest.approx((0.0, -5.0), abs=1e-12)
    params = FlightParams(wind_east=we, wind_north=wn)
    track = fly(FlightState(psi=0.0), FlightCommand(0.0, 0.0, 30.0), 10.0, params)
    assert track[-1].x == pytest.approx(300.0, abs=1e-6)
    assert track[-1].y == pytest.approx(-50.0, abs=1e-6)
    assert track[-1].psi == pytest.approx(0.0)  # heading through the air unchanged
    assert ground_velocity(track[-1], params) == pytest.approx((30.0, -5.0))


def test_climb_rate_limited_and_altitude_reached():
    params = FlightParams(max_climb_rate=5.0, max_sink_rate=3.0)
    track = fly(FlightState(z=0.0), FlightCommand(0.0, 100.0, 30.0), 10.0, params)
    rates = np.diff([s.z for s in track]) / 0.02
    assert rates.max() <= 5.0 + 1e-9
    assert track[-1].z == pytest.approx(50.0, abs=0.1)
    track = fly(track[-1], FlightCommand(0.0, 100.0, 30.0), 30.0, params)
    assert track[-1].z == pytest.approx(100.0, abs=0.1)
    track = fly(track[-1], FlightCommand(0.0, 0.0, 30.0), 2.0, params)
    assert min(np.diff([s.z for s in track]) / 0.02) >= -3.0 - 1e-9


def test_airspeed_change_is_rate_limited():
    params = FlightParams(max_longitudinal_accel=2.0)
    track = fly(FlightState(airspeed=30.0), FlightCommand(0.0, 0.0, 20.0), 2.0, params)
    assert track[-1].airspeed == pytest.approx(26.0, abs=1e-6)


def test_gusts_are_seeded_and_bounded():
    params = FlightParams(gust_sigma=2.0, gust_tau=3.0)
    a = fly(FlightState(), FlightCommand(), 60.0, params, rng=np.random.default_rng(7))
    b = fly(FlightState(), FlightCommand(), 60.0, params, rng=np.random.default_rng(7))
    c = fly(FlightState(), FlightCommand(), 60.0, params, rng=np.random.default_rng(8))
    assert (a[-1].x, a[-1].y) == (b[-1].x, b[-1].y)
    assert (a[-1].x, a[-1].y) != (c[-1].x, c[-1].y)
    gusts = np.array([s.gust_east for s in a])
    assert 0.0 < gusts.std() < 4.0
