"""Flying a plan: one closed loop (plan, upload, fly, record, measure), the flight recording and its metrics;
campaigns of many seeded closed loops on Dask (``campaign``, ``campaign_engine``, ``campaign_summary``,
``campaign_outputs``).

    result = fly_mission("missions/paper_scenario2.plan", PlanningOptions(), speedup=50)
    print(format_report(result))
    print(result.verdict().text)

The names load on first use (PEP 562 module ``__getattr__``), so that a command that only needs the verdict's
thresholds (the CLI's parser) does not import the planner, the link and the simulated vehicle.
"""
from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "FlightError": "gcs_planner.flight.errors",
    **{name: "gcs_planner.flight.closed_loop" for name in (
        "FlightPlan", "FlightRun", "FlyResult", "PlanSummary", "as_drawn_plan", "fly_mission", "fly_plan",
        "live_start", "optimized_plan", "plan_flight")},
    **{name: "gcs_planner.flight.vehicles" for name in ("ConnectedVehicle", "EmbeddedVehicle")},
    **{name: "gcs_planner.flight.metrics" for name in ("FlightReport", "PlannedFlight", "PlannedPath",
                                                        "flight_metrics")},
    **{name: "gcs_planner.flight.recording" for name in ("FlightLog", "record_flight")},
    **{name: "gcs_planner.flight.report" for name in ("format_flight_header", "format_report")},
    **{name: "gcs_planner.flight.schedule_hold" for name in ("HoldOptions", "HoldReport", "ScheduleHold")},
    **{name: "gcs_planner.flight.verdict" for name in ("Verdict", "judge")},
    **{name: "gcs_planner.flight.campaign" for name in ("Campaign", "CampaignError", "CampaignRun", "MissionText",
                                                         "RunResult", "fly_run")},
    **{name: "gcs_planner.flight.campaign_engine" for name in ("Engine", "run_campaign")},
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
