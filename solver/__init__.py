"""wayfinder solver: C-PDDP waypoint trajectory optimization (numerics only: numpy, scipy, numba; SI units).

    from solver import WaypointProblem, solve
    sol = solve(WaypointProblem(start=(0, 0, 0), target=(450, 450, 0.785), waypoints=[(90, 180)]))
    # in a steady wind (east, north m/s), around a no-fly circle:
    sol = solve(WaypointProblem(start=(0, 0, 0), target=(450, 450, 0.785), waypoints=[(90, 180)],
                                wind_m_s=(5.0, -3.0), zones=[CircleZone((300, 330), 40.0, inclusion=False)]))

Importing the package is cheap: the problem type loads at once; the solvers and their numba kernels load
on first use of ``solve``, ``warm_up`` or the result types (PEP 562 module ``__getattr__``), so a program that
only builds problems never imports numba.
"""
from __future__ import annotations

import importlib
from typing import Any

from solver.problem import WaypointProblem
from solver.wind import ground_speed_along
from solver.zones import CircleZone, PolygonZone

_LAZY = {
    "solve": "solver.api", "warm_up": "solver.api", "METHODS": "solver.api", "CpddpOptions": "solver.api",
    "SolverInputError": "solver.api",
    "PaperOptions": "solver.paper_cpddp", "IpoptOptions": "solver.ipopt_reference",
    "Solution": "solver.solution", "IterationRecord": "solver.solution", "SolverHistory": "solver.solution",
}

__all__ = ["WaypointProblem", "PolygonZone", "CircleZone", "ground_speed_along", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'solver' has no attribute {name!r}")
