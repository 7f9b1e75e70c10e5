"""The one error type for mission files a user gave us: it names the file, where in it, and the field."""
from __future__ import annotations

from gcs_planner.errors import WayfinderError


class MissionFileError(WayfinderError):
    """A mission file that cannot be read (or a mission that cannot be written) without changing it.

    The message reads ``<file>:<line>: <location>: field '<field>': <reason>``; parts that do not apply are
    left out. ``line`` is a 1-based text line (QGC WPL, or a .plan's JSON syntax error); ``location`` is a
    JSON path such as ``mission.items[3]`` for a .plan.
    """

    def __init__(
        self,
        file: str,
        reason: str,
        *,
        line: int | None = None,
        location: str | None = None,
        field: str | None = None,
    ) -> None:
        self.file = file
        self.reason = reason
        self.line = line
        self.location = location
        self.field = field
        super().__init__(self._message())

    def _message(self) -> str:
        parts = [self.file if self.line is None else f"{self.file}:{self.line}"]
        if self.location:
            parts.append(self.location)
        if self.field:
            parts.append(f"field '{self.field}'")
        parts.append(self.reason)
        return ": ".join(parts)
