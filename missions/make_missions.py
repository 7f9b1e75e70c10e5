"""Generate the example missions in this directory (QGroundControl .plan files) with the project's own writer.

    python missions/make_missions.py            # rewrites missions/*.plan

Every mission is geo-referenced at the same real open field: the ArduPilot SITL default home, the Canberra
Model Aircraft Club (CMAC) flying field, -35.363261, 149.165230, 584 m AMSL. Positions are laid out in the
local ENU frame of that home (x east, y north, metres; ``mavlink_mission.geodesy``, pymap3d WGS-84) and written as
latitude/longitude. Waypoint altitudes are relative to home (MAV_FRAME_GLOBAL_RELATIVE_ALT).

The paper's scenarios (Zheng et al., Aerospace 2024, 11, 420; ``solver.scenarios``) map onto missions as:
the start (0, 0) is home, the vehicle launches from there heading east (psi = 0, the paper's start course),
the waypoints are NAV_WAYPOINT items, the target (450, 450) is the last NAV_WAYPOINT. A mission has no place
for the paper's 45 deg target heading; ``gcs_planner.planning.runs`` plans the arrival along the last
leg instead.
"""
from __future__ import annotations

from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_planner.missions import Mission, PlanInfo, write_mission
from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.item import MissionItem
from solver.scenarios import SCENARIO1_WAYPOINTS, SCENARIO2_WAYPOINTS, TARGET

HOME = EnuOrigin(-35.363261, 149.165230, 584.0)
"""CMAC, Canberra: ArduPilot SITL's default home location (lat deg, lon deg, alt m AMSL)."""
CRUISE_SPEED_M_S = 30.0
ALTITUDE_M = 50.0
OUT_DIR = Path(__file__).resolve().parent

REL = mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT
MISSION_FRAME = mavlink2.MAV_FRAME_MISSION
SCENARIO_TARGET = TARGET[:2]


def _degE7(east_m: float, north_m: float) -> tuple[int, int]:
    lat, lon, _ = HOME.point_to_geodetic(east_m, north_m, 0.0)
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def nav(command: int, east_m: float, north_m: float, alt_m: float = ALTITUDE_M,
        params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)) -> MissionItem:
    """A positioned navigation item at ENU (east_m, north_m) metres from home, ``alt_m`` above home."""
    x, y = _degE7(east_m, north_m)
    return MissionItem(seq=0, frame=REL, command=command, param1=params[0], param2=params[1], param3=params[2],
                       param4=params[3], x=x, y=y, z=alt_m)


def waypoint(east_m: float, north_m: float, alt_m: float = ALTITUDE_M) -> MissionItem:
    """A fly-through NAV_WAYPOINT (acceptance radius 0 = the vehicle's default)."""
    return nav(mavlink2.MAV_CMD_NAV_WAYPOINT, east_m, north_m, alt_m)


def command(cmd: int, *params: float) -> MissionItem:
    """A non-positioned command item (MAV_FRAME_MISSION) with up to four params."""
    p = list(params) + [0.0] * (4 - len(params))
    return MissionItem(seq=0, frame=MISSION_FRAME, command=cmd, param1=p[0], param2=p[1], param3=p[2], param4=p[3])


def mission(items: list[MissionItem]) -> Mission:
    """A Mission at HOME with ``items`` numbered 0..N-1 and the cruise speed set."""
    numbered = [MissionItem(**{**item.__dict__, "seq": seq}) for seq, item in enumerate(items)]
    hx, hy = int(round(HOME.lat_deg * 1e7)), int(round(HOME.lon_deg * 1e7))
    home = MissionItem(seq=0, frame=mavlink2.MAV_FRAME_GLOBAL, command=mavlink2.MAV_CMD_NAV_WAYPOINT,
                       x=hx, y=hy, z=HOME.alt_m)
    info = PlanInfo(ground_station="wayfinder", firmware_type=mavlink2.MAV_AUTOPILOT_GENERIC,
                    vehicle_type=mavlink2.MAV_TYPE_FIXED_WING)
    result = Mission(items=numbered, home=home, cruise_speed=CRUISE_SPEED_M_S, hover_speed=5.0, plan_info=info)
    result.validate()
    return result


