"""A smooth geometric initial guess: fly a spline through the waypoints with L1 path following.

The guess path is a C1 cubic Hermite spline through start, waypoints and target. Its tangents are the
start and target headings at the ends and the bisector of the two adjacent legs at each waypoint, scaled
by the chord lengths. The vehicle model (constant speed, |a| <= a_max) follows it with the L1 law
a = 2 V^2 sin(eta) / L1 (eta: bearing to the point L1 ahead on the path minus course), integrated finely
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

from solver.model import NUMBA_OPTIONS, wrap_angle
from solver.problem import WaypointProblem

SAMPLES_PER_SEGMENT = 64


@dataclass(frozen=True)
class WarmStart:
    """An initial guess: controls (K,) in m/s^2 and segment times (S,) in seconds."""

    controls: np.ndarray
    segment_times: np.ndarray


def spline_path(problem: WaypointProblem, samples_per_segment: int = SAMPLES_PER_SEGMENT) -> np.ndarray:
    """Hermite spline through start, waypoints and target, sampled: shape (S * samples + 1, 2), metres.

    Point ``j * samples_per_segment`` is knot j (start, waypoint j-1, ..., target).
    """
    knots = problem.segment_endpoints
    legs = np.diff(knots, axis=0)
    chords = np.maximum(np.hypot(legs[:, 0], legs[:, 1]), 1e-6)
    units = legs / chords[:, None]
    tangents = np.empty_like(knots)
    tangents[0] = [math.cos(problem.start[2]), math.sin(problem.start[2])]
    tangents[-1] = [math.cos(problem.target[2]), math.sin(problem.target[2])]
    bisectors = units[:-1] + units[1:]
    norms = np.hypot(bisectors[:, 0], bisectors[:, 1])
    # A reversal (legs in opposite directions) has no bisector: keep the incoming leg's direction.
    bisectors = np.where(norms[:, None] > 1e-9, bisectors / np.maximum(norms, 1e-12)[:, None], units[:-1])
    tangents[1:-1] = bisectors
    s = np.linspace(0.0, 1.0, samples_per_segment, endpoint=False)
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    pieces = [
        h00[:, None] * knots[j] + h10[:, None] * chords[j] * tangents[j]
        + h01[:, None] * knots[j + 1] + h11[:, None] * chords[j] * tangents[j + 1]
        for j in range(len(legs))
    ]
    return np.vstack(pieces + [knots[-1:]])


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
    for j in range(num_segments):
        knot = (j + 1) * samples_per_segment
        steps = 0
        limit = int(time_hi[j] / dt) + 1
        while steps < limit:
            # Advance the progress index to the nearest path point (searching forward only).
            best = (path[progress, 0] - x) ** 2 + (path[progress, 1] - y) ** 2
            i = progress + 1
            while i <= min(last, progress + 32):
                d = (path[i, 0] - x) ** 2 + (path[i, 1] - y) ** 2
                if d < best:
                    best = d
                    progress = i
                i += 1
            if progress >= knot and steps > 0:
                break
            # Lookahead point: the first path point at least L1 away, beyond the progress point.
            aim = progress
            while aim < last and (path[aim, 0] - x) ** 2 + (path[aim, 1] - y) ** 2 < lookahead * lookahead:
                aim += 1
            eta = wrap_angle(math.atan2(path[aim, 1] - y, path[aim, 0] - x) - psi)
            a = 2.0 * speed * speed * math.sin(eta) / lookahead
            a = min(max(a, -accel_limit), accel_limit)
            history[steps] = a
            x += dt * speed * math.cos(psi)
            y += dt * speed * math.sin(psi)
            psi += dt * a / speed
            steps += 1
        steps = max(steps, 1)
        times[j] = min(max(steps * dt, time_lo[j]), time_hi[j])
        for i in range(n):
            idx = min(int((i + 0.5) / n * steps), steps - 1)
            controls[j * n + i] = history[idx]
    return controls, times


def geometric_warm_start(problem: WaypointProblem, dt_s: float = 0.01) -> WarmStart:
    """Spline-following initial guess for ``problem`` (see the module docstring)."""
    bounds = problem.time_bounds
    turn_radius = problem.speed_m_s**2 / problem.accel_limit_m_s2
    controls, times = follow_path(
        problem.start_array, spline_path(problem), SAMPLES_PER_SEGMENT, problem.nodes_per_segment,
        float(problem.speed_m_s), float(problem.accel_limit_m_s2),
        np.ascontiguousarray(bounds[:, 0]), np.ascontiguousarray(bounds[:, 1]),
        float(max(1.5 * turn_radius, 0.5 * problem.speed_m_s)), float(dt_s),
    )
    return WarmStart(controls=controls, segment_times=times)
