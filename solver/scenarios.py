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

import numpy as np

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
    num_waypoints: Optional[int] = None,
) -> WaypointProblem:
    """A seeded random problem with harsh geometry, for robustness tests and benchmarks.

    1 to ``max_waypoints`` waypoints; legs 40-400 m that turn by up to 170 degrees, so that waypoints often lie
    behind the vehicle or inside its 30 m turn circle; a random start course; bounds from the straight-line
    time to that plus a full turn plus 2 s (as the ground station sets them, :func:`segment_time_window`, with
    the ground speed along the chord in ``wind_m_s``); 60 steps per segment. ``num_waypoints`` fixes the count
    (no draw for it; the scaling family).
    """
    count = int(rng.integers(1, max_waypoints + 1)) if num_waypoints is None else int(num_waypoints)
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


def _route_problem(
    points: list[tuple[float, float]], start_course: float, end_course: float, *, nodes_per_segment: int,
    speed_m_s: float, accel_limit_m_s2: float, wind_m_s: Optional[tuple[float, float]], slack_s: float,
    guess_factor: float, time_weight: float = 0.0, zones=(),
) -> WaypointProblem:
    """The problem through ``points`` (start, waypoints..., target) with bounds from
    :func:`segment_time_window` and guesses ``guess_factor`` x the lower bound."""
    bounds, guesses = [], []
    for p, q in zip(points[:-1], points[1:]):
        lower, upper = segment_time_window(p, q, speed_m_s, accel_limit_m_s2, wind_m_s, slack_s)
        bounds.append((lower, upper))
        guesses.append(min(guess_factor * lower, upper))
    return WaypointProblem(
        start=(*points[0], start_course), target=(*points[-1], end_course), waypoints=points[1:-1],
        segment_time_guess_s=guesses, segment_time_bounds_s=bounds, nodes_per_segment=nodes_per_segment,
        speed_m_s=speed_m_s, accel_limit_m_s2=accel_limit_m_s2, time_weight=time_weight,
        wind_m_s=(0.0, 0.0) if wind_m_s is None else tuple(map(float, wind_m_s)), zones=tuple(zones),
    )


