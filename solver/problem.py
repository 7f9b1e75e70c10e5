"""The waypoint trajectory problem: what is to be solved, independent of how.

Discretization (the contract every method and every outside check shares):

* S = len(waypoints) + 1 segments, n = ``nodes_per_segment`` Euler steps each, K = S*n steps, K+1 nodes.
* Segment j lasts theta_j seconds, its step is dt_j = theta_j / n, and
  x_{k+1} = x_k + dt_j * (V cos psi_k + w_x, V sin psi_k + w_y, a_k / V)
  (the paper's eq. 39, constant airspeed, plus the steady wind w = ``wind_m_s``, (0, 0) by default).
  psi is the air-relative heading; the control turns it at a / V; the ground velocity is air velocity + wind.
* Waypoint j sits at node (j+1)*n; the target is node K.
* J = 1/2 W_N |x_K - x_target|^2 (heading error wrapped to (-pi, pi]; the target heading is an air heading) + sum_k 1/2 R a_k^2 dt_j
      (+ W_t * sum_j theta_j when the optional ``time_weight`` W_t is set; 0 by default, as in the paper).
* |a_k| <= accel limit; theta_j within its bounds.
* Fence zones (``zones``): g_z(p_k) <= 0 at every node k = 1..K for every zone z, where g_z is the signed
  distance to the zone's boundary, signed so that violation is positive, plus its margin (solver.zones).

State x = (x_m east, y_m north, psi_rad air heading from +x counter-clockwise; in still air it is the course);
control a = lateral acceleration in m/s^2; all units SI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Sequence, Union

import numpy as np

from solver.wind import ground_speed_along, ground_speeds_along
from solver.zones import Zone, check_zones, pack_zones

# Wind at or above this fraction of the airspeed is refused; a chord whose best-case ground speed is at or
# below MIN_PROGRESS_FRACTION of it cannot be flown. (With |w| < 0.9 V the ground speed along any course is
# at least V - |w| > 0.1 V, so the second check guards the first's constant rather than a reachable case.)
MAX_WIND_FRACTION = 0.9
MIN_PROGRESS_FRACTION = 0.05

TimeGuess = Union[float, Sequence[float]]
TimeBounds = Union[tuple[float, float], Sequence[tuple[float, float]]]


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _finite(name: str, value: np.ndarray) -> None:
    if not np.all(np.isfinite(value)):
        raise ValueError(f"{name} must be finite, got {value.tolist()}")


@dataclass(frozen=True)
class WaypointProblem:
    """A planar waypoint problem with free per-segment flight times (see the module docstring).

    Attributes:
        start: (x_m, y_m, psi_rad) initial state.
        target: (x_m, y_m, psi_rad) desired final state (soft, weighted by ``terminal_weight``).
        waypoints: positions (x_m, y_m) the path must pass, in order; may be empty.
        segment_time_guess_s: one float for all segments, or one per segment (S values).
        segment_time_bounds_s: one (min, max) pair in seconds for all segments, or one per segment.
        nodes_per_segment: Euler steps per segment (n).
        speed_m_s: constant airspeed V.
        accel_limit_m_s2: lateral acceleration limit |a| <= a_max.
        terminal_weight: W_N (the same weight on x, y and psi).
        control_weight: R.
        time_weight: W_t, cost per second of flight (not in the paper; 0 keeps its cost). Without it the
            segment times only trade control energy, which always falls as a leg gets longer, so sharp
            corners take their whole upper bound; a positive W_t prices time against energy.
        wind_m_s: steady wind (east, north) in m/s in the problem frame; ground velocity = air velocity + wind.
            Its magnitude must stay below 0.9 V. The heading state psi (and the target's heading) is the air
            heading.
        zones: fence zones (:class:`solver.zones.PolygonZone`, :class:`solver.zones.CircleZone`), each a
            constraint g_z(p_k) <= 0 at every node k >= 1; start, waypoints and target must respect them.
    """

    start: tuple[float, float, float]
    target: tuple[float, float, float]
    waypoints: Sequence[tuple[float, float]] = field(default_factory=list)
    segment_time_guess_s: TimeGuess = 9.0
    segment_time_bounds_s: TimeBounds = (5.0, 20.0)
    nodes_per_segment: int = 90
    speed_m_s: float = 30.0
    accel_limit_m_s2: float = 30.0
    terminal_weight: float = 15.0
    control_weight: float = 1.0
    time_weight: float = 0.0
    wind_m_s: tuple[float, float] = (0.0, 0.0)
    zones: Sequence[Zone] = ()

    def __post_init__(self) -> None:
        validate(self)

    # Derived quantities (cached: the problem is immutable; treat the returned arrays as read-only) -------
    @property
    def num_segments(self) -> int:
        """S, the number of segments (waypoints + 1)."""
        return len(self.waypoints) + 1

    @property
    def num_steps(self) -> int:
        """K = S * n, the number of Euler steps (controls)."""
        return self.num_segments * self.nodes_per_segment

    @property
    def turn_radius_m(self) -> float:
        """V^2 / a_max: the tightest turn in the air mass, metres."""
        return self.speed_m_s**2 / self.accel_limit_m_s2

    @cached_property
    def start_array(self) -> np.ndarray:
        """Start state, shape (3,)."""
        return _frozen(np.array(self.start, dtype=float))

    @cached_property
    def target_array(self) -> np.ndarray:
        """Target state, shape (3,)."""
        return _frozen(np.array(self.target, dtype=float))

    @cached_property
    def waypoint_array(self) -> np.ndarray:
        """Waypoint positions, shape (S-1, 2), metres."""
        return _frozen(np.array(self.waypoints, dtype=float).reshape(-1, 2))

    @cached_property
    def waypoint_nodes(self) -> np.ndarray:
        """Node index of each waypoint, (j+1)*n, shape (S-1,)."""
        return _frozen((np.arange(1, self.num_segments) * self.nodes_per_segment).astype(np.int64))

    @cached_property
    def time_guess(self) -> np.ndarray:
        """Per-segment time guess theta_j, shape (S,), seconds."""
        return _frozen(_per_segment_guess(self.segment_time_guess_s, self.num_segments))

    @cached_property
    def time_bounds(self) -> np.ndarray:
        """Per-segment (min, max) time bounds, shape (S, 2), seconds."""
        return _frozen(_per_segment_bounds(self.segment_time_bounds_s, self.num_segments).copy())

    @cached_property
    def time_lower_s(self) -> np.ndarray:
        """Per-segment lower time bounds, shape (S,), seconds (contiguous, for the kernels)."""
        return _frozen(np.ascontiguousarray(self.time_bounds[:, 0]))

    @cached_property
    def time_upper_s(self) -> np.ndarray:
        """Per-segment upper time bounds, shape (S,), seconds (contiguous, for the kernels)."""
        return _frozen(np.ascontiguousarray(self.time_bounds[:, 1]))

    @cached_property
    def wind_array(self) -> np.ndarray:
        """Steady wind (w_x, w_y), shape (2,), m/s."""
        return _frozen(np.array(self.wind_m_s, dtype=float).reshape(2))

    @property
    def wind_x(self) -> float:
        """East component of the wind, m/s."""
        return float(self.wind_array[0])

    @property
    def wind_y(self) -> float:
        """North component of the wind, m/s."""
        return float(self.wind_array[1])

    @cached_property
    def zone_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The zones packed for the kernels: (params (Z, 6), offsets (Z+1,), vertices (V, 2)); see
        :mod:`solver.zone_kernels`."""
        return tuple(_frozen(a) for a in pack_zones(tuple(self.zones)))  # type: ignore[return-value]

    @property
    def num_zones(self) -> int:
        """Z, the number of fence zones."""
        return len(self.zones)

    @cached_property
    def segment_endpoints(self) -> np.ndarray:
        """Positions the segments join: start, waypoints..., target; shape (S+1, 2), metres."""
        return _frozen(np.vstack([self.start_array[:2], self.waypoint_array, self.target_array[:2]]))


def _per_segment_guess(guess: TimeGuess, num_segments: int) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(guess, dtype=float))
    if arr.size == 1:
        arr = np.full(num_segments, float(arr[0]))
    if arr.shape != (num_segments,):
        raise ValueError(
            f"segment_time_guess_s must be a float or {num_segments} values (one per segment), got {arr.size}"
        )
    return arr


