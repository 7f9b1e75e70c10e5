"""C-PDDP (default method) against CasADi + IPOPT on the same discrete problems, side by side in one run.

Times are medians of repeated solves in this process; IPOPT's excludes building its symbolic problem.
IPOPT starts from zero controls (the paper's guess) and from the same geometric warm start the default method
uses; the ratio is taken against the faster IPOPT start. Then: how the time grows with the number of
waypoints (1, 3, 10, 30, 100), which must be linear in the horizon.

    python bench/solver_vs_ipopt.py [--repeats 21] [--no-ipopt-scaling]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from solver import solve
from solver.ipopt_reference import IpoptReference
from solver.scenarios import random_problem, scenario2
from solver.warm_start import geometric_warm_start


def median_time(fn, repeats: int) -> tuple[float, object]:
    """(median wall seconds, last result) of ``repeats`` calls of ``fn``."""
    samples, result = [], None
    for _ in range(repeats):
        started = time.perf_counter()
        result = fn()
        samples.append(time.perf_counter() - started)
    return statistics.median(samples), result


def ipopt_median(ref: IpoptReference, controls, times, repeats: int):
    runs = [ref.solve(controls, times) for _ in range(repeats)]
    return statistics.median(r.solve_time_s for r in runs), runs[-1]


def compare(name: str, problem, repeats: int) -> float:
    solve(problem)  # warm-up: compiled kernels loaded from the cache
    ours_s, ours = median_time(lambda: solve(problem), repeats)
    ref = IpoptReference(problem)
    warm = geometric_warm_start(problem)
    zero_s, zero = ipopt_median(ref, np.zeros(problem.num_steps), None, max(3, repeats // 4))
    warm_s, warmed = ipopt_median(ref, warm.controls, warm.segment_times, max(3, repeats // 4))
    ipopt_s = min(zero_s, warm_s)
    best_ipopt = min((r for r in (zero, warmed) if r.converged), key=lambda r: r.cost, default=zero)
    print(f"{name:18s} {problem.num_steps:6d} {ours_s * 1e3:9.3f} {ours.iterations:5d} {ours.cost:11.4f} "
          f"{zero_s * 1e3:10.2f} {zero.cost:11.4f} {warm_s * 1e3:10.2f} {warmed.cost:11.4f} {ipopt_s / ours_s:7.1f}x "
          f"{100 * (ours.cost / best_ipopt.cost - 1):+9.4f}%")
    return ipopt_s / ours_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=21)
    parser.add_argument("--no-ipopt-scaling", action="store_true", help="skip IPOPT in the scaling table")
    args = parser.parse_args()

    print(f"{'problem':18s} {'steps':>6s} {'cpddp ms':>9s} {'iters':>5s} {'cpddp J':>11s} "
          f"{'ipopt0 ms':>10s} {'ipopt0 J':>11s} {'ipoptW ms':>10s} {'ipoptW J':>11s} {'ratio':>8s} {'dJ vs ipopt':>10s}")
    ratios = [compare("scenario 2", scenario2(), args.repeats)]
    rng = np.random.default_rng(2024)
    for i in range(8):
        ratios.append(compare(f"random {1 + i % 4} wp #{i}", random_problem(rng, 1 + i % 4), args.repeats))
    print(f"median speed-up over IPOPT: {statistics.median(ratios):.1f}x (scenario 2: {ratios[0]:.1f}x)")

    print("\nscaling with the number of waypoints (60 steps per segment)")
    print(f"{'waypoints':>9s} {'steps':>6s} {'cpddp ms':>9s} {'iters':>5s} {'us/iter':>8s} {'ns/iter/step':>12s} "
          f"{'ipopt ms':>9s} {'ratio':>7s}")
    rng = np.random.default_rng(7)
    for count in (1, 3, 10, 30, 100):
        problem = random_problem(rng, count)
        solve(problem)
        ours_s, ours = median_time(lambda: solve(problem), max(3, args.repeats // 3))
        per_iter = ours_s / max(ours.iterations, 1)
        ipopt_text = ""
        if not args.no_ipopt_scaling:
            ref = IpoptReference(problem)
            warm = geometric_warm_start(problem)
            ipopt_s, _ = ipopt_median(ref, warm.controls, warm.segment_times, 3)
            ipopt_text = f"{ipopt_s * 1e3:9.1f} {ipopt_s / ours_s:6.1f}x"
        print(f"{count:9d} {problem.num_steps:6d} {ours_s * 1e3:9.3f} {ours.iterations:5d} {per_iter * 1e6:8.1f} "
              f"{per_iter / problem.num_steps * 1e9:12.1f} {ipopt_text}  converged={ours.converged} "
              f"max wp err {ours.max_waypoint_error_m:.1e} m")


if __name__ == "__main__":
    main()
