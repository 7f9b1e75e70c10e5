"""WaypointProblem validation: each mistake is a ValueError naming the field and the value."""
import math

import numpy as np
import pytest

from solver import WaypointProblem

BASE = dict(start=(0.0, 0.0, 0.0), target=(450.0, 450.0, math.radians(45)), waypoints=[(90.0, 180.0), (360.0, 270.0)],
            segment_time_guess_s=9.0, segment_time_bounds_s=(5.0, 20.0), nodes_per_segment=90)


def make(**changes):
    return WaypointProblem(**{**BASE, **changes})


def test_derived_sizes_follow_the_contract():
    p = make()
    assert (p.num_segments, p.num_steps) == (3, 270)
    np.testing.assert_array_equal(p.waypoint_nodes, [90, 180])
    np.testing.assert_array_equal(p.time_bounds, [[5, 20]] * 3)
    np.testing.assert_array_equal(p.time_guess, [9, 9, 9])


@pytest.mark.parametrize("changes, field, value", [
    (dict(start=(0.0, float("nan"), 0.0)), "start", "nan"),
    (dict(target=(float("inf"), 0.0, 0.0)), "target", "inf"),
    (dict(waypoints=[(90.0, float("nan"))]), "waypoints", "nan"),
    (dict(segment_time_guess_s=float("nan")), "segment_time_guess_s", "nan"),
    (dict(nodes_per_segment=0), "nodes_per_segment", "0"),
    (dict(speed_m_s=0.0), "speed_m_s", "0.0"),
    (dict(speed_m_s=-30.0), "speed_m_s", "-30.0"),
    (dict(accel_limit_m_s2=0.0), "accel_limit_m_s2", "0.0"),
    (dict(control_weight=0.0), "control_weight", "0.0"),
    (dict(terminal_weight=-1.0), "terminal_weight", "-1.0"),
    (dict(segment_time_bounds_s=(20.0, 5.0)), "segment_time_bounds_s[0]", "inverted"),
    (dict(segment_time_bounds_s=(-1.0, 5.0)), "segment_time_bounds_s[0]", "-1.0"),
    (dict(segment_time_guess_s=25.0), "segment_time_guess_s[0]", "25.0"),
    (dict(segment_time_guess_s=[9.0, 9.0]), "segment_time_guess_s", "3 values"),
    (dict(segment_time_bounds_s=[(5.0, 20.0)] * 2), "segment_time_bounds_s", "3 pairs"),
    (dict(segment_time_bounds_s=[(5.0, 20.0), (5.0, 9.0), (5.0, 20.0)]), "segment_time_bounds_s[1]", "284.6 m"),
    (dict(start=(0.0, 0.0)), "start", "(0.0, 0.0)"),
])
def test_bad_fields_raise_naming_field_and_value(changes, field, value):
    with pytest.raises(ValueError) as info:
        make(**changes)
    assert field in str(info.value)
    assert value in str(info.value)


def test_no_waypoints_is_one_segment():
    p = make(waypoints=[], segment_time_bounds_s=(5.0, 40.0), segment_time_guess_s=22.0)
    assert p.num_segments == 1 and p.waypoint_nodes.size == 0


def _outcome(kwargs):
    try:
        WaypointProblem(**kwargs)
    except ValueError as exc:
        return str(exc)
    return None


def test_the_array_screen_leaves_out_only_segments_that_pass(monkeypatch):
    """validate runs its per-segment checks only where the array screen says one may fail: on random
    problems whose bounds, guesses and winds sit at the edge of each check, the first error (or none) is the
    one the checks give when run on every segment."""
    import solver.problem as problem_module

    rng = np.random.default_rng(7)
    cases = []
    for _ in range(300):
        count = int(rng.integers(1, 6))
        points = rng.uniform(-600.0, 600.0, size=(count + 1, 2))
        ends = np.vstack([[0.0, 0.0], points])
        distance = np.hypot(*np.diff(ends, axis=0).T)
        wind = (0.0, 0.0) if rng.random() < 0.3 else tuple(rng.uniform(-18.0, 18.0, 2) * (rng.random() < 0.9))
        hi = distance / 30.0 * rng.uniform(0.9, 3.0, count + 1) + rng.choice([0.0, 1e-12], count + 1)
        lo = hi * rng.uniform(0.2, 1.01, count + 1)
        guess = np.where(rng.random(count + 1) < 0.03, hi * 1.5, (lo + hi) / 2)
        cases.append(dict(start=(0.0, 0.0, 0.0), target=(*points[-1], 0.0),
                          waypoints=[tuple(p) for p in points[:-1]], segment_time_guess_s=guess.tolist(),
                          segment_time_bounds_s=list(zip(lo.tolist(), hi.tolist())), nodes_per_segment=4,
                          wind_m_s=wind))
    screened = [_outcome(c) for c in cases]
    monkeypatch.setattr(problem_module, "_segments_to_check",
                        lambda ends, *args: np.arange(ends.shape[0] - 1))
    every = [_outcome(c) for c in cases]
    assert screened == every
    assert sum(o is None for o in every) > 20 and sum(o is not None for o in every) > 100
    assert any(o and "cannot be flown" in o for o in every) or any(o and "covers" in o for o in every)
