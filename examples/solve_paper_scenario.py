"""Solve the paper's scenario 2 with C-PDDP and compare it with the IPOPT reference.

    python examples/solve_paper_scenario.py
"""
import numpy as np

from solver import solve, warm_up
from solver.scenarios import scenario2


def main() -> None:
    problem = scenario2()
    warm_up()  # load the compiled kernels (compiles them on the first run after installing)
    solution = solve(problem)  # the default method: C-PDDP with exact waypoints
    print(f"C-PDDP   {solution.status}")
    print(f"         segment times {np.round(solution.segment_times, 3)} s, total {solution.total_time_s:.2f} s")
    print(f"         J = {solution.cost:.3f}, max waypoint error {solution.max_waypoint_error_m * 1000:.2f} mm, "
          f"{solution.iterations} iterations, {solution.solve_time_s * 1000:.1f} ms")
    for record in solution.history[::3]:
        print(f"         iteration {record.iteration:2d}: J {record.cost:10.3f}, "
              f"waypoint violation {record.constraint_violation_m:8.4f} m, step {record.step_size:.2f}")
    try:
        reference = solve(problem, method="ipopt")
    except ImportError:
        print("IPOPT    not installed (pip install '.[reference]')")
        return
    print(f"IPOPT    {reference.status}: segment times {np.round(reference.segment_times, 3)} s, "
          f"J = {reference.cost:.3f}")


if __name__ == "__main__":
    main()
