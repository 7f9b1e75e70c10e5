"""The default rerun layout of a wayfinder recording."""
from __future__ import annotations

from gcs_planner.viewer.entities import CROSS_TRACK, EVENTS, LATERAL_ACCEL, SOLVER, WORLD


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
