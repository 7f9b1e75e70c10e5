"""QGroundControl ``.plan`` files (JSON; fileType "Plan", file version 1, mission version 2).

Format: https://docs.qgroundcontrol.com/master/en/qgc-dev-guide/file_formats/plan.html

Read:
- ``//`` line comments outside strings are ignored (QGC does not write them, but hand-edited files such as
  PX4's test missions carry them); JSON syntax errors report the line and column;
- ``SimpleItem``: command, frame, autoContinue, 7 params (``null`` = NaN); params 5/6 become MISSION_ITEM_INT
  x/y. ``Altitude`` must agree with params[6] (except for QGC's calculated-above-terrain mode, where
  params[6] holds the AMSL value actually sent);
- ``ComplexItem`` (survey, corridor scan): expanded into the SimpleItems QGC generated for it
  (``TransectStyleComplexItem.Items``); a complex item without generated items is refused;
- DO_JUMP param1 is a ``doJumpId`` in the file (as QGroundControl writes it) and becomes the target's seq;
- ``plannedHomePosition`` [lat, lon, alt] -> ``Mission.home`` (NAV_WAYPOINT, MAV_FRAME_GLOBAL; alt ``null`` = NaN);
- ``cruiseSpeed``, ``hoverSpeed``, ``groundStation``, ``firmwareType``, ``vehicleType``,
  ``globalPlanAltitudeMode`` are kept, and wayfinder's own ``wayfinderPlannedWind`` ({``east``, ``north``} m/s:
  the wind a timed mission was planned for; other tools ignore a key they do not know); ``geoFence`` (polygons, circles, breachReturn) and ``rallyPoints`` become
  fence/rally MissionItems as QGroundControl uploads them.

Written the way QGroundControl writes (sorted keys, 4-space indent, ``doJumpId`` = seq + 1). A .plan has no
``current`` flag, so items' ``current`` is not written (autopilots set it on upload), and home is stored as a
position only. Fence and rally items are written back as polygons/circles/points; items that .plan cannot
express exactly are refused.
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_planner.missions.errors import MissionFileError
from gcs_planner.missions.mission import Mission, PlanInfo
from mavlink_mission.item import (
    InvalidItemError,
    MissionItem,
    decode_position,
    encode_position,
    is_known_frame,
    jump_target,
    param_for_file,
    same_on_wire,
    position_decimals,
    validate_item,
)

FILE_VERSION = 1
MISSION_VERSION = 2
FENCE_VERSION = 2
RALLY_VERSION = 2

# QGroundControl's AltitudeMode values in a SimpleItem, for the frames that have one.
_ALTITUDE_MODE_RELATIVE = 1
_ALTITUDE_MODE_ABSOLUTE = 2
_ALTITUDE_MODE_CALC_ABOVE_TERRAIN = 3
_ALTITUDE_MODE_TERRAIN_FRAME = 4
_ALTITUDE_MODE_OF_FRAME = {
    mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT: _ALTITUDE_MODE_RELATIVE,
    mavlink2.MAV_FRAME_GLOBAL: _ALTITUDE_MODE_ABSOLUTE,
    mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT: _ALTITUDE_MODE_TERRAIN_FRAME,
}

_FENCE_POLYGON_COMMANDS = {
    mavlink2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: True,
    mavlink2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: False,
}
_FENCE_CIRCLE_COMMANDS = {
    mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: True,
    mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: False,
}


def strip_line_comments(text: str) -> str:
    """``text`` with every ``//`` comment outside JSON strings replaced by spaces (lines and columns unchanged)."""
    out: list[str] = []
    in_string = False
    escaped = False
    i = 0
    while i < len(text):
        ch = text[i]
        if in_string:
            out.append(ch)
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
            i += 1
        elif ch == '"':
            in_string = True
            out.append(ch)
            i += 1
        elif text.startswith("//", i):
            end = i
            while end < len(text) and text[end] not in "\r\n":
                end += 1
            out.append(" " * (end - i))
            i = end
        else:
            out.append(ch)
            i += 1
    return "".join(out)


