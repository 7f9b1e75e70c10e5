"""Rerun logging for wayfinder: the plan against the flown track, solver convergence, recordings.

The one module that knows rerun (``solver`` and ``sitl_bridge`` stay free of it). Everything else calls::

    viewer = open_viewer("save", "run.rrd")         # or "spawn", "serve", "off"
    viewer.log_mission_plan(plan)                   # a gcs_planner.planning.MissionPlan
    hook = TelemetryLogger(viewer, origin, planned_path_enu_m)
    link.connection.message_hooks.append(hook)      # live flight: one sample per GLOBAL_POSITION_INT
    ...
    viewer.close()                                  # finalizes the .rrd; "serve" keeps serving until wait()

Modes: ``spawn`` a native viewer window (needs a display), ``serve`` a web viewer over HTTP plus a gRPC
server, both in this process (works without a display: open the printed URL in any browser that reaches this
machine), ``save`` to an .rrd file, ``off`` a no-op viewer (rerun is not even imported).

What is logged (entity paths; units SI, the map in degrees):

* ``world``: the local ENU frame (x east, y north, z up, metres; right-handed, z up), origin = home.
  ``world/plan/optimized`` the dense optimized path (one strip per run), ``world/plan/waypoints`` the
  original waypoints (labelled), ``world/plan/timed_items`` the timed mission's items, ``world/plan/as_drawn``
  the mission as drawn (straight legs). ``world/flight/track/NNNN`` the flown track, ``world/flight/vehicle``
  the vehicle pose (Transform3D; its static ``body`` arrow and wing box hang under it), ``world/flight/target``
  the current mission item, ``world/flight/passes`` waypoint passes labelled with their miss distance.
* ``map``: the same on a map (GeoPoints / GeoLineStrings, latitude/longitude degrees WGS-84).
* ``plots/solver/run_R/...``: on the ``iteration`` timeline, per run: cost, constraint_violation_m,
  segment_time_s/J, step_size, penalty.
* ``plots/flight/cross_track_m``, ``plots/flight/lateral_accel_m_s2`` on ``sim_time``; ``events`` a text log.

Time: the flight is on the ``sim_time`` timeline (a duration, seconds; whatever clock the caller stamps
samples with, e.g. the vehicle's time since boot). The solver is on ``iteration`` (a sequence).

The growing track costs O(1) per sample, and the caller's thread (the telemetry loop) never waits for rerun:
samples, passes and events are appended to lists, and a daemon thread sends them as columns
(``rr.send_columns``: a dozen calls per flush, whatever the number of samples) every ``flush_interval_s`` of
wall time. One ``rr.log`` per sample would cost ~40 us per entity and, worse, hand the GIL to the simulated
vehicle's thread at every native call (measured in bench/viewer_overhead.py). The track is split in blocks of
``TRACK_BLOCK`` samples, each an entity whose strip grows row by row (one row per sample, at most
TRACK_BLOCK + 1 points), so that the viewer's latest-at query at any time shows the track flown so far, in
the 3D view and on the map alike (a map view has no visible-time-range setting); re-logging the whole track
every sample would be O(n^2).
"""
from __future__ import annotations

import math
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence
from urllib.parse import quote

import numpy as np
import numpy.typing as npt

from gcs_planner.flight_metrics import accel_from_roll, distances_to_polyline
from gcs_planner.geodesy import EnuOrigin, enu_to_geodetic, geodetic_to_enu

if TYPE_CHECKING:  # pragma: no cover - types only
    from gcs_planner.planning import MissionPlan
    from solver.solution import SolverHistory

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
MAP_PLAN_PATH = "map/plan/optimized"
MAP_PLAN_WAYPOINTS = "map/plan/waypoints"
MAP_PLAN_TIMED_ITEMS = "map/plan/timed_items"
MAP_PLAN_AS_DRAWN = "map/plan/as_drawn"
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
_GREEN, _RED, _ORANGE, _GREY = (40, 200, 80), (230, 50, 50), (255, 160, 0), (150, 150, 150)
_BLUE, _YELLOW, _MAGENTA = (60, 140, 255), (255, 230, 0), (230, 60, 230)


class ViewerError(ValueError):
    """A viewer that cannot be opened as asked (bad mode, missing path, no display, busy port, bad file)."""


# --------------------------------------------------------------------------------------------- pure helpers


