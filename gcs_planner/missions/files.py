"""Mission files in and out: QGroundControl ``.plan`` and ``QGC WPL 110`` text, chosen by content and extension.

``read_mission`` looks at the content first (a JSON object is a .plan, a ``QGC WPL`` header is the text format)
and falls back to the extension; ``write_mission`` picks the format from the extension (``.plan``;
``.waypoints`` / ``.txt`` for QGC WPL 110). Every problem is a ``MissionFileError`` (a ValueError) naming the
file, the line or JSON path, and the field. A file is never written unless it reads back as the same mission
(what the format cannot hold by design is stated in ``plan_file`` and ``wpl_file``).
"""
from __future__ import annotations

from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_planner.missions.errors import MissionFileError
from gcs_planner.missions.mission import Mission
from gcs_planner.missions.plan_file import format_plan, looks_like_plan, parse_plan
from gcs_planner.missions.wpl_file import format_wpl, looks_like_wpl, parse_wpl
from mavlink_mission.item import MissionItem

__all__ = ["MissionFileError", "read_mission", "read_fence", "write_mission", "parse_mission_text",
           "format_mission_text", "first_number_in_file"]

PLAN_EXTENSIONS = (".plan",)
WPL_EXTENSIONS = (".waypoints", ".txt", ".mission")


def _format_of_extension(path: Path) -> str | None:
    suffix = path.suffix.lower()
    if suffix in PLAN_EXTENSIONS:
        return "plan"
    if suffix in WPL_EXTENSIONS:
        return "wpl"
    return None


def first_number_in_file(mission: Mission, path: str | Path) -> int:
    """The number ``mission``'s first item gets when written to ``path`` (see ``Mission.first_number``): 1 in a
    .plan (QGroundControl's Mission Start is 0) or a WPL file with a home row, else 0."""
    fmt = _format_of_extension(Path(path))
    if fmt == "plan" or (fmt == "wpl" and mission.home is not None):
        return 1
    return 0


def parse_mission_text(text: str, name: str, extension_hint: str = "") -> Mission:
    """Parse mission ``text`` of either format (content decides; ``extension_hint`` such as '.plan' if unclear)."""
    if looks_like_wpl(text):
        return parse_wpl(text, name)
    if looks_like_plan(text):
        return parse_plan(text, name)
    fmt = _format_of_extension(Path("x" + extension_hint))
    if fmt == "plan":
        return parse_plan(text, name)
    if fmt == "wpl":
        return parse_wpl(text, name)
    raise MissionFileError(name, "neither a QGroundControl .plan (JSON) nor a 'QGC WPL 110' file", line=1)


def read_mission(path: str | Path) -> Mission:
    """Read a .plan or QGC WPL 110 file into a Mission (``Mission.source`` = the path); MissionFileError if bad,
    missing or unreadable."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MissionFileError(str(path), exc.strerror or str(exc)) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise MissionFileError(path.name, f"not UTF-8 text (byte {exc.start})", line=line) from None
    mission = parse_mission_text(text, path.name, path.suffix)
    mission.source = str(path)
    return mission


def read_fence(path: str | Path) -> list[MissionItem]:
    """The fence of the .plan at ``path`` (its geoFence as fence items, in QGroundControl's upload order): what
    ``--fence FILE`` gives a mission whose own file cannot hold one. MissionFileError if it has no fence zone."""
    mission = read_mission(path)
    if not any(item.command != mavlink2.MAV_CMD_NAV_FENCE_RETURN_POINT for item in mission.fence):
        raise MissionFileError(Path(path).name, "has no geoFence polygon or circle to use as the fence")
    return list(mission.fence)


def format_mission_text(mission: Mission, fmt: str, name: str = "<mission>") -> str:
    """Text of ``mission`` in ``fmt`` ('plan' or 'wpl'); MissionFileError if that format cannot hold it unchanged."""
    if fmt == "plan":
        return format_plan(mission, name)
    if fmt == "wpl":
        return format_wpl(mission, name)
    raise ValueError(f"unknown mission file format {fmt!r} (plan or wpl)")


def write_mission(mission: Mission, path: str | Path) -> None:
    """Write ``mission`` to ``path`` in the format its extension names (.plan, .waypoints, .txt);
    MissionFileError if the format cannot hold it unchanged or the file cannot be written."""
    path = Path(path)
    fmt = _format_of_extension(path)
    if fmt is None:
        raise MissionFileError(path.name, f"unknown mission file extension {path.suffix!r} "
                               "(use .plan, .waypoints or .txt)")
    text = format_mission_text(mission, fmt, path.name)
    try:
        with open(path, "w", encoding="utf-8", newline="") as f:
            f.write(text)
    except OSError as exc:
        raise MissionFileError(str(path), f"cannot write: {exc.strerror or exc}") from None
