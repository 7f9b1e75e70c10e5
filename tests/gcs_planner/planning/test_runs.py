"""Mission -> WaypointProblem: runs, start states, exact targets, speeds, time bounds, refusals."""
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as m2

from mavlink_mission.geodesy import EnuOrigin
from gcs_planner.missions import Mission
from mavlink_mission.item import MissionItem
from gcs_planner.missions import read_mission
from gcs_planner.planning import PlanningError
from gcs_planner.planning.geodesy import geodetic_to_xy, item_xy, xy_to_geodetic
from gcs_planner.planning.runs import MIN_SEPARATION_M, route_mission, speeds_in_effect, TIME_MARGIN_S
from gcs_planner.planning import plan_mission, solve_run
import solver as solver_package
from solver import solve
from locations import over_shape, own_or_real
from gcs_planner.planning import PlanningOptions, VehicleStart

HOME = EnuOrigin(47.397742, 8.545594, 488.0)


def home_item(origin=HOME):
    return MissionItem(seq=0, frame=m2.MAV_FRAME_GLOBAL, command=m2.MAV_CMD_NAV_WAYPOINT,
                       x=round(origin.lat_deg * 1e7), y=round(origin.lon_deg * 1e7), z=origin.alt_m)


def waypoint_at(seq, east, north, alt=50.0, command=m2.MAV_CMD_NAV_WAYPOINT, frame=m2.MAV_FRAME_GLOBAL_RELATIVE_ALT):
    lat, lon = xy_to_geodetic(np.array([east], float), np.array([north], float), HOME)
    return MissionItem(seq=seq, frame=frame, command=command, x=round(float(lat[0]) * 1e7),
                       y=round(float(lon[0]) * 1e7), z=alt)


def do_item(seq, command, p1=0.0, p2=0.0, p3=0.0):
    return MissionItem(seq=seq, frame=m2.MAV_FRAME_MISSION, command=command, param1=p1, param2=p2, param3=p3)


def mission_of(items, **kw):
    items = [item.__class__(**{**item.__dict__, "seq": i}) for i, item in enumerate(items)]
    return Mission(items=items, home=home_item(), **kw)


def test_enu_round_trip_is_exact_to_micrometres():
    east = np.array([0.0, 1234.5, -8000.0, 15.0])
    north = np.array([0.0, -333.0, 6000.0, 9000.0])
    lat, lon = xy_to_geodetic(east, north, HOME)
    back = np.array([geodetic_to_xy(a, b, HOME) for a, b in zip(lat, lon)])
    assert np.max(np.abs(back - np.column_stack([east, north]))) < 1e-5
    far = np.array([50_000.0, -35_000.0]), np.array([-20_000.0, 50_000.0])
    lat, lon = xy_to_geodetic(*far, HOME)
    back = np.array([geodetic_to_xy(a, b, HOME) for a, b in zip(lat, lon)])
    assert np.max(np.abs(back - np.column_stack(far))) < 1e-3  # 50 km: a millimetre, the degE7 rounding a centimetre


@over_shape("circuit")
def test_circuit_is_one_run_after_the_takeoff_climb_out_with_exact_target(path):
    mission = read_mission(path)
    (run,) = route_mission(mission).runs
    assert run.waypoint_items == (1, 2, 3, 4, 5)
    # TAKEOFF (0) to 80 m without a position: climb out from home toward the first waypoint (no course known)
    # at 30 m/s for 80 m / 5 m/s = 16 s, 480 m; the run starts there, on that course
    assert mission.items[0].command == m2.MAV_CMD_NAV_TAKEOFF and mission.items[0].z == 80.0
    assert run.start_item == 0 and "climb-out" in run.start_label
    p = run.problem
    origin = run.origin
    assert (origin.lat_deg, origin.lon_deg) == (mission.home.x / 1e7, mission.home.y / 1e7)
    first = item_xy(mission.items[1], origin)
    course = math.atan2(first[1], first[0])
    assert p.start == pytest.approx((480.0 * math.cos(course), 480.0 * math.sin(course), course), abs=1e-6)
    # the target is the last waypoint, appended as an exact waypoint; the soft target lies beyond it
    target = item_xy(mission.items[5], origin)
    assert p.waypoints[-1] == pytest.approx(target)
    last_leg = math.atan2(target[1] - p.waypoints[-2][1], target[0] - p.waypoints[-2][0])
    assert p.target[2] == pytest.approx(last_leg)
    assert math.dist(p.target[:2], target) == pytest.approx(run.extension_m)
    solution = solve_run(run)
    node = solution.states[run.last_waypoint_node, :2]
    assert math.dist(node, target) < 0.01
    assert solution.waypoint_errors_m.max() < 0.01