def looks_like_plan(text: str) -> bool:
    """True if ``text`` starts (after whitespace and a byte-order mark) with a JSON object."""
    return text.lstrip("\ufeff \t\r\n").startswith("{")


@dataclass(frozen=True)
class _Where:
    """Where in the file a value was found: file name and JSON path."""

    name: str
    path: str

    def error(self, reason: str, field: str | None = None) -> MissionFileError:
        return MissionFileError(self.name, reason, location=self.path or None, field=field)

    def child(self, suffix: str) -> _Where:
        return _Where(self.name, f"{self.path}{suffix}" if self.path else suffix.lstrip("."))


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _get(obj: dict, key: str, where: _Where, kind: str, required: bool = True) -> Any:
    """``obj[key]`` checked to be of ``kind`` ('int', 'number', 'bool', 'str', 'list', 'dict'); None if optional."""
    if key not in obj:
        if required:
            raise where.error("missing", field=key)
        return None
    value = obj[key]
    checks = {
        "int": _is_int, "number": _is_number, "bool": lambda v: isinstance(v, bool),
        "str": lambda v: isinstance(v, str), "list": lambda v: isinstance(v, list),
        "dict": lambda v: isinstance(v, dict),
    }
    if not checks[kind](value):
        raise where.error(f"expected {'an' if kind == 'int' else 'a'} {kind}, found {json.dumps(value)[:40]}",
                          field=key)
    return value


def _expect_version(obj: dict, key: str, expected: int, where: _Where) -> None:
    version = _get(obj, key, where, "int")
    if version != expected:
        raise where.error(f"version {version} is not supported (only {expected})", field=key)


def _number_or_nan(value: Any, where: _Where, field: str) -> float:
    """A JSON number, or ``null`` meaning NaN."""
    if value is None:
        return math.nan
    if not _is_number(value):
        raise where.error(f"expected a number or null, found {json.dumps(value)[:40]}", field=field)
    return float(value)


def _position(value: Any, frame: int, where: _Where, field: str) -> int:
    """A JSON latitude/longitude/x/y -> the MISSION_ITEM_INT integer for ``frame``."""
    if value is None:
        raise where.error("null cannot be carried by MISSION_ITEM_INT's integer x/y", field=field)
    if not _is_number(value):
        raise where.error(f"expected a number, found {json.dumps(value)[:40]}", field=field)
    try:
        return encode_position(float(value), frame)
    except ValueError as exc:
        raise where.error(str(exc), field=field) from None


def _checked(item: MissionItem, where: _Where, *, home: bool = False) -> MissionItem:
    try:
        validate_item(item, altitude_required=not home)
    except InvalidItemError as exc:
        raise where.error(exc.reason, field=exc.field) from None
    return item


@dataclass(frozen=True)
class _ParsedItem:
    """A SimpleItem as read: the item (seq not yet final, DO_JUMP param1 still a doJumpId) and its file context."""

    item: MissionItem
    do_jump_id: int | None
    where: _Where


def _parse_simple_item(obj: Any, where: _Where) -> _ParsedItem:
    if not isinstance(obj, dict):
        raise where.error("expected a JSON object")
    command = _get(obj, "command", where, "int")
    frame = _get(obj, "frame", where, "int")
    autocontinue = _get(obj, "autoContinue", where, "bool")
    params = _get(obj, "params", where, "list")
    if len(params) != 7:
        raise where.error(f"expected 7 params (param1-4, x, y, z), found {len(params)}", field="params")
    do_jump_id = _get(obj, "doJumpId", where, "int", required=False)
    p = [_number_or_nan(v, where, f"params[{i}]") for i, v in enumerate(params[:4])]
    if not is_known_frame(frame):
        raise where.error(f"unknown MAV_FRAME {frame}", field="frame")
    item = MissionItem(
        seq=0, frame=frame, command=command, current=0, autocontinue=int(autocontinue),
        param1=p[0], param2=p[1], param3=p[2], param4=p[3],
        x=_position(params[4], frame, where, "params[4]"),
        y=_position(params[5], frame, where, "params[5]"),
        z=_number_or_nan(params[6], where, "params[6]"),
    )
    _checked(item, where)
    _check_altitude(obj, item, where)
    return _ParsedItem(item, do_jump_id, where)


