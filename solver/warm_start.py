"""A smooth geometric initial guess, flown closed loop on the solver's own discretization.

The guess path is a C1 cubic Hermite spline through start, waypoints and target (and, with fence zones,
detour knots around exclusion zones that a chord crosses). Its tangents are the start and target headings at
the ends and the bisector of the two adjacent legs at each inner knot, scaled by the chord lengths. Path
samples that break a zone (the spline bulging out of an inclusion fence at a hairpin, or into an exclusion
zone) are pushed back along the zone's gradient to ``clearance`` inside the allowed region.

The vehicle follows the path with an L1-style pursuit on exactly the Euler model the solver rolls out
(per-segment step dt_j = theta_j / n, steady wind): the aim point is the first path point at least L1 ahead;
the commanded air heading is the one whose ground track points at it (the wind triangle), and
a = 2 V^2 sin(eta) / L1 with eta the heading error (a point behind commands the limit). In still air this is
the classic L1 law. Each segment's time theta_j is chosen first, from the path's remaining arc length to the
segment's knot over the ground speed along it, then corrected by a few secant steps on the along-path
progress reached after n steps. Because the controls come from feedback at the solver's own step, rolling
them out reproduces the pursuit's trajectory exactly: the waypoint errors are the pursuit's local tracking
errors and do not grow with the number of waypoints. Cost: O(K) with a small constant.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
from numba import njit

from solver.model import NUMBA_OPTIONS, wrap_angle
from solver.problem import WaypointProblem
from solver.zone_kernels import zone_constraint
from solver.zones import CircleZone

SAMPLES_PER_SEGMENT = 64
# Path sample spacing used by the warm start (m), and the number of secant corrections of a segment's time.
SAMPLE_SPACING_M = 2.5
SECANT_STEPS = 4
# Extra distance (m) beyond a zone's margin at which detour knots and pushed path samples are placed.
DEFAULT_CLEARANCE_M = 5.0


@dataclass(frozen=True)
class WarmStart:
    """An initial guess: controls (K,) in m/s^2 and segment times (S,) in seconds."""

    controls: np.ndarray
    segment_times: np.ndarray


@njit(**NUMBA_OPTIONS)
def hermite_knots_path(
    knots: np.ndarray, start_course: float, end_course: float, samples: np.ndarray
) -> np.ndarray:
    """Hermite spline through ``knots`` (M+1, 2) with ``samples`` (M,) points per piece: shape
    (sum(samples) + 1, 2), metres. Knot j sits at index sum(samples[:j]).

    End tangents follow the given courses (rad); inner tangents bisect the adjacent legs (the incoming leg's
    direction where the legs reverse). Tangent lengths are the piece chords.
    """
    num_pieces = knots.shape[0] - 1
    tangents = np.empty((num_pieces + 1, 2))
    tangents[0, 0] = math.cos(start_course)
    tangents[0, 1] = math.sin(start_course)
    tangents[num_pieces, 0] = math.cos(end_course)
    tangents[num_pieces, 1] = math.sin(end_course)
    chords = np.empty(num_pieces)
    units = np.empty((num_pieces, 2))
    for j in range(num_pieces):
        dx = knots[j + 1, 0] - knots[j, 0]
        dy = knots[j + 1, 1] - knots[j, 1]
        chords[j] = max(math.hypot(dx, dy), 1e-6)
        units[j, 0] = dx / chords[j]
        units[j, 1] = dy / chords[j]
    for j in range(1, num_pieces):
        bx = units[j - 1, 0] + units[j, 0]
        by = units[j - 1, 1] + units[j, 1]
        norm = math.hypot(bx, by)
        if norm > 1e-9:
            tangents[j, 0] = bx / norm
            tangents[j, 1] = by / norm
        else:
            tangents[j, 0] = units[j - 1, 0]
            tangents[j, 1] = units[j - 1, 1]
    total = 0
    for j in range(num_pieces):
        total += samples[j]
    path = np.empty((total + 1, 2))
    index = 0
    for j in range(num_pieces):
        m = samples[j]
        for i in range(m):
            t = i / m
            h00 = 2 * t**3 - 3 * t**2 + 1
            h10 = t**3 - 2 * t**2 + t
            h01 = -2 * t**3 + 3 * t**2
            h11 = t**3 - t**2
            for c in range(2):
                path[index, c] = (
                    h00 * knots[j, c] + h10 * chords[j] * tangents[j, c]
                    + h01 * knots[j + 1, c] + h11 * chords[j] * tangents[j + 1, c]
                )
            index += 1
    path[total, :] = knots[num_pieces]
    return path


def hermite_path(knots: np.ndarray, start_course: float, end_course: float, samples_per_segment: int) -> np.ndarray:
    """Hermite spline through ``knots`` (S+1, 2), sampled: shape (S * samples + 1, 2), metres; point
    j * samples is knot j (see :func:`hermite_knots_path`)."""
    counts = np.full(knots.shape[0] - 1, int(samples_per_segment), dtype=np.int64)
    return hermite_knots_path(np.ascontiguousarray(knots, dtype=float), start_course, end_course, counts)


def spline_path(problem: WaypointProblem, samples_per_segment: int = SAMPLES_PER_SEGMENT) -> np.ndarray:
    """The spline through start, waypoints and target (no detours), shape (S * samples + 1, 2), metres."""
    return hermite_path(problem.segment_endpoints, float(problem.start[2]), float(problem.target[2]),
                        samples_per_segment)


@njit(**NUMBA_OPTIONS)
def push_into_zones(
    path: np.ndarray, fixed: np.ndarray, params: np.ndarray, offsets: np.ndarray, vertices: np.ndarray,
    clearance: float,
) -> None:
    """Move path samples (M, 2) that break a zone, or come within ``clearance`` (m) of breaking it, back along
    the constraint gradient (a few Newton steps on g + clearance = 0), in place. Samples flagged in ``fixed``
    (M,) (the start, waypoints, target) are left alone."""
    for i in range(path.shape[0]):
        if fixed[i]:
            continue
        for _ in range(3):
            moved = False
            for z in range(params.shape[0]):
                g, gx, gy, _, _, _ = zone_constraint(params, offsets, vertices, z, path[i, 0], path[i, 1])
                excess = g + clearance
                if excess > 0.0:
                    path[i, 0] -= excess * gx
                    path[i, 1] -= excess * gy
                    moved = True
            if not moved:
                break


@njit(**NUMBA_OPTIONS)
def _project(path: np.ndarray, arc: np.ndarray, progress: int, last: int, window: float, x: float, y: float):
    """Nearest path sample to (x, y) searching forward from ``progress`` over ``window`` metres of arc, up to
    index ``last``; returns (index, arc length of the projection onto the adjacent path pieces)."""
    best = (path[progress, 0] - x) ** 2 + (path[progress, 1] - y) ** 2
    index = progress
    i = progress + 1
    while i <= last and arc[i] - arc[progress] <= window:
        d = (path[i, 0] - x) ** 2 + (path[i, 1] - y) ** 2
        if d < best:
            best = d
            index = i
        i += 1
    s = arc[index]
    if index < last:
        ex = path[index + 1, 0] - path[index, 0]
        ey = path[index + 1, 1] - path[index, 1]
        length = arc[index + 1] - arc[index]
        if length > 0.0:
            t = ((x - path[index, 0]) * ex + (y - path[index, 1]) * ey) / (length * length)
            if t > 0.0:
                s += min(t, 1.0) * length
    if index > 0 and s == arc[index]:
        ex = path[index, 0] - path[index - 1, 0]
        ey = path[index, 1] - path[index - 1, 1]
        length = arc[index] - arc[index - 1]
        if length > 0.0:
            t = ((x - path[index, 0]) * ex + (y - path[index, 1]) * ey) / (length * length)
            if t < 0.0:
                s += max(t, -1.0) * length
    return index, s


@njit(**NUMBA_OPTIONS)
def _heading_error(x: float, y: float, psi: float, ax: float, ay: float, speed: float, wind_x: float,
                   wind_y: float) -> tuple[bool, float]:
    """(False, 0) at (ax, ay) itself; else (True, the angle (rad) from the air heading ``psi`` to the air
    heading whose ground track points at (ax, ay)): the wind triangle, the course itself when impossible."""
    lx = ax - x
    ly = ay - y
    dist = math.hypot(lx, ly)
    if dist < 1e-9:
        return False, 0.0
    ux = lx / dist
    uy = ly / dist
    cross = wind_x * uy - wind_y * ux
    desired = math.atan2(uy, ux)
    if speed > abs(cross):
        ground = wind_x * ux + wind_y * uy + math.sqrt(speed * speed - cross * cross)
        if ground > 0.0:
            desired = math.atan2(ground * uy - wind_y, ground * ux - wind_x)
    return True, wrap_angle(desired - psi)


@njit(**NUMBA_OPTIONS)
def _pursuit_command(x: float, y: float, psi: float, ax: float, ay: float, speed: float, wind_x: float,
                     wind_y: float, lookahead: float, accel_limit: float) -> float:
    """Lateral acceleration (m/s^2) steering the air heading toward the one whose ground track points at
    (ax, ay) (see the module docstring)."""
    away, eta = _heading_error(x, y, psi, ax, ay, speed, wind_x, wind_y)
    if not away:
        return 0.0
    sin_eta = math.sin(eta)
    if math.cos(eta) < 0.0:
        sin_eta = 1.0 if sin_eta >= 0.0 else -1.0
    a = 2.0 * speed * speed * sin_eta / lookahead
    return min(max(a, -accel_limit), accel_limit)


@njit(**NUMBA_OPTIONS)
def _ground_time(path: np.ndarray, lo: int, hi: int, speed: float, wind_x: float, wind_y: float) -> float:
    """Time (s) to fly the path samples lo..hi at airspeed ``speed`` in the wind (ground speed along each
    piece from the wind triangle, at least 0.1 V)."""
    total = 0.0
    for i in range(lo, hi):
        dx = path[i + 1, 0] - path[i, 0]
        dy = path[i + 1, 1] - path[i, 1]
        length = math.hypot(dx, dy)
        if length <= 0.0:
            continue
        ux = dx / length
        uy = dy / length
        cross = wind_x * uy - wind_y * ux
        ground = 0.1 * speed
        if speed > abs(cross):
            ground = max(wind_x * ux + wind_y * uy + math.sqrt(speed * speed - cross * cross), 0.1 * speed)
        total += length / ground
    return total


@njit(**NUMBA_OPTIONS)
def _fly_segment(
    x: float, y: float, psi: float, progress: int, aim: int, path: np.ndarray, arc: np.ndarray, limit: int,
    last: int, knot: int, n: int, theta: float, speed: float, wind_x: float, wind_y: float, lookahead: float,
    accel_limit: float, trial: np.ndarray,
):
    """Fly n pursuit steps of dt = theta / n from (x, y, psi); the controls go to ``trial`` (n,). Returns the
    end state, progress and aim indices, the end's arc position, and the node (1..n) nearest the knot."""
    h = theta / n
    window = 2.0 * lookahead + 2.0 * h * (speed + math.hypot(wind_x, wind_y))
    kx = path[knot, 0]
    ky = path[knot, 1]
    nearest = n
    nearest_d = np.inf
    for k in range(n):
        progress, _ = _project(path, arc, progress, limit, window, x, y)
        aim = max(aim, progress)
        while aim < last and (path[aim, 0] - x) ** 2 + (path[aim, 1] - y) ** 2 < lookahead * lookahead:
            aim += 1
        ax = path[aim, 0]
        ay = path[aim, 1]
        if (path[progress, 0] - x) ** 2 + (path[progress, 1] - y) ** 2 > 4.0 * lookahead * lookahead:
            # Far off the path (a loop the vehicle could not close in time): head for the knot itself.
            ax = kx
            ay = ky
        a = _pursuit_command(x, y, psi, ax, ay, speed, wind_x, wind_y, lookahead, accel_limit)
        trial[k] = a
        cs = math.cos(psi)
        sn = math.sin(psi)
        x = x + h * (speed * cs + wind_x)
        y = y + h * (speed * sn + wind_y)
        psi = psi + h * a / speed
        d = (x - kx) ** 2 + (y - ky) ** 2
        if d < nearest_d:
            nearest_d = d
            nearest = k + 1
    progress, s_end = _project(path, arc, progress, limit, window, x, y)
    return x, y, psi, progress, aim, s_end, nearest