@over_shape("circuit")
def test_time_bounds_and_node_spacing_from_geometry(path):
    run = route_mission(read_mission(path)).runs[0]
    p = run.problem
    ends = p.segment_endpoints
    straight = np.hypot(*np.diff(ends, axis=0).T) / p.speed_m_s
    bounds = p.time_bounds
    assert bounds[:, 0] == pytest.approx(straight)
    full_turn = 2 * math.pi * p.speed_m_s / p.accel_limit_m_s2
    assert bounds[:, 1] == pytest.approx(straight + full_turn + TIME_MARGIN_S)
    assert np.all(p.time_guess / p.nodes_per_segment <= 0.1 + 1e-12)
    assert p.time_guess.max() / p.nodes_per_segment > 0.09  # not needlessly fine either


@over_shape("do_jump")
def test_do_jump_and_land_start_split_runs(path):
    mission = read_mission(path)
    runs = route_mission(mission).runs
    assert [r.waypoint_items for r in runs] == [(1, 2, 3, 4), own_or_real(path, own=(7, 8), real=(7, 8, 9))]
    assert runs[0].start_item == 0  # the takeoff position
    assert runs[1].start_item == 4  # after the DO_JUMP loop the vehicle continues from item 4
    # continuing after a split: the start course is the previous run's final course
    assert runs[1].problem.start[2] == pytest.approx(runs[0].problem.target[2])


@over_shape("speeds")
def test_speeds_from_do_change_speed_items(path):
    mission = read_mission(path)
    # the vehicle's airspeed range is given wide here: every speed the mission asks for is planned as asked
    runs = route_mission(mission, PlanningOptions(airspeed_range_m_s=(5.0, 50.0))).runs
    assert [(r.waypoint_items, r.speed_m_s) for r in runs] == own_or_real(
        path, own=[((0,), 30.0), ((2, 3), 11.0), ((5,), 24.0), ((7, 8), 18.0)],
        real=[((0,), 30.0), ((2,), 10.0), ((4,), 20.0), ((6, 7), 15.0)])
    # named as the file numbers it: the WPL home row is 0, so Mission.items[1] is item 2
    assert runs[1].speed_source == "DO_CHANGE_SPEED item 2"
    assert all(r.problem.speed_m_s == r.speed_m_s for r in runs)


@over_shape("speeds")
def test_speeds_the_vehicle_cannot_hold_are_planned_at_its_limit_and_said_so(path):
    mission = read_mission(path)
    runs = route_mission(mission).runs  # the SwitchBlade-class default: 15-45 m/s
    assert [r.speed_m_s for r in runs] == own_or_real(path, own=[30.0, 15.0, 24.0, 18.0], real=[30.0, 15.0, 20.0, 15.0])
    asked = own_or_real(path, own=11, real=10)
    assert runs[1].speed_source == f"DO_CHANGE_SPEED item 2 asks {asked} m/s, raised to the vehicle's minimum airspeed"
    assert runs[2].speed_source == own_or_real(path, own="DO_CHANGE_SPEED item 5", real="DO_CHANGE_SPEED item 4")
    assert speeds_in_effect(mission)[2] == 15.0  # toward item 2, after the request below the minimum
    fast = route_mission(mission, PlanningOptions(speed_m_s=60.0)).runs[0]
    assert fast.speed_m_s == 45.0 and "lowered to the vehicle's maximum airspeed" in fast.speed_source
    with pytest.raises(PlanningError, match="airspeed range"):
        route_mission(mission, PlanningOptions(airspeed_range_m_s=(20.0, 10.0))).runs


