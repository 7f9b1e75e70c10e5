"""The closed loop's error: a flight that cannot be measured (no track, a vehicle that never launched)."""
from __future__ import annotations

from gcs_planner.errors import WayfinderError


class FlightError(WayfinderError):
    """A flight that gave nothing to measure against its plan."""