def _check_altitude(obj: dict, item: MissionItem, where: _Where) -> None:
    """Refuse a SimpleItem whose QGC ``Altitude`` disagrees with the params[6] that would be sent."""
    if "Altitude" not in obj or obj["Altitude"] is None:
        return
    altitude = _get(obj, "Altitude", where, "number")
    mode = obj.get("AltitudeMode")
    if mode == _ALTITUDE_MODE_CALC_ABOVE_TERRAIN:
        return
    if not (math.isnan(item.z) or float(altitude) == item.z):
        raise where.error(f"Altitude {altitude} disagrees with params[6] {item.z}", field="Altitude")


def _parse_items(items: list, where: _Where) -> list[_ParsedItem]:
    parsed: list[_ParsedItem] = []
    for index, obj in enumerate(items):
        item_where = where.child(f"[{index}]")
        if not isinstance(obj, dict):
            raise item_where.error("expected a JSON object")
        kind = _get(obj, "type", item_where, "str")
        if kind == "SimpleItem":
            parsed.append(_parse_simple_item(obj, item_where))
        elif kind == "ComplexItem":
            parsed.extend(_expand_complex_item(obj, item_where))
        else:
            raise item_where.error(f"unknown item type {kind!r} (SimpleItem or ComplexItem)", field="type")
    return parsed


def _expand_complex_item(obj: dict, where: _Where) -> list[_ParsedItem]:
    """The SimpleItems QGroundControl generated for a survey/corridor scan; refuse one that has none."""
    complex_type = obj.get("complexItemType", "?")
    transect = obj.get("TransectStyleComplexItem")
    generated = transect.get("Items") if isinstance(transect, dict) else None
    if not isinstance(generated, list) or not generated:
        raise where.error(
            f"ComplexItem {complex_type!r} has no generated items (TransectStyleComplexItem.Items) to expand; "
            "open and re-save it in QGroundControl, or convert it to simple items", field="TransectStyleComplexItem")
    parsed = []
    for index, inner in enumerate(generated):
        inner_where = where.child(f".TransectStyleComplexItem.Items[{index}]")
        kind = inner.get("type") if isinstance(inner, dict) else None
        if kind != "SimpleItem":
            raise inner_where.error(f"expected a SimpleItem, found {kind!r}", field="type")
        parsed.append(_parse_simple_item(inner, inner_where))
    return parsed


def _resolve_jumps(parsed: list[_ParsedItem]) -> list[MissionItem]:
    """Final items: seq = index, DO_JUMP param1 = seq of the item whose doJumpId it names."""
    items = []
    for index, entry in enumerate(parsed):
        item = entry.item
        param1 = item.param1
        if item.command == mavlink2.MAV_CMD_DO_JUMP:
            try:
                jump_id = jump_target(item)
            except ValueError as exc:
                raise entry.where.error(str(exc), field="params[0]") from None
            targets = [i for i, other in enumerate(parsed) if other.do_jump_id == jump_id]
            if len(targets) != 1:
                found = "no item has" if not targets else f"{len(targets)} items have"
                raise entry.where.error(f"DO_JUMP to doJumpId {jump_id}, but {found} that doJumpId",
                                        field="params[0]")
            param1 = float(targets[0])
        items.append(_renumbered(item, index, param1))
    return items


