"""Schedule error in the wind, planned for the wind against planned for still air, on the embedded vehicle.

    python bench/closed_loop_wind.py [--mission missions/paper_scenario2.plan] [--plot wind.png] [--seeds 50]

1. Steady wind 0, 5, 10, 15 m/s from 8 directions: each flight planned for that wind and, beside, for still air.
   Prints per wind speed the largest leg error (flown - planned duration of a leg), the largest arrival error
   and the largest miss over the 8 directions, and writes a PNG of the arrival error against the wind speed.
2. 10 m/s from 90 deg with seeded gusts of 2 m/s RMS the planner does not know, planned for the steady wind:
   the distribution of the arrival error and the miss over ``--seeds`` seeds (the baseline for campaigns).
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs_planner.flight.closed_loop import fly_plan, plan_flight  # noqa: E402
from gcs_planner.flight.vehicles import EmbeddedVehicle  # noqa: E402
from gcs_planner.planning import PlanningOptions  # noqa: E402
from mavlink_mission.wind import CALM, Wind  # noqa: E402

SPEEDS = (0.0, 5.0, 10.0, 15.0)
DIRECTIONS = tuple(range(0, 360, 45))
SPEEDUP = 200.0


def flight(mission: Path, wind: Wind, planned_for: Wind, seed: int = 0, gusts: float = 0.0):
    """The optimized flight's report: ``mission`` planned for ``planned_for``, flown in ``wind`` (+ gusts)."""
    vehicle = EmbeddedVehicle(speedup=SPEEDUP, wind=wind, seed=seed, gust_rms_m_s=gusts)
    plan = plan_flight(mission, PlanningOptions(wind_m_s=planned_for.east_north_m_s), vehicle)
    return fly_plan(plan).optimized.report


def leg_error(report) -> float:
    ws = report.waypoints
    legs = [abs(ws[0].arrival_error_s)] + [
        abs((b.flown_arrival_s - a.flown_arrival_s) - (b.planned_arrival_s - a.planned_arrival_s))
        for a, b in zip(ws, ws[1:])]
    return max(legs)


def steady(mission: Path) -> dict:
    """{(speed, 'aware'|'still'): [(direction, leg error, arrival error, miss), ...]}."""
    rows: dict = {}
    for speed in SPEEDS:
        for direction in DIRECTIONS if speed > 0 else (0,):
            wind = Wind(speed, direction)
            for kind, planned in (("aware", wind), ("still", CALM)):
                report = flight(mission, wind, planned)
                rows.setdefault((speed, kind), []).append(
                    (direction, leg_error(report), report.max_arrival_error_s, report.max_miss_m))
    return rows


def print_steady(rows: dict) -> None:
    print(f"{'wind m/s':>8} | {'planned for the wind':^36} | {'planned for still air':^36}")
    print(f"{'':>8} | {'leg s':>10} {'arrival s':>12} {'miss m':>10} | {'leg s':>10} {'arrival s':>12} {'miss m':>10}")
    for speed in SPEEDS:
        cells = []
        for kind in ("aware", "still"):
            got = rows[(speed, kind)]
            cells.append(f"{max(r[1] for r in got):>10.2f} {max(r[2] for r in got):>12.2f} {max(r[3] for r in got):>10.2f}")
        print(f"{speed:>8g} | {cells[0]} | {cells[1]}")
    print("(the largest over 8 wind directions; leg: |flown - planned| duration of one leg)")


def plot(rows: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for kind, colour, label in (("aware", "tab:blue", "planned for the wind"), ("still", "tab:red", "planned for still air")):
        xs = [speed for speed in SPEEDS for _ in rows[(speed, kind)]]
        ys = [r[2] for speed in SPEEDS for r in rows[(speed, kind)]]
        ax.scatter(xs, ys, s=14, color=colour, alpha=0.6, label=label)
        ax.plot(SPEEDS, [max(r[2] for r in rows[(s, kind)]) for s in SPEEDS], color=colour)
    ax.set_xlabel("steady wind (m/s), 8 directions each")
    ax.set_ylabel("largest arrival error (s)")
    ax.set_title("paper scenario 2 on the embedded vehicle (30 m/s airspeed)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def gusty(mission: Path, seeds: int) -> None:
    wind = Wind(10.0, 90.0)
    arrivals, misses = [], []
    for seed in range(seeds):
        report = flight(mission, wind, wind, seed=seed, gusts=2.0)
        arrivals.append(report.max_arrival_error_s)
        misses.append(report.max_miss_m)

    def pct(values, q):
        ordered = sorted(values)
        return ordered[min(len(ordered) - 1, int(math.ceil(q / 100.0 * len(ordered))) - 1)]

    print(f"\n10 m/s from 90 deg + 2 m/s RMS gusts, {seeds} seeds, planned for the steady wind:")
    print(f"{'':>18} {'p50':>7} {'p90':>7} {'max':>7} {'mean':>7}")
    for name, values in (("arrival error s", arrivals), ("miss m", misses)):
        print(f"{name:>18} {pct(values, 50):>7.2f} {pct(values, 90):>7.2f} {max(values):>7.2f} "
              f"{statistics.fmean(values):>7.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", type=Path, default=ROOT / "missions" / "paper_scenario2.plan")
    parser.add_argument("--plot", type=Path, default=Path("closed_loop_wind.png"))
    parser.add_argument("--seeds", type=int, default=50)
    args = parser.parse_args()
    started = time.perf_counter()
    rows = steady(args.mission)
    print_steady(rows)
    plot(rows, args.plot)
    gusty(args.mission, args.seeds)
    print(f"\n{time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
