"""Missions: the item type, the Mission, and the files they come in (QGroundControl ``.plan``, ``QGC WPL 110``).

    mission = read_mission("survey.plan")      # MissionFileError naming file, line and field if bad
    write_mission(mission, "survey.waypoints")  # refused unless it reads back unchanged
"""
from mavlink_mission.item import MissionItem
from gcs_planner.missions.errors import MissionFileError
from gcs_planner.missions.files import (
    first_number_in_file,
    format_mission_text,
    parse_mission_text,
    read_fence,
    read_mission,
    write_mission,
)
from gcs_planner.missions.mission import Mission, PlanInfo

__all__ = ["Mission", "MissionFileError", "MissionItem", "PlanInfo", "first_number_in_file", "format_mission_text",
           "parse_mission_text", "read_fence", "read_mission", "write_mission"]