def has_display(environ: Mapping[str, str] | None = None, platform: str | None = None) -> bool:
    """Whether a native viewer window can be opened: always on macOS/Windows, else $DISPLAY or $WAYLAND_DISPLAY."""
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if platform.startswith(("darwin", "win")):
        return True
    return bool(environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"))


def body_quaternions_xyzw(course_rad: npt.ArrayLike, roll_rad: npt.ArrayLike) -> np.ndarray:
    """Attitude of the body frame (x forward, y left, z up) in ENU, as quaternions (x, y, z, w), shape (N, 4).

    The rotation is yaw by the course angle ``course_rad`` (CCW from east) about z, then roll ``roll_rad``
    about the body's forward axis, MAVLink convention (positive = right wing down). Shapes (N,) or scalars.
    """
    half_psi = 0.5 * np.atleast_1d(np.asarray(course_rad, dtype=float))
    half_phi = 0.5 * np.atleast_1d(np.asarray(roll_rad, dtype=float))
    cz, sz, cx, sx = np.cos(half_psi), np.sin(half_psi), np.cos(half_phi), np.sin(half_phi)
    return np.column_stack([cz * sx, sz * sx, sz * cx, cz * cx])


def as_enu3(points: npt.ArrayLike, up_m: float | npt.ArrayLike = 0.0) -> np.ndarray:
    """Points (N, 2) east/north or (N, 3) east/north/up, metres -> (N, 3); 2-column input gets z = ``up_m``."""
    p = np.asarray(points, dtype=float)
    if p.size == 0:
        return np.zeros((0, 3))
    p = p.reshape(-1, p.shape[-1])
    if p.shape[1] == 3:
        return p
    if p.shape[1] != 2:
        raise ValueError(f"expected points of shape (N, 2) or (N, 3), got {p.shape}")
    up = np.broadcast_to(np.asarray(up_m, dtype=float), (p.shape[0],))
    return np.column_stack([p, up])


def enu_to_lat_lon(points_enu: np.ndarray, origin: EnuOrigin) -> np.ndarray:
    """ENU points (N, 3) metres about ``origin`` -> (N, 2) latitude, longitude in degrees (for the map)."""
    if points_enu.shape[0] == 0:
        return np.zeros((0, 2))
    lat, lon, _ = enu_to_geodetic(points_enu[:, 0], points_enu[:, 1], points_enu[:, 2], origin)
    return np.column_stack([np.atleast_1d(lat), np.atleast_1d(lon)])


def growing_strip_indices(first_sample: int, count: int, block: int = TRACK_BLOCK) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """How samples ``first_sample .. first_sample+count-1`` extend the track's block strips.

    Returns per block touched: (block number, the global sample indices of the block's rows (R,), and for each
    row the flat indices of its strip's points concatenated (sum of strip lengths,)). Block b's strip at sample
    k is samples max(b*block - 1, 0) .. k (it starts at the previous block's last sample, so the drawn track
    has no gaps).
    """
    out = []
    k = first_sample
    end = first_sample + count
    while k < end:
        b = k // block
        last = min(end, (b + 1) * block)
        rows = np.arange(k, last)
        start = max(b * block - 1, 0)
        flat = np.concatenate([np.arange(start, r + 1) for r in rows])
        out.append((b, rows, flat))
        k = last
    return out


@dataclass(frozen=True)
class PlanGeometry:
    """A plan as plain arrays, ENU metres about ``origin`` (what ``Viewer.log_plan`` draws).

    Attributes:
        origin: the ENU origin (home).
        waypoints_enu: (W, 3) the original waypoints.
        waypoint_labels: (W,) their labels.
        paths_enu: one (M_r, 3) dense optimized path per run.
        timed_items_enu: (T, 3) the timed mission's positioned items.
        timed_item_seqs: (T,) their seq in the timed mission (items numbered from 0, home excluded).
        as_drawn_enu: (D, 3) the mission as drawn: home, then every positioned navigation item in order.
    """

    origin: EnuOrigin
    waypoints_enu: np.ndarray
    waypoint_labels: tuple[str, ...]
    paths_enu: tuple[np.ndarray, ...]
    timed_items_enu: np.ndarray
    timed_item_seqs: tuple[int, ...]
    as_drawn_enu: np.ndarray


_RELATIVE_FRAMES = frozenset({3, 6, 10, 11})  # GLOBAL_RELATIVE_ALT(_INT), GLOBAL_TERRAIN_ALT(_INT)


def item_up_m(z: float, frame: int, origin: EnuOrigin) -> float:
    """Height above the origin (m) of an item altitude ``z`` in MAV_FRAME ``frame`` (relative, or AMSL for 0/5)."""
    if not math.isfinite(z):
        return 0.0
    return float(z) if frame in _RELATIVE_FRAMES else float(z) - origin.alt_m


def plan_geometry(plan: "MissionPlan") -> PlanGeometry:
    """The arrays of a ``gcs_planner.planning.MissionPlan``: runs' dense paths, waypoints, timed items, as drawn.

    Path altitudes: linear in node index between the run's start altitude (the first waypoint's if unknown) and
    its waypoints' altitudes, held after the last waypoint.
    """
    from gcs_planner.problem_from_mission import has_position, item_xy

    runs = plan.runs
    if runs:
        origin = runs[0].origin
    else:
        from gcs_planner.problem_from_mission import origin_of

        origin = origin_of(plan.mission)
    waypoints, labels, paths = [], [], []
    for run, solution in zip(runs, plan.solutions):
        ups = [item_up_m(z, f, origin) for z, f in zip(run.waypoint_alts_m, run.waypoint_frames)]
        start_up = ups[0] if run.start_alt_m is None else item_up_m(run.start_alt_m, run.waypoint_frames[0], origin)
        nodes = np.asarray(run.problem.waypoint_nodes[:run.num_legs], dtype=float)
        k = np.arange(solution.states.shape[0], dtype=float)
        up = np.interp(k, np.concatenate([[0.0], nodes]), np.concatenate([[start_up], ups]))
        paths.append(as_enu3(solution.states[:, :2], up))
        for j, index in enumerate(run.waypoint_items):
            waypoints.append((*run.problem.waypoints[j], ups[j]))
            labels.append(f"WP {index}")
    def enu(item) -> tuple[float, float, float]:
        return (*item_xy(item, origin), item_up_m(item.z, item.frame, origin))

    timed_seqs = [seq for seq, item in enumerate(plan.timed.mission.items) if has_position(item)]
    timed_pts = [enu(plan.timed.mission.items[seq]) for seq in timed_seqs]
    drawn = [(0.0, 0.0, 0.0)] + [enu(item) for item in plan.mission.items if has_position(item)]
    return PlanGeometry(
        origin=origin, waypoints_enu=np.asarray(waypoints, dtype=float).reshape(-1, 3), waypoint_labels=tuple(labels),
        paths_enu=tuple(paths), timed_items_enu=np.asarray(timed_pts, dtype=float).reshape(-1, 3),
        timed_item_seqs=tuple(timed_seqs), as_drawn_enu=np.asarray(drawn, dtype=float).reshape(-1, 3))


def default_blueprint():
    """The default layout: 3D ENU view and map side by side; below, solver convergence (tabs), cross-track,
    lateral acceleration and the event log."""
    import rerun.blueprint as rrb

    solver = rrb.Tabs(
        rrb.TimeSeriesView(name="cost", origin=SOLVER, contents=f"{SOLVER}/*/cost"),
        rrb.TimeSeriesView(name="waypoint violation (m)", origin=SOLVER,
                           contents=f"{SOLVER}/*/constraint_violation_m"),
        rrb.TimeSeriesView(name="segment times (s)", origin=SOLVER, contents=f"{SOLVER}/*/segment_time_s/**"),
        rrb.TimeSeriesView(name="step size", origin=SOLVER, contents=f"{SOLVER}/*/step_size"),
        rrb.TimeSeriesView(name="penalty", origin=SOLVER, contents=f"{SOLVER}/*/penalty"),
        name="solver convergence",
    )
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial3DView(name="local ENU (m)", origin=WORLD),
                rrb.MapView(name="map", origin="map"),
            ),
            rrb.Horizontal(
                solver,
                rrb.TimeSeriesView(name="cross-track error (m)", origin=CROSS_TRACK),
                rrb.TimeSeriesView(name="lateral acceleration (m/s^2)", origin=LATERAL_ACCEL),
                rrb.TextLogView(name="events", origin=EVENTS),
            ),
            row_shares=[3, 2],
        ),
        collapse_panels=False,
    )


