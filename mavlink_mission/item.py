"""A mission item as MAVLink carries it: exactly the fields of MISSION_ITEM_INT, and its edge conversions.

The one item type of the project: the ground station's files, planner and link and the simulated vehicle's
store all hold these. Positions are kept as the integers MAVLink sends so that a round trip through a file
or a vehicle is lossless: global frames carry latitude/longitude in degE7, local frames metres * 1e4, and
``MAV_FRAME_MISSION`` items carry PARAM5/PARAM6 unscaled (integers), as MISSION_ITEM_INT defines its x/y
("PARAM5 / local: x position in meters * 1e4, global: latitude in degrees * 10^7", common.xml). The legacy
float MISSION_ITEM carries degrees, metres or the raw PARAM5/6; :func:`item_from_message` converts it once,
on arrival, with the same three scalings. Altitude ``z`` is in metres in the item's frame.

Command, frame and mission-type names and validity come from pymavlink's generated MAVLink 2 ``ardupilotmega``
dialect (which includes ``common``), never from a hand-typed table.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, fields

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.frames import GLOBAL_FRAMES, MISSION_FRAME

GLOBAL_FRAME = mavlink2.MAV_FRAME_GLOBAL

MAV_CMD = mavlink2.enums["MAV_CMD"]
MAV_FRAME = mavlink2.enums["MAV_FRAME"]
MAV_MISSION_TYPE = mavlink2.enums["MAV_MISSION_TYPE"]

INT32_MIN = -(2**31)
INT32_MAX = 2**31 - 1
UINT16_MAX = 2**16 - 1


class InvalidItemError(ValueError):
    """A mission item field holds a value MAVLink cannot carry or does not define; ``field`` names it."""

    def __init__(self, field_name: str, reason: str) -> None:
        super().__init__(f"field '{field_name}': {reason}")
        self.field = field_name
        self.reason = reason


def _enum_name(enum: dict, value: int) -> str | None:
    """Name of ``value`` in a pymavlink enum, or None if the dialect does not define it."""
    entry = enum.get(value)
    if entry is None or entry.name.endswith("_ENUM_END"):
        return None
    return entry.name


def command_name(command: int) -> str:
    """MAV_CMD name of a command id (e.g. 16 -> 'MAV_CMD_NAV_WAYPOINT'); ValueError if MAVLink does not define it."""
    name = _enum_name(MAV_CMD, command)
    if name is None:
        raise ValueError(f"unknown MAV_CMD {command}")
    return name


def frame_name(frame: int) -> str:
    """MAV_FRAME name of a frame id (e.g. 3 -> 'MAV_FRAME_GLOBAL_RELATIVE_ALT'); ValueError if not a usable frame."""
    name = _enum_name(MAV_FRAME, frame)
    if name is None or "_RESERVED_" in name:
        raise ValueError(f"unknown MAV_FRAME {frame}")
    return name


_KNOWN_COMMANDS = frozenset(value for value in MAV_CMD if _enum_name(MAV_CMD, value) is not None)
_KNOWN_FRAMES = frozenset(value for value in MAV_FRAME if "_RESERVED_" not in (_enum_name(MAV_FRAME, value) or
                                                                              "_RESERVED_"))
_KNOWN_MISSION_TYPES = frozenset(value for value in MAV_MISSION_TYPE if _enum_name(MAV_MISSION_TYPE, value)
                                 is not None and value != mavlink2.MAV_MISSION_TYPE_ALL)


def is_known_command(command: int) -> bool:
    """True if the MAVLink dialect defines this MAV_CMD id."""
    return command in _KNOWN_COMMANDS


def is_known_frame(frame: int) -> bool:
    """True if the MAVLink dialect defines this MAV_FRAME id as a usable (not reserved) frame."""
    return frame in _KNOWN_FRAMES


def position_decimals(frame: int) -> int:
    """Decimal digits by which MISSION_ITEM_INT scales x/y in ``frame``: 7 (global, degE7), 4 (local, m*1e4) or 0."""
    if frame in GLOBAL_FRAMES:
        return 7
    if frame == MISSION_FRAME:
        return 0
    return 4


def encode_position(value: float, frame: int) -> int:
    """File value of x/y (degrees, metres or a raw PARAM5/6) -> the MISSION_ITEM_INT integer for ``frame``.

    Raises ValueError when the value is not finite, does not fit int32, or (MAV_FRAME_MISSION) is not an integer.
    """
    if not math.isfinite(value):
        raise ValueError(f"{value!r} cannot be carried by MISSION_ITEM_INT (integer x/y)")
    decimals = position_decimals(frame)
    scaled = value * 10**decimals
    encoded = int(round(scaled))
    if decimals == 0 and encoded != scaled:
        raise ValueError(f"{value!r} is not an integer; MAV_FRAME_MISSION items carry PARAM5/6 unscaled")
    if not INT32_MIN <= encoded <= INT32_MAX:
        raise ValueError(f"{value!r} does not fit MISSION_ITEM_INT's int32 after scaling by 1e{decimals}")
    return encoded


def decode_position(value: int, frame: int) -> float:
    """MISSION_ITEM_INT x/y integer -> degrees (global), metres (local) or the raw PARAM5/6 (mission frame)."""
    return value / 10 ** position_decimals(frame)


def format_position(value: int, frame: int) -> str:
    """Exact decimal text of a MISSION_ITEM_INT x/y integer in file units (e.g. 473978101 -> '47.3978101')."""
    decimals = position_decimals(frame)
    if decimals == 0:
        return str(value)
    whole, fraction = divmod(abs(value), 10**decimals)
    sign = "-" if value < 0 else ""
    return f"{sign}{whole}.{fraction:0{decimals}d}"


_FLOAT32 = struct.Struct("<f")


def float32(value: float) -> float:
    """``value`` as the float32 MAVLink carries it (NaN stays NaN; beyond float32's range, an infinity).

    C's round-to-nearest ``(float)`` cast, through struct (``PyFloat_Pack4``): about ten times cheaper than a
    numpy scalar in an errstate, and the autopilots' storage tables call it a dozen times an item."""
    try:
        return _FLOAT32.unpack(_FLOAT32.pack(value))[0]
    except OverflowError:  # PyFloat_Pack4 refuses what rounds to an infinity; the C cast gives the infinity
        return math.copysign(math.inf, value)


def param_for_file(value: float) -> float:
    """A float MAVLink parameter (param1-4, z: float32 on the wire) as a file should show it: the shortest
    decimal that is the same float32 (42.23 for float32's 42.22999954223633, what ArduPilot reads back as
    ``alt * 0.01f``); a value that is not a float32 (or NaN) as it is. Reading it back and sending it gives the
    same float32, so the vehicle stores the same thing."""
    value = float(value)
    if not math.isfinite(value) or float32(value) != value:
        return value
    return float(str(np.float32(value)))  # numpy prints a float32 as the shortest decimal that reads back as it


FLOAT_PARAMS = ("param1", "param2", "param3", "param4", "z")
"""The MISSION_ITEM_INT fields that travel as float32."""


def on_wire(item: "MissionItem") -> "MissionItem":
    """``item`` with its float fields as the float32 they travel as (what any vehicle receives)."""
    return item.with_fields(**{f: float32(getattr(item, f)) for f in FLOAT_PARAMS})


def same_on_wire(a: "MissionItem", b: "MissionItem") -> bool:
    """``a`` and ``b`` send the same MISSION_ITEM_INT: equal fields, the float ones compared as the float32 they
    travel as (NaN equal to NaN, as MissionItem compares)."""
    return on_wire(a) == on_wire(b)


def _nan_safe(value: object) -> object:
    """Map NaN to a sentinel so that items holding NaN ("unset") parameters compare equal and hash alike."""
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return value


@dataclass(frozen=True)
class MissionItem:
    """One mission item, field for field as MISSION_ITEM_INT (common.xml).

    ``x``/``y`` are latitude/longitude in degE7 for global frames (local frames: metres * 1e4, as MAVLink
    defines), ``z`` altitude in metres. ``mission_type`` is a MAV_MISSION_TYPE value.

    Equality treats NaN parameters (MAVLink's "unset/default") as equal to each other.
    """

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = 0

    def _key(self) -> tuple:
        # the fields by name (dataclasses.astuple deep-copies each one: the planner compares thousands of items)
        return (self.seq, self.frame, self.command, self.current, self.autocontinue, _nan_safe(self.param1),
                _nan_safe(self.param2), _nan_safe(self.param3), _nan_safe(self.param4), self.x, self.y,
                _nan_safe(self.z), self.mission_type)

    def fields_but_position(self) -> tuple:
        """Every field but seq and the position (x, y, z), as a hashable tuple: what an item's stored form
        depends on when the autopilot stores its position apart. Equal tuples are equal fields; a NaN equals
        only the same NaN object (a memo keyed on it then just misses)."""
        return (self.frame, self.command, self.current, self.autocontinue, self.param1, self.param2, self.param3,
                self.param4, self.mission_type)

    def with_fields(self, **changes) -> "MissionItem":
        """``dataclasses.replace(self, **changes)`` without its per-call field introspection (a tenth of the
        cost): the autopilots' storage tables and the timed mission copy tens of thousands of items."""
        if not _FIELD_NAMES.issuperset(changes):
            raise TypeError(f"MissionItem has no field {', '.join(sorted(changes.keys() - _FIELD_NAMES))}")
        copy = object.__new__(type(self))
        object.__setattr__(copy, "__dict__", self.__dict__ | changes)  # one merged dict: 1.05 us against 1.36
        return copy

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MissionItem):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    @property
    def command_name(self) -> str:
        """MAV_CMD name of this item's command."""
        return command_name(self.command)

    @property
    def frame_name(self) -> str:
        """MAV_FRAME name of this item's frame."""
        return frame_name(self.frame)

    @property
    def is_global(self) -> bool:
        """True if x/y are latitude/longitude (degE7)."""
        return self.frame in GLOBAL_FRAMES

    @property
    def lat_deg(self) -> float:
        """Latitude in degrees (global frames only)."""
        self._require_global()
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        """Longitude in degrees (global frames only)."""
        self._require_global()
        return self.y / 1e7

    def _require_global(self) -> None:
        if not self.is_global:
            raise ValueError(f"item {self.seq} is in {self.frame_name}, not a global frame")