def scenario2() -> Mission:
    """The paper's scenario 2: waypoints (90, 180) and (360, 270), target (450, 450)."""
    return mission([waypoint(*p) for p in SCENARIO2_WAYPOINTS] + [waypoint(*SCENARIO_TARGET)])


def scenario1_case(index: int) -> Mission:
    """Scenario 1, case ``index`` (1-5): one waypoint of Table 2, then the target (450, 450)."""
    return mission([waypoint(*SCENARIO1_WAYPOINTS[index - 1]), waypoint(*SCENARIO_TARGET)])


def survey_lawnmower() -> Mission:
    """A field survey: takeoff (a 40 m climb on the launch heading, 8 s at 5 m/s: ~240 m east), six 400 m survey lines 80 m apart with a camera distance trigger, RTL."""
    C = mavlink2
    items = [nav(C.MAV_CMD_NAV_TAKEOFF, 240.0, 0.0, 40.0, params=(15.0, 0.0, 0.0, 0.0)),
             command(C.MAV_CMD_DO_CHANGE_SPEED, 0.0, 25.0, -1.0)]
    lines = []
    for k in range(6):
        north = 150.0 + 80.0 * k
        ends = [(-200.0, north), (200.0, north)]
        lines.append(ends if k % 2 == 0 else ends[::-1])
    items.append(waypoint(*lines[0][0], 80.0))
    items.append(command(C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 40.0, 0.0, 1.0))
    for k, (a, b) in enumerate(lines):
        if k > 0:
            items.append(waypoint(*a, 80.0))
        items.append(waypoint(*b, 80.0))
    items.append(command(C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 0.0))
    items.append(MissionItem(seq=0, frame=REL, command=C.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    return mission(items)


def perimeter_patrol() -> Mission:
    """A perimeter patrol: a six-corner boundary flown three times (DO_JUMP back, repeat 2), then RTL."""
    C = mavlink2
    corners = [(0.0, 300.0), (300.0, 450.0), (600.0, 300.0), (600.0, -100.0), (300.0, -250.0), (0.0, -100.0)]
    items = [waypoint(*p, 70.0) for p in corners]
    items.append(command(C.MAV_CMD_DO_JUMP, 0.0, 2.0))
    items.append(MissionItem(seq=0, frame=REL, command=C.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    return mission(items)


def takeoff_loiter_land() -> Mission:
    """Takeoff, an inspection run, two loiter turns over a point of interest, a return run, landing."""
    C = mavlink2
    items = [
        nav(C.MAV_CMD_NAV_TAKEOFF, 240.0, 0.0, 40.0, params=(15.0, 0.0, 0.0, 0.0)),
        waypoint(450.0, 120.0, 80.0),
        waypoint(500.0, 400.0, 80.0),
        waypoint(300.0, 600.0, 80.0),
        nav(C.MAV_CMD_NAV_LOITER_TURNS, 100.0, 700.0, 80.0, params=(2.0, 0.0, 80.0, 0.0)),
        waypoint(-150.0, 500.0, 60.0),
        waypoint(-250.0, 200.0, 40.0),
        waypoint(-150.0, 0.0, 20.0),
        nav(C.MAV_CMD_NAV_LAND, 200.0, 0.0, 0.0),
    ]
    return mission(items)


def all_missions() -> dict[str, Mission]:
    """File name -> mission, every example shipped."""
    out = {"paper_scenario2.plan": scenario2()}
    for k in range(1, 6):
        out[f"paper_scenario1_case{k}.plan"] = scenario1_case(k)
    out["survey_lawnmower.plan"] = survey_lawnmower()
    out["perimeter_patrol.plan"] = perimeter_patrol()
    out["takeoff_loiter_land.plan"] = takeoff_loiter_land()
    return out


def main() -> None:
    for name, m in all_missions().items():
        write_mission(m, OUT_DIR / name)
        print(f"wrote {name}: {len(m.items)} items")


if __name__ == "__main__":
    main()
