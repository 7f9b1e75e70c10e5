"""The viewer interface. The base class is the ``off`` viewer: every method does nothing, cheaply, and rerun is
not even imported; ``gcs_planner.viewer.rerun_viewer.RerunViewer`` is the one that logs.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Sequence

import numpy.typing as npt

from mavlink_mission.geodesy import EnuOrigin

if TYPE_CHECKING:  # pragma: no cover - types only
    from gcs_planner.planning import MissionPlan
    from solver import SolverHistory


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
        """``log_plan``, ``log_fence`` and ``log_solver_history`` (one per run) of a
        ``gcs_planner.planning.MissionPlan``."""

    def log_fence(self, origin: EnuOrigin, fence: Any) -> None:
        """The fence, static: ``fence`` a ``gcs_planner.viewer.geometry.FenceGeometry`` (outlines, ENU metres about
        ``origin``, labelled with the timed mission's closest approach to each zone), in the ENU view and on the
        map."""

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

    def telemetry_hook(self, plan: "MissionPlan", *, seq_offset: int = 0, system_id: int | None = None,
                       component_id: int | None = None) -> Any:
        """A pymavlink message hook that logs a live flight of ``plan``'s timed mission, or None (off).

        ``seq_offset``: 1 for a vehicle that keeps home at seq 0; ``system_id``/``component_id``: the vehicle's.
        """
        return None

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
