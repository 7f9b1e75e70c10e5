"""A smooth geometric initial guess: fly a spline through the waypoints with L1 path following.

The guess path is a C1 cubic Hermite spline through start, waypoints and target. Its tangents are the
start and target headings at the ends and the bisector of the two adjacent legs at each waypoint, scaled
by the chord lengths. The vehicle model (constant speed, |a| <= a_max) follows it with the L1 law
a = 2 V^2 sin(eta) / L1 (eta: bearing to the point L1 ahead on the path minus course; a point behind the
vehicle commands the limit), integrated finely
(``dt_s``). A segment ends when the vehicle's progress along the path passes the segment's knot; its duration
(clamped to the bounds) is the time guess and its acceleration history, resampled onto the segment's n nodes,
the control guess. It costs well under a millisecond and starts the solver in the basin of a smooth
trajectory, which white-noise guesses often miss.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from solver.model import NUMBA_OPTIONS
from solver.problem import WaypointProblem

SAMPLES_PER_SEGMENT = 64


@dataclass(frozen=True)
class WarmStart:
    """An initial guess: controls (K,) in m/s^2 and segment times (S,) in seconds."""

    controls: np.ndarray
    segment_times: np.ndarray


@njit(**NUMBA_OPTIONS)
def hermite_path(knots: np.ndarray, start_course: float, end_course: float, samples_per_segment: int) -> np.ndarray:
    """Hermite spline through ``knots`` (S+1, 2), sampled: shape (S * samples + 1, 2), metres.

    End tangents follow the given courses (rad); inner tangents bisect the adjacent legs (the incoming leg's
    direction where the legs reverse). Tangent lengths are the segment chords. Point j * samples is knot j.
    """
    num_segments = knots.shape[0] - 1
    tangents = np.empty((num_segments + 1, 2))
    tangents[0, 0] = math.cos(start_course)
    tangents[0, 1] = math.sin(start_course)
    tangents[num_segments, 0] = math.cos(end_course)
    tangents[num_segments, 1] = math.sin(end_course)
    chords = np.empty(num_segments)
    units = np.empty((num_segments, 2))
    for j in range(num_segments):
        dx = knots[j + 1, 0] - knots[j, 0]
        dy = knots[j + 1, 1] - knots[j, 1]
        chords[j] = max(math.hypot(dx, dy), 1e-6)
        units[j, 0] = dx / chords[j]
        units[j, 1] = dy / chords[j]
    for j in range(1, num_segments):
        bx = units[j - 1, 0] + units[j, 0]
        by = units[j - 1, 1] + units[j, 1]
        norm = math.hypot(bx, by)
        if norm > 1e-9:
            tangents[j, 0] = bx / norm
            tangents[j, 1] = by / norm
        else:
            tangents[j, 0] = units[j - 1, 0]
            tangents[j, 1] = units[j - 1, 1]
    path = np.empty((num_segments * samples_per_segment + 1, 2))
    for j in range(num_segments):
        for i in range(samples_per_segment):
            t = i / samples_per_segment
            h00 = 2 * t**3 - 3 * t**2 + 1
            h10 = t**3 - 2 * t**2 + t
            h01 = -2 * t**3 + 3 * t**2
            h11 = t**3 - t**2
            for c in range(2):
                path[j * samples_per_segment + i, c] = (
                    h00 * knots[j, c] + h10 * chords[j] * tangents[j, c]
                    + h01 * knots[j + 1, c] + h11 * chords[j] * tangents[j + 1, c]
                )
    path[num_segments * samples_per_segment, :] = knots[num_segments]
    return path


def spline_path(problem: WaypointProblem, samples_per_segment: int = SAMPLES_PER_SEGMENT) -> np.ndarray:
    """The warm start's spline through start, waypoints and target, shape (S * samples + 1, 2), metres."""
    return hermite_path(problem.segment_endpoints, float(problem.start[2]), float(problem.target[2]),
                        samples_per_segment)


@njit(**NUMBA_OPTIONS)
def follow_path(
    start: np.ndarray,
    path: np.ndarray,
    samples_per_segment: int,
    n: int,
    speed: float,
    accel_limit: float,
    time_lo: np.ndarray,
    time_hi: np.ndarray,
    lookahead: float,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """L1 path following of ``path`` (M, 2); returns (controls (S*n,), segment_times (S,))."""
    num_segments = (path.shape[0] - 1) // samples_per_segment
    controls = np.empty(num_segments * n)
    times = np.empty(num_segments)
    x = start[0]
    y = start[1]
    psi = start[2]
    last = path.shape[0] - 1
    max_steps = int(time_hi.max() / dt) + 2
    history = np.empty(max_steps)
    progress = 0
    aim = 0
    for j in range(num_segments):
        knot = (j + 1) * samples_per_segment
        steps = 0
        limit = int(time_hi[j] / dt) + 1
        while steps < limit:
            # Advance the progress index to the nearest path point (searching forward only).
            best = (path[progress, 0] - x) ** 2 + (path[progress, 1] - y) ** 2
            i = progress + 1
            while i <= min(last, progress + 8):
                d = (path[i, 0] - x) ** 2 + (path[i, 1] - y) ** 2
                if d < best:
                    best = d
                    progress = i
                i += 1
            if progress >= knot and steps > 0:
                break
            # Lookahead point: the first path point at least L1 away, beyond the progress point; it only
            # moves forward along the path.
            aim = max(aim, progress)
            while aim < last and (path[aim, 0] - x) ** 2 + (path[aim, 1] - y) ** 2 < lookahead * lookahead:
                aim += 1
            # sin(eta) from the cross product of course and line of sight; a point behind turns at the limit.
            cs = math.cos(psi)
            sn = math.sin(psi)
            lx = path[aim, 0] - x
            ly = path[aim, 1] - y
            dist = max(math.hypot(lx, ly), 1e-9)
            sin_eta = (cs * ly - sn * lx) / dist
            if cs * lx + sn * ly < 0.0:
                sin_eta = 1.0 if sin_eta >= 0.0 else -1.0
            a = 2.0 * speed * speed * sin_eta / lookahead
            a = min(max(a, -accel_limit), accel_limit)
            history[steps] = a
            x += dt * speed * cs
            y += dt * speed * sn
            psi += dt * a / speed
            steps += 1
        steps = max(steps, 1)
        times[j] = min(max(steps * dt, time_lo[j]), time_hi[j])
        for i in range(n):
            idx = min(int((i + 0.5) / n * steps), steps - 1)
            controls[j * n + i] = history[idx]
    return controls, times


def geometric_warm_start(problem: WaypointProblem, dt_s: float = 0.08) -> WarmStart:
    """Spline-following initial guess for ``problem`` (see the module docstring)."""
    turn_radius = problem.speed_m_s**2 / problem.accel_limit_m_s2
    controls, times = follow_path(
        problem.start_array, spline_path(problem), SAMPLES_PER_SEGMENT, problem.nodes_per_segment,
        float(problem.speed_m_s), float(problem.accel_limit_m_s2),
        problem.time_lower_s, problem.time_upper_s,
        float(max(1.5 * turn_radius, 0.5 * problem.speed_m_s)), float(dt_s),
    )
    return WarmStart(controls=controls, segment_times=times)