@over_shape("px4_fixed_wing")
def test_speed_from_cruise_speed_and_override(path):
    mission = read_mission(path)
    cruise = own_or_real(path, own=14, real=12)
    assert mission.cruise_speed == cruise
    (run,) = route_mission(mission, PlanningOptions(airspeed_range_m_s=(10.0, 45.0))).runs
    assert run.speed_m_s == cruise and run.speed_source == "mission cruise speed"
    (run,) = route_mission(mission).runs  # below a SwitchBlade-class minimum
    assert run.speed_m_s == 15.0 and run.speed_source == f"mission cruise speed asks {cruise} m/s, raised to the " \
        "vehicle's minimum airspeed"
    (run,) = route_mission(mission, PlanningOptions(speed_m_s=22.0)).runs
    assert run.speed_m_s == 22.0
    plain = mission_of([waypoint_at(0, 300, 0), waypoint_at(0, 600, 200)])
    assert route_mission(plain).runs[0].speed_m_s == 30.0


def test_vehicle_position_and_course_replace_home():
    mission = mission_of([waypoint_at(0, 300, 300), waypoint_at(0, 600, 300)])
    lat, lon = xy_to_geodetic(np.array([-200.0]), np.array([50.0]), HOME)
    (run,) = route_mission(mission, PlanningOptions(), VehicleStart(position_deg=(float(lat[0]), float(lon[0])), course_rad=math.pi / 2)).runs
    assert run.start_label == "vehicle position"
    assert run.problem.start == pytest.approx((-200.0, 50.0, math.pi / 2), abs=1e-6)
    assert run.start_alt_m is None  # unknown: the first leg holds the first waypoint's altitude
    assert solve_run(run).waypoint_errors_m.max() < 0.01


def test_takeoff_climbs_out_on_the_known_course():
    """The vehicle's course (nose east on the ground) sets the climb-out direction, not the first waypoint."""
    takeoff = MissionItem(seq=0, frame=m2.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=m2.MAV_CMD_NAV_TAKEOFF, z=60.0)
    mission = mission_of([takeoff, waypoint_at(1, 0, 800), waypoint_at(2, 600, 800)])
    (run,) = route_mission(mission, PlanningOptions(climb_rate_m_s=4.0), VehicleStart(course_rad=0.0)).runs
    assert run.problem.start == pytest.approx((30.0 * 60.0 / 4.0, 0.0, 0.0), abs=0.01)
    plan = plan_mission(mission, PlanningOptions(climb_rate_m_s=4.0), start=VehicleStart(course_rad=0.0))
    first = plan.timed.schedule[plan.timed.new_seq[1]]
    assert first.planned_time_s > 15.0  # the 15 s climb-out comes first
    assert plan.timed.schedule[plan.timed.new_seq[0]].planned_time_s == pytest.approx(15.0)


def _takeoff_loiter_mission():
    return mission_of([
        waypoint_at(0, 100, 0, command=m2.MAV_CMD_NAV_TAKEOFF),
        waypoint_at(0, 400, 100), waypoint_at(0, 700, 0),
        waypoint_at(0, 900, 300, command=m2.MAV_CMD_NAV_LOITER_TIME),
        waypoint_at(0, 600, 600), waypoint_at(0, 300, 500),
        waypoint_at(0, 0, 0, alt=0.0, command=m2.MAV_CMD_NAV_LAND),
    ])


