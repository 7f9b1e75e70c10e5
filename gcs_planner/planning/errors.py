"""The planner's error: a mission that cannot be planned as it is, naming the items concerned."""
from __future__ import annotations

from typing import Sequence

from gcs_planner.errors import WayfinderError


class PlanningError(WayfinderError):
    """A mission that cannot be planned as it is; ``items`` are the Mission.items indices concerned."""

    def __init__(self, message: str, items: Sequence[int] = ()) -> None:
        super().__init__(message)
        self.items = tuple(items)

    def in_file(self, name: str | None) -> "PlanningError":
        """This error with the mission file's ``name`` in front (as file errors are), unless it names it already."""
        if not name or str(self).startswith(f"{name}:"):
            return self
        return type(self)(f"{name}: {self}", self.items)