# --------------------------------------------------------------------------------------------- viewers


class Viewer:
    """The viewer interface; this base class is the ``off`` viewer: every method does nothing, cheaply.

    Attributes:
        mode: spawn, serve, save or off.
        path: the .rrd file (save), else None.
        url: the web viewer's URL (serve), else None.
    """

    mode = "off"
    path: str | None = None
    url: str | None = None

    @property
    def enabled(self) -> bool:
        """True when something is logged (any mode but off)."""
        return False

    def log_plan(self, origin: EnuOrigin, waypoints_enu: npt.ArrayLike, solution_states: npt.ArrayLike | Sequence,
                 timed_items_enu: npt.ArrayLike, as_drawn_enu: npt.ArrayLike, *,
                 labels: Sequence[str] | None = None, timed_item_seqs: Sequence[int] | None = None,
                 path_up_m: float | npt.ArrayLike | Sequence = 0.0) -> None:
        """The plan, static, in the ENU view and on the map.

        ``waypoints_enu`` (W, 2|3) the original waypoints, labelled ``labels`` (default "WP 1".."WP W");
        ``solution_states`` one solver ``states`` array (K+1, 3) of x east m, y north m, psi rad, or a sequence
        of them (one per run), drawn at height ``path_up_m`` (scalar or (K+1,) per node; a sequence per run);
        ``timed_items_enu`` (T, 2|3) the timed mission's items, ``timed_item_seqs`` their seqs (to mark the
        current item in flight); ``as_drawn_enu`` (D, 2|3) the mission as drawn, straight legs. Metres about
        ``origin``; 2-column points get z = 0.
        """

    def log_mission_plan(self, plan: "MissionPlan") -> None:
        """``log_plan`` and ``log_solver_history`` (one per run) of a ``gcs_planner.planning.MissionPlan``."""

    def log_solver_history(self, history: "SolverHistory", run_index: int = 0) -> None:
        """A solve's convergence on the ``iteration`` timeline (one row per iteration) under plots/solver/run_R."""

    def log_flight_sample(self, t_s: float, position_enu: Sequence[float], course_rad: float, roll_rad: float,
                          current_seq: int, cross_track_m: float, lateral_accel_m_s2: float, lat_deg: float,
                          lon_deg: float) -> None:
        """One telemetry sample at ``t_s`` (s, ``sim_time``): position (east, north, up m), course (rad CCW from
        east), roll (rad, right wing down positive), current mission item seq, cross-track error (m), lateral
        acceleration (m/s^2), and the position's latitude/longitude (deg) for the map."""

    def log_flight_samples(self, t_s: npt.ArrayLike, position_enu: npt.ArrayLike, course_rad: npt.ArrayLike,
                           roll_rad: npt.ArrayLike, current_seq: npt.ArrayLike, cross_track_m: npt.ArrayLike,
                           lateral_accel_m_s2: npt.ArrayLike, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike) -> None:
        """``log_flight_sample`` for N samples at once, as columns: shapes (N,), ``position_enu`` (N, 3). Samples
        must come in time order, after those logged before (e.g. a whole recorded flight, after the fact)."""

    def add_feeder(self, feeder: Any) -> None:
        """Have ``feeder.drain()`` called at every flush (a telemetry hook that buffers raw messages)."""

    flush_interval_s = math.inf
    """Wall seconds between sends of buffered samples (live latency); feeders drain at this rate too."""

    def log_waypoint_pass(self, t_s: float, seq: int, position_enu: Sequence[float], miss_m: float) -> None:
        """A waypoint pass at ``t_s`` (s): item ``seq`` passed at ``position_enu`` (m) missing it by ``miss_m`` (m)."""

    def log_event(self, t_s: float, text: str, level: str = "INFO") -> None:
        """A line in the event log at ``t_s`` (s, ``sim_time``)."""

    def flush(self) -> None:
        """Send buffered flight samples now."""

    def close(self) -> None:
        """Flush and finish: the .rrd is complete (save), the viewer has everything (spawn). ``serve`` keeps
        serving until ``wait`` returns or the process ends."""

    def wait(self, timeout_s: float | None = None) -> None:
        """``serve``: block until Ctrl-C (or ``timeout_s``) so that browsers can still load the data; else
        return at once."""

    def __enter__(self) -> "Viewer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _port_is_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


