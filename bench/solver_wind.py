"""Steady wind: the default method against IPOPT over 8 directions x 3 speeds, and its cost per iteration.

For each of 8 wind directions (every 45 deg) and 5, 10, 15 m/s it solves seeded random problems
(solver.scenarios.random_problem with that wind; bounds from the ground speed along each chord) with the
default method and with IPOPT (best of zero controls and the warm start), and prints the relative cost
difference and the largest segment-time difference. Then it times the default method's local solve from the
warm start on the same geometry in still air and in each wind (same process, best of repeats) and prints
time per iteration in wind / in still air.

    python bench/solver_wind.py [--seeds 2] [--repeats 5]
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

from solver import solve, warm_up
from solver.api import CpddpOptions, _cpddp_attempt
from solver.ipopt_reference import IpoptReference
from solver.scenarios import random_problem
from solver.warm_start import geometric_warm_start

SPEEDS = (5.0, 10.0, 15.0)
DIRECTIONS = range(8)


def wind(direction: int, speed: float) -> tuple[float, float]:
    """The wind vector (m/s) blowing toward ``direction`` * 45 deg."""
    angle = direction * math.pi / 4
    return speed * math.cos(angle), speed * math.sin(angle)


def ipopt_runs(problem):
    """(best converged IPOPT run of zero controls and the warm start, the run from the warm start or None)."""
    ref = IpoptReference(problem)
    warm = geometric_warm_start(problem)
    from_warm = ref.solve(warm.controls, warm.segment_times)
    runs = [r for r in (ref.solve(np.zeros(problem.num_steps)), from_warm) if r.converged]
    best = min(runs, key=lambda r: r.cost) if runs else None
    return best, from_warm if from_warm.converged else None


def per_iteration_s(problem, repeats: int) -> tuple[float, int]:
    """(best wall time per iteration in s, iterations) of the local solve from the warm start."""
    warm = geometric_warm_start(problem)
    opts = CpddpOptions()
    best = math.inf
    iterations = 0
    for _ in range(repeats):
        started = time.perf_counter()
        sol = _cpddp_attempt(problem, warm.controls, warm.segment_times, opts, None)
        elapsed = time.perf_counter() - started
        iterations = sol.iterations
        best = min(best, elapsed / max(sol.iterations, 1))
    return best, iterations


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2, help="problems per (direction, speed)")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    warm_up()
    print("wind toward | speed m/s | seed | waypoints | converged | iters | rel cost diff vs best IPOPT | "
          "max |dtheta| s | vs IPOPT from the same warm start")
    worst_cost = worst_theta = worst_same = 0.0
    failures = other_basin = 0
    for speed in SPEEDS:
        for d in DIRECTIONS:
            for seed in range(args.seeds):
                p = random_problem(np.random.default_rng(3000 + 17 * d + seed), 1 + (d + seed) % 4,
                                   wind_m_s=wind(d, speed))
                sol = solve(p)
                ref, same = ipopt_runs(p)
                ok = sol.converged and sol.max_waypoint_error_m < 0.01
                failures += not ok
                if ref is None:
                    print(f"{45 * d:8d} deg | {speed:9.0f} | {seed:4d} | {len(p.waypoints):9d} | {ok!s:9} | "
                          f"{sol.iterations:5d} | IPOPT did not converge")
                    continue
                rel = (sol.cost - ref.cost) / ref.cost
                dtheta = float(np.max(np.abs(sol.segment_times - ref.segment_times)))
                rel_same = (sol.cost - same.cost) / same.cost if same is not None else math.nan
                if abs(rel) > 1e-4:
                    other_basin += 1  # a different local optimum (IPOPT from zero controls found a better one)
                else:
                    worst_cost = max(worst_cost, abs(rel))
                    worst_theta = max(worst_theta, dtheta)
                worst_same = max(worst_same, abs(rel_same))
                print(f"{45 * d:8d} deg | {speed:9.0f} | {seed:4d} | {len(p.waypoints):9d} | {ok!s:9} | "
                      f"{sol.iterations:5d} | {rel:+26.2e} | {dtheta:14.2e} | {rel_same:+.2e}")
    total = len(SPEEDS) * len(DIRECTIONS) * args.seeds
    print(f"same optimum as the best IPOPT run: {total - other_basin - failures} of {total}: worst |rel cost diff| "
          f"{worst_cost:.2e}, worst segment-time diff {worst_theta:.2e} s")
    print(f"a different local optimum: {other_basin}; not converged: {failures}; worst |rel cost diff| against "
          f"IPOPT from the same warm start (all): {worst_same:.2e}")

    # Time per iteration, same geometry (a longer mission so the kernel dominates), still air vs wind.
    still_t = wind_t = 0.0
    print("\ntime per iteration (local solve from the warm start, best of repeats), 20 waypoints x 60 steps")
    for speed in SPEEDS:
        for d in DIRECTIONS:
            rng_seed = 4000 + d
            still = random_problem(np.random.default_rng(rng_seed), 20)
            windy = random_problem(np.random.default_rng(rng_seed), 20, wind_m_s=wind(d, speed))
            t0, i0 = per_iteration_s(still, args.repeats)
            t1, i1 = per_iteration_s(windy, args.repeats)
            still_t += t0
            wind_t += t1
            print(f"  toward {45 * d:3d} deg at {speed:4.0f} m/s: still {1e3 * t0:.3f} ms/it ({i0} it), "
                  f"wind {1e3 * t1:.3f} ms/it ({i1} it), ratio {t1 / t0:.3f}")
    print(f"time per iteration in wind / still air (all problems): {wind_t / still_t:.3f} (floor: <= 1.5)")


if __name__ == "__main__":
    main()
