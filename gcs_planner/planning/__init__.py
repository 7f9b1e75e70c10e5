"""Planning: a mission -> its route (runs of waypoints as solver problems) -> solutions -> a timed mission.

    plan = plan_mission(read_mission("survey.plan"), PlanningOptions(tolerance_m=2.0))
    write_timed_mission(plan.timed, "survey-timed.plan")   # and survey-timed.plan.schedule.csv
"""
from gcs_planner.planning.errors import PlanningError
from gcs_planner.planning.options import PlanningOptions
from gcs_planner.planning.plan import (FenceSummary, LegSummary, MissionPlan, ZoneClearance, fence_summary,
                                      leg_summaries, plan_mission, solve_run, with_unfenced)
from gcs_planner.planning.runs import MissionRoute, PlannedRun, RoutedItem, VehicleStart, route_mission
from gcs_planner.planning.timed_mission import ScheduleRow, TimedMission, build_timed_mission, write_timed_mission

__all__ = ["FenceSummary", "LegSummary", "MissionPlan", "MissionRoute", "PlannedRun", "PlanningError",
           "PlanningOptions", "RoutedItem", "ScheduleRow", "TimedMission", "VehicleStart", "ZoneClearance",
           "build_timed_mission", "fence_summary", "leg_summaries", "plan_mission", "route_mission", "solve_run",
           "with_unfenced", "write_timed_mission"]