class RerunViewer(Viewer):
    """A viewer backed by a rerun ``RecordingStream`` of its own (not rerun's global recording)."""

    def __init__(self, mode: str, path: str | None, *, application_id: str, grpc_port: int | None,
                 web_port: int | None, flush_interval_s: float, blueprint: bool) -> None:
        import rerun as rr

        self._rr = rr
        self.mode = mode
        self.path = path
        self.url = None
        self.flush_interval_s = float(flush_interval_s)
        self._feeders: list[Any] = []
        self._lock = threading.Lock()  # guards the pending lists (appended by callers, taken by the flusher)
        self._flush_lock = threading.Lock()  # one flush at a time
        self._closed = False
        self._rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
        bp = default_blueprint() if blueprint else None
        if mode == "save":
            self._rec.save(path, default_blueprint=bp)
        elif mode == "spawn":
            self._rec.spawn(default_blueprint=bp, port=grpc_port or DEFAULT_GRPC_PORT)
        elif mode == "serve":
            grpc_port = grpc_port or DEFAULT_GRPC_PORT
            web_port = web_port or DEFAULT_WEB_PORT
            uri = self._rec.serve_grpc(grpc_port=grpc_port, default_blueprint=bp)
            rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=uri)
            self.url = f"http://localhost:{web_port}/?url={quote(uri, safe='')}"
            self.grpc_url = uri
        self._rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log_vehicle_body()
        for entity, colour, radius in ((TARGET, _YELLOW, 9.0), (PASSES, _MAGENTA, 5.0)):
            self._rec.log(entity, rr.Points3D.from_fields(colors=[colour], radii=rr.Radius.ui_points(radius),
                                                          show_labels=True), static=True)
        for entity, colour, radius in ((MAP_TARGET, _YELLOW, 9.0), (MAP_PASSES, _MAGENTA, 5.0)):
            self._rec.log(entity, rr.GeoPoints.from_fields(colors=[colour], radii=rr.Radius.ui_points(radius)),
                          static=True)
        # flight state: pending (appended by the callers' threads) ...
        self._buffer: list[tuple[float, ...]] = []
        self._batches: list[np.ndarray] = []
        self._events: list[tuple[float, str, str]] = []
        self._new_passes: list[tuple[float, np.ndarray, str]] = []
        # ... and sent (touched by the flusher only)
        self._track = np.zeros((1024, 5))  # east, north, up, lat, lon of every sample so far
        self._samples = 0
        self._last_seq: int | None = None
        self._items: dict[int, np.ndarray] = {}
        self._origin: EnuOrigin | None = None
        self._passes: list[tuple[float, np.ndarray, str]] = []
        # the flusher: a daemon thread, so that the telemetry loop never waits for rerun
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._flush_loop, name="wayfinder-rerun-flush", daemon=True)
        self._thread.start()

    @property
    def enabled(self) -> bool:
        return True

    @property
    def recording(self):
        """The underlying ``rerun.RecordingStream`` (for logging anything else)."""
        return self._rec

    # ------------------------------------------------------------------ plan

    def _log_vehicle_body(self) -> None:
        rr = self._rr
        self._rec.log(VEHICLE_BODY, rr.Arrows3D(vectors=[[25.0, 0.0, 0.0]], colors=[_YELLOW],
                                                radii=rr.Radius.ui_points(2.0)), static=True)
        self._rec.log(f"{VEHICLE_BODY}/wing", rr.Boxes3D(half_sizes=[[2.0, 8.0, 0.3]], colors=[_YELLOW]), static=True)

    def log_plan(self, origin, waypoints_enu, solution_states, timed_items_enu, as_drawn_enu, *,
                 labels=None, timed_item_seqs=None, path_up_m=0.0) -> None:
        rr, rec = self._rr, self._rec
        self._origin = origin
        single = isinstance(solution_states, np.ndarray) or (len(solution_states) > 0
                                                             and np.ndim(solution_states[0]) == 1)
        runs = [np.asarray(solution_states, dtype=float)] if single else \
            [np.asarray(s, dtype=float) for s in solution_states]
        ups = [path_up_m] * len(runs) if single or not isinstance(path_up_m, (list, tuple)) else list(path_up_m)
        paths = [as_enu3(s.reshape(-1, 3)[:, :2], up) for s, up in zip(runs, ups)]
        wps = as_enu3(waypoints_enu)
        items = as_enu3(timed_items_enu)
        drawn = as_enu3(as_drawn_enu)
        labels = list(labels) if labels is not None else [f"WP {i + 1}" for i in range(len(wps))]
        if len(labels) != len(wps):
            raise ValueError(f"{len(labels)} labels for {len(wps)} waypoints")
        seqs = list(timed_item_seqs) if timed_item_seqs is not None else list(range(len(items)))
        self._items = {int(s): p for s, p in zip(seqs, items)}
        line = rr.Radius.ui_points(2.0)
        rec.log(PLAN_PATH, rr.LineStrips3D(paths, colors=[_GREEN], radii=line), static=True)
        rec.log(PLAN_WAYPOINTS, rr.Points3D(wps, labels=labels, colors=[_RED], radii=rr.Radius.ui_points(6.0),
                                            show_labels=True), static=True)
        rec.log(PLAN_TIMED_ITEMS, rr.Points3D(items, labels=[f"seq {s}" for s in seqs], colors=[_ORANGE],
                                              radii=rr.Radius.ui_points(3.0), show_labels=False), static=True)
        rec.log(PLAN_AS_DRAWN, rr.LineStrips3D([drawn], colors=[_GREY], radii=rr.Radius.ui_points(1.0)),
                static=True)
        rec.log(MAP_PLAN_PATH, rr.GeoLineStrings(lat_lon=[enu_to_lat_lon(p, origin) for p in paths],
                                                 colors=[_GREEN], radii=line), static=True)
        rec.log(MAP_PLAN_WAYPOINTS, rr.GeoPoints(lat_lon=enu_to_lat_lon(wps, origin), colors=[_RED],
                                                 radii=rr.Radius.ui_points(6.0)), static=True)
        rec.log(MAP_PLAN_TIMED_ITEMS, rr.GeoPoints(lat_lon=enu_to_lat_lon(items, origin), colors=[_ORANGE],
                                                   radii=rr.Radius.ui_points(3.0)), static=True)
        rec.log(MAP_PLAN_AS_DRAWN, rr.GeoLineStrings(lat_lon=[enu_to_lat_lon(drawn, origin)], colors=[_GREY],
                                                     radii=rr.Radius.ui_points(1.0)), static=True)

    def log_mission_plan(self, plan) -> None:
        geometry = plan_geometry(plan)
        self.log_plan(geometry.origin, geometry.waypoints_enu, [s.states for s in plan.solutions],
                      geometry.timed_items_enu, geometry.as_drawn_enu, labels=geometry.waypoint_labels,
                      timed_item_seqs=geometry.timed_item_seqs, path_up_m=[p[:, 2] for p in geometry.paths_enu])
        for index, solution in enumerate(plan.solutions):
            self.log_solver_history(solution.history, index)

    def log_solver_history(self, history, run_index: int = 0) -> None:
        rr = self._rr
        n = len(history)
        if n == 0:
            return
        times = [rr.TimeColumn(ITERATION, sequence=np.arange(n))]
        base = f"{SOLVER}/run_{run_index}"
        series = {"cost": history.cost, "constraint_violation_m": history.constraint_violation_m,
                  "step_size": history.step_size, "penalty": history.penalty}
        segment_times = np.asarray(history.segment_times_s, dtype=float).reshape(n, -1)
        for j in range(segment_times.shape[1]):
            series[f"segment_time_s/{j}"] = segment_times[:, j]
        for name, values in series.items():
            self._rec.log(f"{base}/{name}", rr.SeriesLines(names=f"run {run_index} {name}"), static=True)
            rr.send_columns(f"{base}/{name}", indexes=times,
                            columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
                            recording=self._rec)

    # ------------------------------------------------------------------ flight

    def log_flight_sample(self, t_s, position_enu, course_rad, roll_rad, current_seq, cross_track_m,
                          lateral_accel_m_s2, lat_deg, lon_deg) -> None:
        row = (t_s, position_enu[0], position_enu[1], position_enu[2], course_rad, roll_rad, current_seq,
               cross_track_m, lateral_accel_m_s2, lat_deg, lon_deg)
        with self._lock:
            self._buffer.append(row)

    def log_flight_samples(self, t_s, position_enu, course_rad, roll_rad, current_seq, cross_track_m,
                           lateral_accel_m_s2, lat_deg, lon_deg) -> None:
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        if t.size == 0:
            return
        columns = [t, *np.asarray(position_enu, dtype=float).reshape(-1, 3).T]
        columns += [np.broadcast_to(np.asarray(c, dtype=float), t.shape) for c in
                    (course_rad, roll_rad, current_seq, cross_track_m, lateral_accel_m_s2, lat_deg, lon_deg)]
        batch = np.column_stack(columns)
        with self._lock:
            self._take_buffer()  # keep the samples in order
            self._batches.append(batch)

    def _take_buffer(self) -> None:
        """Move single samples into the batch list (lock held)."""
        if self._buffer:
            self._batches.append(np.asarray(self._buffer, dtype=float))
            self._buffer = []

    def add_feeder(self, feeder) -> None:
        self._feeders.append(feeder)

    def log_waypoint_pass(self, t_s, seq, position_enu, miss_m) -> None:
        point = as_enu3([position_enu])[0]
        label = f"seq {seq}: miss {miss_m:.2f} m"
        with self._lock:
            self._new_passes.append((float(t_s), point, label))
            self._events.append((float(t_s), f"passed {label}", "INFO"))

    def log_event(self, t_s, text, level="INFO") -> None:
        with self._lock:
            self._events.append((float(t_s), str(text), str(level)))

    def _flush_loop(self) -> None:
        while not self._stop.wait(self.flush_interval_s):
            try:
                self.flush()
            except Exception:  # noqa: BLE001 - a viewer must never take the flight down; close() re-raises
                pass

    def flush(self) -> None:
        """Send everything pending: feeders' samples, samples, item changes, passes, events (a few
        ``send_columns`` calls, whatever the number of samples)."""
        with self._flush_lock:
            for feeder in self._feeders:
                feeder.drain()
            with self._lock:
                self._take_buffer()
                batches, self._batches = self._batches, []
                events, self._events = self._events, []
                passes, self._new_passes = self._new_passes, []
            for batch in batches:
                events += self._send_samples(batch)
            self._send_passes(passes)
            self._send_events(events)

    def _send_samples(self, a: np.ndarray) -> list[tuple[float, str, str]]:
        """Samples (m, 11): t, east, north, up, course, roll, seq, cross-track, lateral accel, lat, lon.

        Returns the events of current-item changes (sent with the other events)."""
        rr, rec = self._rr, self._rec
        m = a.shape[0]
        first = self._samples
        while self._track.shape[0] < first + m:
            self._track = np.concatenate([self._track, np.zeros_like(self._track)])
        self._track[first:first + m] = a[:, [1, 2, 3, 9, 10]]
        self._samples += m
        t = a[:, 0]
        times = [rr.TimeColumn(SIM_TIME, duration=t)]
        rr.send_columns(VEHICLE, times, rr.Transform3D.columns(
            translation=a[:, 1:4], quaternion=body_quaternions_xyzw(a[:, 4], a[:, 5])), recording=rec)
        rr.send_columns(MAP_VEHICLE, times, rr.GeoPoints.columns(positions=a[:, 9:11]), recording=rec)
        rr.send_columns(CROSS_TRACK, times, rr.Scalars.columns(scalars=a[:, 7]), recording=rec)
        rr.send_columns(LATERAL_ACCEL, times, rr.Scalars.columns(scalars=a[:, 8]), recording=rec)
        for block, rows, flat in growing_strip_indices(first, m):
            lengths = rows - max(block * TRACK_BLOCK - 1, 0) + 1
            offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32)
            block_times = [rr.TimeColumn(SIM_TIME, duration=t[rows - first])]
            strips = _strip_array(self._track[flat, 0:3], offsets, np.float32)
            rr.send_columns(f"{TRACK}/{block:04d}", block_times, rr.LineStrips3D.columns(strips=strips),
                            recording=rec)
            geo = _strip_array(self._track[flat, 3:5], offsets, np.float64)
            rr.send_columns(f"{MAP_TRACK}/{block:04d}", block_times, rr.GeoLineStrings.columns(line_strings=geo),
                            recording=rec)
        return self._send_current_items(t, a[:, 6].astype(int))

    def _send_current_items(self, t: np.ndarray, seqs: np.ndarray) -> list[tuple[float, str, str]]:
        """Mark each change of the current mission item (the item's position, if known from the plan)."""
        rr, rec = self._rr, self._rec
        previous = np.concatenate([[-10**9 if self._last_seq is None else self._last_seq], seqs[:-1]])
        changed = np.flatnonzero(seqs != previous)
        if seqs.size:
            self._last_seq = int(seqs[-1])
        events = [(float(t[i]), f"current mission item: seq {seqs[i]}", "INFO") for i in changed]
        known = [i for i in changed if int(seqs[i]) in self._items]
        if known:
            points = np.array([self._items[int(seqs[i])] for i in known])
            times = [rr.TimeColumn(SIM_TIME, duration=t[known])]
            rr.send_columns(TARGET, times, rr.Points3D.columns(positions=points,
                                                               labels=[f"seq {seqs[i]}" for i in known]),
                            recording=rec)
            if self._origin is not None:
                rr.send_columns(MAP_TARGET, times,
                                rr.GeoPoints.columns(positions=enu_to_lat_lon(points, self._origin)), recording=rec)
        return events

    def _send_passes(self, passes: list[tuple[float, np.ndarray, str]]) -> None:
        """Each new pass re-sends every pass so far (a handful), so that all stay drawn."""
        if not passes:
            return
        rr, rec = self._rr, self._rec
        before = len(self._passes)
        self._passes += passes
        points = np.array([p for _, p, _ in self._passes])
        lengths = np.arange(before + 1, len(self._passes) + 1)
        flat = np.concatenate([np.arange(k) for k in lengths])
        times = [rr.TimeColumn(SIM_TIME, duration=[t for t, _, _ in passes])]
        labels = [self._passes[i][2] for i in flat]
        rr.send_columns(PASSES, times, rr.Points3D.columns(positions=points[flat], labels=labels).partition(lengths),
                        recording=rec)
        if self._origin is not None:
            lat_lon = enu_to_lat_lon(points, self._origin)[flat]
            rr.send_columns(MAP_PASSES, times, rr.GeoPoints.columns(positions=lat_lon).partition(lengths),
                            recording=rec)

    def _send_events(self, events: list[tuple[float, str, str]]) -> None:
        if not events:
            return
        rr = self._rr
        events.sort(key=lambda e: e[0])
        rr.send_columns(EVENTS, [rr.TimeColumn(SIM_TIME, duration=[e[0] for e in events])],
                        rr.TextLog.columns(text=[e[1] for e in events], level=[e[2] for e in events]),
                        recording=self._rec)

    # ------------------------------------------------------------------ lifetime

    def _stop_flusher(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join()

    def close(self) -> None:
        if self._closed:
            return
        self._stop_flusher()
        self.flush()
        self._rec.flush()
        if self.mode != "serve":
            self._rec.disconnect()
            self._closed = True

    def wait(self, timeout_s: float | None = None) -> None:
        if self.mode != "serve" or self._closed:
            return
        self._stop_flusher()
        self.flush()
        self._rec.flush()
        deadline = math.inf if timeout_s is None else time.monotonic() + timeout_s
        try:
            while time.monotonic() < deadline:
                time.sleep(min(0.2, max(deadline - time.monotonic(), 0.0)))
        except KeyboardInterrupt:
            pass
        self._rec.disconnect()
        self._closed = True


def _strip_array(points: np.ndarray, offsets: np.ndarray, dtype: type) -> Any:
    """Points (P, D) and row offsets (R+1,) -> an arrow list<fixed_size_list<dtype, D>> of R strips.

    The exact arrow type of rerun's LineStrip3D (float32, D=3) or GeoLineString (float64, D=2) component, so
    that rerun takes it as it is instead of converting a Python list of arrays.
    """
    import pyarrow as pa

    width = points.shape[1]
    value = pa.float32() if dtype is np.float32 else pa.float64()
    inner = pa.list_(pa.field("item", value, nullable=False), width)
    outer = pa.list_(pa.field("item", inner, nullable=False))
    values = pa.FixedSizeListArray.from_arrays(pa.array(np.ascontiguousarray(points, dtype=dtype).ravel()), type=inner)
    return pa.ListArray.from_arrays(pa.array(offsets, pa.int32()), values, type=outer)


def open_viewer(mode: str, path: str | os.PathLike | None = None, *, application_id: str = "wayfinder",
                grpc_port: int | None = None, web_port: int | None = None, flush_interval_s: float = 0.25,
                blueprint: bool = True) -> Viewer:
    """A viewer: ``spawn`` a native window, ``serve`` a web viewer (headless), ``save`` to ``path`` (.rrd), ``off``.

    ``grpc_port`` / ``web_port``: ports for spawn/serve (default 9876 / 9090). Flight samples are sent every
    ``flush_interval_s`` seconds of wall time by a background thread (and at ``flush``/``close``).
    Raises ViewerError (a ValueError) for an unknown mode, save without a path (or a path not ending .rrd),
    spawn without a display, or serve on a port in use.
    """
    if mode not in VIEWER_MODES:
        raise ViewerError(f"rerun mode must be one of {', '.join(VIEWER_MODES)}; got {mode!r}")
    if mode == "off":
        return Viewer()
    if mode == "save":
        if path is None or str(path) == "":
            raise ViewerError("rerun save needs a PATH: --rerun save RUN.rrd")
        if Path(path).suffix != ".rrd":
            raise ViewerError(f"rerun save: {path} must end in .rrd")
        parent = Path(path).resolve().parent
        if not parent.is_dir():
            raise ViewerError(f"rerun save: {parent} is not a directory")
        path = str(path)
    elif path is not None:
        raise ViewerError(f"rerun {mode} takes no PATH (only save does)")
    if mode == "spawn" and not has_display():
        raise ViewerError("rerun spawn: no display to open a viewer window on (no $DISPLAY); use --rerun serve "
                          "(web viewer) or --rerun save RUN.rrd")
    if mode == "serve":
        for port, what in ((grpc_port or DEFAULT_GRPC_PORT, "gRPC"), (web_port or DEFAULT_WEB_PORT, "web viewer")):
            if not _port_is_free(port):
                raise ViewerError(f"rerun serve: port {port} ({what}) is in use; stop the other viewer or use "
                                  f"--rerun save RUN.rrd")
    return RerunViewer(mode, path, application_id=application_id, grpc_port=grpc_port, web_port=web_port,
                       flush_interval_s=flush_interval_s, blueprint=blueprint)


def open_viewer_for(target: Any, **options: Any) -> Viewer:
    """``open_viewer`` for the CLI's RerunTarget (``mode``, ``path``); None is off."""
    if target is None:
        return Viewer()
    return open_viewer(target.mode, target.path, **options)


# --------------------------------------------------------------------------------------------- telemetry


class TelemetryLogger:
    """A pymavlink message hook (``conn.message_hooks.append(hook)``) feeding a viewer one flight sample per
    GLOBAL_POSITION_INT of vehicle ``system_id``/``component_id`` (None: the first vehicle heard).

    ATTITUDE gives the roll (and lateral acceleration g tan(roll), as ``gcs_planner.flight_metrics`` computes
    it), MISSION_CURRENT the current item (mission numbering minus ``seq_offset``, 1 for a vehicle that keeps home
    at seq 0), the velocity of GLOBAL_POSITION_INT the course. Cross-track error is the distance to the planned
    polyline ``planned_path_enu`` (M, 2) m. Time: the vehicle's ``time_boot_ms`` in seconds (``sim_time``).
    Positions are converted about ``origin``.

    Cheap per message (a tuple appended): raw values are converted (geodesy, cross-track) a batch at a time by
    the viewer's flusher thread (every ``viewer.flush_interval_s`` of wall time, and at ``viewer.close()``).

    MISSION_ITEM_REACHED marks a pass whose miss distance is the horizontal distance from the vehicle to the
    item's planned position at the report (``item_positions_enu`` (T, 2|3) by seq; reports of unknown seqs are
    logged as events). That is the autopilot's view (a fly-through autopilot reports an acceptance radius
    early), not the closest approach that ``gcs_planner.flight_metrics`` measures after the flight: pass
    ``mark_passes=False`` and log those with ``Viewer.log_waypoint_pass`` to show the measured misses instead.
    """

    def __init__(self, viewer: Viewer, origin: EnuOrigin, planned_path_enu: npt.ArrayLike,
                 item_positions_enu: Mapping[int, Sequence[float]] | None = None, *, seq_offset: int = 0,
                 system_id: int | None = None, component_id: int | None = None, mark_passes: bool = True) -> None:
        self.viewer = viewer
        self.origin = origin
        self.path = np.asarray(planned_path_enu, dtype=float).reshape(-1, 2)
        self.items = {int(k): as_enu3([v])[0] for k, v in (item_positions_enu or {}).items()}
        self.seq_offset = seq_offset
        self.system_id = system_id
        self.component_id = component_id
        self.mark_passes = mark_passes
        self.samples = 0
        self._t = math.nan
        self._roll = 0.0
        self._seq = -1
        self._last_raw: tuple[float, ...] | None = None
        self._raw: list[tuple[float, ...]] = []  # t, lat, lon, alt, v_east, v_north, roll, seq
        self._lock = threading.Lock()
        viewer.add_feeder(self)

    @classmethod
    def for_plan(cls, viewer: Viewer, plan: "MissionPlan", *, seq_offset: int = 0, system_id: int | None = None,
                 component_id: int | None = None, mark_passes: bool = True) -> "TelemetryLogger":
        """A logger measuring against a MissionPlan whose timed mission is what the vehicle flies: cross-track to
        the runs' dense paths (joined), passes against the timed items (seq = index in the timed mission)."""
        geometry = plan_geometry(plan)
        path = np.concatenate([p[:, :2] for p in geometry.paths_enu]) if geometry.paths_enu else np.zeros((0, 2))
        items = dict(zip(geometry.timed_item_seqs, geometry.timed_items_enu))
        return cls(viewer, geometry.origin, path, items, seq_offset=seq_offset, system_id=system_id,
                   component_id=component_id, mark_passes=mark_passes)

    def __call__(self, _conn: object, msg: Any) -> None:
        if not self.viewer.enabled:
            return
        kind = msg.get_type()
        if kind not in ("GLOBAL_POSITION_INT", "ATTITUDE", "MISSION_CURRENT", "MISSION_ITEM_REACHED"):
            return
        if self.system_id is None:
            if kind != "GLOBAL_POSITION_INT":
                return
            self.system_id, self.component_id = msg.get_srcSystem(), msg.get_srcComponent()
        if msg.get_srcSystem() != self.system_id or msg.get_srcComponent() != self.component_id:
            return
        if kind == "GLOBAL_POSITION_INT":
            self._t = msg.time_boot_ms * 1e-3
            self._last_raw = (self._t, msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, msg.vy * 1e-2, msg.vx * 1e-2,
                              self._roll, self._seq)
            with self._lock:
                self._raw.append(self._last_raw)
            self.samples += 1
        elif kind == "ATTITUDE":
            self._t = msg.time_boot_ms * 1e-3
            self._roll = float(msg.roll)
        elif kind == "MISSION_CURRENT":
            self._seq = int(msg.seq) - self.seq_offset
        elif self.mark_passes:
            self._reached(int(msg.seq) - self.seq_offset)

    def drain(self) -> None:
        """Convert the buffered samples and hand them to the viewer (called by ``viewer.flush``)."""
        with self._lock:
            pending, self._raw = self._raw, []
        if not pending:
            return
        raw = np.asarray(pending, dtype=float)
        t, lat, lon, alt, v_east, v_north, roll, seq = raw.T
        e, n, u = geodetic_to_enu(lat, lon, alt, self.origin)
        position = np.column_stack([e, n, u]).reshape(-1, 3)
        cross_track = distances_to_polyline(position[:, :2], self.path) if len(self.path) else np.full(len(t), np.nan)
        self.viewer.log_flight_samples(t, position, np.arctan2(v_north, v_east), roll, seq, cross_track,
                                       accel_from_roll(roll), lat, lon)

    def _reached(self, seq: int) -> None:
        t = self._t if math.isfinite(self._t) else 0.0
        item = self.items.get(seq)
        if item is None or self._last_raw is None:
            self.viewer.log_event(t, f"reached seq {seq}")
            return
        _, lat, lon, alt = self._last_raw[:4]
        e, n, u = geodetic_to_enu(lat, lon, alt, self.origin)
        position = np.array([float(e), float(n), float(u)])
        self.viewer.log_waypoint_pass(t, seq, position, float(np.hypot(*(position[:2] - item[:2]))))


# --------------------------------------------------------------------------------------------- CLI hooks


def log_plan(plan: "MissionPlan", target: Any) -> Viewer:
    """What ``gcs-planner plan|upload-optimized-mission --rerun MODE`` calls after planning.

    Logs ``plan`` (paths, waypoints, timed items, as drawn, solver convergence) to a viewer opened for
    ``target`` (the CLI's RerunTarget). save/spawn: finished before returning. serve: prints the URL and keeps
    serving, in this process, until Ctrl-C after the command is done (an exit handler waits).
    """
    viewer = open_viewer_for(target)
    viewer.log_mission_plan(plan)
    finish(viewer)
    return viewer


def finish(viewer: Viewer, *, out=None) -> None:
    """Close ``viewer``; for serve, print its URL and wait for Ctrl-C when the process exits (atexit)."""
    out = sys.stderr if out is None else out
    viewer.close()
    if viewer.mode == "serve":
        import atexit

        print(f"rerun web viewer: {viewer.url}  (serving from this process; Ctrl-C to stop)", file=out, flush=True)
        atexit.register(viewer.wait)
    elif viewer.mode == "save":
        print(f"rerun recording saved to {viewer.path} (open it with: gcs-planner view {viewer.path})", file=out)


def rerun_executable() -> str | None:
    """The rerun viewer binary of the installed rerun-sdk (rerun_cli's), else ``rerun`` on PATH, else None."""
    try:
        import rerun_cli

        bundled = Path(rerun_cli.__file__).parent / "rerun"
        if bundled.is_file() and os.access(bundled, os.X_OK):
            return str(bundled)
    except ImportError:
        pass
    return shutil.which("rerun")


def check_recording(path: str | os.PathLike) -> None:
    """ViewerError unless ``path`` is an existing .rrd file that rerun can read with at least one recording."""
    p = Path(path)
    if p.suffix != ".rrd":
        raise ViewerError(f"{path}: not a rerun recording (expected a .rrd file)")
    if not p.is_file():
        raise ViewerError(f"{path}: no such file")
    from rerun.chunk import RrdReader

    try:
        recordings = RrdReader(p).recordings()
    except Exception as exc:  # noqa: BLE001 - rerun raises various types for a bad file
        raise ViewerError(f"{path}: not a readable rerun recording ({' '.join(str(exc).split())[:200]})") from None
    if not recordings:
        raise ViewerError(f"{path}: holds no recording")


def view_recording(path: str | os.PathLike, *, out=None, environ: Mapping[str, str] | None = None,
                   popen=subprocess.Popen) -> int:
    """``gcs-planner view RUN.rrd``: open the recording in a native viewer (detached); 0 on success.

    Returns 1 with a one-line message on ``out`` (default stderr) if the file is missing or not an .rrd, if
    there is no display (then it says how to serve it to a browser instead) or no rerun binary.
    """
    out = sys.stderr if out is None else out
    try:
        check_recording(path)
    except ViewerError as exc:
        print(f"gcs-planner view: error: {exc}", file=out)
        return 1
    exe = rerun_executable()
    if not has_display(environ):
        how = f"{'rerun' if shutil.which('rerun') or exe is None else exe} --serve-web {path}"
        print(f"gcs-planner view: error: no display to open a viewer window on; serve it to a browser instead: "
              f"`{how}` and open http://localhost:{DEFAULT_WEB_PORT}", file=out)
        return 1
    if exe is None:
        print("gcs-planner view: error: the rerun viewer binary is not installed (pip install rerun-sdk)", file=out)
        return 1
    popen([exe, str(path)], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
          start_new_session=True)
    return 0


def run_view(args: Any) -> int:
    """The CLI's ``view`` handler: ``view_recording(args.recording)``."""
    return view_recording(args.recording)
