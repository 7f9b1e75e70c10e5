"""The viewer's error: a viewer that cannot be opened as asked."""
from __future__ import annotations

from gcs_planner.errors import WayfinderError


class ViewerError(WayfinderError):
    """A viewer that cannot be opened as asked (bad mode, missing path, no display, busy port, bad file)."""
