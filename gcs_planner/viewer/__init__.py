"""rerun for wayfinder: the plan against the flown track, the solver's convergence, recordings.

    viewer = open_viewer("save", "run.rrd")         # or "spawn", "serve", "off"
    viewer.log_mission_plan(plan)                   # a gcs_planner.planning.MissionPlan
    hook = viewer.telemetry_hook(plan)              # a pymavlink message hook: the live flight
    ...
    finish(viewer)                                  # finalizes the .rrd; "serve" keeps serving until Ctrl-C

Modules: ``entities`` (what is logged where), ``geometry`` (the arrays, pure), ``blueprint`` (the layout),
``viewer`` (the interface and the ``off`` viewer), ``rerun_viewer`` (the one that logs, with its flusher
thread), ``arrow`` (arrays in rerun's component types), ``telemetry`` (the live hook), ``session`` (opening
and finishing for a command) and ``recordings`` (``gcs-planner view``).
"""
from gcs_planner.viewer.errors import ViewerError
from gcs_planner.viewer.geometry import PlanGeometry, plan_geometry
from gcs_planner.viewer.recordings import check_recording, run_view, view_recording
from gcs_planner.viewer.rerun_viewer import RerunViewer
from gcs_planner.viewer.session import finish, log_plan, open_viewer, open_viewer_for
from gcs_planner.viewer.telemetry import TelemetryLogger
from gcs_planner.viewer.viewer import Viewer

__all__ = ["PlanGeometry", "RerunViewer", "TelemetryLogger", "Viewer", "ViewerError", "check_recording", "finish",
           "log_plan", "open_viewer", "open_viewer_for", "plan_geometry", "run_view", "view_recording"]
