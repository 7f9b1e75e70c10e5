"""Long missions solved window by window: the windows splice into one exact rollout, the whole-mission solve
confirms their optimum, and missions that do not need windows are solved as before."""
import numpy as np
import pytest

from solver import WaypointProblem, solve
from solver.api import CpddpOptions, _cpddp_attempt, _solve_cpddp
from solver.model import rollout, waypoint_errors
from solver import api
from solver.scenarios import hairpin_problem, lawnmower_problem, random_turning_problem
from solver.warm_start import geometric_warm_start, guide_path, pursue
from solver.windows import WindowedStart, carried_multipliers, lookahead_of, solve_in_windows, window_problem


def random_mission(size):
    return random_turning_problem(np.random.default_rng(size), num_waypoints=size)


def solved_both_ways(problem, **other):
    """(solve(problem), solve(problem, **other)), each checked converged through every waypoint."""
    pair = solve(problem), solve(problem, **other)
    for sol in pair:
        assert sol.converged, sol.status
        assert sol.max_waypoint_error_m < 1e-2
    return pair


def test_a_window_is_the_stretch_of_segments_it_names():
    problem = random_mission(20)
    start = np.array([*problem.waypoint_array[4], 0.3])
    window = window_problem(problem, start, 5, 12, 1.25)
    assert window.num_segments == 7
    np.testing.assert_array_equal(window.waypoint_array, problem.waypoint_array[5:11])
    assert window.target == (*problem.waypoint_array[11], 1.25)
    np.testing.assert_array_equal(window.time_bounds, problem.time_bounds[5:12])
    np.testing.assert_array_equal(window.start_array, start)
    last = window_problem(problem, np.array([*problem.waypoint_array[14], 0.0]), 15, problem.num_segments, 0.0)
    assert last.target == problem.target
    np.testing.assert_array_equal(last.waypoint_array, problem.waypoint_array[15:])


def test_a_window_pursues_the_missions_own_guide():
    """The first window's pursuit from the mission's start is the mission's own warm start, step for step."""
    problem = random_mission(40)
    guide = guide_path(problem)
    whole = pursue(problem, guide)
    np.testing.assert_array_equal(whole.controls, geometric_warm_start(problem).controls)
    first = pursue(window_problem(problem, problem.start_array, 0, problem.num_segments, 0.0), guide, 0)
    np.testing.assert_array_equal(first.controls, whole.controls)


def test_the_windows_splice_into_one_rollout_through_every_waypoint():
    problem = random_mission(200)
    warm = geometric_warm_start(problem)
    headings = rollout(problem.start_array, warm.controls, warm.segment_times, problem.nodes_per_segment,
                       problem.speed_m_s)[:, 2]
    guide = guide_path(problem)
    windowed = solve_in_windows(
        problem, lambda sub, first, ahead: _solve_cpddp(sub, None, None, api._window_start(sub, guide, first, ahead),
                                                        window_segments=0),
        headings, 50, 10)
    assert windowed.complete and windowed.windows == 4
    states = rollout(problem.start_array, windowed.controls, windowed.segment_times, problem.nodes_per_segment,
                     problem.speed_m_s)
    assert waypoint_errors(states, problem.waypoint_array, problem.nodes_per_segment).max() < 1e-2
    assert np.all(np.abs(windowed.controls) <= problem.accel_limit_m_s2)
    assert np.all(windowed.penalties >= CpddpOptions().initial_penalty)
    assert np.any(windowed.multipliers != 0.0)


def test_a_window_that_does_not_converge_hands_the_mission_back_whole():
    problem = random_mission(120)
    headings = np.zeros(problem.num_steps + 1)
    calls = []

    def failing(sub, first, ahead):
        calls.append(first)
        start = geometric_warm_start(sub)
        return _cpddp_attempt(sub, start.controls, start.segment_times, CpddpOptions(max_iterations=1), None)

    handed_back = solve_in_windows(problem, failing, headings, 50, 10)
    assert not handed_back.complete and handed_back.windows == 1 and calls == [0]
    # The work spent still counts: one iteration of the first window's 50 + 10 segments.
    assert handed_back.step_iterations == 1 * 60 * problem.nodes_per_segment


