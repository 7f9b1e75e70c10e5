"""Long missions: iterations, planning time and time per step-iteration from 10 to 3000 waypoints.

Three families (solver.scenarios): lawnmower surveys (180-degree turns between lines 80 m apart), hairpin
zig-zags (every turn 157-172 deg) and harsh random geometry (random_turning_problem: legs 40-400 m, turns up
to 170 deg). Each size of the hairpin and random families is drawn ``--seeds`` times (seed 0 is the one
tests/solver/test_scaling.py uses; the lawnmower has no randomness): one draw's figures are luck (3000 hairpins
solved whole took 74 iterations on draw 0 and 96-118 on three other seeds). For each draw it runs the default
method (planning time = the whole ``solve``, warm start, windows and any fallback attempts included; best of
``--repeats``) and prints the medians over the draws: the whole-mission solve's iterations, the work in
whole-mission iterations (steps x iterations over every attempt and window, / K: the figure the floor of 2x
from 100 to 3000 is judged on; its range over the draws in brackets), time and time per step-iteration; then
the exponent p of time ~ N^p fitted to the median times from 100 to 3000 waypoints. Up to ``--ipopt-max``
waypoints it also times IPOPT started from draw 0's warm start (build excluded) and prints IPOPT time / C-PDDP
time.

    python bench/solver_scaling.py [--sizes 10,100,300,1000,3000] [--seeds 5] [--ipopt-max 100] [--repeats 3]
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

from solver import solve, warm_up
from solver.scenarios import hairpin_problem, lawnmower_problem, random_turning_problem
from solver.warm_start import geometric_warm_start


def family(name: str, size: int, draw: int = 0):
    """Draw ``draw`` of the problem of ``name`` with ``size`` waypoints: draw 0 is seeded by ``size`` (the
    seed tests/solver/test_scaling.py uses), draw k by (size, k); the lawnmower is the same at every draw."""
    seed = size if draw == 0 else [size, draw]
    if name == "lawnmower":
        return lawnmower_problem(size)
    if name == "hairpin":
        return hairpin_problem(np.random.default_rng(seed), size)
    return random_turning_problem(np.random.default_rng(seed), num_waypoints=size)


def timed_solve(problem, repeats: int):
    best = math.inf
    sol = None
    for _ in range(repeats):
        started = time.perf_counter()
        sol = solve(problem)
        best = min(best, time.perf_counter() - started)
    return sol, best


def ipopt_time(problem) -> tuple[float, bool, float]:
    """(IPOPT solve time s, converged, cost) from the geometric warm start; the NLP build is not timed."""
    from solver.ipopt_reference import IpoptReference  # noqa: PLC0415

    ref = IpoptReference(problem)
    warm = geometric_warm_start(problem)
    sol = ref.solve(warm.controls, warm.segment_times)
    return sol.solve_time_s, sol.converged, sol.cost


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="10,100,300,1000,3000")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--ipopt-max", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    warm_up()
    print(f"medians over {args.seeds} draws of each size (the lawnmower: one)")
    print("family    | waypoints | converged | iterations | work [range]  | time s  | us per step-iteration | "
          "IPOPT time / C-PDDP (draw 0)")
    for name in ("lawnmower", "hairpin", "random"):
        medians = {}
        for size in sizes:
            draws = []
            for draw in range(1 if name == "lawnmower" else args.seeds):
                p = family(name, size, draw)
                sol, seconds = timed_solve(p, args.repeats if size <= 1000 else 1)
                ok = sol.converged and sol.max_waypoint_error_m < 0.01
                draws.append((seconds, sol.step_iterations / p.num_steps, sol.iterations,
                              1e6 * seconds / max(sol.step_iterations, 1), ok))
                if draw == 0:
                    first = p, seconds, sol
            seconds, work, iterations, per = (float(np.median([d[i] for d in draws])) for i in range(4))
            low, high = min(d[1] for d in draws), max(d[1] for d in draws)
            converged = sum(d[4] for d in draws)
            ratio = ""
            if size <= args.ipopt_max:
                p, own, own_sol = first
                t_ipopt, ok, cost = ipopt_time(p)
                ratio = f"{t_ipopt / own:8.1f}x" + ("" if ok else " (IPOPT not converged)")
                if ok:
                    ratio += f" (cost diff {(own_sol.cost - cost) / cost:+.1e})"
            medians[size] = (seconds, work)
            print(f"{name:9s} | {size:9d} | {converged:3d} of {len(draws):<2d} | {iterations:10.0f} | "
                  f"{work:4.0f} [{low:.0f}-{high:.0f}] | {seconds:7.3f} | {per:21.3f} | {ratio}", flush=True)
        fit = [(n, medians[n][0]) for n in sizes if n >= 100]
        if len(fit) >= 2:
            slope = np.polyfit(np.log([n for n, _ in fit]), np.log([t for _, t in fit]), 1)[0]
            ratio = medians[3000][1] / medians[100][1] if 3000 in medians and 100 in medians else np.nan
            print(f"{name:9s} | time exponent of the medians (100..{fit[-1][0]}) {slope:.2f} (floor <= 1.1); "
                  f"median work at 3000 / at 100: {ratio:.2f} (floor <= 2)")


if __name__ == "__main__":
    main()
