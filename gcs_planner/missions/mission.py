"""A mission as the ground station holds it: the ordered items (seq 0..N-1), home, fence and rally.

Sequence numbers and DO_JUMP targets refer to this mission's own numbering: ``items`` are seq 0..N-1, the home
position is *not* an item. A vehicle that stores home at seq 0 (ArduPilot) needs every seq and DO_JUMP
target shifted by one on the wire; that is the link's job, and files with a home row are shifted when read.
The items themselves are :class:`mavlink_mission.item.MissionItem`, the type the simulated vehicle stores too.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.item import InvalidItemError, MissionItem, item_problem, jump_target, validate_item


@dataclass(frozen=True)
class PlanInfo:
    """What a QGroundControl .plan says about itself beyond the items; kept so that a .plan is written back alike.

    ``None`` means the key was absent from the file (and is not written back).
    """

    ground_station: str | None = None
    firmware_type: int | None = None
    vehicle_type: int | None = None
    global_plan_altitude_mode: int | None = None
    planned_wind_m_s: tuple[float, float] | None = None  # wayfinder's: the wind a timed mission was planned for


@dataclass
class Mission:
    """A mission: the ordered items (seq 0..N-1, no home row), the home position, fence and rally items.

    ``cruise_speed``/``hover_speed`` (m/s) are the planning defaults a .plan carries (None if absent);
    ``plan_info`` the .plan's own metadata; ``source`` the file the mission was read from (not compared).
    ``first_number`` is the number the user sees on ``items[0]`` (not compared): 1 where a home row or
    QGroundControl's Mission Start is number 0 (a .plan, a WPL file with a home row, a download from a vehicle
    that keeps home at seq 0), else 0. Every message and table names items by :meth:`number`.
    """

    items: list[MissionItem] = field(default_factory=list)
    home: MissionItem | None = None
    fence: list[MissionItem] = field(default_factory=list)
    rally: list[MissionItem] = field(default_factory=list)
    cruise_speed: float | None = None
    hover_speed: float | None = None
    plan_info: PlanInfo | None = None
    source: str | None = field(default=None, compare=False)
    first_number: int = field(default=0, compare=False)

    def number(self, index: int) -> int:
        """The number the user's file (and QGroundControl, Mission Planner, MAVProxy) gives ``items[index]``."""
        return index + self.first_number

    def validate(self) -> None:
        """Check the whole mission; raise ValueError (InvalidItemError for a bad field) naming list, index and field.

        Checks: every item valid; each list numbered 0..N-1 with the right mission_type; DO_JUMP targets exist.
        The fields besides seq and position are checked once for items that share them (a timed mission's
        inserted waypoints): the same checks, in the same order.
        """
        lists = (
            ("items", self.items, mavlink2.MAV_MISSION_TYPE_MISSION),
            ("fence", self.fence, mavlink2.MAV_MISSION_TYPE_FENCE),
            ("rally", self.rally, mavlink2.MAV_MISSION_TYPE_RALLY),
        )
        shapes_checked: set[tuple] = set()
        for list_name, items, mission_type in lists:
            for index, item in enumerate(items):
                shape = item.fields_but_position()
                problem = item_problem(item, shape_checked=shape in shapes_checked)
                if problem is not None:
                    raise InvalidItemError(problem.field, f"{list_name}[{index}]: {problem.reason}")
                shapes_checked.add(shape)
                if item.seq != index:
                    raise InvalidItemError("seq", f"{list_name}[{index}]: seq {item.seq}, expected {index}")
                if item.mission_type != mission_type:
                    raise InvalidItemError("mission_type", f"{list_name}[{index}]: {item.mission_type}, "
                                                           f"expected {mission_type}")
        for index, item in enumerate(self.items):
            if item.command == mavlink2.MAV_CMD_DO_JUMP:
                try:
                    target = jump_target(item)
                except ValueError as exc:
                    raise InvalidItemError("param1", f"items[{index}]: {exc}") from None
                if target >= len(self.items):
                    raise InvalidItemError("param1", f"items[{index}]: DO_JUMP target {target} beyond the last item")
        if self.home is not None:
            try:
                validate_item(self.home, altitude_required=False)
            except InvalidItemError as exc:
                raise InvalidItemError(exc.field, f"home: {exc.reason}") from None
            if self.home.seq != 0 or self.home.mission_type != mavlink2.MAV_MISSION_TYPE_MISSION:
                raise InvalidItemError("seq", "home: must have seq 0 and mission_type MAV_MISSION_TYPE_MISSION")
