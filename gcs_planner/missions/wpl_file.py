"""The ``QGC WPL 110`` plain-text mission format (Mission Planner, MAVProxy, ArduPilot autotest, QGroundControl).

Format (https://mavlink.io/en/file_formats/): a header line ``QGC WPL 110``, then one item per line with the 12
columns ``seq current frame command param1 param2 param3 param4 x y z autocontinue``; x/y in degrees for global
frames, metres for local frames, PARAM5/6 for MAV_FRAME_MISSION.

Read leniently where the meaning is unambiguous, and refuse everything else with a line-numbered error:
- tabs or spaces between columns, LF / CRLF / CR line ends, a UTF-8 byte-order mark, a missing final newline,
  blank lines and lines starting with ``#`` (comments, also before the header) are accepted;
- ``nan`` / ``NaN`` / ``null`` in a float column means NaN (MAVLink's "unset"); integer columns may be written
  as integral decimals (``3.0``);
- Mission Planner's home row: if the first row is seq 0, MAV_CMD_NAV_WAYPOINT in MAV_FRAME_GLOBAL (absolute
  altitude), it is the home position (``Mission.home``), not an item. The remaining rows are renumbered from 0
  and their DO_JUMP targets shifted down by one, so that they keep pointing at the same items; writing puts the
  home row back and shifts them up again. Without such a row (e.g. seq 0 is a TAKEOFF) nothing is shifted.
- refused: a wrong header or version, a wrong column count, non-numeric values, non-consecutive seq numbers,
  unknown commands or frames, values MISSION_ITEM_INT cannot carry, DO_JUMP to the home row or past the end.

Written with tabs and LF line ends; floats in their shortest exact form, x/y as exact decimals of the integer.
"""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_planner.missions.errors import MissionFileError
from gcs_planner.missions.mission import Mission
from mavlink_mission.item import (
    InvalidItemError,
    MissionItem,
    encode_position,
    format_position,
    jump_target,
    param_for_file,
    validate_item,
)

HEADER = "QGC WPL 110"
COLUMNS = (
    "seq", "current", "frame", "command", "param1", "param2", "param3", "param4", "x", "y", "z", "autocontinue",
)
_NAN_WORDS = ("nan", "null")


def looks_like_wpl(text: str) -> bool:
    """True if the first line of ``text`` that is neither blank nor a ``#`` comment starts with ``QGC WPL``."""
    for line in text.lstrip("\ufeff").splitlines():
        if line.strip() and not line.strip().startswith("#"):
            return line.strip().startswith("QGC WPL")
    return False


def _parse_int(token: str) -> int:
    """An integer column: ``16`` or an integral decimal ``16.0``; ValueError otherwise."""
    try:
        return int(token)
    except ValueError:
        pass
    try:
        value = float(token)
    except ValueError:
        raise ValueError(f"not an integer: {token!r}") from None
    if not math.isfinite(value) or value != int(value):
        raise ValueError(f"not an integer: {token!r}")
    return int(value)


def _parse_float(token: str) -> float:
    """A float column; ``nan``/``null`` (any case) -> NaN; ValueError for anything that is not a number."""
    if token.lower() in _NAN_WORDS:
        return math.nan
    try:
        return float(token)
    except ValueError:
        raise ValueError(f"not a number: {token!r}") from None


def _parse_row(tokens: list[str], name: str, line_no: int) -> MissionItem:
    """The 12 columns of one line -> a MissionItem (seq as written), checked field by field."""
    if len(tokens) != len(COLUMNS):
        raise MissionFileError(name, f"expected {len(COLUMNS)} columns ({' '.join(COLUMNS)}), found {len(tokens)}",
                               line=line_no)
    values: dict[str, object] = {}
    for column, token in zip(COLUMNS, tokens):
        try:
            if column in ("seq", "current", "frame", "command", "autocontinue"):
                values[column] = _parse_int(token)
            else:
                values[column] = _parse_float(token)
        except ValueError as exc:
            raise MissionFileError(name, str(exc), line=line_no, field=column) from None
    for column in ("x", "y"):
        try:
            values[column] = encode_position(values[column], values["frame"])  # type: ignore[arg-type]
        except ValueError as exc:
            raise MissionFileError(name, str(exc), line=line_no, field=column) from None
    item = MissionItem(**values)  # type: ignore[arg-type]
    try:
        validate_item(item, altitude_required=not _is_home_row(item))  # a home's altitude may be unknown
    except InvalidItemError as exc:
        raise MissionFileError(name, exc.reason, line=line_no, field=exc.field) from None
    return item


def _is_home_row(item: MissionItem) -> bool:
    """Mission Planner's home row: seq 0, NAV_WAYPOINT, MAV_FRAME_GLOBAL."""
    return (
        item.seq == 0
        and item.command == mavlink2.MAV_CMD_NAV_WAYPOINT
        and item.frame == mavlink2.MAV_FRAME_GLOBAL
    )