def lawnmower_points(num_waypoints: int, line_length_m: float = 400.0, spacing_m: float = 80.0,
                     origin: tuple[float, float] = (0.0, 0.0)) -> list[tuple[float, float]]:
    """Start, ``num_waypoints`` waypoints and target of a lawnmower survey: parallel lines along +-x of
    ``line_length_m``, ``spacing_m`` apart in +y, flown alternately; the waypoints are the line ends."""
    x0, y0 = origin
    points = [(x0, y0)]
    for i in range(num_waypoints + 1):
        line = (i + 1) // 2
        at_far_end = (i // 2) % 2 == 0
        # i even: run along the line (to its other end); i odd: step across to the next line.
        x = x0 + (line_length_m if at_far_end else 0.0)
        y = y0 + line * spacing_m
        points.append((x, y))
    return points


def lawnmower_problem(
    num_waypoints: int, *, line_length_m: float = 400.0, spacing_m: float = 80.0, nodes_per_segment: int = 30,
    speed_m_s: float = 30.0, accel_limit_m_s2: float = 30.0, wind_m_s: Optional[tuple[float, float]] = None,
    time_weight: float = 50.0, zones=(),
) -> WaypointProblem:
    """A lawnmower survey (:func:`lawnmower_points`): 180-degree hairpins between lines ``spacing_m`` apart
    (at 80 m and a 30 m turn radius, no bulb needed; below 60 m a bulb turn is forced). Bounds as the ground
    station sets them (straight-line time to that plus a full turn plus 2 s), guess 1.1x the lower bound."""
    points = lawnmower_points(num_waypoints, line_length_m, spacing_m)
    last = math.atan2(points[-1][1] - points[-2][1], points[-1][0] - points[-2][0])
    return _route_problem(points, 0.0, last,
                          nodes_per_segment=nodes_per_segment, speed_m_s=speed_m_s, accel_limit_m_s2=accel_limit_m_s2,
                          wind_m_s=wind_m_s, slack_s=2.0, guess_factor=1.1, time_weight=time_weight, zones=zones)


def hairpin_problem(
    rng, num_waypoints: int, *, leg_m: tuple[float, float] = (250.0, 350.0),
    turn_deg: tuple[float, float] = (157.0, 172.0), nodes_per_segment: int = 30, speed_m_s: float = 30.0,
    accel_limit_m_s2: float = 30.0, wind_m_s: Optional[tuple[float, float]] = None, time_weight: float = 50.0,
) -> WaypointProblem:
    """A seeded zig-zag of hairpins: every leg turns by 157-172 degrees from the previous one, alternately
    left and right, legs 250-350 m; bounds from the straight-line time to that plus a full turn plus 2 s."""
    heading = rng.uniform(-math.pi, math.pi)
    start_course = heading
    points = [(0.0, 0.0)]
    side = 1.0
    for _ in range(num_waypoints + 1):
        length = rng.uniform(*leg_m)
        points.append((points[-1][0] + length * math.cos(heading), points[-1][1] + length * math.sin(heading)))
        heading += side * math.radians(rng.uniform(*turn_deg))
        side = -side
    last = math.atan2(points[-1][1] - points[-2][1], points[-1][0] - points[-2][0])
    return _route_problem(points, start_course, last, nodes_per_segment=nodes_per_segment, speed_m_s=speed_m_s,
                          accel_limit_m_s2=accel_limit_m_s2, wind_m_s=wind_m_s, slack_s=2.0, guess_factor=1.1,
                          time_weight=time_weight)


def random_fenced_problem(rng, *, max_waypoints: int = 4, nodes_per_segment: int = 40,
                          fence_vertices: Optional[int] = None, exclusions: Optional[int] = None):
    """A seeded random fenced problem, for tests and benchmarks; returns the problem, or None where the draw
    put a start, waypoint or target inside a zone (the problem is then refused, as it should be).

    Route: :func:`random_problem` geometry (1..``max_waypoints`` waypoints, legs 150-350 m, turns up to
    100 deg), bounds from the straight-line time to that plus a full turn plus 25 s (room for detours).
    Inclusion polygon around the route: star-shaped about the route's centroid with ``fence_vertices``
    vertices (default 5-12) at radii 120-260 m beyond the route's extent in that direction (often concave),
    margin 0-15 m. Exclusions near the legs (default 1-2): circles of radius 20-60 m or random convex
    quadrilaterals, centred on a leg offset sideways by up to 0.8 of their size, margin 0-10 m.
    """
    from solver.zones import CircleZone, PolygonZone  # noqa: PLC0415

    base = random_problem(rng, int(rng.integers(1, max_waypoints + 1)), nodes_per_segment=nodes_per_segment)
    points = [tuple(p) for p in base.segment_endpoints]
    route = np.array(points)
    centre = route.mean(axis=0)
    count = int(fence_vertices) if fence_vertices else int(rng.integers(5, 13))
    angles = np.linspace(0.0, 2.0 * math.pi, count, endpoint=False) + rng.uniform(-0.3, 0.3, count) * (
        2.0 * math.pi / count) + rng.uniform(0, 2 * math.pi)
    rel = route - centre
    rho = np.hypot(rel[:, 0], rel[:, 1])
    reach = float(rho.max())
    radii = reach + rng.uniform(120.0, 260.0, count)
    fence = PolygonZone(centre + np.column_stack([radii * np.cos(angles), radii * np.sin(angles)]), inclusion=True,
                        margin_m=float(rng.uniform(0.0, 15.0)))
    zones = [fence]
    for _ in range(int(exclusions) if exclusions is not None else int(rng.integers(1, 3))):
        leg = int(rng.integers(0, len(points) - 1))
        a, b = np.array(points[leg]), np.array(points[leg + 1])
        u = (b - a) / np.hypot(*(b - a))
        normal = np.array([-u[1], u[0]])
        size = float(rng.uniform(20.0, 60.0))
        centre_z = a + rng.uniform(0.35, 0.65) * (b - a) + rng.uniform(-0.8, 0.8) * size * normal
        margin = float(rng.uniform(0.0, 10.0))
        if rng.uniform() < 0.5:
            zones.append(CircleZone(tuple(centre_z), size, inclusion=False, margin_m=margin))
        else:
            phis = np.sort(rng.uniform(0.0, 2.0 * math.pi, 4))
            r = size * rng.uniform(0.6, 1.0, 4)
            verts = centre_z + np.column_stack([r * np.cos(phis), r * np.sin(phis)])
            try:
                zones.append(PolygonZone(_convex(verts), inclusion=False, margin_m=margin))
            except ValueError:
                zones.append(CircleZone(tuple(centre_z), size, inclusion=False, margin_m=margin))
    bounds = [(lo, hi + 23.0) for lo, hi in base.time_bounds]
    try:
        return WaypointProblem(
            start=base.start, target=base.target, waypoints=base.waypoints, segment_time_guess_s=base.time_guess,
            segment_time_bounds_s=bounds, nodes_per_segment=nodes_per_segment, zones=tuple(zones),
        )
    except ValueError:
        return None


def _convex(points: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of a few points; raises ValueError if it is degenerate."""
    pts = sorted(map(tuple, points))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    hull: list = []
    for sequence in (pts, pts[::-1]):
        chain: list = []
        for p in sequence:
            while len(chain) >= 2 and cross(chain[-2], chain[-1], p) <= 0:
                chain.pop()
            chain.append(p)
        hull.extend(chain[:-1])
    if len(hull) < 3:
        raise ValueError("degenerate hull")
    return np.array(hull)