def test_arduplane_takeoff_ignores_its_position_and_the_run_after_a_loiter_starts_where_it_is_left():
    """ArduPlane: the takeoff climbs on the heading (east here) and ignores its lat/lon; a LOITER_TIME flies
    WP_LOITER_RAD (60 m) clockwise and is left once the course points within 10 deg at the next waypoint."""
    runs = route_mission(_takeoff_loiter_mission(), PlanningOptions(autopilot="ardupilot"),
                         VehicleStart(course_rad=0.0)).runs
    assert [(r.waypoint_items, r.start_item) for r in runs] == [((1, 2), 0), ((4, 5), 3)]
    # 50 m at 5 m/s: 10 s of climb at 30 m/s on the heading, 300 m east of home
    assert runs[0].problem.start == pytest.approx((300.0, 0.0, 0.0), abs=0.01)
    assert runs[0].start_alt_m == 50.0  # the takeoff altitude, same frame
    x, y, course = runs[1].problem.start
    center = item_xy(_takeoff_loiter_mission().items[3], HOME)
    assert math.dist((x, y), center) == pytest.approx(60.0, abs=0.01)  # on the circle
    radial = math.atan2(y - center[1], x - center[0])
    assert math.cos(course - (radial - math.pi / 2)) == pytest.approx(1.0, abs=1e-9)  # clockwise tangent
    to_next = math.atan2(600 - y, 600 - x)
    assert abs(math.remainder(to_next - course, 2 * math.pi)) <= math.radians(10.0) + 1e-6


def test_px4_takeoff_climbs_toward_its_position_and_leaves_a_loiter_where_the_time_ends():
    """PX4: the takeoff tracks toward its position; LOITER_TIME flies NAV_LOITER_RAD (80 m) and is left where
    its time is up, wherever the heading points."""
    mission = _takeoff_loiter_mission()
    runs = route_mission(mission, PlanningOptions(autopilot="px4"), VehicleStart(course_rad=math.pi / 2)).runs
    assert runs[0].problem.start[:2] == pytest.approx((300.0, 0.0), abs=0.01)  # 300 m along home -> (100, 0)
    x, y, _ = runs[1].problem.start
    center = item_xy(mission.items[3], HOME)
    assert math.dist((x, y), center) == pytest.approx(80.0, abs=0.01)


def test_mission_without_waypoints_has_no_runs():
    mission = mission_of([waypoint_at(0, 100, 0, command=m2.MAV_CMD_NAV_TAKEOFF),
                          waypoint_at(0, 0, 0, command=m2.MAV_CMD_NAV_LAND)])
    assert route_mission(mission).runs == ()


def test_close_waypoints_are_refused_naming_both_items():
    mission = mission_of([waypoint_at(0, 300, 0), waypoint_at(0, 300.4, 0.2), waypoint_at(0, 600, 100)])
    with pytest.raises(PlanningError) as info:
        route_mission(mission).runs
    assert info.value.items == (0, 1)
    assert "item 0 and item 1" in str(info.value) and f"{MIN_SEPARATION_M:g} m" in str(info.value)


def test_first_waypoint_on_home_is_refused():
    mission = mission_of([waypoint_at(0, 0.3, 0), waypoint_at(0, 300, 0)])
    with pytest.raises(PlanningError, match=r"home and item 0 are 0\.30\d m apart"):
        route_mission(mission).runs


def test_local_frame_waypoint_is_refused():
    item = MissionItem(seq=0, frame=m2.MAV_FRAME_LOCAL_NED, command=m2.MAV_CMD_NAV_WAYPOINT, x=1000, y=0, z=-50)
    with pytest.raises(PlanningError, match="item 0: ArduPlane refuses it .*MAV_FRAME_LOCAL_NED"):
        route_mission(Mission(items=[item], home=home_item())).runs
    with pytest.raises(PlanningError, match="item 0: PX4 .*refuses it .*MAV_FRAME_LOCAL_NED"):
        route_mission(Mission(items=[item], home=home_item()), PlanningOptions(autopilot="px4")).runs