@dataclass(frozen=True)
class ItemProblem:
    """Why an item cannot be stored: the field, the MAV_MISSION_RESULT a vehicle answers, and the reason."""

    field: str
    result: int
    reason: str


_FIELD_NAMES = frozenset(f.name for f in fields(MissionItem))


_PARAM_RESULTS = (mavlink2.MAV_MISSION_INVALID_PARAM1, mavlink2.MAV_MISSION_INVALID_PARAM2,
                  mavlink2.MAV_MISSION_INVALID_PARAM3, mavlink2.MAV_MISSION_INVALID_PARAM4)


def position_problem(item: MissionItem, *, location: bool | None = None,
                     altitude_required: bool = True) -> ItemProblem | None:
    """The first bad position field of ``item``, None if none: a latitude outside [-90, 90] deg
    (MAV_MISSION_INVALID_PARAM5_X), a longitude outside [-180, 180] deg (INVALID_PARAM6_Y), an altitude that is
    not a number (INVALID_PARAM7), as AP_Mission's ``mavlink_int_to_mission_cmd`` refuses them for a location
    (``check_lat``, ``check_lng``, the altitude's conversion).

    ``location``: x/y/z are a location (an autopilot that knows which of its commands keep one says so); by
    default the latitude and longitude of every item in a global frame are checked, and the altitude of a
    navigation command (id up to MAV_CMD_NAV_LAST) there. ``altitude_required`` False lets a NaN altitude
    through (a home position whose altitude is unknown: a vehicle replaces it with its own).
    """
    if location is None:
        if item.frame not in GLOBAL_FRAMES:
            return None
        altitude_required = altitude_required and item.command <= mavlink2.MAV_CMD_NAV_LAST
    elif not location:
        return None
    if abs(item.x) > 90 * 10**7:
        return ItemProblem("x", mavlink2.MAV_MISSION_INVALID_PARAM5_X,
                           f"latitude {format_position(item.x, GLOBAL_FRAME)} is outside [-90, 90] degrees")
    if abs(item.y) > 180 * 10**7:
        return ItemProblem("y", mavlink2.MAV_MISSION_INVALID_PARAM6_Y,
                           f"longitude {format_position(item.y, GLOBAL_FRAME)} is outside [-180, 180] degrees")
    if altitude_required and math.isnan(item.z):
        return ItemProblem("z", mavlink2.MAV_MISSION_INVALID_PARAM7, f"altitude {item.z!r} is not a number")
    return None


