"""Live flight logging: a pymavlink message hook that buffers telemetry and feeds a viewer in batches."""
from __future__ import annotations

import math
import threading
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from gcs_planner.flight.metrics import accel_from_roll, distances_to_polyline
from gcs_planner.viewer.geometry import as_enu3, plan_geometry
from gcs_planner.viewer.viewer import Viewer
from mavlink_mission.geodesy import EnuOrigin, geodetic_to_enu

if TYPE_CHECKING:  # pragma: no cover - types only
    from gcs_planner.planning import MissionPlan


def severity_level(severity: int) -> str:
    """The rerun TextLog level of a MAV_SEVERITY: EMERGENCY/ALERT/CRITICAL -> CRITICAL, ERROR, WARNING -> WARN,
    NOTICE/INFO -> INFO, DEBUG."""
    if severity <= 2:
        return "CRITICAL"
    return {3: "ERROR", 4: "WARN", 5: "INFO", 6: "INFO"}.get(severity, "DEBUG")


class TelemetryLogger:
    """A pymavlink message hook (``conn.message_hooks.append(hook)``) feeding a viewer one flight sample per
    GLOBAL_POSITION_INT of vehicle ``system_id``/``component_id`` (None: the first vehicle heard).

    ATTITUDE gives the roll (and lateral acceleration g tan(roll), as ``gcs_planner.flight.metrics`` computes
    it), MISSION_CURRENT the current item (mission numbering minus ``seq_offset``, 1 for a vehicle that keeps home
    at seq 0), the velocity of GLOBAL_POSITION_INT the course. Cross-track error is the distance to the planned
    polyline ``planned_path_enu`` (M, 2) m. Time: the vehicle's ``time_boot_ms`` in seconds (``sim_time``).
    Positions are converted about ``origin``.

    Cheap per message (a tuple appended): raw values are converted (geodesy, cross-track) a batch at a time by
    the viewer's flusher thread (every ``viewer.flush_interval_s`` of wall time, and at ``viewer.close()``).

    STATUSTEXT (what the vehicle says, a fence breach among it) goes to the event log at its MAV_SEVERITY.

    A GLOBAL_POSITION_INT no later than the last one logged is dropped: a vehicle answers a request for the
    message (MAV_CMD_REQUEST_MESSAGE) at once, beside its periodic one of the same instant, and a UDP link may
    deliver one twice or late; a time series takes one sample an instant, in order.

    MISSION_ITEM_REACHED marks a pass whose miss distance is the horizontal distance from the vehicle to the
    item's planned position at the report (``item_positions_enu`` (T, 2|3) by seq; reports of unknown seqs are
    logged as events). That is the autopilot's view (a fly-through autopilot reports an acceptance radius
    early), not the closest approach that ``gcs_planner.flight.metrics`` measures after the flight: pass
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
        if kind not in ("GLOBAL_POSITION_INT", "ATTITUDE", "MISSION_CURRENT", "MISSION_ITEM_REACHED", "STATUSTEXT"):
            return
        if self.system_id is None:
            if kind != "GLOBAL_POSITION_INT":
                return
            self.system_id, self.component_id = msg.get_srcSystem(), msg.get_srcComponent()
        if msg.get_srcSystem() != self.system_id or msg.get_srcComponent() != self.component_id:
            return
        if kind == "GLOBAL_POSITION_INT":
            if self._last_raw is not None and msg.time_boot_ms * 1e-3 <= self._last_raw[0]:
                return  # a repeat (answered request, duplicated datagram) or a late one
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
        elif kind == "STATUSTEXT":
            text = msg.text.decode("ascii", "replace") if isinstance(msg.text, bytes) else str(msg.text)
            self.viewer.log_event(self._t if math.isfinite(self._t) else 0.0, f"vehicle: {text.rstrip(chr(0))}",
                                  severity_level(int(msg.severity)))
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
