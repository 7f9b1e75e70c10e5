"""How often the default method converges on harsh random geometry (solver.scenarios.random_turning_problem).

Waypoints 40-400 m apart with turns up to 170 degrees: many lie behind the vehicle or inside its turn circle.
Reports the rate at which the default (globalized) method and the local solve from the warm start alone meet
every waypoint to 1 cm, and the wall time.

    python bench/solver_robustness.py [--problems 1500] [--seed 11]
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


if __name__ == "__main__":
    main()
