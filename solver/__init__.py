"""wayfinder solver: C-PDDP waypoint trajectory optimization (numerics only: numpy, scipy, numba; SI units).

    from solver import WaypointProblem, solve
    sol = solve(WaypointProblem(start=(0, 0, 0), target=(450, 450, 0.785), waypoints=[(90, 180)]))
"""
from solver.problem import WaypointProblem
from solver.solution import IterationRecord, Solution
from solver.api import METHODS, solve, warm_up

__all__ = ["WaypointProblem", "Solution", "IterationRecord", "solve", "warm_up", "METHODS"]