def _with_seq(item: MissionItem, seq: int, jump_offset: int) -> MissionItem:
    """``item`` renumbered to ``seq``; a DO_JUMP's target moved by ``jump_offset``."""
    param1 = item.param1
    if item.command == mavlink2.MAV_CMD_DO_JUMP:
        param1 = float(jump_target(item) + jump_offset)
    return MissionItem(
        seq=seq, frame=item.frame, command=item.command, current=item.current, autocontinue=item.autocontinue,
        param1=param1, param2=item.param2, param3=item.param3, param4=item.param4,
        x=item.x, y=item.y, z=item.z, mission_type=item.mission_type,
    )


def _read_rows(text: str, name: str) -> list[tuple[int, MissionItem]]:
    """(line number, item as written) for every item line, after checking the header and the seq numbering."""
    lines = text.lstrip("\ufeff").replace("\r\n", "\n").replace("\r", "\n").split("\n")
    rows: list[tuple[int, MissionItem]] = []
    header_seen = False
    for line_no, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if not header_seen:
            words = line.split()
            if words[:2] != ["QGC", "WPL"]:
                raise MissionFileError(name, f"not a QGC WPL file: first line is {line[:40]!r}", line=line_no)
            if " ".join(words) != HEADER:
                raise MissionFileError(name, f"unsupported format {' '.join(words)!r} (only {HEADER!r} is read)",
                                       line=line_no)
            header_seen = True
            continue
        item = _parse_row(line.split(), name, line_no)
        if item.seq != len(rows):
            raise MissionFileError(name, f"seq {item.seq} where {len(rows)} was expected (numbering must be "
                                   "consecutive from 0)", line=line_no, field="seq")
        rows.append((line_no, item))
    if not header_seen:
        raise MissionFileError(name, f"empty file (no {HEADER!r} header)")
    return rows


def parse_wpl(text: str, name: str) -> Mission:
    """Parse QGC WPL 110 ``text`` (``name`` is used in error messages) into a Mission; MissionFileError if bad."""
    rows = _read_rows(text, name)
    home: MissionItem | None = None
    if rows and _is_home_row(rows[0][1]):
        home = rows[0][1]
        rows = rows[1:]
    offset = 1 if home is not None else 0
    items: list[MissionItem] = []
    for line_no, item in rows:
        if item.command == mavlink2.MAV_CMD_DO_JUMP:
            try:
                target = jump_target(item)
            except ValueError as exc:
                raise MissionFileError(name, str(exc), line=line_no, field="param1") from None
            if home is not None and target == 0:
                raise MissionFileError(name, "DO_JUMP target 0 is the home row, not a mission item",
                                       line=line_no, field="param1")
            if not offset <= target < len(rows) + offset:
                raise MissionFileError(name, f"DO_JUMP target {target} is not a seq in this file",
                                       line=line_no, field="param1")
        items.append(_with_seq(item, item.seq - offset, -offset))
    return Mission(items=items, home=home, source=name, first_number=offset)


def _format_float(value: float) -> str:
    """The shortest text of ``value`` as MAVLink carries it (``param_for_file``: 42.23, not float32's
    42.22999954223633); NaN as ``nan``."""
    return "nan" if math.isnan(value) else repr(param_for_file(value))


def _format_row(item: MissionItem) -> str:
    """One tab-separated line for ``item``."""
    return "\t".join([
        str(item.seq), str(item.current), str(item.frame), str(item.command),
        _format_float(item.param1), _format_float(item.param2), _format_float(item.param3), _format_float(item.param4),
        format_position(item.x, item.frame), format_position(item.y, item.frame), _format_float(item.z),
        str(item.autocontinue),
    ])


def format_wpl(mission: Mission, name: str = "<mission>") -> str:
    """QGC WPL 110 text for ``mission``; MissionFileError if the format cannot hold it unchanged.

    Refused: fence or rally items (the format has no mission type), an invalid mission, and a mission without
    home whose first item would read back as a home row.
    """
    if mission.fence or mission.rally:
        raise MissionFileError(name, f"QGC WPL 110 cannot hold fence or rally items (this mission has "
                               f"{len(mission.fence)} fence and {len(mission.rally)} rally items); write a .plan")
    try:
        mission.validate()
    except ValueError as exc:
        raise MissionFileError(name, f"invalid mission: {exc}") from None
    rows: list[MissionItem] = []
    if mission.home is not None:
        rows.append(mission.home)
    elif mission.items and _is_home_row(mission.items[0]):
        raise MissionFileError(name, "mission has no home, but its first item (NAV_WAYPOINT in MAV_FRAME_GLOBAL) "
                               "would read back as a Mission Planner home row; set Mission.home")
    offset = 1 if mission.home is not None else 0
    rows.extend(_with_seq(item, item.seq + offset, offset) for item in mission.items)
    return "\n".join([HEADER, *(_format_row(item) for item in rows)]) + "\n"
