"""The fenced example missions, planned and flown: the issue-10 floors, measured.

For each mission with a fence (missions/*.plan with a geoFence):

* plan: planning time (warm, median of 5; the unfenced comparison solve excluded) and its ratio to the same
  mission planned without its fence, the timed mission's path
  densified to 1 m: samples outside the fence and its closest approach; every original waypoint kept exactly;
  what the fence costs (time, energy) against the same runs planned without it, and how far that plan would
  leave the fence;
* fly: on the embedded simulated vehicle, each autopilot, no wind and 5 m/s wind from the four quarters:
  breaches reported by the vehicle (FENCE_STATUS / STATUSTEXT), telemetry samples outside the fence, closest
  approach flown, worst waypoint miss; the mission as drawn beside it.

    python bench/fence_missions.py [--speedup 200] [--autopilots ardupilot,px4] [--winds 0,5]
"""
from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from gcs_planner.flight import fly_mission
from gcs_planner.missions import read_mission
from gcs_planner.planning import PlanningOptions, fence_summary, plan_mission
from mavlink_mission.fence import breached, clearance, densify
from mavlink_mission.wind import CALM, Wind

ROOT = Path(__file__).resolve().parents[1]
WIND_FROM_DEG = (0.0, 90.0, 180.0, 270.0)


def fenced_missions() -> list[Path]:
    return [p for p in sorted((ROOT / "missions").glob("*.plan")) if read_mission(p).fence]


def _median_plan_s(mission, options: PlanningOptions, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        plan_mission(mission, options, unfenced=False)
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def plan_row(path: Path, options: PlanningOptions) -> str:
    mission = read_mission(path)
    try:
        plan = plan_mission(mission, options)
    except Exception as error:  # noqa: BLE001 - a report row, not a crash
        return f"{path.name:22s} {options.autopilot:9s} not planned: {str(error)[:90]}"
    fenced_s = _median_plan_s(mission, options)
    unfenced_s = _median_plan_s(replace(mission, fence=[]), options)
    zones = plan.route.fence.zones
    samples = np.vstack([densify(p, 1.0) for p in plan.timed.run_paths])
    outside = int(np.count_nonzero(breached(zones, samples)))
    closest = min(float(np.min(clearance(zone, samples))) for zone in zones)
    kept = all((plan.timed.mission.items[plan.timed.new_seq[i]].x, plan.timed.mission.items[plan.timed.new_seq[i]].y)
               == (plan.route.stored[i].x, plan.route.stored[i].y) for run in plan.runs for i in run.waypoint_items)
    summary = fence_summary(plan)
    cost = "n/a" if summary.unfenced_time_s is None else (
        f"{summary.time_s - summary.unfenced_time_s:+6.2f} s {summary.energy - summary.unfenced_energy:+8.1f}")
    unfenced = min((z.unfenced_m for z in summary.zones if z.unfenced_m is not None), default=float("nan"))
    return (f"{path.name:22s} {options.autopilot:9s} {fenced_s * 1e3:6.1f} ms {fenced_s / unfenced_s:5.2f}x "
            f"{len(samples):6d} {outside:4d} {closest:7.2f} {'yes' if kept else 'NO':>4s}  {cost:20s} {unfenced:8.1f}")


def fly_row(path: Path, autopilot: str, wind: Wind, speedup: float) -> str:
    label = "calm" if wind.speed_m_s == 0 else f"{wind.speed_m_s:g} from {wind.from_deg:03.0f}"
    try:
        result = fly_mission(path, PlanningOptions(autopilot=autopilot), speedup=speedup, wind=wind,
                             compare_as_drawn=True)
    except Exception as error:  # noqa: BLE001 - a report row, not a crash
        return f"{path.name:22s} {autopilot:9s} {label:12s} | not flown: {str(error)[:90]}"
    cells = []
    for run in (result.optimized, result.as_drawn):
        f = run.report.fence
        vehicle = "-" if f.vehicle_breaches is None else str(f.vehicle_breaches)
        cells.append(f"{vehicle:>3s} {f.samples_outside:5d} {f.min_clearance_m:7.2f} {run.report.max_miss_m:6.2f}")
    return f"{path.name:22s} {autopilot:9s} {label:12s} | {cells[0]} | {cells[1]}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speedup", type=float, default=200.0)
    parser.add_argument("--autopilots", default="ardupilot,px4")
    parser.add_argument("--winds", default="0,5", help="wind speeds (m/s); each non-zero from the four quarters")
    args = parser.parse_args()
    autopilots = args.autopilots.split(",")
    missions = fenced_missions()
    from solver import warm_up

    warm_up()
    print(f"{'mission':22s} {'autopilot':9s} {'plan':>9s} {'ratio':>6s} {'1 m pts':>6s} {'out':>4s} {'closest':>7s} "
          f"{'wps':>4s}  {'fence cost s, m2/s3':20s} {'unfenced':>8s}")
    for path in missions:
        for autopilot in autopilots:
            print(plan_row(path, PlanningOptions(autopilot=autopilot)))
    print()
    print(f"{'mission':22s} {'autopilot':9s} {'wind m/s':12s} | {'optimized: brch  out closest  miss':34s} | "
          f"{'as drawn: brch  out closest  miss':34s}")
    for path in missions:
        for autopilot in autopilots:
            for speed in (float(s) for s in args.winds.split(",")):
                winds = [CALM] if speed == 0 else [Wind(speed, d) for d in WIND_FROM_DEG]
                for wind in winds:
                    print(fly_row(path, autopilot, wind, args.speedup), flush=True)


if __name__ == "__main__":
    main()
