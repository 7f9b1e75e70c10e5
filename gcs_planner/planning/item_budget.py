"""The item budget: a timed mission that fits the vehicle's flight plan.

A vehicle stores a bounded number of mission items (``mavlink_mission.autopilots``: ArduPlane 724 on a
16 KiB-storage board, ``AP_Mission::num_commands_max``; PX4 2000, its dataman's mission slots) and refuses a
longer upload with MAV_MISSION_NO_SPACE after the old mission was already being replaced. The budget is
``PlanningOptions.max_items`` (``--max-items``), else the capacity of the autopilot the plan is for.

The decimation (``decimation.douglas_peucker``) already spends items only where the path curves: a straight
stretch costs none, a turn as many as its curvature needs at the tolerance. When the items at the requested
tolerance do not fit, the tolerance is loosened to the smallest that fits, to the centimetre: each inserted
waypoint is kept up to a tolerance of its own (``timed_mission.inserted_waypoint_thresholds``), so the count at
any tolerance is known without building the mission again, and the loosest tolerance the budget allows is read
off them. A fence may split chords on top of that; then the tolerance is found by bisection on built missions
(to TOLERANCE_RESOLUTION). The timed mission says what happened (``TimedMission.requested_tolerance_m``). When
even the fewest items (the mission's own, its speed items and what a fence needs) exceed the budget, the plan
is refused.
"""
from __future__ import annotations

import gc
import math
from contextlib import contextmanager
from dataclasses import replace
from typing import TYPE_CHECKING, Iterator, Sequence

import numpy as np

from gcs_planner.planning.errors import PlanningError
from gcs_planner.planning.runs import MissionRoute
from gcs_planner.planning.timed_mission import (Decimation, TimedMission, build_timed_mission, decimate,
                                               timed_item_count)

if TYPE_CHECKING:
    from solver import Solution

TOLERANCE_RESOLUTION = 0.05
"""The loosened tolerance is found to within this fraction of itself."""
LOOSEST_TOLERANCE_M = 1.0e6
"""A tolerance no path needs: the decimation then keeps only what it must (the fewest items)."""


def item_budget(route: MissionRoute) -> int:
    """Items the timed mission may use (the vehicle stores): ``--max-items``, else the autopilot's capacity."""
    options = route.options
    return options.max_items if options.max_items is not None else options.autopilot_model.mission_capacity


def fit_item_budget(route: MissionRoute, solutions: Sequence["Solution"]) -> TimedMission:
    """The timed mission of ``route`` within its item budget, at the requested tolerance if it fits there, else at
    the smallest tolerance that fits. PlanningError when the fewest items it can have do not fit.

    The legs are decimated once (``timed_mission.decimate``). Without a fence the inserted waypoints'
    thresholds then say how many items each tolerance gives: a mission is not built at a tolerance that cannot
    fit (its own items and the waypoints inserted there already exceed the budget), and the tolerance that fits
    is read off them and built once, beside the count of the fewest items (``timed_item_count``: how many
    items are not inserted, laid out without being built).

    Python's cycle collector is paused meanwhile (``_cycle_collection_paused``)."""
    with _cycle_collection_paused():
        return _fit_item_budget(route, solutions)


@contextmanager
def _cycle_collection_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector (``gc.disable``) inside the block, if it was running; resumed after.

    A conversion makes several objects per item (items, their stored forms, timings, schedule rows). None of them
    form cycles, and reference counting frees them. But their allocations set off the collector's full passes
    over the heap (numba's, pymavlink's and the mission's objects), about 130,000 objects here. Measured on
    ArduPlane without a budget, best of 3 or more: 17,552 items (3000 random waypoints) 474 -> 369 ms, 11,254 (1500
    survey waypoints) 257 -> 199 ms, 580 (100 random) 15.3 -> 14.2 ms, 79 (10 survey) unchanged. ``timeit``
    pauses it the same way. Cycles made inside the block are collected once it resumes."""
    if not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def _fit_item_budget(route: MissionRoute, solutions: Sequence["Solution"]) -> TimedMission:
    """``fit_item_budget``'s work."""
    budget = item_budget(route)
    requested = route.options.tolerance_m
    decimation = decimate(route, solutions, requested)
    thresholds = None if route.fence else decimation.inserted_thresholds()
    timed = None
    if thresholds is None or len(route.stored) + len(thresholds) <= budget:
        timed = build_timed_mission(route, solutions, requested, decimation)
        if timed.wire_items <= budget:
            return replace(timed, item_budget=budget)
    fewest = timed_item_count(route, solutions, LOOSEST_TOLERANCE_M, decimation)
    at_requested = timed.wire_items if timed is not None else fewest + len(thresholds)
    if fewest > budget:
        label = route.options.autopilot_model.label
        source = "--max-items" if route.options.max_items is not None else f"{label}'s mission capacity"
        raise PlanningError(
            f"the timed mission needs at least {fewest} items (at {requested:g} m tolerance: "
            f"{at_requested}), more than the {budget} the vehicle holds ({source}); split the mission")
    fits = None
    if thresholds is not None:
        fits = build_timed_mission(route, solutions, _loosest_needed(thresholds, budget - fewest, requested),
                                   decimation)
    if fits is None or fits.wire_items > budget:  # a fence's splits: search by building
        fits, fails = _first_fitting(route, solutions, budget, requested, decimation)
        while fits.tolerance_m - fails > max(TOLERANCE_RESOLUTION * fits.tolerance_m, 0.01):
            middle = build_timed_mission(route, solutions, _centimetres(math.sqrt(fits.tolerance_m * fails)),
                                         decimation)
            if middle.wire_items <= budget:
                fits = middle
            else:
                fails = middle.tolerance_m
    note = (f"the timed mission fits the {budget}-item budget at {fits.tolerance_m:.2f} m tolerance (asked "
            f"{requested:g} m: {at_requested} items)")
    return replace(fits, item_budget=budget, requested_tolerance_m=requested, notes=fits.notes + (note,))


def _loosest_needed(thresholds: np.ndarray, room: int, requested_m: float) -> float:
    """The smallest tolerance (to the centimetre, at least ``requested_m``) that inserts at most ``room`` of the
    waypoints whose ``thresholds`` (each one's loosest tolerance) are given."""
    if room >= len(thresholds):
        return requested_m
    return max(_centimetres(float(np.sort(thresholds)[::-1][room])), requested_m)


def _centimetres(tolerance_m: float) -> float:
    """A tolerance rounded up to the centimetre (as it is printed)."""
    return math.ceil(tolerance_m * 100.0) / 100.0


def _first_fitting(route: MissionRoute, solutions: Sequence["Solution"], budget: int, failing_m: float,
                   decimation: Decimation) -> tuple[TimedMission, float]:
    """A timed mission within ``budget`` at a tolerance doubled from ``failing_m``, and the last that failed."""
    tolerance = failing_m
    while True:
        candidate = build_timed_mission(route, solutions, _centimetres(tolerance * 2.0), decimation)
        if candidate.wire_items <= budget:
            return candidate, tolerance
        tolerance *= 2.0