def _renumbered(item: MissionItem, seq: int, param1: float, mission_type: int | None = None) -> MissionItem:
    return MissionItem(
        seq=seq, frame=item.frame, command=item.command, current=item.current, autocontinue=item.autocontinue,
        param1=param1, param2=item.param2, param3=item.param3, param4=item.param4, x=item.x, y=item.y, z=item.z,
        mission_type=item.mission_type if mission_type is None else mission_type,
    )


def _parse_home(value: Any, where: _Where) -> MissionItem:
    if not isinstance(value, list) or len(value) != 3:
        raise where.error("expected [latitude, longitude, altitude]", field="plannedHomePosition")
    frame = mavlink2.MAV_FRAME_GLOBAL
    home_where = where.child(".plannedHomePosition")
    home = MissionItem(
        seq=0, frame=frame, command=mavlink2.MAV_CMD_NAV_WAYPOINT,
        x=_position(value[0], frame, home_where, "[0]"),
        y=_position(value[1], frame, home_where, "[1]"),
        z=_number_or_nan(value[2], home_where, "[2]"),
    )
    return _checked(home, home_where, home=True)


def _fence_item(command: int, lat: Any, lon: Any, param1: float, z: float, where: _Where, frame: int) -> MissionItem:
    return _checked(MissionItem(
        seq=0, frame=frame, command=command, autocontinue=0, param1=param1,
        x=_position(lat, frame, where, "[0]"), y=_position(lon, frame, where, "[1]"), z=z,
        mission_type=mavlink2.MAV_MISSION_TYPE_FENCE,
    ), where)


