"""Flying a plan: one closed loop (plan, upload, fly, record, measure), the flight recording and its metrics.

    result = fly_mission("missions/paper_scenario2.plan", PlanningOptions(), speedup=50)
    print(format_report(result))
"""
from gcs_planner.flight.errors import FlightError
from gcs_planner.flight.closed_loop import (
    FlightPlan,
    FlightRun,
    FlyResult,
    PlanSummary,
    as_drawn_plan,
    fly_mission,
    fly_plan,
    optimized_plan,
    plan_flight,
)
from gcs_planner.flight.metrics import FlightReport, PlannedFlight, PlannedPath, flight_metrics
from gcs_planner.flight.recording import FlightLog, record_flight
from gcs_planner.flight.report import format_flight_header, format_report

__all__ = ["FlightError", "FlightLog", "FlightPlan", "FlightReport", "FlightRun", "FlyResult", "PlanSummary",
           "PlannedFlight", "PlannedPath", "as_drawn_plan", "flight_metrics", "fly_mission", "fly_plan",
           "format_flight_header", "format_report", "optimized_plan", "plan_flight", "record_flight"]
