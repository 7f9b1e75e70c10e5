"""Reproduction report: the paper's Tables 2-4 beside this project's figures and the IPOPT optimum.

Zheng et al., "Constrained Parameterized Differential Dynamic Programming for Waypoint-Trajectory
Optimization", Aerospace 2024, 11, 420. Every figure below is computed here, in this run, on exactly the
paper's discretization (270 Euler nodes, W_N = 15 I, R = 1, V = 30 m/s, a_max = 30 m/s^2, [5, 20] s);
nothing is tuned to the paper's numbers.

    python bench/paper_tables.py
"""
from __future__ import annotations


import numpy as np

from solver import WaypointProblem, solve
from solver.scenarios import SCENARIO1_WAYPOINTS, SCENARIO2_WAYPOINTS, scenario1_cases, scenario1_literal, scenario2

PAPER_TABLE4 = {
    "C-PDDP": dict(error_m=1.06, total_s=23.67, energy=2099.0, times=(7.35, 9.50, 6.71)),
    "C-DDP": dict(error_m=7.34, total_s=27.00, energy=4901.9, times=(9.0, 9.0, 9.0)),
}


def reference(problem: WaypointProblem):
    """The IPOPT optimum (best of its zero start and the geometric warm start), or None without CasADi."""
    try:
        from solver.ipopt_reference import IpoptReference
        from solver.warm_start import geometric_warm_start
    except ImportError:
        return None
    ref = IpoptReference(problem)
    warm = geometric_warm_start(problem)
    runs = [ref.solve(np.zeros(problem.num_steps)), ref.solve(warm.controls, warm.segment_times)]
    runs = [r for r in runs if r.converged]
    return min(runs, key=lambda r: r.cost) if runs else None


def energies(sol) -> str:
    """The candidate 'energy' definitions, for comparison with the paper's unexplained values."""
    dt = np.diff(sol.times)
    return (f"J={sol.cost:9.2f}  1/2*int(a^2)={0.5 * np.sum(sol.controls**2 * dt):9.2f}  "
            f"int(a^2)={np.sum(sol.controls**2 * dt):9.2f}  sum(a^2)={np.sum(sol.controls**2):10.1f}")


def row(name: str, sol) -> str:
    times = " / ".join(f"{t:6.3f}" for t in sol.segment_times)
    return (f"  {name:28s} {times:>26s} {sol.total_time_s:8.2f} {sol.max_waypoint_error_m:11.4f} {sol.cost:10.2f} "
            f"{'yes' if sol.converged else 'no':>5s} {sol.iterations:6d}")


def header() -> str:
    return (f"  {'':28s} {'segment times (s)':>26s} {'total s':>8s} {'wp err m':>11s} {'J':>10s} {'conv':>5s} "
            f"{'iters':>6s}")


def main() -> None:
    print(__doc__.split("\n\n")[0])
    print()
    print("Table 3 (scenario 2): start (0, 0, 0), target (450 m, 450 m, 45 deg), waypoints "
          f"{SCENARIO2_WAYPOINTS}, guess 9 s per segment")
    p = scenario2()
    ref = reference(p)
    default = solve(p)
    paper = solve(p, method="cpddp-paper")
    cddp = solve(p, method="cddp")
    literal = solve(p, method="cpddp-paper", stabilized=False, max_iterations=400)

    print("\nTable 4 (C-PDDP vs C-DDP), as published:")
    print(f"  {'':28s} {'segment times (s)':>26s} {'total s':>8s} {'wp err m':>11s} {'energy':>10s}")
    for name, fig in PAPER_TABLE4.items():
        times = " / ".join(f"{t:6.3f}" for t in fig["times"])
        print(f"  {'paper ' + name:28s} {times:>26s} {fig['total_s']:8.2f} {fig['error_m']:11.4f} {fig['energy']:10.1f}")
    print("\nThis project, same problem:")
    print(header())
    if ref is not None:
        print(row("IPOPT optimum (reference)", ref))
    print(row("cpddp (default, exact wp)", default))
    print(row("cpddp-paper (Alg. 1, stab.)", paper))
    print(row("cddp (times held at 9 s)", cddp))
    print(row("cpddp-paper as published", literal))
    print(f"    (as published: {literal.status}; penalty reached {literal.history[-1].penalty:.2e} "
          f"after {literal.iterations} iterations)")

    print("\nEnergy definitions (the paper's 2099.0 and 4901.9 match none of them):")
    print(f"  cpddp  {energies(default)}")
    print(f"  cddp   {energies(cddp)}")

    print("\nFacts about Table 4:")
    chords = np.hypot(*np.diff(p.segment_endpoints, axis=0).T)
    minimum = chords / p.speed_m_s
    paper_times = PAPER_TABLE4["C-PDDP"]["times"]
    for j, (chord, tmin, tp) in enumerate(zip(chords, minimum, paper_times)):
        print(f"  segment {j + 1}: chord {chord:6.1f} m, straight-line minimum time {tmin:6.3f} s, paper {tp:5.2f} s, "
              f"optimum {default.segment_times[j]:6.3f} s")
    held = solve(WaypointProblem(
        start=p.start, target=p.target, waypoints=list(p.waypoints), segment_time_guess_s=list(paper_times),
        segment_time_bounds_s=[(t, t) for t in paper_times], nodes_per_segment=p.nodes_per_segment,
    ))
    print(f"  holding the paper's times {paper_times} (waypoints met exactly) costs J = {held.cost:.2f}, "
          f"{100 * (held.cost / default.cost - 1):.1f} % above the optimum J = {default.cost:.2f}")
    print(f"  the paper's segment times sum to {sum(paper_times):.2f} s, not the printed "
          f"{PAPER_TABLE4['C-PDDP']['total_s']:.2f} s; the optimum's total is {default.total_time_s:.2f} s")
    print(f"  with the times held at 9 s, segment 2 flies {9.0 * p.speed_m_s:.0f} m against a {chords[1]:.1f} m "
          f"chord: both waypoints cannot be met; C-DDP here ends {cddp.max_waypoint_error_m:.2f} m off "
          f"(errors {', '.join(f'{e:.2f}' for e in cddp.waypoint_errors_m)} m), the paper reports 7.34 m")

    print("\nTable 2 (scenario 1): waypoints", SCENARIO1_WAYPOINTS, "guess 13.5 s, bounds [5, 20] s")
    print("  Read as five cases with one waypoint each (the paper's text and Figure 2):")
    print(header())
    for wp, case in zip(SCENARIO1_WAYPOINTS, scenario1_cases()):
        print(row(f"case wp {wp}", solve(case)))
    literal1 = scenario1_literal()
    sol1 = solve(literal1)
    print("  Read literally (all five in one trajectory, six segments of 45 nodes):")
    print(header())
    print(row("literal, cpddp", sol1))
    path_m = float(np.sum(sol1.segment_times) * literal1.speed_m_s)
    print(f"    the 5 s minimum per segment forces {5 * literal1.speed_m_s:.0f} m of flight between waypoints "
          f"{', '.join(f'{d:.0f}' for d in np.hypot(*np.diff(literal1.segment_endpoints, axis=0).T)[1:-1])} m "
          f"apart: loops ({path_m:.0f} m flown in all)")
    print("\nMonte Carlo (section 4.4): run `python bench/monte_carlo.py --ipopt`.")


if __name__ == "__main__":
    main()
