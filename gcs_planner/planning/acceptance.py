"""Where ArduPlane should take each waypoint of an optimized run as reached: its acceptance radius (param2).

ArduPlane (``ArduPlane/commands_logic.cpp``, ``verify_nav_wp``) completes a NAV_WAYPOINT within its param2
(an integer 0..255 m) or once past its finish line; when param2 is 0, within
``AP_L1_Control::turn_distance(WP_RADIUS, turn)``: up to 90 m early at a 90 deg turn. It then steers onto the
next leg, tracking the line from the waypoint it took to the next one with its L1 look-ahead.

On the decimated optimized path the inserted waypoints are a polyline close to a smooth curve. Taking each
one a turn radius ``R = V^2 / a_max`` early makes the vehicle steer along the curve (its L1 law otherwise lags
the polyline's corners); but a waypoint must never lie inside the radius of the one before it, or the vehicle
takes several at once. So:

* an inserted waypoint: ``floor(min(R, gap - GAP_MARGIN_M))``, ``gap`` the distance to the next waypoint;
* a run's own waypoint whose param2 is 0: ``floor(min(OWN_WAYPOINT_RADIUS_M, gap - GAP_MARGIN_M))``: the
  plan passes through it exactly and the vehicle should too (a waypoint with its own radius keeps it);
* never below 1 m (0 would mean the default) and never above 255 (a byte).

Measured on the embedded ArduPlane vehicle (no wind; worst miss of an original waypoint / worst arrival
error against the schedule), paper scenario 2, perimeter patrol, survey, circuit: this rule 0.96 m / 0.22 s,
1.27 m / 0.17 s, 4.27 m / 2.05 s, 0.72 m / 0.02 s, and no waypoint taken in the same step as the one before;
half the gap at each end instead (so that taking one waypoint can never put the vehicle inside the next one's
radius) 5.0 m / 0.76 s, 5.3 m / 1.1 s, 9.9 m / 7.0 s, 8.9 m / 0.6 s: the L1 law then lags every corner.

PX4's fixed wing ignores param2 (``mission_block.cpp``, ``is_mission_item_reached``: it switches at the
controller's switch distance), so nothing here applies to it.
"""
from __future__ import annotations

import math

import numpy as np

GAP_MARGIN_M = 1.0
"""The acceptance radius ends at least this far (m) short of the next waypoint."""
OWN_WAYPOINT_RADIUS_M = 5.0
"""Acceptance radius (m) of the mission's own waypoints that ask for the default (param2 0)."""
MIN_RADIUS_M = 1
"""Smallest radius emitted (m): 0 would mean the autopilot's default."""
MAX_RADIUS_M = 255
"""ArduPlane stores param2 in a byte."""


def acceptance_radii_m(points: np.ndarray, own: np.ndarray, turn_radius_m: float | np.ndarray,
                       next_xy: tuple[float, float] | None = None) -> np.ndarray:
    """Integer acceptance radius (m) of each of ``points[1:]`` (see the module docstring), shape (P - 1,).

    ``points``: (P, 2) the run's start and then every waypoint the timed mission flies, ENU metres;
    ``own``: (P - 1,) True where the waypoint is the mission's own (not inserted); ``turn_radius_m``: the
    turn radius there, one for all or (P - 1,) (in wind, g^2 / a_max with g the planned ground speed there: the
    track turns wider downwind); ``next_xy``: where the vehicle goes after the last one (None: nowhere known).
    """
    points = np.asarray(points, dtype=float)
    gaps = np.hypot(*np.diff(points, axis=0).T)
    after = np.append(gaps[1:], math.dist(points[-1], next_xy) if next_xy is not None else np.inf)
    cap = np.where(np.asarray(own, dtype=bool), OWN_WAYPOINT_RADIUS_M, turn_radius_m)
    radius = np.minimum(cap, after - GAP_MARGIN_M)
    return np.clip(np.floor(radius), MIN_RADIUS_M, MAX_RADIUS_M).astype(int)
