"""Long missions: iterations, planning time and time per step-iteration from 10 to 3000 waypoints.

Three families (solver.scenarios): lawnmower surveys (180-degree turns between lines 80 m apart), hairpin
zig-zags (every turn 157-172 deg) and harsh random geometry (random_turning_problem: legs 40-400 m, turns up
to 170 deg). For each size it runs the default method (planning time = the whole ``solve``, warm start, windows
and any fallback attempts included; best of ``--repeats``), prints the whole-mission solve's iterations, the
work in whole-mission iterations (steps x iterations over every attempt and window, / K: the figure the
floor of 2x from 100 to 3000 is judged on), time, time per step-iteration and the exponent p of
time ~ N^p fitted from 100 to 3000 waypoints. Up to
``--ipopt-max`` waypoints it also times IPOPT started from the same warm start (build excluded) and prints
IPOPT time / C-PDDP time.

    python bench/solver_scaling.py [--sizes 10,100,300,1000,3000] [--ipopt-max 100] [--repeats 3]
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

from solver import solve, warm_up
from solver.scenarios import hairpin_problem, lawnmower_problem, random_turning_problem
from solver.warm_start import geometric_warm_start


def family(name: str, size: int):
    """The seeded problem of ``name`` with ``size`` waypoints (the seeds tests/solver/test_scaling.py uses)."""
    if name == "lawnmower":
        return lawnmower_problem(size)
    if name == "hairpin":
        return hairpin_problem(np.random.default_rng(size), size)
    return random_turning_problem(np.random.default_rng(size), num_waypoints=size)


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
    parser.add_argument("--ipopt-max", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    warm_up()
    print("family    | waypoints | converged | iterations | work | time s  | us per step-iteration | "
          "IPOPT time / C-PDDP")
    for name in ("lawnmower", "hairpin", "random"):
        rows = []
        for size in sizes:
            p = family(name, size)
            sol, seconds = timed_solve(p, args.repeats if size <= 1000 else 1)
            work = sol.step_iterations / p.num_steps
            per = 1e6 * seconds / max(sol.step_iterations, 1)
            ratio = ""
            if size <= args.ipopt_max:
                t_ipopt, ok, cost = ipopt_time(p)
                ratio = f"{t_ipopt / seconds:8.1f}x" + ("" if ok else " (IPOPT not converged)")
                if ok:
                    ratio += f" (cost diff {(sol.cost - cost) / cost:+.1e})"
            ok = sol.converged and sol.max_waypoint_error_m < 0.01
            rows.append((size, seconds, work))
            print(f"{name:9s} | {size:9d} | {ok!s:9} | {sol.iterations:10d} | {work:4.0f} | "
                  f"{seconds:7.3f} | {per:21.3f} | {ratio}", flush=True)
        fit = [(n, t) for n, t, _ in rows if n >= 100]
        if len(fit) >= 2:
            slope = np.polyfit(np.log([n for n, _ in fit]), np.log([t for _, t in fit]), 1)[0]
            its = {n: i for n, _, i in rows}
            ratio = its.get(3000, np.nan) / its.get(100, np.nan) if 100 in its else np.nan
            print(f"{name:9s} | time exponent (100..{fit[-1][0]}) {slope:.2f} (floor <= 1.1); work at "
                  f"{fit[-1][0]} / at 100: {ratio:.2f} (floor <= 2)")


if __name__ == "__main__":
    main()