def item_problem(item: MissionItem, *, altitude_required: bool = True,
                 shape_checked: bool = False) -> ItemProblem | None:
    """The first field of ``item`` that no vehicle stores, None if none: the one table of item validity that the
    ground station's files and uploader and the simulated vehicle's receipt all check.

    In order: seq (uint16), current/autocontinue (0 or 1), mission_type (a defined plan), params 1-4 (not
    infinite: NaN is MAVLink's "unset"; AP_Mission's ``sanity_check_params`` runs before the command), command
    and frame (defined by the MAVLink dialect), x/y (int32), then ``position_problem``. ``shape_checked``: the
    fields between seq and x/y (``MissionItem.fields_but_position``) are known good (an item of the same
    fields passed), so only seq and the position are checked.
    """
    if not 0 <= item.seq <= UINT16_MAX:
        return ItemProblem("seq", mavlink2.MAV_MISSION_INVALID_SEQUENCE, f"{item.seq} is outside 0..{UINT16_MAX}")
    if not shape_checked:
        problem = _shape_problem(item)
        if problem is not None:
            return problem
    if math.isinf(item.z):
        return ItemProblem("z", mavlink2.MAV_MISSION_INVALID_PARAM7, f"{item.z} is not finite")
    if not INT32_MIN <= item.x <= INT32_MAX:
        return ItemProblem("x", mavlink2.MAV_MISSION_INVALID_PARAM5_X, f"{item.x} does not fit int32")
    if not INT32_MIN <= item.y <= INT32_MAX:
        return ItemProblem("y", mavlink2.MAV_MISSION_INVALID_PARAM6_Y, f"{item.y} does not fit int32")
    return position_problem(item, altitude_required=altitude_required)


