"""Timed-mission conversion against the solve, 10 to 3000 waypoints (issue 15, section 3: conversion <= 0.5x).

Two mission families: the field survey of ``missions/make_missions.py`` (lines of 400 m, 80 m apart: a hairpin
every two waypoints) and random legs (``bench/plan_speed.generated_mission``: 150-400 m, turns up to 110 deg,
a speed change halfway). Each is planned for ArduPlane and PX4, at the autopilot's own item budget (724 and
2000: past it the tolerance is loosened, or the mission refused) and with no budget (``--max-items`` 10^6,
every item at the 2 m tolerance). Per case, in one process and warm, best of ``--repeats`` (more below 500
waypoints: ``repeats_for``):

* solve: C-PDDP on every run of the mission (``solve_run``, fallbacks included);
* conversion: everything after the solve that ``plan_mission`` does, ``fit_item_budget`` (decimation, the
  budget, item building in the autopilot's storage form, schedule, validation);

and prints conversion / solve, the items and the tolerance used.

    python bench/conversion.py [--sizes 10,100,500,1500,3000] [--repeats 5]
"""
from __future__ import annotations

import argparse
import importlib.util
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from gcs_planner.planning import PlanningError, PlanningOptions  # noqa: E402
from gcs_planner.planning.item_budget import fit_item_budget  # noqa: E402
from gcs_planner.planning.plan import solve_run  # noqa: E402
from gcs_planner.planning.runs import route_mission  # noqa: E402
from plan_speed import generated_mission  # noqa: E402
from solver import warm_up  # noqa: E402

NO_BUDGET = 10**6


def survey(waypoints: int):
    spec = importlib.util.spec_from_file_location("make_missions", ROOT / "missions" / "make_missions.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.survey_lawnmower(max(1, waypoints // 2))


def best_of(repeats: int, call) -> tuple[float, object]:
    """(fastest wall time s, last result) of ``repeats`` calls; a PlanningError is a result."""
    best, result = math.inf, None
    for _ in range(repeats):
        started = time.perf_counter()
        try:
            result = call()
        except PlanningError as exc:
            result = exc
        best = min(best, time.perf_counter() - started)
    return best, result


def repeats_for(size: int, repeats: int) -> int:
    """Timings per side of a case of ``size`` waypoints: ``repeats``, half that past 1500 waypoints, and below
    500 at least 1500 / ``size`` (150 at 10 waypoints, 15 at 100): the best of 5 of a 1.5 ms conversion and a
    3 ms solve moved the ratio by 0.07 between runs."""
    if size > 1500:
        return max(1, repeats // 2)
    return max(repeats, 1500 // size) if size < 500 else repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="10,100,500,1500,3000")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    warm_up()
    print(f"{'family':7s} {'waypoints':>9s} {'autopilot':9s} {'budget':>7s} {'solve ms':>9s} {'convert ms':>10s} "
          f"{'ratio':>6s}  result")
    worst = 0.0
    for family in ("survey", "random"):
        for size in [int(s) for s in args.sizes.split(",")]:
            mission = survey(size) if family == "survey" else generated_mission(size, seed=size)
            for autopilot in ("ardupilot", "px4"):
                for budget in (None, NO_BUDGET):
                    route = route_mission(mission, PlanningOptions(autopilot=autopilot, max_items=budget))
                    repeats = repeats_for(size, args.repeats)
                    solve_s, solutions = best_of(repeats, lambda: [solve_run(run) for run in route.runs])
                    convert_s, timed = best_of(repeats, lambda: fit_item_budget(route, solutions))
                    if isinstance(timed, PlanningError):
                        result = "refused: needs more items than the budget"
                    else:
                        loosened = f" (loosened from {timed.requested_tolerance_m:g})" if timed.tolerance_loosened \
                            else ""
                        result = f"{timed.wire_items} items at {timed.tolerance_m:.2f} m{loosened}"
                    ratio = convert_s / solve_s
                    worst = max(worst, ratio)
                    label = "own" if budget is None else "none"
                    print(f"{family:7s} {size:9d} {autopilot:9s} {label:>7s} {solve_s * 1e3:9.2f} "
                          f"{convert_s * 1e3:10.2f} {ratio:6.2f}  {result}", flush=True)
    print(f"largest conversion / solve: {worst:.2f} (floor <= 0.5)")


if __name__ == "__main__":
    main()
