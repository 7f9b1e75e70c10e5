"""Point-mass fixed-wing flight model: the paper's kinematics plus altitude, airspeed changes and wind.

Horizontal motion is the paper's unicycle model flown through a moving air mass::

    x' = V cos(psi) + w_x,   y' = V sin(psi) + w_y,   psi' = a / V

with ``V`` the (horizontal) airspeed, ``psi`` the heading of the air-relative velocity (radians,
counter-clockwise from east; with no wind it is the ground course) and ``a`` the commanded lateral
acceleration, limited to ``params.max_lateral_accel``. The bank angle that produces ``a`` in a coordinated
turn is ``atan(a / g)``. Altitude follows its command through a first-order response with climb/sink rate
limits, airspeed follows its command with a longitudinal acceleration limit, and the wind is a steady vector
plus an optional first-order Gauss-Markov gust whose noise the caller supplies (so ``step`` stays pure and a
seeded generator makes runs repeatable).

Everything is SI in a local ENU frame (x east, y north, z up, metres) whose origin is home.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from mavlink_mission.geodesy import wrap_angle

GRAVITY = 9.80665  # m/s^2


@dataclass(frozen=True)
class FlightParams:
    """Vehicle and atmosphere parameters (SI).

    ``wind_east``/``wind_north`` are the steady wind velocity (m/s, the direction the air moves *towards*).
    ``gust_sigma`` is the standard deviation (m/s) of each horizontal gust component and ``gust_tau`` its
    correlation time (s); ``gust_sigma = 0`` disables gusts.
    """

    cruise_airspeed: float = 30.0  # m/s
    min_airspeed: float = 15.0  # m/s
    max_airspeed: float = 45.0  # m/s
    max_longitudinal_accel: float = 3.0  # m/s^2, airspeed change rate
    max_lateral_accel: float = 30.0  # m/s^2
    max_climb_rate: float = 5.0  # m/s
    max_sink_rate: float = 5.0  # m/s
    altitude_time_constant: float = 2.0  # s, first-order altitude response below the rate limits
    wind_east: float = 0.0  # m/s
    wind_north: float = 0.0  # m/s
    gust_sigma: float = 0.0  # m/s
    gust_tau: float = 5.0  # s


@dataclass(frozen=True)
class FlightState:
    """Vehicle state (SI, ENU metres, origin at home).

    ``psi`` is the heading of the air-relative velocity (rad, CCW from east), ``airspeed`` the horizontal
    airspeed (m/s), ``lateral_accel`` the lateral acceleration flown during the last step (m/s^2, positive
    turns left/CCW), ``climb_rate`` the vertical speed (m/s, up positive), ``gust_east``/``gust_north`` the
    current gust velocity (m/s) and ``time`` the simulated time (s).
    """

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    psi: float = 0.0
    airspeed: float = 30.0
    lateral_accel: float = 0.0
    climb_rate: float = 0.0
    gust_east: float = 0.0
    gust_north: float = 0.0
    time: float = 0.0


@dataclass(frozen=True)
class FlightCommand:
    """What guidance asks for: lateral acceleration (m/s^2, +CCW), altitude (m, ENU z) and airspeed (m/s)."""

    lateral_accel: float = 0.0
    altitude: float = 0.0
    airspeed: float = 30.0


def clamp(value: float, low: float, high: float) -> float:
    """``value`` limited to the closed interval [low, high]."""
    return max(low, min(high, value))


def bank_angle(lateral_accel: float) -> float:
    """Bank angle (rad) of a coordinated level turn with lateral acceleration ``lateral_accel`` (m/s^2).

    Positive for a left (CCW) turn here; MAVLink's roll (right wing down positive) is its negative.
    """
    return math.atan2(lateral_accel, GRAVITY)


def wind_velocity(state: FlightState, params: FlightParams) -> tuple[float, float]:
    """Total wind (steady + gust) as (east, north) in m/s."""
    return params.wind_east + state.gust_east, params.wind_north + state.gust_north


def ground_velocity(state: FlightState, params: FlightParams) -> tuple[float, float]:
    """Ground velocity (east, north) in m/s: air velocity plus wind."""
    we, wn = wind_velocity(state, params)
    return state.airspeed * math.cos(state.psi) + we, state.airspeed * math.sin(state.psi) + wn


def _arc_displacement(speed: float, psi0: float, turn_rate: float, dt: float) -> tuple[float, float]:
    """Displacement (east, north) in m of a constant-speed, constant-turn-rate arc of duration ``dt``."""
    if abs(turn_rate * dt) < 1e-9:
        return speed * math.cos(psi0) * dt, speed * math.sin(psi0) * dt
    psi1 = psi0 + turn_rate * dt
    r = speed / turn_rate
    return r * (math.sin(psi1) - math.sin(psi0)), -r * (math.cos(psi1) - math.cos(psi0))


def _gust_update(gust: float, sigma: float, tau: float, dt: float, noise: float) -> float:
    """Exact discrete first-order Gauss-Markov update of one gust component (m/s); ``noise`` ~ N(0, 1)."""
    if sigma <= 0.0:
        return 0.0
    phi = math.exp(-dt / max(tau, 1e-6))
    return phi * gust + sigma * math.sqrt(max(0.0, 1.0 - phi * phi)) * noise


def step(
    state: FlightState,
    command: FlightCommand,
    dt: float,
    params: FlightParams,
    noise: tuple[float, float] = (0.0, 0.0),
) -> FlightState:
    """Advance ``state`` by ``dt`` seconds under ``command``; pure.

    Within the step the lateral acceleration (clamped to +-``max_lateral_accel``) and airspeed are held, so
    the air-relative path is an exact circular arc; the wind (steady + gust at the start of the step) adds a
    straight drift. ``noise`` is a pair of standard-normal samples driving the east/north gusts (ignored when
    ``params.gust_sigma`` is 0).
    """
    if dt <= 0.0:
        return state
    # airspeed: rate-limited towards the command, within the envelope
    v_cmd = clamp(command.airspeed, params.min_airspeed, params.max_airspeed)
    dv = clamp(v_cmd - state.airspeed, -params.max_longitudinal_accel * dt, params.max_longitudinal_accel * dt)
    v = state.airspeed + dv
    v_mid = 0.5 * (state.airspeed + v)
    a = clamp(command.lateral_accel, -params.max_lateral_accel, params.max_lateral_accel)
    turn_rate = a / max(v_mid, 1e-3)
    ax, ay = _arc_displacement(v_mid, state.psi, turn_rate, dt)
    we, wn = wind_velocity(state, params)
    # altitude: first-order towards the command, climb/sink rate limited
    climb = clamp((command.altitude - state.z) / max(params.altitude_time_constant, dt),
                  -params.max_sink_rate, params.max_climb_rate)
    return replace(
        state,
        x=state.x + ax + we * dt,
        y=state.y + ay + wn * dt,
        z=state.z + climb * dt,
        psi=wrap_angle(state.psi + turn_rate * dt),
        airspeed=v,
        lateral_accel=a,
        climb_rate=climb,
        gust_east=_gust_update(state.gust_east, params.gust_sigma, params.gust_tau, dt, noise[0]),
        gust_north=_gust_update(state.gust_north, params.gust_sigma, params.gust_tau, dt, noise[1]),
        time=state.time + dt,
    )