def _shape_problem(item: MissionItem) -> ItemProblem | None:
    """``item_problem``'s checks of the fields an item's stored form depends on apart from seq and position."""
    for name in ("current", "autocontinue"):
        if getattr(item, name) not in (0, 1):
            return ItemProblem(name, mavlink2.MAV_MISSION_ERROR, f"{getattr(item, name)} is not 0 or 1")
    if item.mission_type not in _KNOWN_MISSION_TYPES:
        return ItemProblem("mission_type", mavlink2.MAV_MISSION_INVALID,
                           f"unknown MAV_MISSION_TYPE {item.mission_type}")
    for k, name in enumerate(("param1", "param2", "param3", "param4")):
        if math.isinf(getattr(item, name)):
            return ItemProblem(name, _PARAM_RESULTS[k], f"{getattr(item, name)} is not finite")
    if not is_known_command(item.command):
        return ItemProblem("command", mavlink2.MAV_MISSION_UNSUPPORTED, f"unknown MAV_CMD {item.command}")
    if not is_known_frame(item.frame):
        return ItemProblem("frame", mavlink2.MAV_MISSION_UNSUPPORTED_FRAME, f"unknown MAV_FRAME {item.frame}")
    return None


def validate_item(item: MissionItem, *, altitude_required: bool = True) -> None:
    """Check every field of ``item`` against :func:`item_problem`; raise InvalidItemError naming the first bad field.

    ``altitude_required`` False: a home position, whose altitude may be unknown (NaN)."""
    problem = item_problem(item, altitude_required=altitude_required)
    if problem is not None:
        raise InvalidItemError(problem.field, problem.reason)


def jump_target(item: MissionItem) -> int:
    """The seq a MAV_CMD_DO_JUMP item jumps to (its param1); ValueError if that is not a whole number >= 0."""
    target = item.param1
    if not math.isfinite(target) or target != int(target) or target < 0:
        raise ValueError(f"DO_JUMP target {target!r} is not a sequence number")
    return int(target)


def renumbered(item: MissionItem, offset: int) -> MissionItem:
    """``item`` with its seq moved by ``offset``, and a DO_JUMP's target (param1) moved along with it.

    How a mission numbered without a home row goes on the wire of an autopilot that keeps home at seq 0
    (offset +1), and back (-1)."""
    param1 = item.param1 + offset if item.command == mavlink2.MAV_CMD_DO_JUMP else item.param1
    return item.with_fields(seq=item.seq + offset, param1=param1)


def legacy_position_to_int(value: float, frame: int) -> int:
    """A legacy float MISSION_ITEM x/y (degrees, metres or a raw PARAM5/6) as the MISSION_ITEM_INT integer.

    Rounded to the nearest integer after the frame's scaling (1e7, 1e4 or 1, see :func:`position_decimals`).
    """
    return int(round(float(value) * 10 ** position_decimals(frame)))


def item_from_message(msg) -> MissionItem:
    """The item a received MISSION_ITEM_INT (or legacy float MISSION_ITEM) carries; ``current`` as sent."""
    x, y = msg.x, msg.y
    if msg.get_type() == "MISSION_ITEM":
        x, y = legacy_position_to_int(x, msg.frame), legacy_position_to_int(y, msg.frame)
    return MissionItem(seq=int(msg.seq), frame=int(msg.frame), command=int(msg.command), current=int(msg.current),
                       autocontinue=int(msg.autocontinue), param1=float(msg.param1), param2=float(msg.param2),
                       param3=float(msg.param3), param4=float(msg.param4), x=int(x), y=int(y), z=float(msg.z),
                       mission_type=int(getattr(msg, "mission_type", 0) or 0))


def item_to_message(item: MissionItem, target_system: int, target_component: int
                    ) -> mavlink2.MAVLink_mission_item_int_message:
    """The MISSION_ITEM_INT that sends ``item`` to (target_system, target_component)."""
    return mavlink2.MAVLink_mission_item_int_message(
        target_system, target_component, item.seq, item.frame, item.command, item.current, item.autocontinue,
        item.param1, item.param2, item.param3, item.param4, int(item.x), int(item.y), item.z, item.mission_type)