@njit(**NUMBA_OPTIONS)
def _fly_to_point(
    x: float, y: float, psi: float, kx: float, ky: float, n: int, theta: float, direction: float, speed: float,
    wind_x: float, wind_y: float, accel_limit: float, trial: np.ndarray,
):
    """Fly n steps of dt = theta / n from (x, y, psi) to the point (kx, ky): a full-rate turn in ``direction``
    (+1 counter-clockwise, -1 clockwise) until the ground track points at it, then straight at it (the heading
    error taken out in one step where the limit allows). The controls go to ``trial`` (n,). Returns the end
    state and the step (1..n) nearest the point."""
    h = theta / n
    aligned = False
    nearest = n
    nearest_d = np.inf
    for k in range(n):
        away, eta = _heading_error(x, y, psi, kx, ky, speed, wind_x, wind_y)
        a = 0.0
        if away:
            if not aligned and abs(eta) <= h * accel_limit / speed:
                aligned = True
            a = direction * accel_limit if not aligned else min(max(eta * speed / h, -accel_limit), accel_limit)
        trial[k] = a
        x = x + h * (speed * math.cos(psi) + wind_x)
        y = y + h * (speed * math.sin(psi) + wind_y)
        psi = psi + h * a / speed
        d = (x - kx) ** 2 + (y - ky) ** 2
        if d < nearest_d:
            nearest_d = d
            nearest = k + 1
    return x, y, psi, nearest


