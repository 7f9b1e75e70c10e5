"""The paper's scenarios (Zheng et al., Aerospace 2024, 11, 420) as ready problems.

Shared settings (Tables 1-3): start (0 m, 0 m, 0 deg), target (450 m, 450 m, 45 deg), V = 30 m/s,
a_max = 30 m/s^2, W_N = 15 I3, R = 1, bounds [5, 20] s, N = 270 nodes in all.

Scenario 1 (Table 2) lists five waypoints 70-100 m apart with a 13.5 s guess per segment. Read literally
(one trajectory through all five, six segments) it has no sensible solution at 30 m/s with a 5 s minimum per
segment (150 m of flight between waypoints 70-100 m apart forces loops). The paper's own text ("in all five
cases ... one large deflection", Figure 2 with one curve per case) reads it as five separate cases with one
waypoint each; both readings are shipped.
"""
from __future__ import annotations

import math
from typing import Optional

from solver.problem import WaypointProblem
from solver.wind import ground_speed_along

START = (0.0, 0.0, 0.0)
TARGET = (450.0, 450.0, math.radians(45.0))
TOTAL_NODES = 270
COMMON = dict(speed_m_s=30.0, accel_limit_m_s2=30.0, terminal_weight=15.0, control_weight=1.0,
              segment_time_bounds_s=(5.0, 20.0))

SCENARIO1_WAYPOINTS = ((80.0, 250.0), (150.0, 250.0), (250.0, 250.0), (350.0, 250.0), (420.0, 250.0))
SCENARIO2_WAYPOINTS = ((90.0, 180.0), (360.0, 270.0))


def scenario2() -> WaypointProblem:
    """Scenario 2 (Table 3): two waypoints, three segments of 90 nodes, guess 9 s each."""
    return WaypointProblem(
        start=START, target=TARGET, waypoints=list(SCENARIO2_WAYPOINTS), segment_time_guess_s=9.0,
        nodes_per_segment=TOTAL_NODES // 3, **COMMON,
    )


def scenario1_cases() -> list[WaypointProblem]:
    """Scenario 1 as the paper's text reads it: five cases, one waypoint each, two segments of 135 nodes."""
    return [
        WaypointProblem(
            start=START, target=TARGET, waypoints=[wp], segment_time_guess_s=13.5,
            nodes_per_segment=TOTAL_NODES // 2, **COMMON,
        )
        for wp in SCENARIO1_WAYPOINTS
    ]


def scenario1_literal() -> WaypointProblem:
    """Scenario 1 read literally: all five waypoints in one trajectory, six segments of 45 nodes."""
    return WaypointProblem(
        start=START, target=TARGET, waypoints=list(SCENARIO1_WAYPOINTS), segment_time_guess_s=13.5,
        nodes_per_segment=TOTAL_NODES // 6, **COMMON,
    )


def segment_time_window(
    p: tuple[float, float], q: tuple[float, float], speed_m_s: float, accel_limit_m_s2: float,
    wind_m_s: Optional[tuple[float, float]], slack_s: float,
) -> tuple[float, float]:
    """(lower, upper) time bounds in seconds for the chord p -> q (metres) as the ground station sets them.

    Lower: the chord over the best-case ground speed along it (:func:`solver.wind.ground_speed_along`; the
    airspeed in still air). Upper: that plus a full turn (2 pi V / a_max, stretched by V / (V - |w|) in wind)
    plus ``slack_s``.
    """
    full_turn_s = 2.0 * math.pi * speed_m_s / accel_limit_m_s2
    distance = math.dist(p, q)
    ground = speed_m_s
    if wind_m_s is not None and (wind_m_s[0] or wind_m_s[1]):
        if distance > 0.0:
            ground = ground_speed_along(math.atan2(q[1] - p[1], q[0] - p[0]), speed_m_s, wind_m_s)
        full_turn_s *= speed_m_s / (speed_m_s - math.hypot(*wind_m_s))
    straight_s = distance / ground
    return straight_s, straight_s + full_turn_s + slack_s


