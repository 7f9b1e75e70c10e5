"""``gcs-planner view RUN.rrd``: check a recording and open it in rerun's native viewer (a detached process)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any, Mapping

from gcs_planner.viewer.entities import DEFAULT_WEB_PORT
from gcs_planner.viewer.errors import ViewerError
from gcs_planner.viewer.geometry import has_display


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
