"""The waypoint trajectory problem: what is to be solved, independent of how.

Discretization (the contract every method and every outside check shares):

* S = len(waypoints) + 1 segments, n = ``nodes_per_segment`` Euler steps each, K = S*n steps, K+1 nodes.
* Segment j lasts theta_j seconds, its step is dt_j = theta_j / n, and
  x_{k+1} = x_k + dt_j * (V cos psi_k, V sin psi_k, a_k / V)   (the paper's eq. 39, constant speed).
* Waypoint j sits at node (j+1)*n; the target is node K.
* J = 1/2 W_N |x_K - x_target|^2 (heading error wrapped to (-pi, pi]) + sum_k 1/2 R a_k^2 dt_j
      (+ W_t * sum_j theta_j when the optional ``time_weight`` W_t is set; 0 by default, as in the paper).
* |a_k| <= accel limit; theta_j within its bounds.

State x = (x_m east, y_m north, psi_rad course from +x counter-clockwise); control a = lateral acceleration
in m/s^2; all units SI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Sequence, Union

import numpy as np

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
    num_segments = len(p.waypoints) + 1
    guess = _per_segment_guess(p.segment_time_guess_s, num_segments)
    bounds = _per_segment_bounds(p.segment_time_bounds_s, num_segments)
    _finite("segment_time_guess_s", guess)
    _finite("segment_time_bounds_s", bounds)
    ends = np.vstack([start[:2], wps.reshape(-1, 2), target[:2]])
    for j in range(num_segments):
        lo, hi = bounds[j]
        if lo <= 0.0 or hi <= 0.0:
            raise ValueError(f"segment_time_bounds_s[{j}] must be positive, got ({lo}, {hi})")
        if lo > hi:
            raise ValueError(f"segment_time_bounds_s[{j}] is inverted: min {lo} > max {hi}")
        if not lo <= guess[j] <= hi:
            raise ValueError(f"segment_time_guess_s[{j}] = {guess[j]} lies outside its bounds ({lo}, {hi})")
        distance = float(np.hypot(*(ends[j + 1] - ends[j])))
        if p.speed_m_s * hi < distance:
            raise ValueError(
                f"segment_time_bounds_s[{j}]: max {hi} s at speed_m_s {p.speed_m_s} covers "
                f"{p.speed_m_s * hi:.1f} m, less than the {distance:.1f} m straight-line distance of segment {j}"
            )