def random_problem(
    rng, num_waypoints: int, *, nodes_per_segment: int = 60, speed_m_s: float = 30.0, accel_limit_m_s2: float = 30.0,
    wind_m_s: Optional[tuple[float, float]] = None,
) -> WaypointProblem:
    """A seeded random problem with sensible geometry, for tests and benchmarks.

    Legs are 150-350 m long and turn by up to 100 degrees from the previous leg; the target heading is within
    60 degrees of the last leg. Each segment's time is bounded below by its straight-line time and above by
    that plus a full turn plus 5 s (:func:`segment_time_window`; in ``wind_m_s`` the straight-line time is at
    the ground speed along the chord); the guess is 1.2x the straight-line time. ``rng`` is a numpy Generator;
    the wind draws nothing from it, so the geometry of a seed is the same in any wind.
    """
    course = rng.uniform(-math.pi, math.pi)
    start = (0.0, 0.0, course)
    points = [(0.0, 0.0)]
    heading = course
    for _ in range(num_waypoints + 1):
        heading += rng.uniform(-math.radians(100.0), math.radians(100.0))
        length = rng.uniform(150.0, 350.0)
        x, y = points[-1]
        points.append((x + length * math.cos(heading), y + length * math.sin(heading)))
    target = (*points[-1], heading + rng.uniform(-math.radians(60.0), math.radians(60.0)))
    bounds, guesses = [], []
    for p, q in zip(points[:-1], points[1:]):
        lower, upper = segment_time_window(p, q, speed_m_s, accel_limit_m_s2, wind_m_s, 5.0)
        bounds.append((lower, upper))
        guesses.append(1.2 * lower)
    return WaypointProblem(
        start=start, target=target, waypoints=points[1:-1], segment_time_guess_s=guesses,
        segment_time_bounds_s=bounds, nodes_per_segment=nodes_per_segment, speed_m_s=speed_m_s,
        accel_limit_m_s2=accel_limit_m_s2, terminal_weight=15.0, control_weight=1.0,
        wind_m_s=(0.0, 0.0) if wind_m_s is None else tuple(map(float, wind_m_s)),
    )


def random_turning_problem(
    rng, max_waypoints: int = 7, *, time_weight: float = 50.0, wind_m_s: Optional[tuple[float, float]] = None,
) -> WaypointProblem:
    """A seeded random problem with harsh geometry, for robustness tests and benchmarks.

    1 to ``max_waypoints`` waypoints; legs 40-400 m that turn by up to 170 degrees, so that waypoints often lie
    behind the vehicle or inside its 30 m turn circle; a random start course; bounds from the straight-line
    time to that plus a full turn plus 2 s (as the ground station sets them, :func:`segment_time_window`, with
    the ground speed along the chord in ``wind_m_s``); 60 steps per segment.
    """
    count = int(rng.integers(1, max_waypoints + 1))
    points = [(0.0, 0.0)]
    heading = rng.uniform(-math.pi, math.pi)
    for _ in range(count + 1):
        heading += rng.uniform(-math.radians(170.0), math.radians(170.0))
        length = rng.uniform(40.0, 400.0)
        points.append((points[-1][0] + length * math.cos(heading), points[-1][1] + length * math.sin(heading)))
    speed, accel = 30.0, 30.0
    bounds, guesses = [], []
    for p, q in zip(points[:-1], points[1:]):
        lower, upper = segment_time_window(p, q, speed, accel, wind_m_s, 2.0)
        bounds.append((lower, upper))
        guesses.append(lower + 1.0)
    return WaypointProblem(
        start=(0.0, 0.0, rng.uniform(-3.0, 3.0)), target=(*points[-1], heading), waypoints=points[1:-1],
        segment_time_guess_s=guesses, segment_time_bounds_s=bounds, nodes_per_segment=60, speed_m_s=speed,
        accel_limit_m_s2=accel, time_weight=time_weight,
        wind_m_s=(0.0, 0.0) if wind_m_s is None else tuple(map(float, wind_m_s)),
    )