def test_a_window_starts_from_the_previous_windows_lookahead():
    """Window 1 of a 200-waypoint mission starts where window 0 left its 50th waypoint, from window 0's solution
    over the 10 segments it looked ahead: that start rolls out to window 0's own states over them, its
    waypoints keep window 0's multipliers, and the pursuit takes over from where window 0 ended."""
    problem = random_mission(200)
    n = problem.nodes_per_segment
    guide = guide_path(problem)
    first = window_problem(problem, problem.start_array, 0, 60, 0.5)
    solved = _solve_cpddp(first, None, None, api._window_start(first, guide, 0, None), window_segments=0)
    assert solved.converged, solved.status
    ahead = lookahead_of(solved, 50)
    assert ahead.num_segments == 10
    second = window_problem(problem, solved.states[50 * n], 50, 110, 0.5)
    start = api._window_start(second, guide, 50, ahead)
    assert start.controls.shape == (60 * n,) and start.segment_times.shape == (60,)
    states = rollout(second.start_array, start.controls, start.segment_times, n, problem.speed_m_s)
    np.testing.assert_allclose(states[:10 * n + 1], solved.states[50 * n:], atol=1e-9)
    multipliers, penalties = carried_multipliers(second, ahead, 10.0)
    np.testing.assert_array_equal(multipliers[:9], solved.waypoint_multipliers[50:])
    assert np.all(multipliers[9:] == 0.0) and np.all(penalties[9:] == 10.0)
    # Beyond the look-ahead, the pursuit flies the guide on to the next waypoints (within a turn radius).
    beyond = waypoint_errors(states, second.waypoint_array, n)[10:20]
    assert beyond.max() < problem.turn_radius_m


def test_windows_carried_over_are_confirmed_whole_in_one_iteration(monkeypatch):
    """A 531-waypoint random mission whose windows, each started from the pursuit alone, settled a turn at a
    boundary otherwise than the window before had looked ahead: the whole solve took 7 iterations to reshape it.
    Started from the previous window's look-ahead, the whole solve confirms the windows in one."""
    rng = np.random.default_rng(5)
    for _ in range(27):  # bench/solver_robustness.py's long mission 26
        problem = random_turning_problem(rng, num_waypoints=int(rng.integers(150, 700)))
    assert problem.num_segments == 531
    whole_iterations = []
    attempt = api._cpddp_attempt

    def recording(sub, *args, **kwargs):
        solution = attempt(sub, *args, **kwargs)
        if sub.num_segments == problem.num_segments:
            whole_iterations.append(solution.iterations)
        return solution

    monkeypatch.setattr(api, "_cpddp_attempt", recording)
    carried = solve(problem)
    assert carried.converged and whole_iterations == [1]
    window_start = api._window_start
    monkeypatch.setattr(api, "_window_start", lambda window, guide, first, ahead: window_start(window, guide, first,
                                                                                               None))
    monkeypatch.setattr(api, "carried_multipliers", lambda window, ahead, penalty: (None, None))
    whole_iterations.clear()
    pursued = solve(problem)
    assert pursued.converged and whole_iterations[0] > 3
    assert carried.step_iterations < pursued.step_iterations


def test_windowed_long_mission_reaches_the_whole_solves_optimum_with_less_work():
    problem = random_mission(300)
    windowed, whole = solved_both_ways(problem, window_segments=0)
    assert windowed.cost <= whole.cost * 1.005, (windowed.cost, whole.cost)
    assert windowed.step_iterations < whole.step_iterations
    # The whole-mission solve that decides convergence starts at the windows' optimum and multipliers.
    assert windowed.iterations <= 5



def test_the_progress_callback_hears_every_windows_iterations_and_changes_nothing():
    """A windowed solve reports as it goes: a record for each iteration of each window, then of the whole-mission
    solve, as many as the work counts (each window's steps x its iterations), and the same solution as without."""
    problem = random_mission(300)
    records = []
    heard = solve(problem, callback=records.append)
    quiet = solve(problem)
    np.testing.assert_array_equal(heard.controls, quiet.controls)
    assert heard.step_iterations == quiet.step_iterations
    assert heard.iterations < 5 < len(records)  # the windows' iterations came first
    assert records[-heard.iterations].iteration == 0 and records[-1].iteration == heard.iterations - 1
    window_records = records[:-heard.iterations]
    starts = [i for i, r in enumerate(window_records) if r.iteration == 0]
    assert len(starts) >= 6  # 300 waypoints in windows of 50 segments
    steps = [len(r.segment_times_s) * problem.nodes_per_segment for r in window_records]
    assert sum(steps) + heard.iterations * problem.num_steps == heard.step_iterations

def test_a_mission_its_warm_start_flies_well_is_solved_whole():
    """A 200-waypoint survey: every waypoint within metres of the warm start, so no windows: the same
    solution, bit for bit, as with windows off."""
    problem = lawnmower_problem(200)
    default, whole = solve(problem), solve(problem, window_segments=0)
    np.testing.assert_array_equal(default.controls, whole.controls)
    assert default.step_iterations == whole.step_iterations == whole.iterations * problem.num_steps


