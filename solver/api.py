"""``solve(problem, method=...)``: one entry point for every method, one Solution type out."""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable, Iterator, Optional

import numpy as np

from solver import cpddp
from solver.ipopt_reference import IpoptOptions, solve_ipopt
from solver.options import SolverInputError, check_positive, check_positive_int, options_from
from solver.paper_cpddp import PaperOptions, solve_paper
from solver.problem import WaypointProblem
from solver.solution import IterationRecord, Solution, SolverHistory, build_solution
from solver.model import rollout, waypoint_errors
from solver.warm_start import GuidePath, WarmStart, geometric_warm_start, guide_path, pursue
from solver.windows import Lookahead, WindowedStart, carried_multipliers, solve_in_windows, window_problem

ProgressCallback = Callable[[IterationRecord], None]

METHODS = ("cpddp", "cpddp-paper", "cddp", "ipopt")


@dataclass(frozen=True)
class CpddpOptions:
    """Options of the production method (``method="cpddp"``).

    Attributes:
        max_iterations: iteration limit of one attempt.
        tolerance: inner convergence: predicted decrease below tolerance * (1 + |merit|).
        constraint_tolerance_m: waypoint error at which the waypoints count as met, metres.
        initial_penalty: mu at the start of the augmented Lagrangian.
        penalty_growth: factor on mu where the waypoint error did not shrink fourfold.
        max_penalty: cap on mu.
        globalize: also start from the geometric warm start and keep the better of the two solutions.
        long_mission_segments: from this many segments on, a mission is solved in long-mission mode: each
            segment time has its own regularization, raised alone where the value is not convex in that time,
            and the global Levenberg-Marquardt rho grows 3x (not 10x) on a failure. On a long mission some hard
            turn needs damping in most iterations, and one global rho raised tenfold damped all the thousands of
            other steps too (hairpins, 3000 waypoints: 331 -> 74 iterations). Short missions keep the classic
            global rho: from poor starts (the paper's white-noise controls) local time damping lets the
            accelerations run into looping local minima (41 % instead of 100 % reach the optimum).
        regularization_growth: factor on rho where a control Hessian is not positive definite or the line
            search fails (it falls by 3 after an accepted step); None: 10, or 3 in long-mission mode.
        window_segments: segments kept per window when a long mission is first solved window by window
            (:mod:`solver.windows`); 0 never windows.
        window_overlap: segments each window looks ahead beyond those it keeps.
        windowed_from_segments: missions of at least this many segments are solved in windows first (the
            whole-mission solve then starts from the windows' solution and multipliers).
        window_after_iterations: a mission of at least ``windowed_from_segments`` segments solved whole whose
            solve has not converged after this many iterations is finished window by window from that iterate
            (``_stalled_windows``); 0 never does.
    """

    max_iterations: int = 500
    tolerance: float = 1e-10
    constraint_tolerance_m: float = 1e-3
    initial_penalty: float = 10.0
    penalty_growth: float = 10.0
    max_penalty: float = 1e9
    globalize: bool = True
    long_mission_segments: int = 20
    regularization_growth: Optional[float] = None
    window_segments: int = 50
    window_overlap: int = 10
    windowed_from_segments: int = 150
    window_after_iterations: int = 20

    def __post_init__(self) -> None:
        check_positive_int(self, "max_iterations")
        check_positive_int(self, "long_mission_segments")
        check_positive_int(self, "windowed_from_segments")
        for name in ("window_segments", "window_overlap", "window_after_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise SolverInputError(f"{name} must be a non-negative integer, got {value!r}")
        for name in ("tolerance", "constraint_tolerance_m", "initial_penalty"):
            check_positive(self, name)
        if not self.penalty_growth > 1.0:
            raise SolverInputError(f"penalty_growth must be greater than 1, got {self.penalty_growth!r}")
        if self.regularization_growth is not None and not self.regularization_growth > 1.0:
            raise SolverInputError(f"regularization_growth must be greater than 1, got {self.regularization_growth!r}")
        if not self.max_penalty >= self.initial_penalty:
            raise SolverInputError(f"max_penalty {self.max_penalty!r} is below initial_penalty {self.initial_penalty!r}")


def _checked_controls(problem: WaypointProblem, initial_controls: Optional[np.ndarray]) -> Optional[np.ndarray]:
    if initial_controls is None:
        return None
    controls = np.asarray(initial_controls, dtype=float)
    if controls.shape != (problem.num_steps,):
        raise SolverInputError(f"initial_controls must have shape ({problem.num_steps},), got {controls.shape}")
    if not np.all(np.isfinite(controls)):
        raise SolverInputError("initial_controls must be finite")
    return np.clip(controls, -problem.accel_limit_m_s2, problem.accel_limit_m_s2)


def _cpddp_attempt(
    problem: WaypointProblem,
    controls: np.ndarray,
    segment_times: np.ndarray,
    opts: CpddpOptions,
    callback: Optional[ProgressCallback],
    multipliers: Optional[np.ndarray] = None,
    penalties: Optional[np.ndarray] = None,
) -> Solution:
    """One local C-PDDP solve from (controls, segment_times), and from each waypoint's multiplier (S-1, 2) and
    penalty (S-1,) when given (else 0 and ``opts.initial_penalty``)."""
    n = problem.nodes_per_segment
    num_wp = len(problem.waypoints)
    num_segments = problem.num_segments
    lower, upper = problem.time_lower_s, problem.time_upper_s
    states = np.empty((problem.num_steps + 1, 3))
    controls = controls.astype(float)  # a copy: the kernel works in place
    times = np.minimum(np.maximum(segment_times, lower), upper)
    lam = np.zeros((num_wp, 2)) if multipliers is None else np.array(multipliers, dtype=float)
    mu = np.full(num_wp, float(opts.initial_penalty)) if penalties is None else np.array(penalties, dtype=float)
    prev_err = np.full(num_wp, np.inf)
    scalars = np.zeros(cpddp.NUM_SCALARS)
    scalars[cpddp.S_ZMU] = float(opts.initial_penalty)
    scalars[cpddp.S_ZPREV] = np.inf
    num_zones = problem.num_zones
    zone_lam = np.zeros((problem.num_steps + 1, num_zones))
    zone_ref = np.zeros((problem.num_steps + 1, num_zones, 3))
    zone_ref[:, :, 2] = np.inf
    zone_g = np.zeros((problem.num_steps + 1, num_zones))
    ints = np.zeros(cpddp.NUM_INTS, dtype=np.int64)
    ints[cpddp.I_NEEDS_ROLLOUT] = 1
    long_mission = num_segments >= opts.long_mission_segments
    growth = opts.regularization_growth or (3.0 if long_mission else 10.0)
    options = np.array(
        [opts.max_iterations, opts.tolerance, opts.constraint_tolerance_m, opts.penalty_growth,
         opts.max_penalty, 1e-9, 1e10, growth, float(long_mission)],
        dtype=float,
    )
    rows = opts.max_iterations + 1
    hist = (np.zeros(rows), np.zeros(rows), np.zeros((rows, num_segments)), np.zeros(rows), np.zeros(rows))
    hist_zone = np.zeros(rows)
    wp = problem.waypoint_array
    args = (
        problem.start_array, problem.target_array, wp, n, float(problem.speed_m_s),
        float(problem.accel_limit_m_s2), lower, upper,
        float(problem.terminal_weight), float(problem.control_weight), float(problem.time_weight),
        states, controls, times, lam, mu, prev_err, scalars, ints, options,
        *hist,
    )
    rho_time = np.zeros(num_segments)
    tail = (problem.wind_x, problem.wind_y, *problem.zone_arrays, zone_lam, zone_ref, zone_g, hist_zone, rho_time)
    status = cpddp.RUNNING
    if callback is None:
        status = cpddp.run(*args, opts.max_iterations + 1, *tail)
    else:
        while status == cpddp.RUNNING:
            done = int(ints[cpddp.I_ITER])
            status = cpddp.run(*args, done + 1, *tail)
            partial = SolverHistory.from_arrays(*hist, int(ints[cpddp.I_ITER]), hist_zone)
            for i in range(done, len(partial)):
                callback(partial[i])
    iterations = int(ints[cpddp.I_ITER])
    text = cpddp.STATUS_TEXT[status]
    if status not in (cpddp.CONVERGED, cpddp.ZONE_INFEASIBLE) and scalars[cpddp.S_ZVIOL] > opts.constraint_tolerance_m:
        text = (f"zone constraints could not be satisfied (largest violation {scalars[cpddp.S_ZVIOL]:.3g} m); "
                f"{text}")
    return build_solution(
        problem, controls, times,
        iterations=iterations,
        converged=status == cpddp.CONVERGED,
        status=text,
        history=SolverHistory.from_arrays(*hist, iterations, hist_zone),
        method="cpddp",
        waypoint_multipliers=lam,
        waypoint_penalties=mu,
    )


def _better(a: Solution, b: Solution) -> Solution:
    """The preferred of two attempts: converged beats not converged, then lower cost."""
    if a.converged != b.converged:
        return a if a.converged else b
    return a if a.cost <= b.cost else b


def _same_start(a: WarmStart, b: WarmStart) -> bool:
    """Whether two warm starts are the same controls and segment times (one attempt would repeat the other)."""
    return np.array_equal(a.controls, b.controls) and np.array_equal(a.segment_times, b.segment_times)


def _straight_starts(problem: WaypointProblem, warm: WarmStart) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Straight flight at the time guess, straight flight at the upper time bounds, and the warm start's
    controls at the upper bounds: the longest segments leave room for the loops that waypoints behind the
    vehicle or inside its turn circle need, where the first attempts can stall at a locally infeasible point."""
    zeros = np.zeros(problem.num_steps)
    upper = problem.time_upper_s
    yield zeros, problem.time_guess
    yield zeros, upper
    yield warm.controls, upper


def _knot_aiming_starts(problem: WaypointProblem, warm: WarmStart) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """The warm starts that fly straight at a waypoint the pursuit passes a turn radius off, then a quarter
    turn radius off (``follow_path_closed_loop``'s ``aim_at_knots``), each worked out only when it is reached
    and skipped where it equals ``warm`` or the one before."""
    tried = [warm]
    for fraction in (1.0, 0.25):
        aiming = geometric_warm_start(problem, aim_at_knots=True, aim_fraction=fraction)
        if not any(_same_start(aiming, other) for other in tried):
            tried.append(aiming)
            yield aiming.controls, aiming.segment_times


def _cheapest_fallback(problem: WaypointProblem, warm: WarmStart, best: Solution,
                       attempt: Callable[[np.ndarray, np.ndarray], Solution]) -> Solution:
    """The best of ``best`` (an attempt that did not converge) and the fallback starts: both knot-aiming
    starts (``_knot_aiming_starts``), the cheaper converged kept; only if neither converges, the straight starts
    (``_straight_starts``), the cheapest kept. ``attempt(controls, segment_times)`` solves from one start.

    Aiming at the knots as the first start brings the 3000-waypoint random family from 112 to 70 iterations
    but leads one real mission (ArduPilot's DO_CHANGE_SPEED test) to a worse local optimum (cost 4944 against
    3099), so it is a fallback; the quarter-radius one is for a takeoff climb-out that ends a few metres past
    the first waypoint, in a tailwind, which leaves it behind the vehicle: the pursuit of a spline hooking back
    to it misses it by half a turn radius at the segment's shortest time, where every other start stalls (2 of
    1000 survey campaign runs); flying the loop back to it converges in 18 iterations. The straight starts
    came first, the first that converged kept, until on the 1520 harsh random missions of the robustness and
    scaling benches (1-100 waypoints) the 13 that needed a fallback showed the aiming ones cheaper: the same
    missions converge, 8 plans 6-39 % cheaper, 4 the same, one 12 % costlier, and the work lower on 11 (100
    random waypoints, draw 4: 244 -> 160 whole-mission iterations, the plan 26 % cheaper). On windows the same:
    of 8 that needed a fallback, the cheapest of all five starts was an aiming one wherever one converged (7);
    straight flight never converged in a window but took 143-500 iterations to fail.
    """
    for starts in (_knot_aiming_starts(problem, warm), _straight_starts(problem, warm)):
        for start_controls, start_times in starts:
            best = _better(best, attempt(start_controls, start_times))
        if best.converged:
            break
    return best


def _solve_cpddp(
    problem: WaypointProblem, controls: Optional[np.ndarray], callback: Optional[ProgressCallback],
    warm: Optional[WarmStart] = None, **options
) -> Solution:
    """Globalized C-PDDP.

    With a user guess: solve from it and, if ``globalize``, also from the geometric warm start; keep the
    better. Without one: a long mission (``windowed_from_segments``) whose warm start passes a waypoint more
    than a turn radius off is first solved window by window and the whole mission from the windows' solution
    and multipliers (``_windowed_start``, ``solver.windows``); otherwise, or if that has not converged, from the
    geometric warm start (the default initialization), a long mission's whole solve that has not converged after
    ``window_after_iterations`` being finished window by window from its iterate (``_stalled_windows``). With
    exclusion zones, if that has not converged (to a plan that respects every zone), the warm start that
    detours around each crossed zone on its other side is tried next. If ``globalize`` is on and nothing has
    converged yet, the fallback starts (``_cheapest_fallback``), and last a long mission's windows with the
    fallback starts in each window; the best attempt is returned, its ``step_iterations`` the work of
    every attempt and window. ``globalize=False`` is one local solve from the
    user's guess (zeros if none). ``warm``: the warm start, if the caller has it (a window's, from the whole
    mission's guide path); else the geometric warm start of ``problem``.
    """
    opts = options_from(CpddpOptions, options, "cpddp")
    if not opts.globalize:
        start = np.zeros(problem.num_steps) if controls is None else controls
        return _cpddp_attempt(problem, start, problem.time_guess, opts, callback)
    work = 0

    def attempt(start_controls: np.ndarray, start_times: np.ndarray, attempt_opts: CpddpOptions = opts,
                **multipliers) -> Solution:
        nonlocal work
        solution = _cpddp_attempt(problem, start_controls, start_times, attempt_opts, callback, **multipliers)
        work += solution.step_iterations
        return solution

    def from_windows(windowed: Optional[WindowedStart]) -> Optional[Solution]:
        """The whole-mission attempt from complete windows (their work counted either way); None without."""
        nonlocal work
        if windowed is None:
            return None
        work += windowed.step_iterations
        if not windowed.complete:
            return None
        return attempt(windowed.controls, windowed.segment_times, multipliers=windowed.multipliers,
                       penalties=windowed.penalties)

    guide = None
    if warm is None:
        guide = guide_path(problem)
        warm = pursue(problem, guide)
    windows_allowed = controls is None and guide is not None

    def whole_from_warm_start(windows_tried: bool) -> Solution:
        """The whole mission from the warm start; a long one that was not windowed first and is still
        unconverged after ``opts.window_after_iterations`` iterations is finished in windows from there, and
        if they do not converge, whole from that iterate and its multipliers. (Where the windows from the warm
        start did not converge, a window from the iterate stalls on the same hard stretch: 3000 random
        waypoints, 179 -> 215 and 375 -> 402 whole-mission iterations of work.)"""
        stall = opts.window_after_iterations
        if windows_tried or not (windows_allowed and 0 < stall < opts.max_iterations
                                 and _windows_apply(problem, opts)):
            return attempt(warm.controls, warm.segment_times)
        partial = attempt(warm.controls, warm.segment_times, replace(opts, max_iterations=stall))
        if partial.converged:
            return partial
        finished = from_windows(_stalled_windows(problem, partial, opts, callback))
        if finished is not None and finished.converged:
            return finished
        rest = attempt(partial.controls, partial.segment_times, multipliers=partial.waypoint_multipliers,
                       penalties=partial.waypoint_penalties)
        return rest if finished is None else _better(finished, rest)

    windowed = _windowed_start(problem, guide, warm, opts, callback) if windows_allowed else None
    best = from_windows(windowed)
    if best is None or not best.converged:
        from_warm = whole_from_warm_start(windows_tried=windowed is not None)
        best = from_warm if best is None else _better(best, from_warm)
    if controls is not None:
        best = _better(attempt(controls, problem.time_guess), best)
    if not best.converged and any(not zone.inclusion for zone in problem.zones):
        # The detours went around the exclusion zones on their shorter sides: try the other sides.
        other = geometric_warm_start(problem, flip=True)
        if not _same_start(other, warm):
            best = _better(best, attempt(other.controls, other.segment_times))
    if not best.converged:
        best = _cheapest_fallback(problem, warm, best, attempt)
    if not best.converged and windows_allowed:
        # Last: windows that may take the fallback starts themselves (a window's optimum can then be a loop
        # the whole solve would not fly, so this only comes when nothing else converged).
        last_resort = from_windows(_windowed_start(problem, guide, warm, opts, callback, options))
        if last_resort is not None:
            best = _better(best, last_resort)
    return best if work == best.step_iterations else replace(best, step_iterations=work)


def _windows_apply(problem: WaypointProblem, opts: CpddpOptions) -> bool:
    """Whether ``problem`` is long enough to be solved in windows (``opts.windowed_from_segments``) and windows
    are on."""
    return bool(opts.window_segments) and problem.num_segments >= opts.windowed_from_segments


def _windowed_start(problem: WaypointProblem, guide: GuidePath, warm: WarmStart, opts: CpddpOptions,
                    callback: Optional[ProgressCallback], fallback_options: Optional[dict] = None
                    ) -> Optional[WindowedStart]:
    """The window-by-window solution of a long mission (``solver.windows``; not ``complete`` if a window did
    not converge), or None: windows are off, the mission is shorter than ``opts.windowed_from_segments``, or
    its warm start meets every waypoint within a turn radius.

    Windows pay where the warm start leaves a hard stretch (a waypoint it passes more than a turn radius off:
    the random family from 150 waypoints on); where it meets every waypoint (surveys, hairpins: 2-5 m at any
    length) the whole solve converges in as many iterations as a short mission and the windows would only add
    their overhead. Each window is one local solve from ``_window_start``: the first from the pursuit of the
    mission's own ``guide`` from its start, every later one from the previous window's solution over the
    segments it looked ahead, with their waypoints' multipliers and penalties, and the pursuit beyond (its
    look-ahead end at the warm start's heading there). From the pursuit alone a window could settle the turn
    at its start otherwise than the previous window's look-ahead had, and the whole solve then spent 4-13
    iterations reshaping that boundary (5 of 30 random missions of 150-700 waypoints; 26 on 3000 waypoints,
    draw 1); carried over, the whole solve confirms the windows in 1 iteration on all of them and on 300 and
    1000 waypoints (ten draws), the median work at 3000 goes from 38.7 to 34.0 whole-mission iterations, and
    the plans' cost moves by -0.6 % to +0.5 % (+2.8 % on one mission whose windows needed the straight
    starts). A window that does not converge from it takes the cheapest fallback (``_cheapest_fallback``); only
    if none converges is the mission handed back whole. The cheapest, not the first that converges: the first
    gave loops 60 % costlier than the whole solve's path through the same stretch (30 random missions of
    150-700 waypoints); the cheapest is the whole solve's own local optimum where it was measured (3000 random
    waypoints, draw 2: a stretch of 50 segments at 34454 against 45991), and handing the mission back had cost
    179-375 whole-mission iterations of work where the windows now take 32-37 (3000 waypoints, five draws).
    With ``fallback_options`` (the last resort, when the whole mission converged from no start) every long
    mission is windowed, whatever its warm start, and each window is the globalized solve with those options.
    ``callback`` receives every window's iterations as they are made (their records are the window's own: its
    cost and its waypoints' miss).
    """
    if not _windows_apply(problem, opts):
        return None
    states = rollout(problem.start_array, warm.controls, warm.segment_times, problem.nodes_per_segment,
                     float(problem.speed_m_s), problem.wind_x, problem.wind_y)
    if fallback_options is None and \
            waypoint_errors(states, problem.waypoint_array, problem.nodes_per_segment).max() <= problem.turn_radius_m:
        return None

    def solve_window(window: WaypointProblem, first_segment: int, ahead: Optional[Lookahead]) -> Solution:
        start = _window_start(window, guide, first_segment, ahead)
        if fallback_options is not None:
            return _solve_cpddp(window, None, callback, start, **{**fallback_options, "window_segments": 0})
        multipliers, penalties = carried_multipliers(window, ahead, opts.initial_penalty)
        solution = _cpddp_attempt(window, start.controls, start.segment_times, opts, callback,
                                  multipliers=multipliers, penalties=penalties)
        if solution.converged:
            return solution
        work = solution.step_iterations

        def attempt(start_controls: np.ndarray, start_times: np.ndarray) -> Solution:
            nonlocal work
            other = _cpddp_attempt(window, start_controls, start_times, opts, callback)
            work += other.step_iterations
            return other

        return replace(_cheapest_fallback(window, start, solution, attempt), step_iterations=work)

    return solve_in_windows(problem, solve_window, states[:, 2], opts.window_segments, opts.window_overlap)


def _window_start(window: WaypointProblem, guide: GuidePath, first_segment: int, ahead: Optional[Lookahead]
                  ) -> WarmStart:
    """A window's warm start: the previous window's solution over the segments it looked ahead (``ahead``), then
    the pursuit of the mission's ``guide`` from where that ends; the pursuit from the window's start for the
    first window (``ahead`` None)."""
    if ahead is None:
        return pursue(window, guide, first_segment)
    m = ahead.num_segments
    rest = window_problem(window, ahead.end_state, m, window.num_segments, float(window.target[2]))
    pursued = pursue(rest, guide, first_segment + m)
    return WarmStart(controls=np.concatenate([ahead.controls, pursued.controls]),
                     segment_times=np.concatenate([ahead.segment_times, pursued.segment_times]))


def _stalled_windows(problem: WaypointProblem, partial: Solution, opts: CpddpOptions,
                     callback: Optional[ProgressCallback]) -> WindowedStart:
    """The window-by-window finish of a long mission's whole solve that has not converged (``partial``, after
    ``opts.window_after_iterations`` iterations): each window is one local solve started from ``partial``'s
    controls, segment times, multipliers and penalties over its segments, from the state the previous window
    reached (``solver.windows``).

    Where the warm start meets every waypoint (hairpins: 2-5 m) the whole solve is not windowed first, but a
    long one can still need far more iterations than a short one: on 1000-3000 hairpins some hard turn's
    control Hessian is not positive definite in most iterations, and the one regularization that this raises
    damps every other step of the mission too, so the work grows with the number of hard turns (medians of five
    draws, bench/solver_scaling.py: 43 whole-mission iterations at 100 waypoints, 71 at 1000, 86 at 3000). By
    then the iterate is near the path, so each window starts from it without a pursuit of its own and damps
    only its own stretch. After 20 iterations (a survey converges in 10, so it never gets here) the median work
    at 3000 is 60 and the time 0.66x the whole solve's; at 1000, 0.82x; at 300, where the whole solve needs 44,
    1.11x (on other seeds 1.04-1.07x at 200-500). Switching after 15 or 30 iterations did no better. A window
    here ignores the previous window's look-ahead (``ahead``): the iterate already joins the windows, and
    starting each window's first segments from the look-ahead instead raised the median work at 3000 from 60
    to 101 whole-mission iterations.
    """
    n = problem.nodes_per_segment

    def solve_window(window: WaypointProblem, first_segment: int, ahead: Optional[Lookahead]) -> Solution:
        last = first_segment + window.num_segments
        return _cpddp_attempt(window, partial.controls[first_segment * n:last * n],
                              partial.segment_times[first_segment:last], opts, callback,
                              multipliers=partial.waypoint_multipliers[first_segment:last - 1],
                              penalties=partial.waypoint_penalties[first_segment:last - 1])

    return solve_in_windows(problem, solve_window, partial.states[:, 2], opts.window_segments, opts.window_overlap)


def warm_up() -> float:
    """Load (or, on the first run after installing, compile) every kernel of the default method; seconds taken.

    The kernels are numba-compiled with ``cache=True``: the first call in a fresh installation compiles them
    (some seconds) and caches the machine code; later processes load it in well under a second. Callers that
    report solve times call this first so that the times are the solver's, not the compiler's.
    """
    started = time.perf_counter()
    tiny = WaypointProblem(start=(0.0, 0.0, 0.0), target=(200.0, 0.0, 0.0), waypoints=[(100.0, 20.0)],
                           segment_time_guess_s=4.0, segment_time_bounds_s=(3.0, 10.0), nodes_per_segment=8)
    solve(tiny)
    return time.perf_counter() - started


def solve(
    problem: WaypointProblem,
    method: str = "cpddp",
    initial_controls: Optional[np.ndarray] = None,
    callback: Optional[ProgressCallback] = None,
    **options,
) -> Solution:
    """Solve ``problem`` with ``method`` from ``initial_controls`` (K,).

    Without ``initial_controls`` the default method starts from its geometric warm start; the others start
    from zero controls (the paper's uncontrolled initial guess) at the problem's segment time guess.

    Methods and their ``options`` (keyword arguments, each a field of the method's options dataclass):

    * ``"cpddp"`` (default, exact waypoints): :class:`CpddpOptions`;
    * ``"cpddp-paper"`` (the paper's Algorithm 1, stabilized) and ``"cddp"`` (its fixed-time baseline):
      :class:`solver.paper_cpddp.PaperOptions`;
    * ``"ipopt"`` (CasADi + IPOPT reference; needs the ``reference`` extra): :class:`IpoptOptions`.

    Every method flies the problem's steady wind (``WaypointProblem.wind_m_s``). Fence zones
    (``WaypointProblem.zones``) are honoured by ``"cpddp"`` and ``"ipopt"``; the paper's methods refuse a
    problem with zones (SolverInputError). A fenced problem that cannot be satisfied ends with
    ``converged=False`` and a status saying that the zone constraints could not be satisfied.

    ``callback`` receives an IterationRecord per iteration (DDP methods). Numerical failure never raises:
    the Solution has ``converged=False`` and a ``status`` saying why. Bad arguments (an unknown method or
    option, an option out of range, ``initial_controls`` of the wrong shape) raise SolverInputError, a
    ValueError naming the argument.
    """
    if method not in METHODS:
        raise SolverInputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    controls = _checked_controls(problem, initial_controls)
    started = time.perf_counter()
    if method == "cpddp":
        solution = _solve_cpddp(problem, controls, callback, **options)
    elif method in ("cpddp-paper", "cddp"):
        guess = np.zeros(problem.num_steps) if controls is None else controls
        solution = solve_paper(problem, guess, options_from(PaperOptions, options, method),
                               free_time=method == "cpddp-paper", callback=callback)
    else:
        guess = np.zeros(problem.num_steps) if controls is None else controls
        solution = solve_ipopt(problem, guess, options_from(IpoptOptions, options, method))
    solution.solve_time_s = time.perf_counter() - started
    solution.method = method
    return solution
