"""Closed-loop fidelity over every example and real mission: how closely the simulated vehicle flies each plan.

For each mission in missions/ and ../shared/missions-real/: plan, fly on the embedded simulated vehicle (no wind)
and report the worst miss distance, the worst arrival-time error against the schedule, the cross-track RMS and
the flown lateral-acceleration energy, optimized and (with --compare-as-drawn) as drawn.

    python bench/closed_loop_missions.py [--speedup 200] [--compare-as-drawn]
"""
from __future__ import annotations

import argparse
from pathlib import Path

from gcs_planner.flight import fly_mission

ROOT = Path(__file__).resolve().parents[1]


def mission_files() -> list[Path]:
    real = ROOT.parent / "shared" / "missions-real"
    found = sorted((ROOT / "missions").glob("*.plan"))
    if real.is_dir():
        found += sorted(p for p in real.iterdir() if p.suffix in (".plan", ".txt", ".waypoints"))
    return found


def row(label: str, report) -> str:
    worst_miss = max((w.miss_m for w in report.waypoints), default=float("nan"))
    worst_time = max((abs(w.arrival_error_s) for w in report.waypoints), default=float("nan"))
    return (f"{label:10s} {len(report.waypoints):4d} {worst_miss:9.2f} {worst_time:9.2f} "
            f"{report.cross_track_rms_m:8.2f} {report.flown_energy:9.0f} {report.flown_total_time_s:8.1f} "
            f"{'yes' if report.mission_complete else 'no':>5s}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speedup", type=float, default=200.0)
    parser.add_argument("--compare-as-drawn", action="store_true")
    args = parser.parse_args()
    print(f"{'mission':48s} {'':10s} {'wps':>4s} {'miss m':>9s} {'|dt| s':>9s} {'xtrk m':>8s} {'energy':>9s} "
          f"{'time s':>8s} {'done':>5s}")
    for path in mission_files():
        name = path.name[-48:]
        try:
            result = fly_mission(path, speedup=args.speedup, compare_as_drawn=args.compare_as_drawn)
        except Exception as error:  # noqa: BLE001 - a report row, not a crash, for what cannot be flown
            print(f"{name:48s} {'':10s} not flown: {str(error).splitlines()[0][:80]}")
            continue
        print(f"{name:48s} {row('optimized', result.optimized.report)}")
        if result.as_drawn is not None:
            print(f"{'':48s} {row('as drawn', result.as_drawn.report)}")


if __name__ == "__main__":
    main()