def test_unconverged_solve_is_a_planning_error(monkeypatch):
    mission = mission_of([waypoint_at(0, 300, 0), waypoint_at(0, 600, 100)])
    (run,) = route_mission(mission).runs
    real_solution = solve(run.problem)
    monkeypatch.setattr(solver_package, "solve", lambda *a, **k: real_solution.__class__(
        **{**real_solution.__dict__, "converged": False, "status": "iteration limit reached"}))
    with pytest.raises(PlanningError, match=r"items 0, 1 \(from home\): .*iteration limit reached"):
        plan_mission(mission)


def test_waypoint_inside_the_turn_circle_is_reached_by_a_loop():
    """3 m abeam of a vehicle flying east at 30 m/s (turn radius 30 m): no path reaches it without looping; the
    planner finds the loop within the segment's full-turn time bound and the lateral limit."""
    mission = mission_of([waypoint_at(0, 0, 3), waypoint_at(0, 300, 3)])
    plan = plan_mission(mission, start=VehicleStart(course_rad=0.0))
    (run,), (solution,) = plan.runs, plan.solutions
    assert solution.converged and solution.waypoint_errors_m.max() < 0.01
    first = solution.segment_times[0]
    assert first > math.pi * 30.0 / 30.0  # at least half a circle of turning at 30 m/s, 30 m/s^2
    assert first <= run.problem.segment_time_bounds_s[0][1] + 1e-9
    assert np.abs(solution.controls).max() <= 30.0 + 1e-9


def test_a_takeoff_placed_at_home_climbs_out_at_the_vehicles_own_cruise_speed():
    """QGroundControl puts the takeoff where the vehicle stands; the vehicle flies its own cruise speed (30 m/s)
    until the run's speed item, whatever the .plan's cruiseSpeed (15 m/s here) says."""
    mission = mission_of([waypoint_at(0, 0, 0, alt=50.0, command=m2.MAV_CMD_NAV_TAKEOFF),
                          waypoint_at(1, 0, 800), waypoint_at(2, 600, 800)])
    mission.cruise_speed = 15.0
    (run,) = route_mission(mission, PlanningOptions(), VehicleStart(course_rad=0.0)).runs
    assert run.speed_m_s == 15.0
    assert run.problem.start == pytest.approx((30.0 * 50.0 / 5.0, 0.0, 0.0), abs=0.05)


@pytest.mark.parametrize("beyond_m", [-0.6, 0.0, 0.45])
def test_a_climb_out_that_ends_on_the_first_waypoint_is_planned(beyond_m):
    """The climb-out's ground length depends on the wind: in some wind it ends on the first waypoint. The run then
    starts on the climb-out line just before the waypoint (a campaign found 8 of 1000 survey runs refused)."""
    takeoff = MissionItem(seq=0, frame=m2.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=m2.MAV_CMD_NAV_TAKEOFF, z=60.0)
    climb = 30.0 * 60.0 / 4.0  # 450 m east at 30 m/s for 15 s
    mission = mission_of([takeoff, waypoint_at(1, climb + beyond_m, 0), waypoint_at(2, climb + 400, 300)])
    options = PlanningOptions(climb_rate_m_s=4.0)
    (run,) = route_mission(mission, options, VehicleStart(course_rad=0.0)).runs
    assert run.problem.start[:2] == pytest.approx((climb + beyond_m - 2.0, 0.0), abs=0.05)
    plan = plan_mission(mission, options, start=VehicleStart(course_rad=0.0))
    assert plan.solutions[0].converged
    times = [plan.timed.schedule[plan.timed.new_seq[i]].planned_time_s for i in (0, 1)]
    assert times[1] - times[0] == pytest.approx(2.0 / 30.0 + max(beyond_m, 0.0) / 30.0, abs=0.1)