def test_waypoint_multipliers_are_the_costs_sensitivity_to_the_waypoints():
    """lambda_j = -dJ*/dw_j (the Lagrangian J + lambda . (p - w) at the optimum), checked by central
    differences of re-solved optima."""
    def problem_with(waypoints):
        return WaypointProblem(start=(0.0, 0.0, 0.0), target=(600.0, 100.0, 0.0), waypoints=waypoints,
                               segment_time_guess_s=8.0, segment_time_bounds_s=(4.0, 20.0), nodes_per_segment=60)

    waypoints = [(200.0, 60.0), (400.0, -40.0)]
    base = solve(problem_with(waypoints), tolerance=1e-13, constraint_tolerance_m=1e-7)
    assert base.converged
    step = 0.05
    for j in range(2):
        for axis in range(2):
            moved = [np.array(w, dtype=float) for w in (waypoints, waypoints)]
            moved[0][j, axis] += step
            moved[1][j, axis] -= step
            plus, minus = (solve(problem_with([tuple(w) for w in m]), tolerance=1e-13,
                                 constraint_tolerance_m=1e-7) for m in moved)
            slope = (plus.cost - minus.cost) / (2 * step)
            assert base.waypoint_multipliers[j, axis] == pytest.approx(-slope, rel=2e-3, abs=1e-3)


@pytest.mark.parametrize("field, value", [("window_segments", -1), ("window_overlap", 1.5),
                                          ("windowed_from_segments", 0), ("window_after_iterations", -1)])
def test_window_options_are_checked(field, value):
    with pytest.raises(Exception, match=field):
        CpddpOptions(**{field: value})


def test_windows_are_the_last_resort_where_no_whole_mission_start_converges():
    """The 25th of bench/solver_robustness.py's seeded long missions (447 waypoints): the whole solve converges
    from none of its starts; windows that may take the fallback starts each do."""
    rng = np.random.default_rng(5)
    problems = [random_turning_problem(rng, num_waypoints=int(rng.integers(150, 700))) for _ in range(25)]
    problem = problems[24]
    assert len(problem.waypoints) == 447
    assert not solve(problem, window_segments=0).converged
    rescued = solve(problem)
    assert rescued.converged, rescued.status
    assert rescued.max_waypoint_error_m < 1e-2


def hairpins(size):
    return hairpin_problem(np.random.default_rng(size), size)


def test_a_long_whole_solve_that_stalls_is_finished_in_windows_at_the_same_optimum():
    """1000 hairpins: the warm start meets every waypoint, so the mission is not windowed first, but its whole
    solve has not converged after 20 iterations; windows from that iterate, then the whole mission from them,
    reach the optimum of the whole solve left alone with less work."""
    problem = hairpins(1000)
    finished, whole = solved_both_ways(problem, window_after_iterations=0)
    assert finished.cost == pytest.approx(whole.cost, rel=1e-4)
    assert whole.step_iterations == whole.iterations * problem.num_steps > 60 * problem.num_steps
    # 20 whole-mission iterations, the windows, then a few whole-mission ones that confirm their optimum.
    assert finished.iterations <= 10
    assert 20 * problem.num_steps < finished.step_iterations < whole.step_iterations


def test_a_survey_converges_before_it_would_be_windowed():
    """A 300-waypoint survey converges whole in 10 iterations: the same solution, bit for bit, whatever the
    switch to windows is set to."""
    problem = lawnmower_problem(300)
    default, never = solve(problem), solve(problem, window_after_iterations=0)
    np.testing.assert_array_equal(default.controls, never.controls)
    assert default.step_iterations == never.step_iterations == default.iterations * problem.num_steps


def test_stalled_windows_that_do_not_converge_hand_the_mission_back_to_the_whole_solve(monkeypatch):
    """If a window from the stalled iterate does not converge, the whole solve goes on from that iterate and its
    multipliers: it converges, and the work counts the first 20 iterations, the window and the rest."""
    problem = hairpins(300)
    spent = 7 * problem.num_steps

    def failing(problem, solve_window, headings, window, overlap):
        return WindowedStart(controls=np.zeros(problem.num_steps), segment_times=problem.time_guess,
                             multipliers=np.zeros((problem.num_segments - 1, 2)),
                             penalties=np.zeros(problem.num_segments - 1), step_iterations=spent, windows=1,
                             complete=False)

    monkeypatch.setattr(api, "solve_in_windows", failing)
    handed_back = solve(problem)
    assert handed_back.converged, handed_back.status
    assert handed_back.max_waypoint_error_m < 1e-2
    assert handed_back.step_iterations == (20 + handed_back.iterations) * problem.num_steps + spent
    assert handed_back.cost == pytest.approx(solve(problem, window_after_iterations=0).cost, rel=1e-4)


def test_a_window_its_pursuit_cannot_solve_takes_the_cheapest_fallback_start():
    """1000 random waypoints, draw 2: from its pursuit, window 9 stalls with a waypoint 20 m off at the largest
    penalty. Solved from the fallback starts and kept at the cheapest, the windows finish: under
    100 whole-mission iterations of work where handing the mission back whole cost 211, within 1 % of the whole
    solve's cost."""
    problem = random_turning_problem(np.random.default_rng([1000, 2]), num_waypoints=1000)
    windowed, whole = solved_both_ways(problem, window_segments=0)
    assert windowed.iterations <= 5  # the whole-mission solve confirms the windows' optimum
    assert windowed.step_iterations < 100 * problem.num_steps < whole.step_iterations
    assert windowed.cost == pytest.approx(whole.cost, rel=1e-2)