def _parse_fence(fence: Any, where: _Where) -> list[MissionItem]:
    """geoFence -> fence items: polygon vertices, circles, breach return point (QGroundControl's upload form)."""
    if not isinstance(fence, dict):
        raise where.error("expected a JSON object")
    _expect_version(fence, "version", FENCE_VERSION, where)
    items: list[MissionItem] = []
    polygons = _get(fence, "polygons", where, "list", required=False) or []
    for index, polygon in enumerate(polygons):
        pw = where.child(f".polygons[{index}]")
        if not isinstance(polygon, dict):
            raise pw.error("expected a JSON object")
        inclusion = _get(polygon, "inclusion", pw, "bool")
        vertices = _get(polygon, "polygon", pw, "list")
        if len(vertices) < 3:
            raise pw.error(f"a fence polygon needs at least 3 vertices, found {len(vertices)}", field="polygon")
        command = (mavlink2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION if inclusion
                   else mavlink2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
        for j, vertex in enumerate(vertices):
            vw = pw.child(f".polygon[{j}]")
            if not isinstance(vertex, list) or len(vertex) != 2:
                raise vw.error("expected [latitude, longitude]")
            items.append(_fence_item(command, vertex[0], vertex[1], float(len(vertices)), 0.0, vw,
                                     mavlink2.MAV_FRAME_GLOBAL))
    circles = _get(fence, "circles", where, "list", required=False) or []
    for index, circle in enumerate(circles):
        cw = where.child(f".circles[{index}]")
        if not isinstance(circle, dict):
            raise cw.error("expected a JSON object")
        inclusion = _get(circle, "inclusion", cw, "bool")
        body = _get(circle, "circle", cw, "dict")
        center = _get(body, "center", cw.child(".circle"), "list")
        radius = _get(body, "radius", cw.child(".circle"), "number")
        if len(center) != 2:
            raise cw.error("expected [latitude, longitude]", field="circle.center")
        command = (mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION if inclusion
                   else mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
        items.append(_fence_item(command, center[0], center[1], float(radius), 0.0, cw.child(".circle.center"),
                                 mavlink2.MAV_FRAME_GLOBAL))
    if fence.get("breachReturn") is not None:
        point = _get(fence, "breachReturn", where, "list")
        bw = where.child(".breachReturn")
        if len(point) != 3:
            raise where.error("expected [latitude, longitude, altitude]", field="breachReturn")
        items.append(_fence_item(mavlink2.MAV_CMD_NAV_FENCE_RETURN_POINT, point[0], point[1], 0.0,
                                 _number_or_nan(point[2], bw, "[2]"), bw, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT))
    return [_renumbered(item, seq, item.param1) for seq, item in enumerate(items)]


def _parse_rally(rally: Any, where: _Where) -> list[MissionItem]:
    """rallyPoints -> rally items (MAV_CMD_NAV_RALLY_POINT, altitude relative to home)."""
    if not isinstance(rally, dict):
        raise where.error("expected a JSON object")
    _expect_version(rally, "version", RALLY_VERSION, where)
    items = []
    frame = mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT
    for index, point in enumerate(_get(rally, "points", where, "list", required=False) or []):
        pw = where.child(f".points[{index}]")
        if not isinstance(point, list) or len(point) != 3:
            raise pw.error("expected [latitude, longitude, altitude]")
        items.append(_checked(MissionItem(
            seq=index, frame=frame, command=mavlink2.MAV_CMD_NAV_RALLY_POINT,
            x=_position(point[0], frame, pw, "[0]"), y=_position(point[1], frame, pw, "[1]"),
            z=_number_or_nan(point[2], pw, "[2]"), mission_type=mavlink2.MAV_MISSION_TYPE_RALLY,
        ), pw))
    return items


def parse_plan(text: str, name: str) -> Mission:
    """Parse .plan ``text`` (``name`` is used in error messages) into a Mission; MissionFileError if bad."""
    try:
        root = json.loads(strip_line_comments(text.lstrip("\ufeff")))
    except json.JSONDecodeError as exc:
        raise MissionFileError(name, f"invalid JSON: {exc.msg} (column {exc.colno})", line=exc.lineno) from None
    top = _Where(name, "")
    if not isinstance(root, dict):
        raise top.error("a .plan must be a JSON object")
    file_type = _get(root, "fileType", top, "str")
    if file_type != "Plan":
        raise top.error(f"fileType {file_type!r} is not 'Plan'", field="fileType")
    _expect_version(root, "version", FILE_VERSION, top)
    mission_where = top.child("mission")
    mission_obj = _get(root, "mission", top, "dict")
    _expect_version(mission_obj, "version", MISSION_VERSION, mission_where)
    items = _resolve_jumps(_parse_items(_get(mission_obj, "items", mission_where, "list"),
                                        mission_where.child(".items")))
    home = None
    if mission_obj.get("plannedHomePosition") is not None:
        home = _parse_home(mission_obj["plannedHomePosition"], mission_where)
    cruise = _get(mission_obj, "cruiseSpeed", mission_where, "number", required=False)
    hover = _get(mission_obj, "hoverSpeed", mission_where, "number", required=False)
    info = PlanInfo(
        ground_station=_get(root, "groundStation", top, "str", required=False),
        firmware_type=_get(mission_obj, "firmwareType", mission_where, "int", required=False),
        vehicle_type=_get(mission_obj, "vehicleType", mission_where, "int", required=False),
        global_plan_altitude_mode=_get(mission_obj, "globalPlanAltitudeMode", mission_where, "int", required=False),
        planned_wind_m_s=_parse_planned_wind(mission_obj.get(PLANNED_WIND_KEY), mission_where),
    )
    fence = _parse_fence(root["geoFence"], top.child("geoFence")) if root.get("geoFence") is not None else []
    rally = _parse_rally(root["rallyPoints"], top.child("rallyPoints")) if root.get("rallyPoints") is not None else []
    return Mission(
        items=items, home=home, fence=fence, rally=rally,
        cruise_speed=None if cruise is None else float(cruise),
        hover_speed=None if hover is None else float(hover),
        plan_info=info, source=name, first_number=1,  # QGroundControl: Mission Start is 0, the first item 1
    )


# ---------------------------------------------------------------- writing


def _json_float(value: float) -> float | None:
    """NaN -> null (as QGroundControl writes it); a float32 as its shortest decimal (``param_for_file``)."""
    return None if math.isnan(value) else param_for_file(value)


def _json_position(value: int, frame: int) -> float | int:
    """MISSION_ITEM_INT x/y -> the .plan number (degrees, metres, or the raw integer)."""
    return value if position_decimals(frame) == 0 else decode_position(value, frame)


def _simple_item_json(item: MissionItem, do_jump_id: int) -> dict:
    param1 = item.param1
    if item.command == mavlink2.MAV_CMD_DO_JUMP:
        param1 = float(jump_target(item) + 1)  # target's doJumpId
    obj: dict[str, Any] = {
        "autoContinue": bool(item.autocontinue),
        "command": item.command,
        "doJumpId": do_jump_id,
        "frame": item.frame,
        "params": [
            _json_float(param1), _json_float(item.param2), _json_float(item.param3), _json_float(item.param4),
            _json_position(item.x, item.frame), _json_position(item.y, item.frame), _json_float(item.z),
        ],
        "type": "SimpleItem",
    }
    if item.frame in _ALTITUDE_MODE_OF_FRAME:
        obj["AMSLAltAboveTerrain"] = None
        obj["Altitude"] = _json_float(item.z)
        obj["AltitudeMode"] = _ALTITUDE_MODE_OF_FRAME[item.frame]
    return obj


def _fence_json(fence: list[MissionItem], name: str) -> dict:
    """Fence items -> geoFence (polygons from runs of vertices, circles, breachReturn).

    Only the form is built here; whether every detail survived is checked by reading the result back.
    """
    polygons: list[dict] = []
    circles: list[dict] = []
    breach_return: list | None = None
    index = 0
    while index < len(fence):
        item = fence[index]
        if item.command in _FENCE_POLYGON_COMMANDS:
            count = int(item.param1) if math.isfinite(item.param1) and item.param1 == int(item.param1) else 0
            run = fence[index:index + count]
            if count < 3 or len(run) < count or any(v.command != item.command for v in run):
                raise MissionFileError(name, f"polygon vertex count {item.param1} does not match the run of "
                                       "vertices that follows", location=f"fence[{index}]", field="param1")
            polygons.append({
                "inclusion": _FENCE_POLYGON_COMMANDS[item.command],
                "polygon": [[decode_position(v.x, v.frame), decode_position(v.y, v.frame)] for v in run],
                "version": 1,
            })
            index += count
            continue
        if item.command in _FENCE_CIRCLE_COMMANDS:
            circles.append({
                "circle": {"center": [decode_position(item.x, item.frame), decode_position(item.y, item.frame)],
                           "radius": _json_float(item.param1)},
                "inclusion": _FENCE_CIRCLE_COMMANDS[item.command],
                "version": 1,
            })
        elif item.command == mavlink2.MAV_CMD_NAV_FENCE_RETURN_POINT and breach_return is None:
            breach_return = [decode_position(item.x, item.frame), decode_position(item.y, item.frame),
                             _json_float(item.z)]
        else:
            raise MissionFileError(name, f"{item.command_name} cannot be stored in a .plan geoFence",
                                   location=f"fence[{index}]", field="command")
        index += 1
    obj: dict[str, Any] = {"circles": circles, "polygons": polygons, "version": FENCE_VERSION}
    if breach_return is not None:
        obj["breachReturn"] = breach_return
    return obj


def _rally_json(rally: list[MissionItem]) -> dict:
    """Rally items -> rallyPoints (checked by reading the result back)."""
    points = [[decode_position(item.x, item.frame), decode_position(item.y, item.frame), _json_float(item.z)]
              for item in rally]
    return {"points": points, "version": RALLY_VERSION}


def _without_current(item: MissionItem) -> MissionItem:
    return dataclasses.replace(item, current=0)


def _first_difference(label: str, wanted: list[MissionItem], got: list[MissionItem]) -> str | None:
    """Description of the first item of ``wanted`` that ``got`` does not reproduce, or None."""
    for index, (a, b) in enumerate(zip(wanted, got)):
        if not same_on_wire(a, b):
            return f"{label}[{index}] would read back as {b} instead of {a}"
    if len(wanted) != len(got):
        return f"{label} would read back with {len(got)} items instead of {len(wanted)}"
    return None


def _check_read_back(mission: Mission, text: str, name: str) -> None:
    """Refuse to write ``text`` unless it reads back as ``mission`` (up to ``current`` flags, which .plan lacks)."""
    back = parse_plan(text, name)
    problems = [
        _first_difference("items", [_without_current(i) for i in mission.items], back.items),
        _first_difference("fence", [_without_current(i) for i in mission.fence], back.fence),
        _first_difference("rally", [_without_current(i) for i in mission.rally], back.rally),
        _first_difference("home", [_without_current(mission.home)] if mission.home else [],
                          [back.home] if back.home else []),
    ]
    problem = next((p for p in problems if p is not None), None)
    if problem is not None:
        raise MissionFileError(name, f"a .plan cannot hold this mission unchanged: {problem}")


PLANNED_WIND_KEY = "wayfinderPlannedWind"


def _parse_planned_wind(value: Any, where) -> tuple[float, float] | None:
    """``{"east": E, "north": N}`` (m/s) -> (E, N); None when absent; MissionFileError when malformed."""
    if value is None:
        return None
    if not isinstance(value, dict) or not all(isinstance(value.get(k), (int, float)) and
                                              math.isfinite(value.get(k)) for k in ("east", "north")):
        raise where.child(f".{PLANNED_WIND_KEY}").error(f"expected {{\"east\": m/s, \"north\": m/s}}, got {value!r}")
    return float(value["east"]), float(value["north"])


def format_plan(mission: Mission, name: str = "<mission>") -> str:
    """.plan JSON text for ``mission``; MissionFileError if it is invalid or not expressible in a .plan."""
    try:
        mission.validate()
    except ValueError as exc:
        raise MissionFileError(name, f"invalid mission: {exc}") from None
    info = mission.plan_info or PlanInfo(
        ground_station="wayfinder",
        firmware_type=mavlink2.MAV_AUTOPILOT_GENERIC,
        vehicle_type=mavlink2.MAV_TYPE_FIXED_WING,
        global_plan_altitude_mode=None,
    )
    mission_obj: dict[str, Any] = {
        "items": [_simple_item_json(item, item.seq + 1) for item in mission.items],
        "version": MISSION_VERSION,
    }
    optional = {
        "cruiseSpeed": mission.cruise_speed, "hoverSpeed": mission.hover_speed,
        "firmwareType": info.firmware_type, "vehicleType": info.vehicle_type,
        "globalPlanAltitudeMode": info.global_plan_altitude_mode,
    }
    mission_obj.update({key: value for key, value in optional.items() if value is not None})
    if info.planned_wind_m_s is not None:
        east, north = info.planned_wind_m_s
        mission_obj[PLANNED_WIND_KEY] = {"east": float(east), "north": float(north)}
    if mission.home is not None:
        home = mission.home
        mission_obj["plannedHomePosition"] = [decode_position(home.x, home.frame), decode_position(home.y, home.frame),
                                              _json_float(home.z)]
    root: dict[str, Any] = {
        "fileType": "Plan",
        "geoFence": _fence_json(mission.fence, name),
        "mission": mission_obj,
        "rallyPoints": _rally_json(mission.rally),
        "version": FILE_VERSION,
    }
    if info.ground_station is not None:
        root["groundStation"] = info.ground_station
    text = json.dumps(root, indent=4, sort_keys=True, allow_nan=False) + "\n"
    _check_read_back(mission, text, name)
    return text