def _per_segment_bounds(bounds: TimeBounds, num_segments: int) -> np.ndarray:
    arr = np.asarray(bounds, dtype=float)
    if arr.shape == (2,):
        arr = np.tile(arr, (num_segments, 1))
    if arr.shape != (num_segments, 2):
        raise ValueError(
            f"segment_time_bounds_s must be one (min, max) pair or {num_segments} pairs, got shape {arr.shape}"
        )
    return arr


def _segments_to_check(ends: np.ndarray, guess: np.ndarray, bounds: np.ndarray, wind: np.ndarray,
                       speed: float) -> np.ndarray:
    """Indices of the segments that may fail a check of :func:`validate`, in order: the same checks on
    whole arrays, with a margin, so that a segment left out certainly passes and the scalar checks (and their
    messages) run only where one may fail. ``ends`` (S+1, 2) m, ``guess`` (S,) s, ``bounds`` (S, 2) s."""
    lo, hi = bounds[:, 0], bounds[:, 1]
    chord = np.diff(ends, axis=0)
    distance = np.hypot(chord[:, 0], chord[:, 1])
    margin = 1e-9
    ground = np.full(distance.shape, speed)
    if np.any(wind != 0.0):  # as validate: the best-case ground speed along each chord, 0 where none holds it
        along = ground_speeds_along(np.arctan2(chord[:, 1], chord[:, 0]), speed * (1.0 - margin), tuple(wind))
        ground = np.where(distance > 0.0, along, speed)
    suspect = (lo <= 0.0) | (hi <= 0.0) | (lo > hi) | ~((lo <= guess) & (guess <= hi))
    suspect |= ground <= MIN_PROGRESS_FRACTION * speed * (1.0 + margin) + margin
    suspect |= ground * hi < distance * (1.0 + margin) + margin
    return np.flatnonzero(suspect)


