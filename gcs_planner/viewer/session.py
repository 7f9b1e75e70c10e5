"""Opening a viewer for a command, and finishing it: save/spawn close at once, serve waits at exit (atexit)."""
from __future__ import annotations

import os
import socket
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs_planner.viewer.entities import DEFAULT_GRPC_PORT, DEFAULT_WEB_PORT, VIEWER_MODES
from gcs_planner.viewer.errors import ViewerError
from gcs_planner.viewer.geometry import has_display
from gcs_planner.viewer.rerun_viewer import RerunViewer
from gcs_planner.viewer.viewer import Viewer

if TYPE_CHECKING:  # pragma: no cover - types only
    from gcs_planner.planning import MissionPlan


def _port_is_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


def open_viewer(mode: str, path: str | os.PathLike | None = None, *, application_id: str = "wayfinder",
                grpc_port: int | None = None, web_port: int | None = None, flush_interval_s: float = 0.25,
                blueprint: bool = True) -> Viewer:
    """A viewer: ``spawn`` a native window, ``serve`` a web viewer (headless), ``save`` to ``path`` (.rrd), ``off``.

    ``grpc_port`` / ``web_port``: ports for spawn/serve (default 9876 / 9090). Flight samples are sent every
    ``flush_interval_s`` seconds of wall time by a background thread (and at ``flush``/``close``).
    Raises ViewerError (a WayfinderError) for an unknown mode, save without a path (or a path not ending .rrd),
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
