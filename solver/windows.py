"""Long missions solved window by window, then confirmed whole.

A long mission is a chain of local problems coupled only through the state passed from one waypoint to the
next. Solved whole from the warm start, C-PDDP needs as many iterations as its hardest stretch (a loop around a
waypoint inside the turn circle): on the 3000-waypoint random family 112 iterations against 28 at 100
waypoints, because 3000 waypoints hold more hard stretches than 100.

Here the mission is cut into windows of ``window`` segments, solved in order: each window starts at the state
the previous one reached at its last kept waypoint (so the spliced controls roll out to exactly the windows'
trajectories) and looks ``overlap`` segments further ahead than it keeps, towards the waypoint there at the
warm start's heading, so that its kept end is not bent to a truncated future. Each window hands the next its
solution over those look-ahead segments (a ``Lookahead``: the next window's first segments, flown from the same
state), the next window's start where the caller wants it, as a receding-horizon controller shifts its last
plan. How a window is solved is the caller's (``solver.api._windowed_start``: one local solve from the previous
window's look-ahead and its multipliers, then the pursuit of the mission's own guide path beyond, or the
globalized solve as a last resort; ``solver.api._stalled_windows``: one local solve from a whole-mission
iterate that has not converged in 20 iterations, as on hairpins). The spliced controls, segment times and each
waypoint's multiplier and penalty then start the whole-mission solve, which is the one that decides
convergence: with multipliers that already balance every waypoint it confirms the optimum in a few iterations
(random missions of 150-3000 waypoints: 1; hairpins 300-3000: 2-6, medians of five draws). The work is the
windows' (about one short mission's iterations over the whole length) plus that, so it no longer grows with the
hardest of many stretches.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from solver.problem import WaypointProblem
from solver.solution import Solution


@dataclass(frozen=True)
class WindowedStart:
    """The windows' spliced solution, to start the whole-mission solve from.

    Attributes:
        controls: (K,) lateral accelerations, m/s^2.
        segment_times: (S,) seconds.
        multipliers: (S-1, 2) each waypoint's Lagrange multiplier from its window.
        penalties: (S-1,) each waypoint's penalty from its window.
        step_iterations: sum over the windows of steps x iterations (every attempt of each window).
        windows: number of windows solved.
        complete: every window converged; if not, the arrays hold only the windows before the one that
            did not, and only ``step_iterations`` and ``windows`` count (the work spent).
    """

    controls: np.ndarray
    segment_times: np.ndarray
    multipliers: np.ndarray
    penalties: np.ndarray
    step_iterations: int
    windows: int
    complete: bool = True


@dataclass(frozen=True)
class Lookahead:
    """A window's solution over the segments it looked ahead beyond those it kept: the next window's first
    segments, flown from the same state (the previous window's at its last kept waypoint).

    Attributes:
        controls: (m*n,) lateral accelerations, m/s^2, of those m segments.
        segment_times: (m,) seconds.
        multipliers: (m-1, 2) the multipliers of the waypoints they end at (not the last: the window's target).
        penalties: (m-1,) those waypoints' penalties.
        end_state: (3,) the state the solution ends at (x m, y m, heading rad).
    """

    controls: np.ndarray
    segment_times: np.ndarray
    multipliers: np.ndarray
    penalties: np.ndarray
    end_state: np.ndarray

    @property
    def num_segments(self) -> int:
        return int(self.segment_times.shape[0])


def lookahead_of(solution: Solution, kept: int) -> Lookahead:
    """A window's ``solution`` beyond its first ``kept`` segments, as the next window's start."""
    n = solution.controls.shape[0] // solution.segment_times.shape[0]
    return Lookahead(controls=solution.controls[kept * n:], segment_times=solution.segment_times[kept:],
                     multipliers=solution.waypoint_multipliers[kept:], penalties=solution.waypoint_penalties[kept:],
                     end_state=np.array(solution.states[-1]))


def carried_multipliers(window: WaypointProblem, ahead: Optional[Lookahead], initial_penalty: float
                        ) -> tuple[Optional[np.ndarray], Optional[np.ndarray]]:
    """The starting multipliers (S-1, 2) and penalties (S-1,) of ``window``'s waypoints: those of the previous
    window over the segments it looked ahead (``ahead``), 0 and ``initial_penalty`` beyond; (None, None) for
    the first window."""
    if ahead is None:
        return None, None
    carried = ahead.num_segments - 1
    multipliers = np.zeros((window.num_segments - 1, 2))
    multipliers[:carried] = ahead.multipliers
    penalties = np.full(window.num_segments - 1, float(initial_penalty))
    penalties[:carried] = ahead.penalties
    return multipliers, penalties


def window_problem(problem: WaypointProblem, start: np.ndarray, first: int, last: int,
                   end_heading_rad: float) -> WaypointProblem:
    """The sub-problem of segments ``first``..``last``-1 of ``problem`` flown from ``start`` (3,): the waypoints
    those segments end at, but the last, which becomes the target at ``end_heading_rad``; ``problem``'s own
    target when ``last`` is its last segment."""
    waypoints = problem.waypoint_array
    if last == problem.num_segments:
        target = tuple(problem.target)
        inner = waypoints[first:]
    else:
        target = (float(waypoints[last - 1, 0]), float(waypoints[last - 1, 1]), float(end_heading_rad))
        inner = waypoints[first:last - 1]
    return dataclasses.replace(
        problem, start=tuple(float(v) for v in start), target=target,
        waypoints=[(float(x), float(y)) for x, y in inner],
        segment_time_guess_s=[float(t) for t in problem.time_guess[first:last]],
        segment_time_bounds_s=[(float(lo), float(hi)) for lo, hi in problem.time_bounds[first:last]],
    )


def solve_in_windows(problem: WaypointProblem,
                     solve_window: Callable[[WaypointProblem, int, Optional[Lookahead]], Solution],
                     headings_rad: np.ndarray, window: int, overlap: int) -> WindowedStart:
    """Solve ``problem`` window by window with ``solve_window(window problem, its first segment in
    problem, the previous window's Lookahead or None for the first)``; it stops, ``complete`` False, as soon as a
    window does not converge (or cannot be posed), so that the caller solves the mission whole instead.

    ``headings_rad`` (K+1,): a guess trajectory's heading at every node (the warm start's), the target heading
    of each window's look-ahead end; ``window``, ``overlap``: segments kept and looked ahead per window.
    """
    n = problem.nodes_per_segment
    num_segments = problem.num_segments
    controls = np.empty(problem.num_steps)
    times = np.empty(num_segments)
    multipliers = np.zeros((num_segments - 1, 2))
    penalties = np.zeros(num_segments - 1)
    state = problem.start_array.copy()
    first = 0
    work = 0
    count = 0

    def spliced(complete: bool) -> WindowedStart:
        return WindowedStart(controls=controls, segment_times=times, multipliers=multipliers,
                             penalties=penalties, step_iterations=work, windows=count, complete=complete)

    lookahead = None
    while first < num_segments:
        kept_end = min(first + window, num_segments)
        last = min(kept_end + overlap, num_segments)
        if last == num_segments:
            kept_end = num_segments
        try:
            sub = window_problem(problem, state, first, last, float(headings_rad[last * n]))
        except ValueError:
            return spliced(False)
        solution = solve_window(sub, first, lookahead)
        work += solution.step_iterations
        count += 1
        if not solution.converged:
            return spliced(False)
        kept = kept_end - first
        controls[first * n:kept_end * n] = solution.controls[:kept * n]
        times[first:kept_end] = solution.segment_times[:kept]
        waypoints_kept = min(kept, sub.num_segments - 1)
        multipliers[first:first + waypoints_kept] = solution.waypoint_multipliers[:waypoints_kept]
        penalties[first:first + waypoints_kept] = solution.waypoint_penalties[:waypoints_kept]
        state = np.array(solution.states[kept * n])
        lookahead = lookahead_of(solution, kept)
        first = kept_end
    return spliced(True)
