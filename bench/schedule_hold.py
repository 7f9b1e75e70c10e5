"""Holding the schedule in flight (``fly --hold-schedule``): the timed mission flown alone, then with the hold.

Cases, each flown on the embedded vehicle for ArduPlane and for PX4:

* ``survey``: the 100-waypoint survey of ``missions/make_missions.py`` (50 hairpins, 17 minutes), still air,
  at the autopilot's own item budget;
* ``forecast``: paper scenario 2 planned for still air and flown in 8 m/s from the west: a forecast that was wrong.

Prints per flight the largest miss of a waypoint, the largest arrival error against the schedule, the last
waypoint's, the cross-track RMS, and for the hold its commands (and the largest change asked for).

    python bench/schedule_hold.py [--speedup 500] [--cases survey,forecast]
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs_planner.flight import HoldOptions, fly_mission  # noqa: E402
from gcs_planner.missions import write_mission  # noqa: E402
from gcs_planner.planning import PlanningOptions  # noqa: E402
from mavlink_mission.wind import Wind  # noqa: E402


def survey_file(folder: Path) -> Path:
    spec = importlib.util.spec_from_file_location("make_missions", ROOT / "missions" / "make_missions.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    path = folder / "survey_100.plan"
    write_mission(module.survey_lawnmower(50), path)
    return path


def row(case: str, autopilot: str, label: str, result) -> str:
    report = result.optimized.report
    hold = result.optimized.hold
    last = report.waypoints[-1].arrival_error_s if report.waypoints else float("nan")
    held = "-" if hold is None else f"{hold.commands} commands, largest {hold.largest_change_m_s:+.1f} m/s" + (
        f", {hold.refused} refused" if hold.refused else "")
    return (f"{case:9s} {autopilot:9s} {label:6s} {report.max_miss_m:8.2f} {report.max_arrival_error_s:9.2f} "
            f"{last:+9.2f} {report.cross_track_rms_m:9.2f}  {held}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speedup", type=float, default=500.0)
    parser.add_argument("--cases", default="survey,forecast")
    args = parser.parse_args()
    cases = args.cases.split(",")
    print(f"{'case':9s} {'autopilot':9s} {'hold':6s} {'max miss':>8s} {'max late':>9s} {'last late':>9s} "
          f"{'xtrack RMS':>9s}  commands")
    with tempfile.TemporaryDirectory() as folder:
        flights = []
        if "survey" in cases:
            flights.append(("survey", survey_file(Path(folder)), Wind(0.0, 0.0)))
        if "forecast" in cases:
            flights.append(("forecast", ROOT / "missions" / "paper_scenario2.plan", Wind(8.0, 270.0)))
        for case, path, wind in flights:
            for autopilot in ("ardupilot", "px4"):
                options = PlanningOptions(autopilot=autopilot)  # still air: the forecast case's wrong plan
                for label, hold in (("alone", None), ("held", HoldOptions())):
                    result = fly_mission(path, options, speedup=args.speedup, wind=wind, hold=hold)
                    print(row(case, autopilot, label, result), flush=True)


if __name__ == "__main__":
    main()
