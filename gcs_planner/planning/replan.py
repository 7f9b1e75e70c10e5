"""Planning a timed mission again gives the same timed mission: the items a previous plan inserted are taken out.

A timed mission written by ``write_timed_mission`` has its schedule beside it (``<file>.schedule.csv``), which
names every inserted item (an empty ``original_seq``). When that schedule describes the file exactly (one
first-visit row per item, the same positions), the inserted waypoints and speed items are dropped and the
mission the plan was made from is planned again; otherwise the file is planned as it is. (Speed items never
stack in any case: ``timed_mission`` reuses a mission's own request to the planned airspeed.)
"""
from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_planner.missions import Mission, read_fence, read_mission
from gcs_planner.planning.timed_mission import schedule_path


def inserted_items(mission: Mission, schedule_csv: Path, file_first_number: int) -> list[int] | None:
    """Indices (Mission.items) of the items the schedule ``schedule_csv`` names inserted, None when it does not
    describe ``mission`` exactly (another count of items, another position, unreadable)."""
    try:
        with open(schedule_csv, newline="", encoding="utf-8") as handle:
            rows = [row for row in csv.DictReader(line for line in handle if not line.startswith("#"))
                    if row.get("visit", "1") in ("1", "0")]
    except (OSError, csv.Error, UnicodeDecodeError):
        return None
    try:
        by_seq = {int(row["seq"]) - file_first_number: row for row in rows}
    except (KeyError, ValueError):
        return None
    if sorted(by_seq) != list(range(len(mission.items))):
        return None
    inserted = []
    for index, item in enumerate(mission.items):
        row = by_seq[index]
        if row["lat_deg"] and row["lon_deg"]:
            try:
                if (round(float(row["lat_deg"]) * 1e7), round(float(row["lon_deg"]) * 1e7)) != (item.x, item.y):
                    return None
            except ValueError:
                return None
        if not row["original_seq"]:
            if item.command not in (mavlink2.MAV_CMD_NAV_WAYPOINT, mavlink2.MAV_CMD_DO_CHANGE_SPEED):
                return None
            inserted.append(index)
    return inserted


def without_items(mission: Mission, drop: list[int]) -> Mission | None:
    """``mission`` without the items at ``drop``, renumbered, DO_JUMP targets moved along; None when a DO_JUMP
    targets a dropped item."""
    gone = set(drop)
    new_index, kept = {}, []
    for index, item in enumerate(mission.items):
        if index not in gone:
            new_index[index] = len(kept)
            kept.append(item)
    items = []
    for seq, item in enumerate(kept):
        if item.command == mavlink2.MAV_CMD_DO_JUMP:
            target = int(item.param1)
            if target not in new_index:
                return None
            item = replace(item, param1=float(new_index[target]))
        items.append(replace(item, seq=seq))
    return replace(mission, items=items)


def mission_to_plan(path: str | Path) -> tuple[Mission, str | None]:
    """The mission file ``path`` to plan, and a note when it is a timed mission whose inserted items were taken
    out (see the module docstring). Raises MissionFileError as ``read_mission`` does."""
    mission = read_mission(path)
    csv_path = schedule_path(path)
    if not csv_path.is_file():
        return mission, None
    drop = inserted_items(mission, csv_path, mission.first_number)
    if not drop:
        return mission, None
    original = without_items(mission, drop)
    if original is None:
        return mission, None
    original.source = mission.source
    note = (f"{Path(path).name} is a timed mission (its schedule {csv_path.name} names {len(drop)} inserted "
            f"item{'s' if len(drop) != 1 else ''}): planned again from the {len(original.items)} items it was made from")
    return original, note


def with_fence_of(mission: Mission, fence_path: str | Path | None) -> Mission:
    """``mission`` with the geoFence of the .plan ``fence_path`` (``--fence``) in place of its own; itself when
    None. Raises MissionFileError as ``read_fence`` does."""
    if fence_path is not None:
        mission.fence = read_fence(fence_path)
    return mission


def read_for_planning(path: str | Path, fence_path: str | Path | None = None) -> tuple[Mission, str | None]:
    """The mission file ``path`` as it is planned, and the note of ``mission_to_plan`` (a timed mission planned
    again from its own items), with the fence of ``fence_path`` if given: what ``plan``, ``upload`` and ``fly``
    read."""
    mission, note = mission_to_plan(path)
    return with_fence_of(mission, fence_path), note