def validate(p: WaypointProblem) -> None:
    """Raise ValueError naming the field and value of the first thing wrong with ``p``."""
    start = np.asarray(p.start, dtype=float)
    target = np.asarray(p.target, dtype=float)
    if start.shape != (3,):
        raise ValueError(f"start must be (x_m, y_m, psi_rad), got {p.start!r}")
    if target.shape != (3,):
        raise ValueError(f"target must be (x_m, y_m, psi_rad), got {p.target!r}")
    _finite("start", start)
    _finite("target", target)
    wps = np.asarray(p.waypoints, dtype=float)
    if wps.size and (wps.ndim != 2 or wps.shape[1] != 2):
        raise ValueError(f"waypoints must be a list of (x_m, y_m) pairs, got shape {wps.shape}")
    _finite("waypoints", wps)
    if not isinstance(p.nodes_per_segment, (int, np.integer)) or p.nodes_per_segment < 1:
        raise ValueError(f"nodes_per_segment must be a positive integer, got {p.nodes_per_segment!r}")
    for name in ("speed_m_s", "accel_limit_m_s2"):
        value = float(getattr(p, name))
        if not math.isfinite(value) or value <= 0.0:
            raise ValueError(f"{name} must be positive and finite, got {value!r}")
    for name in ("terminal_weight", "control_weight", "time_weight"):
        value = float(getattr(p, name))
        if not math.isfinite(value) or value < 0.0:
            raise ValueError(f"{name} must be non-negative and finite, got {value!r}")
    if float(p.control_weight) <= 0.0:
        raise ValueError(f"control_weight must be positive, got {p.control_weight!r}")
    wind = np.asarray(p.wind_m_s, dtype=float)
    if wind.shape != (2,):
        raise ValueError(f"wind_m_s must be (east, north) in m/s, got {p.wind_m_s!r}")
    _finite("wind_m_s", wind)
    if float(np.hypot(*wind)) >= MAX_WIND_FRACTION * float(p.speed_m_s):
        raise ValueError(
            f"wind_m_s ({wind[0]}, {wind[1]}) has magnitude {float(np.hypot(*wind)):.2f} m/s, not below "
            f"{MAX_WIND_FRACTION} x speed_m_s {p.speed_m_s} = {MAX_WIND_FRACTION * float(p.speed_m_s):.2f} m/s"
        )
    num_segments = len(p.waypoints) + 1
    guess = _per_segment_guess(p.segment_time_guess_s, num_segments)
    bounds = _per_segment_bounds(p.segment_time_bounds_s, num_segments)
    _finite("segment_time_guess_s", guess)
    _finite("segment_time_bounds_s", bounds)
    ends = np.vstack([start[:2], wps.reshape(-1, 2), target[:2]])
    for j in _segments_to_check(ends, guess, bounds, wind, float(p.speed_m_s)):
        lo, hi = bounds[j]
        if lo <= 0.0 or hi <= 0.0:
            raise ValueError(f"segment_time_bounds_s[{j}] must be positive, got ({lo}, {hi})")
        if lo > hi:
            raise ValueError(f"segment_time_bounds_s[{j}] is inverted: min {lo} > max {hi}")
        if not lo <= guess[j] <= hi:
            raise ValueError(f"segment_time_guess_s[{j}] = {guess[j]} lies outside its bounds ({lo}, {hi})")
        chord = ends[j + 1] - ends[j]
        distance = float(np.hypot(*chord))
        ground = float(p.speed_m_s)
        if distance > 0.0 and np.any(wind != 0.0):
            course = math.atan2(chord[1], chord[0])
            try:
                ground = ground_speed_along(course, float(p.speed_m_s), (float(wind[0]), float(wind[1])))
            except ValueError:
                ground = 0.0
            if ground <= MIN_PROGRESS_FRACTION * float(p.speed_m_s):
                raise ValueError(
                    f"segment {j}: its chord (course {math.degrees(course):.1f} deg) cannot be flown in wind_m_s "
                    f"({wind[0]}, {wind[1]}) at speed_m_s {p.speed_m_s}: ground speed along it {ground:.2f} m/s"
                )
        if ground * hi < distance:
            raise ValueError(
                f"segment_time_bounds_s[{j}]: max {hi} s at speed_m_s {p.speed_m_s} covers "
                f"{ground * hi:.1f} m, less than the {distance:.1f} m straight-line distance of segment {j}"
                + (f" (best-case ground speed {ground:.2f} m/s in wind_m_s ({wind[0]}, {wind[1]}))"
                   if np.any(wind != 0.0) else "")
            )
    if isinstance(p.zones, (str, bytes)) or not isinstance(p.zones, (list, tuple)):
        raise ValueError(f"zones must be a sequence of PolygonZone or CircleZone, got {type(p.zones).__name__}")
    points = [("start", start[:2])]
    points += [(f"waypoints[{j}]", w) for j, w in enumerate(wps.reshape(-1, 2))]
    points.append(("target", target[:2]))
    check_zones(p.zones, points)
