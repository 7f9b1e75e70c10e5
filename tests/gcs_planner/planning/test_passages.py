"""How the autopilot flies unplanned items: checked against a vehicle stepped here along the same rules."""
import math

import numpy as np
import pytest

from gcs_planner.planning.passages import (
    Circle,
    GoTo,
    Loiter,
    Takeoff,
    fly_passage,
    heading_exit_angle,
    turn_then_straight,
)

V = 30.0
R = 30.0  # V^2 / a at 30 m/s^2
DS = 0.01  # m per step of the stepped vehicle


def stepped_turn_then_straight(start, course, aim, radius):
    """Length (m) of the path of a vehicle that turns at ``radius`` toward ``aim`` until it points at it, then
    flies straight: stepped in 1 cm arcs (not the tangent construction under test)."""
    x, y, psi = float(start[0]), float(start[1]), float(course)
    turned = 0.0
    for _ in range(int(2 * math.pi * radius / DS) + 2):
        bearing = math.atan2(aim[1] - y, aim[0] - x)
        error = math.remainder(bearing - psi, 2 * math.pi)
        if abs(error) < DS / radius:
            break
        side = 1.0 if error > 0 else -1.0
        psi += side * DS / radius
        x += DS * math.cos(psi)
        y += DS * math.sin(psi)
        turned += DS
    return turned, math.dist((x, y), aim)


@pytest.mark.parametrize("aim", [(500.0, 0.0), (0.0, 400.0), (-300.0, 50.0), (-200.0, -300.0), (80.0, -20.0)])
def test_turn_then_straight_matches_a_stepped_turn(aim):
    approach = turn_then_straight((0.0, 0.0), 0.0, aim, R)
    turned, straight = stepped_turn_then_straight((0.0, 0.0), 0.0, aim, R)
    assert approach.turn_m == pytest.approx(turned, abs=0.05)
    assert approach.straight_m == pytest.approx(straight, abs=0.05)
    assert approach.course_rad == pytest.approx(math.atan2(aim[1] - approach.line_start[1],
                                                           aim[0] - approach.line_start[0]))


def test_turn_then_straight_without_a_course_or_into_the_turn_circle_is_the_straight_line():
    assert turn_then_straight((0.0, 0.0), None, (300.0, 400.0), R).straight_m == pytest.approx(500.0)
    inside = turn_then_straight((0.0, 0.0), 0.0, (0.0, 20.0), R)  # inside the left turn circle (centre (0, 30))
    assert (inside.turn_m, inside.straight_m) == (0.0, pytest.approx(20.0))


def test_takeoff_climbs_out_straight_on_its_course_or_toward_its_position():
    on_heading = fly_passage(Takeoff(climb_s=10.0), (0.0, 0.0), math.pi / 2, V)
    assert on_heading.leave_xy == pytest.approx((0.0, 300.0)) and on_heading.reach_s == on_heading.leave_s == 10.0
    toward = fly_passage(Takeoff(climb_s=10.0, toward_xy=(100.0, 0.0)), (0.0, 0.0), math.pi / 2, V)
    assert toward.leave_xy == pytest.approx((300.0, 0.0)) and toward.leave_course_rad == pytest.approx(0.0)
    launched = fly_passage(Takeoff(climb_s=2.0, launch_xy=(50.0, 50.0)), None, 0.0, V)
    assert launched.leave_xy == pytest.approx((110.0, 50.0))


def stepped_loiter_exit(circle, start_angle, target, tolerance_deg=10.0):
    """Polar angle where a vehicle circling from ``start_angle`` first has its course within the tolerance of
    the bearing to ``target``: stepped by 0.01 deg."""
    angle = start_angle
    for _ in range(36001):
        x = circle.center[0] + circle.radius_m * math.cos(angle)
        y = circle.center[1] + circle.radius_m * math.sin(angle)
        course = angle + circle.direction * math.pi / 2
        bearing = math.atan2(target[1] - y, target[0] - x)
        if abs(math.remainder(bearing - course, 2 * math.pi)) <= math.radians(tolerance_deg):
            return angle
        angle += circle.direction * math.radians(0.01)
    raise AssertionError("never lined up")


