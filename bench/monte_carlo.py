"""The paper's Monte Carlo (section 4.4) on scenario 2: 500 white-noise initial control sequences.

Each run draws a_k ~ U[-30, 30] m/s^2 at every node, segment time guess 9 s. A run "reaches the optimum"
when it converges with a cost within 0.5 % of the best-known optimum (the best of every run here and of
IPOPT from the zero guess and from the geometric warm start). Reported: the default method (the user's guess
tried beside the geometric warm start), the same solver local-only (the user's guess alone), and IPOPT from
the same guesses (``--ipopt``), with the wall time of the 500 default solves.

    python bench/monte_carlo.py [--runs 500] [--seed 0] [--ipopt]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from solver import solve
from solver.scenarios import scenario2
from solver.warm_start import geometric_warm_start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ipopt", action="store_true", help="also run IPOPT from every guess")
    args = parser.parse_args()

    problem = scenario2()
    rng = np.random.default_rng(args.seed)
    guesses = rng.uniform(-problem.accel_limit_m_s2, problem.accel_limit_m_s2, (args.runs, problem.num_steps))
    solve(problem, initial_controls=guesses[0])  # compile / warm caches outside the timing

    started = time.perf_counter()
    default = [solve(problem, initial_controls=g) for g in guesses]
    default_s = time.perf_counter() - started
    started = time.perf_counter()
    local = [solve(problem, initial_controls=g, globalize=False) for g in guesses]
    local_s = time.perf_counter() - started

    references = []
    ipopt_runs = []
    try:
        from solver.ipopt_reference import IpoptReference

        ref = IpoptReference(problem)
        warm = geometric_warm_start(problem)
        references = [ref.solve(np.zeros(problem.num_steps)), ref.solve(warm.controls, warm.segment_times)]
        if args.ipopt:
            ipopt_runs = [ref.solve(g) for g in guesses]
    except ImportError:
        print("(CasADi not installed: no IPOPT reference)")
    candidates = [s.cost for s in default + local + references + ipopt_runs if s.converged]
    best = min(candidates)

    def rate(solutions):
        hits = [s.converged and s.cost <= best * 1.005 for s in solutions]
        return 100.0 * float(np.mean(hits)), int(np.sum(hits))

    print(f"scenario 2, {args.runs} white-noise initial guesses (seed {args.seed}); best-known optimum J = {best:.4f}")
    print(f"{'method':34s} {'reach optimum':>14s} {'runs':>7s} {'median iters':>13s} {'wall time':>10s}")
    pct, hits = rate(default)
    print(f"{'cpddp (default, globalized)':34s} {pct:13.1f}% {hits:7d} {np.median([s.iterations for s in default]):13.0f} "
          f"{default_s:9.2f}s")
    pct, hits = rate(local)
    print(f"{'cpddp local only (user guess)':34s} {pct:13.1f}% {hits:7d} {np.median([s.iterations for s in local]):13.0f} "
          f"{local_s:9.2f}s")
    if ipopt_runs:
        pct, hits = rate(ipopt_runs)
        ipopt_s = sum(s.solve_time_s for s in ipopt_runs)
        print(f"{'ipopt local (same guesses)':34s} {pct:13.1f}% {hits:7d} "
              f"{np.median([s.iterations for s in ipopt_runs]):13.0f} {ipopt_s:9.2f}s")
    worst = max(s.cost for s in default)
    print(f"default method: worst cost {worst:.4f} ({100 * (worst / best - 1):.3f} % above the optimum), "
          f"max waypoint error {max(s.max_waypoint_error_m for s in default):.2e} m")
    print("paper (section 4.4): 99.4 % reach the optimum, mostly under 400 iterations, about 1 s a solve")


if __name__ == "__main__":
    main()
