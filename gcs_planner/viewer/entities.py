"""What the viewer logs where: entity paths, timelines, colours and the viewer's modes and ports.

Entity paths (units SI, the map in degrees):

* ``world``: the local ENU frame (x east, y north, z up, metres; right-handed, z up), origin = home.
  ``world/plan/optimized`` the dense optimized path (one strip per run), ``world/plan/waypoints`` the
  original waypoints (labelled), ``world/plan/timed_items`` the timed mission's items, ``world/plan/as_drawn``
  the mission as drawn (straight legs), ``world/plan/fence`` the fence's zones (outlines on the ground, labelled
  with the timed mission's closest approach), ``world/plan/fence_closest`` where that approach is.
  ``world/flight/track/NNNN`` the flown track, ``world/flight/vehicle``
  the vehicle pose (Transform3D; its static ``body`` arrow and wing box hang under it), ``world/flight/target``
  the current mission item, ``world/flight/passes`` waypoint passes labelled with their miss distance.
* ``map``: the same on a map (GeoPoints / GeoLineStrings, latitude/longitude degrees WGS-84).
* ``plots/solver/run_R/...``: on the ``iteration`` timeline, per run: cost, constraint_violation_m,
  segment_time_s/J, step_size, penalty.
* ``plots/flight/cross_track_m``, ``plots/flight/lateral_accel_m_s2`` on ``sim_time``; ``events`` a text log.

Time: the flight is on the ``sim_time`` timeline (a duration, seconds; whatever clock the caller stamps
samples with, e.g. the vehicle's time since boot). The solver is on ``iteration`` (a sequence).
"""
from __future__ import annotations

VIEWER_MODES = ("spawn", "serve", "save", "off")
DEFAULT_GRPC_PORT = 9876
DEFAULT_WEB_PORT = 9090
TRACK_BLOCK = 64
"""Samples per track block entity (each re-logged strip has at most TRACK_BLOCK + 1 points)."""

# entity paths
WORLD = "world"
PLAN_PATH = "world/plan/optimized"
PLAN_WAYPOINTS = "world/plan/waypoints"
PLAN_TIMED_ITEMS = "world/plan/timed_items"
PLAN_AS_DRAWN = "world/plan/as_drawn"
PLAN_WIND = "world/plan/wind"
WIND_ARROW_S = 10.0
"""The wind arrow is the air's travel in this many seconds (10 m/s: a 100 m arrow)."""
PLAN_FENCE = "world/plan/fence"
PLAN_FENCE_CLOSEST = "world/plan/fence_closest"
MAP_PLAN_PATH = "map/plan/optimized"
MAP_PLAN_WAYPOINTS = "map/plan/waypoints"
MAP_PLAN_TIMED_ITEMS = "map/plan/timed_items"
MAP_PLAN_AS_DRAWN = "map/plan/as_drawn"
MAP_PLAN_FENCE = "map/plan/fence"
TRACK = "world/flight/track"
MAP_TRACK = "map/flight/track"
VEHICLE = "world/flight/vehicle"
VEHICLE_BODY = "world/flight/vehicle/body"
MAP_VEHICLE = "map/flight/vehicle"
TARGET = "world/flight/target"
MAP_TARGET = "map/flight/target"
PASSES = "world/flight/passes"
MAP_PASSES = "map/flight/passes"
CROSS_TRACK = "plots/flight/cross_track_m"
LATERAL_ACCEL = "plots/flight/lateral_accel_m_s2"
SOLVER = "plots/solver"
EVENTS = "events"
SIM_TIME = "sim_time"
ITERATION = "iteration"

# colours (RGB)
GREEN, RED, ORANGE, GREY = (40, 200, 80), (230, 50, 50), (255, 160, 0), (150, 150, 150)
BLUE, YELLOW, MAGENTA = (60, 140, 255), (255, 230, 0), (230, 60, 230)
FENCE_INCLUSION, FENCE_EXCLUSION = BLUE, (200, 30, 30)
"""Fence outlines: zones to stay inside, zones to stay out of."""
