"""Steady-wind kinematics the solver and the ground station share (pure Python, no numba).

A vehicle flying at airspeed V with air heading psi in a steady wind w moves over the ground at
V (cos psi, sin psi) + w. To make its ground track follow a course u = (cos chi, sin chi) it must cancel the
wind's cross-track component w x u with its own, which leaves along-track ground speed

    g(chi) = w . u + sqrt(V^2 - (w x u)^2)       (w x u = w_x u_y - w_y u_x)

possible only while V > |w x u| and g > 0.
"""
from __future__ import annotations

import math

import numpy as np


def ground_speed_along(course_rad: float, airspeed_m_s: float, wind_m_s: tuple[float, float]) -> float:
    """Ground speed (m/s) along ``course_rad`` (rad, from +x counter-clockwise) when the air heading is chosen
    so that the ground track follows that course, at airspeed ``airspeed_m_s`` in the steady wind ``wind_m_s``
    (east, north) m/s.

    Raises ValueError when the crosswind component is at least the airspeed (no air heading holds the course)
    or the resulting ground speed is not positive (the headwind leaves no progress).
    """
    ux, uy = math.cos(course_rad), math.sin(course_rad)
    wx, wy = float(wind_m_s[0]), float(wind_m_s[1])
    speed = float(airspeed_m_s)
    cross = wx * uy - wy * ux
    if not speed > abs(cross):
        raise ValueError(
            f"course {course_rad:.4f} rad cannot be held at airspeed {speed} m/s in wind ({wx}, {wy}) m/s: "
            f"crosswind component {abs(cross):.3f} m/s is not below the airspeed"
        )
    ground = wx * ux + wy * uy + math.sqrt(speed * speed - cross * cross)
    if not ground > 0.0:
        raise ValueError(
            f"course {course_rad:.4f} rad makes no progress at airspeed {speed} m/s in wind ({wx}, {wy}) m/s: "
            f"ground speed {ground:.3f} m/s"
        )
    return ground


def ground_speeds_along(course_rad: np.ndarray, airspeed_m_s: float, wind_m_s: tuple[float, float]) -> np.ndarray:
    """:func:`ground_speed_along` of every course in ``course_rad`` (S,) rad at once, (S,) m/s: the same formula,
    with 0 where that raises (no air heading holds the course, or the headwind leaves no progress)."""
    ux, uy = np.cos(course_rad), np.sin(course_rad)
    wx, wy = float(wind_m_s[0]), float(wind_m_s[1])
    speed = float(airspeed_m_s)
    cross = wx * uy - wy * ux
    ground = wx * ux + wy * uy + np.sqrt(np.maximum(speed * speed - cross * cross, 0.0))
    return np.where((np.abs(cross) < speed) & (ground > 0.0), ground, 0.0)


def air_heading_for_course(course_rad: float, airspeed_m_s: float, wind_m_s: tuple[float, float]) -> float:
    """The air heading (rad) whose ground track follows ``course_rad`` in the wind (see
    :func:`ground_speed_along`); raises ValueError where that function does."""
    ground = ground_speed_along(course_rad, airspeed_m_s, wind_m_s)
    vx = ground * math.cos(course_rad) - float(wind_m_s[0])
    vy = ground * math.sin(course_rad) - float(wind_m_s[1])
    return math.atan2(vy, vx)
