"""The item budget on the 100-waypoint survey (issue 15): items per waypoint against what is flown.

The survey of ``missions/make_missions.py`` with 50 lines of 400 m, 80 m apart (100 waypoints, hairpin
turns, about 17 minutes of flight at 25 m/s), planned for ArduPlane at several item budgets (its default 724,
then smaller), each flown on the embedded ArduPlane (still air). Prints per budget: the items used, items per
original waypoint, the tolerance the budget needed, and the flown cross-track (RMS, max), the largest miss and
the largest arrival error. (The conversion's cost against the solve is ``bench/conversion.py``'s.)

    python bench/item_budget.py [--budgets 724,500,350,250,180] [--speedup 500]
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs_planner.flight import fly_mission  # noqa: E402
from gcs_planner.missions import write_mission  # noqa: E402
from gcs_planner.planning import PlanningOptions  # noqa: E402


def survey(lines: int):
    spec = importlib.util.spec_from_file_location("make_missions", ROOT / "missions" / "make_missions.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.survey_lawnmower(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budgets", default="724,500,350,250,180")
    parser.add_argument("--speedup", type=float, default=500.0)
    parser.add_argument("--lines", type=int, default=50)
    args = parser.parse_args()
    mission = survey(args.lines)
    waypoints = 2 * args.lines
    budgets = [int(b) for b in args.budgets.split(",")]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"survey_{waypoints}.plan"
        write_mission(mission, path)
        print(f"{waypoints}-waypoint survey on ArduPlane, still air, speedup {args.speedup:g}")
        print(f"{'budget':>6} {'items':>6} {'per wp':>6} {'tol m':>6} {'xtrack RMS':>10} {'xtrack max':>10} "
              f"{'max miss':>8} {'max late s':>10} {'complete':>8}")
        for budget in budgets:
            result = fly_mission(path, PlanningOptions(autopilot="ardupilot", max_items=budget),
                                 speedup=args.speedup)
            report = result.optimized.report
            items = len(result.optimized.items) + 1  # and the home row
            print(f"{budget:>6} {items:>6} {items / waypoints:>6.2f} {report_tolerance(result):>6.2f} "
                  f"{report.cross_track_rms_m:>10.2f} {report.cross_track_max_m:>10.2f} {report.max_miss_m:>8.2f} "
                  f"{report.max_arrival_error_s:>10.2f} {'yes' if report.mission_complete else 'NO':>8}",
                  flush=True)


def report_tolerance(result) -> float:
    return result.planning.tolerance_m


if __name__ == "__main__":
    main()