@pytest.mark.parametrize("direction", [1, -1])
@pytest.mark.parametrize("target", [(1000.0, 0.0), (0.0, -700.0), (-400.0, 300.0)])
def test_heading_exit_is_where_the_course_first_points_at_the_next_waypoint(direction, target):
    circle = Circle((0.0, 0.0), 60.0, direction)
    for start in (0.0, 2.0, -2.5):
        got = heading_exit_angle(circle, start, target)
        want = stepped_loiter_exit(circle, start, target)
        assert abs(math.remainder(got - want, 2 * math.pi)) < math.radians(0.3)
        assert direction * (got - start) >= -1e-9  # only ever further on in the circle's direction


def test_heading_exit_is_immediate_when_the_next_waypoint_is_inside_the_circle():
    circle = Circle((0.0, 0.0), 60.0, -1)
    assert heading_exit_angle(circle, 1.0, (10.0, 20.0)) == 1.0


def test_loiter_is_joined_radially_held_and_left_on_its_tangent():
    """From 500 m east heading west (at the centre: no turn), a clockwise 60 m circle is joined after 440 m;
    60 s at 30 m/s is 30 rad of arc; the exit then points at the next waypoint."""
    circle = Circle((0.0, 0.0), 60.0, -1)
    motion = Loiter(circle=circle, hold_s=60.0, exit_on_heading=True, next_xy=(0.0, 1000.0))
    passage = fly_passage(motion, (500.0, 0.0), math.pi, V, R)
    assert passage.reach_s == pytest.approx(440.0 / V)
    done = 0.0 - V * 60.0 / 60.0  # clockwise from the join point at angle 0
    exit_angle = stepped_loiter_exit(circle, done, (0.0, 1000.0))
    arc_s = abs(exit_angle - done) * 60.0 / V
    assert passage.leave_s == pytest.approx(440.0 / V + 60.0 + arc_s, abs=0.02)
    x, y = passage.leave_xy
    assert math.hypot(x, y) == pytest.approx(60.0)
    bearing = math.atan2(1000.0 - y, 0.0 - x)
    assert abs(math.remainder(bearing - passage.leave_course_rad, 2 * math.pi)) <= math.radians(10.0) + 1e-6
    px4 = fly_passage(Loiter(circle=circle, hold_s=60.0, exit_on_heading=False, next_xy=(0.0, 1000.0)),
                      (500.0, 0.0), math.pi, V, R)
    assert px4.leave_s == pytest.approx(440.0 / V + 60.0)  # PX4 leaves where the time is up
    assert px4.leave_xy == pytest.approx((60.0 * math.cos(done), 60.0 * math.sin(done)))


def test_unending_loiter_and_final_items_leave_nothing_later_a_time():
    forever = fly_passage(Loiter(Circle((0.0, 0.0), 60.0, -1), None, True, None), (300.0, 0.0), math.pi, V, R)
    assert forever.leave_s is None and forever.reach_s == pytest.approx(240.0 / V)
    land = fly_passage(GoTo((0.0, 600.0), reach_radius_m=5.0, final=True), (0.0, 0.0), math.pi / 2, V, R)
    assert land.leave_s is None and land.reach_s == pytest.approx(595.0 / V)


def test_a_goto_behind_the_vehicle_turns_first():
    ahead = fly_passage(GoTo((0.0, 0.0)), (600.0, 0.0), math.pi, V, R).reach_s
    behind = fly_passage(GoTo((0.0, 0.0)), (600.0, 0.0), 0.0, V, R).reach_s
    turned, straight = stepped_turn_then_straight((600.0, 0.0), 0.0, (0.0, 0.0), R)
    assert ahead == pytest.approx(600.0 / V)
    assert behind == pytest.approx((turned + straight) / V, abs=0.01) and behind > ahead + math.pi * R / V - 1.0
    assert np.isfinite(behind)
