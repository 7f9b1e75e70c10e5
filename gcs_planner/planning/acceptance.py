"""Where ArduPlane should take each waypoint of an optimized run as reached: its acceptance radius (param2).

ArduPlane (``ArduPlane/commands_logic.cpp``, ``verify_nav_wp``) completes a NAV_WAYPOINT within its param2
(an integer 0..255 m) or once past its finish line; when param2 is 0, within
``AP_L1_Control::turn_distance(WP_RADIUS, turn)``: up to 90 m early at a 90 deg turn. It then steers onto the
next leg, tracking the line from the waypoint it took to the next one with its L1 look-ahead.

On the decimated optimized path the inserted waypoints are a polyline close to a smooth curve. Taking each
one a turn radius ``R = V^2 / a_max`` early makes the vehicle steer along the curve (its L1 law otherwise lags
the polyline's corners). Where the curve is sampled densely (a tight tolerance, a tight turn) the next inserted
waypoint can lie inside that radius: ArduPlane then takes it too at its next navigation update and steers to
the one after, a look-ahead of about R along the curve. Taking several at once would steer through a run of
intermediate aims, so at most one may lie inside. So:

* an inserted waypoint: ``floor(min(R, reach - GAP_MARGIN_M))``, ``reach`` the distance to the waypoint after
  the next one, or to the next one where that is farther (a polyline folding back on itself): at most one
  waypoint inside its radius where the path does not fold back, and never less than short of the next;
* a run's own waypoint between its first and its last whose param2 is 0: ``floor(min(R, gap - GAP_MARGIN_M))``,
  ``gap`` the distance to the next waypoint: taken as early as the inserted waypoints around it, but never with
  the next one. On the optimized path it is one more point of the curve; a smaller radius than its neighbours'
  keeps the vehicle on the chord into it for longer, it turns onto the next one late and lags outside the curve
  after it (the 100-waypoint survey's line starts, which lie in its long turns: 3.6-3.8 m with 5 m against the
  2 m the path is flown to elsewhere). Reaching past the next waypoint as an inserted one may, it cuts it instead
  where the wind makes the turn radius large (paper scenario 2 in 15 m/s, R = 60-65 m against 33 m between
  waypoints: its second waypoint 4.0 m off, 2.3 m without);
* the run's first and last own waypoint whose param2 is 0: ``floor(min(OWN_WAYPOINT_RADIUS_M, gap -
  GAP_MARGIN_M))``, ``gap`` the distance to the next waypoint: the vehicle comes to the first from what the plan
  does not fly (a climb-out, a loiter, a DO_JUMP back) and leaves the last for it, so neither is a point of a
  curve it is following: it should pass them exactly, and nothing after the last is taken with it (taken early
  like the others: the perimeter patrol, whose DO_JUMP loops back to its first waypoint, 0.80 m -> 4.29 m, and
  MAVSDK's Mission Planner sample, whose waypoints are 5 m apart, was measured as ending 0.4 s after launch);
* a waypoint with its own radius keeps it;
* never below 1 m (0 would mean the default) and never above 255 (a byte).

Measured on the embedded ArduPlane vehicle (no wind; ``bench/closed_loop_missions.py``, worst miss of an original
waypoint / worst arrival error against the schedule) against the earlier rule that kept every radius short of
the next waypoint: the fenced survey 6.14 m / 1.09 s -> 4.02 m / 0.57 s, ArduPilot's MainFlight ap1 4.16 m ->
1.76 m, its LOITER_TO_ALT mission 1.70 m -> 0.19 m, QGroundControl's MissionManager test 5.40 m / 0.83 s -> 4.03 m
/ 0.29 s, the CMAC foamy mission 2.94 m -> 1.81 m, the ArduPilot circuit 1.38 m / 0.46 s -> 1.49 m / 0.10 s,
the survey 3.73 m / 1.63 s -> 3.77 m / 1.51 s, 16 others the same; and a finer ``--tolerance`` no longer flies
worse (the four-line survey at 0.5 m: 7.86 m -> 3.46 m; its radii had shrunk with the spacing). Taking any
number at once (no reach limit) gains no more (3.42 m). Then every own waypoint's 5 m against the inserted
waypoints' radius short of the next one for those inside a run: the fenced survey 4.02 m / 0.57 s -> 1.30 m / 0.10 s,
the survey 3.77 m / 1.51 s -> 2.32 m / 0.69 s (the 100-waypoint survey 3.77 m -> 2.3 m), QGroundControl's
MissionManager test 4.03 m -> 2.67 m, the CMAC foamy mission 1.81 m -> 0.76 m, MainFlight ap1 1.76 m -> 1.59 m,
the fenced circuit 0.99 m -> 0.75 m, the takeoff-loiter-land mission 0.81 m -> 0.67 m, the paper's scenario 2
0.76 m -> 1.14 m, the perimeter patrol 0.80 m -> 0.83 m, 14 others the same.

PX4's fixed wing ignores param2 (``mission_block.cpp``, ``is_mission_item_reached``: it switches at the
controller's switch distance), so nothing here applies to it.
"""
from __future__ import annotations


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
    ``own``: (P - 1,) True where the waypoint is the mission's own (not inserted): the first and last of them
    get the own waypoints' radius, those between a turn radius short of the next waypoint; ``turn_radius_m``: the
    turn radius there, one for all or (P - 1,) (in wind, g^2 / a_max with g the planned ground speed there: the
    track turns wider downwind); ``next_xy``: where the vehicle goes after the last one (None: nowhere known).
    """
    points = np.asarray(points, dtype=float)
    own = np.asarray(own, dtype=bool)
    ahead = points if next_xy is None else np.vstack([points, np.asarray(next_xy, dtype=float)[None, :]])
    gap = _distance_ahead(ahead, len(points) - 1, 1)
    reach = np.maximum(gap, _distance_ahead(ahead, len(points) - 1, 2))
    ends = np.zeros_like(own)
    ends[np.flatnonzero(own)[[0, -1]] if own.any() else []] = True
    radius = np.where(ends, np.minimum(OWN_WAYPOINT_RADIUS_M, gap - GAP_MARGIN_M),
                      np.minimum(turn_radius_m, np.where(own, gap, reach) - GAP_MARGIN_M))
    return np.clip(np.floor(radius), MIN_RADIUS_M, MAX_RADIUS_M).astype(int)


def _distance_ahead(points: np.ndarray, count: int, step: int) -> np.ndarray:
    """Distance (m) from each of ``points[1:count + 1]`` to the point ``step`` after it, inf past the end; (count,)."""
    distance = np.full(count, np.inf)
    inside = max(0, min(count, len(points) - 1 - step))  # points 1..inside have one ``step`` after them
    distance[:inside] = np.hypot(*(points[1 + step:1 + step + inside] - points[1:1 + inside]).T)
    return distance