@njit(**NUMBA_OPTIONS)
def follow_path_closed_loop(
    start: np.ndarray,
    path: np.ndarray,
    segment_ends: np.ndarray,
    n: int,
    speed: float,
    accel_limit: float,
    time_lo: np.ndarray,
    time_hi: np.ndarray,
    lookahead: float,
    wind_x: float,
    wind_y: float,
    aim_at_knots: bool = False,
    aim_fraction: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Pursuit of ``path`` (M, 2) on the solver's Euler model; segment j ends at path index
    ``segment_ends[j]``. Returns (controls (S*n,), segment_times (S,)).

    Segment j's time: the path's ground time to its knot, corrected by secant steps on the arc position
    reached after n steps; where that still ends more than a turn radius from the knot, the time of closest
    approach when flying the segment's longest time is tried too, and the nearer end is kept. With
    ``aim_at_knots``, where even that is a turn radius off (a knot inside the turn circle, whose loop the path
    pursuit cuts), a full-rate turn either way until the track points at the knot, then straight at it
    (``_fly_to_point``), is tried last (on the 3000-waypoint random family the worst waypoint error goes from
    137 m to 30 m); with ``aim_at_knots`` both are tried beyond ``aim_fraction`` turn radii instead of one.
    """
    num_segments = segment_ends.shape[0]
    controls = np.empty(num_segments * n)
    times = np.empty(num_segments)
    last = path.shape[0] - 1
    arc = np.zeros(path.shape[0])
    for i in range(last):
        arc[i + 1] = arc[i] + math.hypot(path[i + 1, 0] - path[i, 0], path[i + 1, 1] - path[i, 1])
    trial = np.empty(n)
    x = start[0]
    y = start[1]
    psi = start[2]
    progress = 0
    aim = 0
    s_now = 0.0
    radius = speed * speed / accel_limit
    for j in range(num_segments):
        knot = segment_ends[j]
        s_knot = arc[knot]
        lo = time_lo[j]
        hi = time_hi[j]
        # Each segment is pursued from its own start knot on (a vehicle that could not reach the last knot, say
        # a waypoint inside its turn circle, does not drag the rest of the mission behind it), and the
        # progress search never runs past the segment's end knot by more than L1 (a path that crosses itself
        # must not pull the vehicle ahead to a later pass).
        if j > 0 and progress < segment_ends[j - 1]:
            progress = segment_ends[j - 1]
            s_now = arc[progress]
        aim = max(aim, progress)
        limit = knot
        while limit < last and arc[limit] - s_knot < lookahead:
            limit += 1
        theta = _ground_time(path, progress, knot, speed, wind_x, wind_y)
        if s_now > arc[progress]:
            theta -= (s_now - arc[progress]) / speed
        theta = min(max(theta, lo), hi)
        prev_theta = -1.0
        prev_s = 0.0
        best = (x, y, psi, progress, aim, s_now, n)
        for attempt in range(SECANT_STEPS + 1):
            best = _fly_segment(x, y, psi, progress, aim, path, arc, limit, last, knot, n, theta, speed, wind_x,
                                wind_y, lookahead, accel_limit, trial)
            s_end = best[5]
            for k in range(n):
                controls[j * n + k] = trial[k]
            times[j] = theta
            if j == num_segments - 1 or abs(s_end - s_knot) < 0.25 or attempt == SECANT_STEPS:
                break
            # Secant on the progress reached after n steps (the first step uses the average ground speed).
            if prev_theta > 0.0 and abs(s_end - prev_s) > 1e-9:
                slope = (s_end - prev_s) / (theta - prev_theta)
            else:
                slope = max((s_end - s_now) / theta, 0.1 * speed)
            slope = max(slope, 0.1 * speed)
            new_theta = min(max(theta + (s_knot - s_end) / slope, lo), hi)
            prev_theta = theta
            prev_s = s_end
            if abs(new_theta - theta) < 1e-6:
                break
            theta = new_theta
        miss = math.hypot(best[0] - path[knot, 0], best[1] - path[knot, 1])
        far = aim_fraction * radius if aim_at_knots else radius
        if j < num_segments - 1 and miss > far:
            # Fly the longest time, then stop at the closest approach (re-flown at that step, twice).
            candidate_theta = hi
            for _ in range(3):
                other = _fly_segment(x, y, psi, progress, aim, path, arc, limit, last, knot, n, candidate_theta,
                                     speed, wind_x, wind_y, lookahead, accel_limit, trial)
                if other[6] >= n:
                    break
                candidate_theta = max(candidate_theta * other[6] / n, lo)
            other = _fly_segment(x, y, psi, progress, aim, path, arc, limit, last, knot, n, candidate_theta,
                                 speed, wind_x, wind_y, lookahead, accel_limit, trial)
            other_miss = math.hypot(other[0] - path[knot, 0], other[1] - path[knot, 1])
            if other_miss < miss:
                best = other
                miss = other_miss
                for k in range(n):
                    controls[j * n + k] = trial[k]
                times[j] = candidate_theta
        # Still far: turn at the limit either way until the track points at the knot, then fly straight at it;
        # the time is where that passes closest (re-flown at that step, twice), within the segment's bounds;
        # the nearer end is kept.
        if aim_at_knots and j < num_segments - 1 and miss > far:
            for direction in (1.0, -1.0):
                candidate_theta = hi
                for _ in range(3):
                    reached = _fly_to_point(x, y, psi, path[knot, 0], path[knot, 1], n, candidate_theta,
                                            direction, speed, wind_x, wind_y, accel_limit, trial)
                    if reached[3] >= n:
                        break
                    candidate_theta = max(candidate_theta * reached[3] / n, lo)
                reached = _fly_to_point(x, y, psi, path[knot, 0], path[knot, 1], n, candidate_theta,
                                        direction, speed, wind_x, wind_y, accel_limit, trial)
                reached_miss = math.hypot(reached[0] - path[knot, 0], reached[1] - path[knot, 1])
                if reached_miss < miss:
                    miss = reached_miss
                    best = (reached[0], reached[1], reached[2], knot, max(aim, knot), arc[knot], n)
                    for k in range(n):
                        controls[j * n + k] = trial[k]
                    times[j] = candidate_theta
        x, y, psi, progress, aim, s_now = best[0], best[1], best[2], best[3], best[4], best[5]
    return controls, times


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of ``points`` (N, 2), counter-clockwise (monotone chain)."""
    pts = sorted(map(tuple, np.asarray(points, dtype=float)))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _segment_hits_zone(zone, a: np.ndarray, b: np.ndarray, clearance: float) -> bool:
    """Whether the straight chord a->b (metres) comes closer than margin + clearance to an exclusion zone."""
    from solver.zones import constraint_value  # noqa: PLC0415

    length = float(np.hypot(*(b - a)))
    count = max(2, int(length / 2.0) + 1)
    for t in np.linspace(0.0, 1.0, count):
        if constraint_value(zone, a + t * (b - a)) > -clearance:
            return True
    return False


def _detour_candidates(zone, a: np.ndarray, b: np.ndarray, clearance: float) -> list[np.ndarray]:
    """The two detours (left, right of the chord a->b), each a (D, 2) array of knots around the zone."""
    u = (b - a) / max(float(np.hypot(*(b - a))), 1e-9)
    left = np.array([-u[1], u[0]])
    out = []
    if isinstance(zone, CircleZone):
        c = np.asarray(zone.center)
        radius = (zone.radius_m + zone.margin_m + clearance) / math.cos(math.radians(30.0))
        for side in (1.0, -1.0):
            knots = [c + radius * (math.cos(phi) * side * left + math.sin(phi) * u)
                     for phi in np.radians([-60.0, 0.0, 60.0])]
            out.append(np.array(knots))
        return out
    hull = _hull(zone.vertices)
    m = len(hull)
    offset = zone.margin_m + clearance
    moved = []
    for i in range(m):
        prev_edge = hull[i] - hull[i - 1]
        next_edge = hull[(i + 1) % m] - hull[i]
        n1 = np.array([prev_edge[1], -prev_edge[0]]) / np.hypot(*prev_edge)
        n2 = np.array([next_edge[1], -next_edge[0]]) / np.hypot(*next_edge)
        bis = n1 + n2
        cos_half = max(float(np.hypot(*bis)) / 2.0, 1.0 / 3.0)
        moved.append(hull[i] + offset / cos_half * bis / np.hypot(*bis))
    moved = np.array(moved)
    for side in (1.0, -1.0):
        on_side = [i for i in range(m) if side * float(np.dot(moved[i] - a, left)) > 0.0]
        if not on_side:
            out.append(np.zeros((0, 2)))
            continue
        chosen = moved[on_side]
        order = np.argsort((chosen - a) @ u)
        out.append(chosen[order])
    return out


def _path_length(points: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))


