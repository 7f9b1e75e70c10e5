"""How often the default method converges on harsh random geometry (solver.scenarios.random_turning_problem).

Waypoints 40-400 m apart with turns up to 170 degrees: many lie behind the vehicle or inside its turn circle.
Reports the rate at which the default (globalized) method and the local solve from the warm start alone meet
every waypoint to 1 cm, and the wall time. Then ``--long-missions`` seeded random missions of 150-700
waypoints (seed 5), solved by default (in windows where the warm start leaves a hard stretch) and whole
(``window_segments=0``): converged, cost, work in whole-mission iterations and time, windowed against whole.

    python bench/solver_robustness.py [--problems 1500] [--seed 11] [--long-missions 30]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from solver import solve, warm_up
from solver.api import CpddpOptions, _cpddp_attempt
from solver.scenarios import random_turning_problem
from solver.warm_start import geometric_warm_start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=1500)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--long-missions", type=int, default=30)
    args = parser.parse_args()
    warm_up()
    rng = np.random.default_rng(args.seed)
    problems = [random_turning_problem(rng) for _ in range(args.problems)]
    started = time.perf_counter()
    default = [solve(p) for p in problems]
    default_s = time.perf_counter() - started
    opts = CpddpOptions()
    local = []
    for p in problems:
        warm = geometric_warm_start(p)
        local.append(_cpddp_attempt(p, warm.controls, warm.segment_times, opts, None))

    def ok(s) -> bool:
        return s.converged and s.max_waypoint_error_m < 0.01

    print(f"{args.problems} harsh random problems (seed {args.seed}), 1-7 waypoints")
    print(f"default (globalized):  {100 * np.mean([ok(s) for s in default]):6.2f} % converge, {default_s:.2f} s in all")
    print(f"warm start alone:      {100 * np.mean([ok(s) for s in local]):6.2f} % converge")
    for i, s in enumerate(default):
        if not ok(s):
            print(f"  problem {i}: {len(problems[i].waypoints)} waypoints, {s.status}, "
                  f"waypoint error {s.max_waypoint_error_m:.2f} m")
    if args.long_missions:
        long_missions(args.long_missions, ok)


def long_missions(count: int, ok) -> None:
    """Windowed (default) against whole-mission solves on ``count`` seeded long random missions."""
    rng = np.random.default_rng(5)
    rows = []
    for _ in range(count):
        p = random_turning_problem(rng, num_waypoints=int(rng.integers(150, 700)))
        timed = []
        for options in ({}, {"window_segments": 0}):
            started = time.perf_counter()
            timed.append((solve(p, **options), time.perf_counter() - started))
        (windowed, t_windowed), (whole, t_whole) = timed
        both = ok(windowed) and ok(whole)
        rows.append((ok(windowed), ok(whole), windowed.cost / whole.cost - 1.0 if both else np.nan,
                     windowed.step_iterations / whole.step_iterations, t_windowed / t_whole))
    r = np.array(rows, dtype=float)
    print(f"{count} long random missions (150-700 waypoints, seed 5): default {100 * r[:, 0].mean():.1f} % "
          f"converge, whole-mission solve {100 * r[:, 1].mean():.1f} %")
    print(f"  where both converge: cost default / whole - 1 median {np.nanmedian(r[:, 2]):+.1e}, worst "
          f"{np.nanmax(r[:, 2]):+.1e}, best {np.nanmin(r[:, 2]):+.1e}")
    print(f"  work default / whole: median {np.median(r[:, 3]):.2f} (range {r[:, 3].min():.2f}-{r[:, 3].max():.2f}); "
          f"time: median {np.median(r[:, 4]):.2f} (range {r[:, 4].min():.2f}-{r[:, 4].max():.2f})")


if __name__ == "__main__":
    main()
