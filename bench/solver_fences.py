"""Fence zones: robustness over seeded random fenced problems, and what a fence costs in planning time.

Robustness: ``--problems`` draws of solver.scenarios.random_fenced_problem (a random star-shaped, often
concave, inclusion polygon around a random route of 1-4 waypoints, and 1-2 exclusion circles or convex
polygons near its legs). Each is planned with the default method. Outcomes: a fence-respecting plan
(converged, every node within every zone's margin to 1 mm, waypoints to 1 cm); refused up front (a start,
waypoint or target inside a zone: certain infeasibility); or not converged, in which case IPOPT is run from the
warm start and from zero controls: if it finds a fence-respecting plan, the case is a failure, otherwise it
counts as correctly reported infeasible.

Cost: the same routes planned with one inclusion fence of 10, 50 and 200 vertices (no exclusions) and with no
fence; prints total planning time ratios (floor: 50 vertices within 3x of unfenced) and the time per fence
vertex per node and iteration.

    python bench/solver_fences.py [--problems 500] [--seed 21] [--timing-problems 60]
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

from solver import solve, warm_up
from solver.scenarios import random_fenced_problem
from solver.zones import PolygonZone


def fence_respecting(sol, tol_m: float = 1e-3) -> bool:
    return bool(sol.converged and sol.zone_violation_m <= tol_m and sol.max_waypoint_error_m < 0.01)


def ipopt_finds_a_plan(problem) -> bool:
    """Whether IPOPT, from the warm start or from zero controls, reaches a fence-respecting plan."""
    from solver.ipopt_reference import IpoptReference  # noqa: PLC0415
    from solver.warm_start import geometric_warm_start  # noqa: PLC0415

    ref = IpoptReference(problem)
    warm = geometric_warm_start(problem)
    for controls, times in ((warm.controls, warm.segment_times), (np.zeros(problem.num_steps), None)):
        sol = ref.solve(controls, times)
        if sol.converged and sol.zone_violation_m <= 1e-3 and sol.max_waypoint_error_m < 0.01:
            return True
    return False


def robustness(count: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    planned = refused = confirmed = failed = 0
    failures = []
    started = time.perf_counter()
    for index in range(count):
        problem = random_fenced_problem(rng)
        if problem is None:
            refused += 1
            continue
        sol = solve(problem)
        if fence_respecting(sol):
            planned += 1
        elif ipopt_finds_a_plan(problem):
            failed += 1
            failures.append((index, sol.status, sol.zone_violation_m, sol.max_waypoint_error_m))
        else:
            confirmed += 1
    elapsed = time.perf_counter() - started
    ok = planned + refused + confirmed
    print(f"{count} random fenced problems (seed {seed}), {elapsed:.1f} s")
    print(f"  fence-respecting plan:                {planned:4d}")
    print(f"  refused up front (point inside zone): {refused:4d}")
    print(f"  not converged, IPOPT finds none:      {confirmed:4d}")
    print(f"  not converged, IPOPT finds a plan:    {failed:4d}   (failures)")
    print(f"  success rate: {100.0 * ok / count:.2f} % (floor: >= 99 %)")
    for index, status, zone, wp in failures:
        print(f"    problem {index}: {status}; zone violation {zone:.3g} m, waypoint error {wp:.3g} m")


def star_fence(problem, vertices: int, rng) -> PolygonZone:
    """A star-shaped inclusion fence of ``vertices`` vertices 150-250 m beyond the route (margin 5 m)."""
    route = problem.segment_endpoints
    centre = route.mean(axis=0)
    reach = float(np.max(np.hypot(*(route - centre).T)))
    angles = np.linspace(0.0, 2.0 * math.pi, vertices, endpoint=False)
    radii = reach + rng.uniform(150.0, 250.0, vertices)
    return PolygonZone(centre + np.column_stack([radii * np.cos(angles), radii * np.sin(angles)]), inclusion=True,
                       margin_m=5.0)


def timing(count: int, seed: int, repeats: int = 3) -> None:
    rng = np.random.default_rng(seed + 1)
    bases = []
    while len(bases) < count:
        p = random_fenced_problem(rng, exclusions=0)
        if p is not None:
            bases.append(dataclasses.replace(p, zones=()))
    variants = {"none": [(p, ()) for p in bases]}
    for v in (10, 50, 200):
        fence_rng = np.random.default_rng(seed + v)
        variants[str(v)] = [(p, (star_fence(p, v, fence_rng),)) for p in bases]
    totals, node_iterations = {}, {}
    for name, cases in variants.items():
        total = 0.0
        work = 0
        for base, zones in cases:
            problem = dataclasses.replace(base, zones=zones)
            best = math.inf
            for _ in range(repeats):
                started = time.perf_counter()
                sol = solve(problem)
                best = min(best, time.perf_counter() - started)
            total += best
            work += sol.iterations * problem.num_steps
        totals[name] = total
        node_iterations[name] = work
    print(f"\nplanning time, {count} routes, one inclusion fence (best of {repeats})")
    for name in variants:
        print(f"  {name:>4} vertices: {totals[name]:.3f} s  ({totals[name] / totals['none']:.2f}x unfenced)")
    per_vertex = (totals["200"] / node_iterations["200"] - totals["10"] / node_iterations["10"]) / 190.0
    print(f"  50-vertex fence / unfenced: {totals['50'] / totals['none']:.2f}x (floor: <= 3x)")
    print(f"  cost per fence vertex: {1e9 * per_vertex:.3f} ns per node-iteration "
          f"(from 10 to 200 vertices; the Lipschitz skip leaves exact evaluations to nodes near the fence)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=500)
    parser.add_argument("--seed", type=int, default=21)
    parser.add_argument("--timing-problems", type=int, default=60)
    args = parser.parse_args()
    warm_up()
    robustness(args.problems, args.seed)
    timing(args.timing_problems, args.seed)


if __name__ == "__main__":
    main()