def detour_knots(problem: WaypointProblem, flip: bool = False, clearance: float = DEFAULT_CLEARANCE_M
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Knots of the guess path and the knot index of each segment end: (knots (M+1, 2), ends (S,)).

    Around every exclusion zone that a chord (start -> waypoints -> target) crosses, within its margin plus
    ``clearance``, detour knots are inserted on the shorter side (the other side with ``flip``).
    """
    ends_xy = problem.segment_endpoints
    exclusions = [z for z in problem.zones if not z.inclusion]
    knots = [ends_xy[0]]
    ends = []
    for j in range(problem.num_segments):
        a, b = ends_xy[j], ends_xy[j + 1]
        hits = [z for z in exclusions if _segment_hits_zone(z, a, b, clearance)]
        # Order the detours along the chord by the zones' projection on it.
        u = (b - a) / max(float(np.hypot(*(b - a))), 1e-9)

        def along(zone):
            c = np.asarray(zone.center) if isinstance(zone, CircleZone) else zone.vertices.mean(axis=0)
            return float(np.dot(c - a, u))

        for zone in sorted(hits, key=along):
            options = [d for d in _detour_candidates(zone, a, b, clearance) if len(d)]
            if not options:
                continue
            lengths = [_path_length(np.vstack([a, d, b])) for d in options]
            order = np.argsort(lengths)
            pick = options[order[-1] if flip and len(options) > 1 else order[0]]
            knots.extend(pick)
        knots.append(b)
        ends.append(len(knots) - 1)
    return np.array(knots, dtype=float), np.array(ends, dtype=np.int64)


def guess_path(problem: WaypointProblem, flip: bool = False, clearance: float = DEFAULT_CLEARANCE_M
               ) -> tuple[np.ndarray, np.ndarray]:
    """The sampled guess path and each segment's end index: (path (M, 2) metres, ends (S,)).

    Samples every ~2.5 m; detours around crossed exclusion zones; samples pushed back inside the zones.
    """
    knots, knot_ends = detour_knots(problem, flip, clearance)
    chords = np.hypot(*np.diff(knots, axis=0).T)
    counts = np.maximum(8, np.ceil(chords / SAMPLE_SPACING_M)).astype(np.int64)
    path = hermite_knots_path(knots, float(problem.start[2]), float(problem.target[2]), counts)
    index_of_knot = np.concatenate([[0], np.cumsum(counts)])
    ends = index_of_knot[knot_ends]
    if problem.num_zones:
        fixed = np.zeros(path.shape[0], dtype=np.bool_)
        fixed[0] = True
        fixed[ends] = True
        push_into_zones(path, fixed, *problem.zone_arrays, float(clearance))
    return path, np.ascontiguousarray(ends, dtype=np.int64)


@dataclass(frozen=True)
class GuidePath:
    """What the pursuit follows: the sampled guess path ``points`` (M, 2) in metres, the index of each
    segment's end knot in it ``ends`` (S,), and the look-ahead distance L1 in metres."""

    points: np.ndarray
    ends: np.ndarray
    lookahead_m: float


def guide_path(problem: WaypointProblem, flip: bool = False, lookahead_m: Optional[float] = None) -> GuidePath:
    """The guess path of ``problem`` (``guess_path``) and its look-ahead: ``lookahead_m``, or by default
    max(1.5 turn radii, half a second of flight)."""
    lookahead = float(lookahead_m) if lookahead_m else float(max(1.5 * problem.turn_radius_m,
                                                                 0.5 * problem.speed_m_s))
    points, ends = guess_path(problem, flip)
    return GuidePath(points=points, ends=ends, lookahead_m=lookahead)


def pursue(problem: WaypointProblem, guide: GuidePath, first_segment: int = 0, aim_at_knots: bool = False,
           aim_fraction: float = 1.0) -> WarmStart:
    """``problem``'s warm start by pursuit of ``guide`` from ``problem.start``: its S segments are the guide's
    segments ``first_segment``.. ``first_segment`` + S - 1 (a window of a longer mission whose guide this is;
    0 and the whole guide for the problem's own). ``aim_at_knots``: see ``follow_path_closed_loop``."""
    num_segments = problem.num_segments
    begin = int(guide.ends[first_segment - 1]) if first_segment > 0 else 0
    # The pursuit looks up to L1 past a segment's end: keep the guide up to two segments beyond the last.
    stop = int(guide.ends[min(first_segment + num_segments + 1, guide.ends.shape[0] - 1)]) + 1
    points = np.ascontiguousarray(guide.points[begin:stop])
    ends = np.ascontiguousarray(guide.ends[first_segment:first_segment + num_segments] - begin)
    controls, times = follow_path_closed_loop(
        problem.start_array, points, ends, problem.nodes_per_segment, float(problem.speed_m_s),
        float(problem.accel_limit_m_s2), problem.time_lower_s, problem.time_upper_s, guide.lookahead_m,
        problem.wind_x, problem.wind_y, aim_at_knots, aim_fraction,
    )
    return WarmStart(controls=controls, segment_times=times)


def geometric_warm_start(problem: WaypointProblem, flip: bool = False,
                         lookahead_m: Optional[float] = None, aim_at_knots: bool = False,
                         aim_fraction: float = 1.0) -> WarmStart:
    """Closed-loop spline-following initial guess for ``problem`` (see the module docstring); ``flip`` takes
    the longer side around each crossed exclusion zone; ``aim_at_knots`` flies straight at a waypoint the
    pursuit passes a turn radius off (``follow_path_closed_loop``)."""
    return pursue(problem, guide_path(problem, flip, lookahead_m), aim_at_knots=aim_at_knots,
                  aim_fraction=aim_fraction)
