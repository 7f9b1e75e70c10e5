"""The viewer that logs: a rerun RecordingStream of its own, fed by a flusher thread.

The one module that logs to rerun (``solver`` and ``sitl_bridge`` stay free of it); what it logs where is
``gcs_planner.viewer.entities``, the arrays it logs are computed in ``gcs_planner.viewer.geometry``.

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
import threading
import time
import uuid
from typing import Any
from urllib.parse import quote

import numpy as np

from gcs_planner.viewer.arrow import strip_array
from gcs_planner.viewer.blueprint import default_blueprint
from gcs_planner.viewer.entities import (
    GREEN,
    RED,
    ORANGE,
    GREY,
    YELLOW,
    MAGENTA,
    CROSS_TRACK,
    DEFAULT_GRPC_PORT,
    DEFAULT_WEB_PORT,
    EVENTS,
    FENCE_EXCLUSION,
    FENCE_INCLUSION,
    ITERATION,
    LATERAL_ACCEL,
    MAP_PASSES,
    MAP_PLAN_AS_DRAWN,
    MAP_PLAN_FENCE,
    MAP_PLAN_PATH,
    MAP_PLAN_TIMED_ITEMS,
    MAP_PLAN_WAYPOINTS,
    MAP_TARGET,
    MAP_TRACK,
    MAP_VEHICLE,
    PLAN_WIND,
    WIND_ARROW_S,
    PASSES,
    PLAN_AS_DRAWN,
    PLAN_FENCE,
    PLAN_FENCE_CLOSEST,
    PLAN_PATH,
    PLAN_TIMED_ITEMS,
    PLAN_WAYPOINTS,
    SIM_TIME,
    SOLVER,
    TARGET,
    TRACK,
    TRACK_BLOCK,
    VEHICLE,
    VEHICLE_BODY,
    WORLD,
)
from mavlink_mission.wind import Wind
from gcs_planner.viewer.geometry import as_enu3, body_quaternions_xyzw, enu_to_lat_lon, growing_strip_indices, plan_geometry
from gcs_planner.viewer.viewer import Viewer
from mavlink_mission.geodesy import EnuOrigin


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
        for entity, colour, radius in ((TARGET, YELLOW, 9.0), (PASSES, MAGENTA, 5.0)):
            self._rec.log(entity, rr.Points3D.from_fields(colors=[colour], radii=rr.Radius.ui_points(radius),
                                                          show_labels=True), static=True)
        for entity, colour, radius in ((MAP_TARGET, YELLOW, 9.0), (MAP_PASSES, MAGENTA, 5.0)):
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
        self._rec.log(VEHICLE_BODY, rr.Arrows3D(vectors=[[25.0, 0.0, 0.0]], colors=[YELLOW],
                                                radii=rr.Radius.ui_points(2.0)), static=True)
        self._rec.log(f"{VEHICLE_BODY}/wing", rr.Boxes3D(half_sizes=[[2.0, 8.0, 0.3]], colors=[YELLOW]), static=True)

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
        rec.log(PLAN_PATH, rr.LineStrips3D(paths, colors=[GREEN], radii=line), static=True)
        rec.log(PLAN_WAYPOINTS, rr.Points3D(wps, labels=labels, colors=[RED], radii=rr.Radius.ui_points(6.0),
                                            show_labels=True), static=True)
        rec.log(PLAN_TIMED_ITEMS, rr.Points3D(items, labels=[f"seq {s}" for s in seqs], colors=[ORANGE],
                                              radii=rr.Radius.ui_points(3.0), show_labels=False), static=True)
        rec.log(PLAN_AS_DRAWN, rr.LineStrips3D([drawn], colors=[GREY], radii=rr.Radius.ui_points(1.0)),
                static=True)
        rec.log(MAP_PLAN_PATH, rr.GeoLineStrings(lat_lon=[enu_to_lat_lon(p, origin) for p in paths],
                                                 colors=[GREEN], radii=line), static=True)
        rec.log(MAP_PLAN_WAYPOINTS, rr.GeoPoints(lat_lon=enu_to_lat_lon(wps, origin), colors=[RED],
                                                 radii=rr.Radius.ui_points(6.0)), static=True)
        rec.log(MAP_PLAN_TIMED_ITEMS, rr.GeoPoints(lat_lon=enu_to_lat_lon(items, origin), colors=[ORANGE],
                                                   radii=rr.Radius.ui_points(3.0)), static=True)
        rec.log(MAP_PLAN_AS_DRAWN, rr.GeoLineStrings(lat_lon=[enu_to_lat_lon(drawn, origin)], colors=[GREY],
                                                     radii=rr.Radius.ui_points(1.0)), static=True)

    def log_mission_plan(self, plan) -> None:
        geometry = plan_geometry(plan)
        self.log_plan(geometry.origin, geometry.waypoints_enu, [s.states for s in plan.solutions],
                      geometry.timed_items_enu, geometry.as_drawn_enu, labels=geometry.waypoint_labels,
                      timed_item_seqs=geometry.timed_item_seqs, path_up_m=[p[:, 2] for p in geometry.paths_enu])
        self.log_fence(geometry.origin, geometry.fence)
        for index, solution in enumerate(plan.solutions):
            self.log_solver_history(solution.history, index)
        self._log_wind(plan.options.wind_m_s, geometry.waypoints_enu)

    def _log_wind(self, wind_m_s, waypoints_enu) -> None:
        """The planning wind as an arrow over the mission (the air's travel in WIND_ARROW_S), if there is one."""
        east, north = (float(w) for w in wind_m_s)
        if east == 0.0 and north == 0.0:
            return
        rr = self._rr
        points = np.asarray(waypoints_enu, dtype=float).reshape(-1, 3)
        centre = points.mean(axis=0) if len(points) else np.zeros(3)
        vector = np.array([east, north, 0.0]) * WIND_ARROW_S
        label = Wind.from_east_north(east, north).describe()
        self._rec.log(PLAN_WIND, rr.Arrows3D(origins=[centre - vector / 2.0], vectors=[vector], labels=[label],
                                             colors=[(80, 160, 255)]), static=True)

    def log_fence(self, origin, fence) -> None:
        """The fence (a ``gcs_planner.viewer.geometry.FenceGeometry``), static: outlines in the ENU view and on the
        map, inclusion zones blue and exclusion zones red, labelled with the timed mission's closest approach,
        which is marked."""
        if not fence.outlines:
            return
        rr, rec = self._rr, self._rec
        colours = [FENCE_INCLUSION if inside else FENCE_EXCLUSION for inside in fence.inclusion]
        line = rr.Radius.ui_points(2.0)
        rec.log(PLAN_FENCE, rr.LineStrips3D(list(fence.outlines), colors=colours, labels=list(fence.labels),
                                            radii=line, show_labels=True), static=True)
        rec.log(PLAN_FENCE_CLOSEST, rr.Points3D(fence.closest_enu, colors=colours, labels=list(fence.labels),
                                                radii=rr.Radius.ui_points(5.0), show_labels=False), static=True)
        rec.log(MAP_PLAN_FENCE, rr.GeoLineStrings(lat_lon=[enu_to_lat_lon(o, origin) for o in fence.outlines],
                                                  colors=colours, radii=line), static=True)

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

    def telemetry_hook(self, plan, *, seq_offset=0, system_id=None, component_id=None):
        from gcs_planner.viewer.telemetry import TelemetryLogger

        return TelemetryLogger.for_plan(self, plan, seq_offset=seq_offset, system_id=system_id,
                                        component_id=component_id)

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
            strips = strip_array(self._track[flat, 0:3], offsets, np.float32)
            rr.send_columns(f"{TRACK}/{block:04d}", block_times, rr.LineStrips3D.columns(strips=strips),
                            recording=rec)
            geo = strip_array(self._track[flat, 3:5], offsets, np.float64)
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
