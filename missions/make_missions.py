"""Generate the example missions in this directory with the project's own writer (or, for the few files whose
quirks the writer does not produce, as exact text).

    python missions/make_missions.py            # rewrites every mission file listed by all_missions()

Formats: QGroundControl ``.plan`` (written by ``gcs_planner.missions.write_mission``), ``QGC WPL 110``
``.waypoints``/``.txt`` (Mission Planner's home row, or none), and three files emitted as text because they
carry what real-world files carry and our writer never writes: CRLF line ends, a missing final newline, and
``//`` comments in a hand-written PX4-style ``.plan`` (``file_texts``). The test suite checks that every
committed file is exactly what this script writes and reads back as the mission built here.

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

import math
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_planner.missions import Mission, PlanInfo, write_mission
from gcs_planner.missions.wpl_file import format_wpl
from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.item import MissionItem, format_position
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


def numbered(items: list[MissionItem], mission_type: int | None = None) -> list[MissionItem]:
    """``items`` renumbered 0..N-1 (and given ``mission_type`` when set)."""
    extra = {} if mission_type is None else {"mission_type": mission_type}
    return [MissionItem(**{**item.__dict__, "seq": seq, **extra}) for seq, item in enumerate(items)]


def home_item() -> MissionItem:
    """HOME as a mission's home position (NAV_WAYPOINT in MAV_FRAME_GLOBAL, altitude AMSL)."""
    hx, hy = int(round(HOME.lat_deg * 1e7)), int(round(HOME.lon_deg * 1e7))
    return MissionItem(seq=0, frame=mavlink2.MAV_FRAME_GLOBAL, command=mavlink2.MAV_CMD_NAV_WAYPOINT,
                       x=hx, y=hy, z=HOME.alt_m)


def mission(items: list[MissionItem]) -> Mission:
    """A Mission at HOME with ``items`` numbered 0..N-1 and the cruise speed set (written as a .plan)."""
    info = PlanInfo(ground_station="wayfinder", firmware_type=mavlink2.MAV_AUTOPILOT_GENERIC,
                    vehicle_type=mavlink2.MAV_TYPE_FIXED_WING)
    result = Mission(items=numbered(items), home=home_item(), cruise_speed=CRUISE_SPEED_M_S, hover_speed=5.0,
                     plan_info=info)
    result.validate()
    return result


def wpl_mission(items: list[MissionItem], with_home: bool = True) -> Mission:
    """A Mission as a QGC WPL 110 file holds it: items numbered 0..N-1, Mission Planner's home row or none, and
    nothing a .plan adds (no cruise speed, no metadata)."""
    result = Mission(items=numbered(items), home=home_item() if with_home else None)
    result.validate()
    return result


def scenario2() -> Mission:
    """The paper's scenario 2: waypoints (90, 180) and (360, 270), target (450, 450)."""
    return mission([waypoint(*p) for p in SCENARIO2_WAYPOINTS] + [waypoint(*SCENARIO_TARGET)])


def scenario1_case(index: int) -> Mission:
    """Scenario 1, case ``index`` (1-5): one waypoint of Table 2, then the target (450, 450)."""
    return mission([waypoint(*SCENARIO1_WAYPOINTS[index - 1]), waypoint(*SCENARIO_TARGET)])


def survey_lawnmower(lines_count: int = 6) -> Mission:
    """A field survey: takeoff (a 40 m climb on the launch heading, 8 s at 5 m/s: ~240 m east), ``lines_count``
    400 m survey lines 80 m apart (two waypoints each) with a camera distance trigger, RTL. The shipped file has
    six lines; 50 make the 100-waypoint survey of the item-budget floor (issue 15)."""
    C = mavlink2
    items = [nav(C.MAV_CMD_NAV_TAKEOFF, 240.0, 0.0, 40.0, params=(15.0, 0.0, 0.0, 0.0)),
             command(C.MAV_CMD_DO_CHANGE_SPEED, 0.0, 25.0, -1.0)]
    lines = []
    for k in range(lines_count):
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


def _at(command: int, east_m: float, north_m: float, alt_m: float, frame: int = REL,
        params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0), current: int = 0) -> MissionItem:
    """A positioned item in any global ``frame`` (``nav`` is the relative-altitude shorthand)."""
    x, y = _degE7(east_m, north_m)
    return MissionItem(seq=0, frame=frame, command=command, current=current, param1=params[0], param2=params[1],
                       param3=params[2], param4=params[3], x=x, y=y, z=alt_m)


def circuit() -> Mission:
    """An autotest-style circuit (QGC WPL 110 with Mission Planner's home row): a NAV_TAKEOFF without a position
    climbing to 80 m (the vehicle climbs out toward the first waypoint), five waypoints round the field with a
    descent from 90 m to 35 m into the fourth, and a NAV_LAND near home."""
    C = mavlink2
    takeoff = MissionItem(seq=0, frame=REL, command=C.MAV_CMD_NAV_TAKEOFF, param1=12.0, z=80.0)  # no x/y
    items = [takeoff,
             waypoint(120.0, 760.0, 90.0),
             waypoint(-620.0, 820.0, 90.0),
             waypoint(-860.0, -180.0, 90.0),
             waypoint(-260.0, -560.0, 35.0),
             waypoint(180.0, -380.0, 20.0),
             nav(C.MAV_CMD_NAV_LAND, 90.0, -40.0, 0.0)]
    return wpl_mission(items)


def speed_changes() -> Mission:
    """Airspeed changes mid-mission (QGC WPL 110, written with CRLF line ends): DO_CHANGE_SPEED to 11 m/s (below
    a 15 m/s minimum airspeed, so the planner raises it), then 24 m/s, then 18 m/s; each speed its own run."""
    C = mavlink2
    items = [waypoint(350.0, 300.0, 60.0),
             command(C.MAV_CMD_DO_CHANGE_SPEED, 0.0, 11.0, -1.0),
             waypoint(750.0, 120.0, 60.0),
             waypoint(900.0, -300.0, 60.0),
             command(C.MAV_CMD_DO_CHANGE_SPEED, 0.0, 24.0, -1.0),
             waypoint(400.0, -650.0, 60.0),
             command(C.MAV_CMD_DO_CHANGE_SPEED, 0.0, 18.0, -1.0),
             waypoint(-250.0, -450.0, 60.0),
             waypoint(-350.0, 150.0, 60.0)]
    return wpl_mission(items)


def loiter_to_alt() -> Mission:
    """Loiter-to-altitude (a .plan): takeoff to 40 m, a NAV_LOITER_TO_ALT climbing to 120 m (radius 80 m,
    clockwise), two waypoints, a NAV_LOITER_TO_ALT descending to 50 m (radius 70 m, counter-clockwise), a
    waypoint, then a NAV_LOITER_UNLIM: what follows it (a return waypoint, NAV_LAND) is flown only once the
    operator moves the vehicle on, so the schedule leaves it untimed."""
    C = mavlink2
    items = [MissionItem(seq=0, frame=REL, command=C.MAV_CMD_NAV_TAKEOFF, param1=12.0, z=40.0),
             waypoint(450.0, 250.0, 60.0),
             nav(C.MAV_CMD_NAV_LOITER_TO_ALT, 750.0, 600.0, 120.0, params=(0.0, 80.0, 0.0, 0.0)),
             waypoint(1000.0, 250.0, 120.0),
             waypoint(700.0, -100.0, 120.0),
             nav(C.MAV_CMD_NAV_LOITER_TO_ALT, 300.0, -250.0, 50.0, params=(0.0, -70.0, 0.0, 0.0)),
             waypoint(-50.0, -350.0, 50.0),
             nav(C.MAV_CMD_NAV_LOITER_UNLIM, -350.0, -100.0, 50.0, params=(0.0, 0.0, 60.0, 0.0)),
             waypoint(-200.0, 250.0, 40.0),
             nav(C.MAV_CMD_NAV_LAND, 100.0, 60.0, 0.0)]
    return mission(items)


def do_jump_loop() -> Mission:
    """A DO_JUMP loop in QGC WPL 110 (home row, so the file's DO_JUMP names row 2 for item 1): a positioned
    takeoff, four waypoints flown three times (DO_JUMP back to item 1, repeat 2), a DO_LAND_START, two approach
    waypoints and NAV_LAND."""
    C = mavlink2
    items = [nav(C.MAV_CMD_NAV_TAKEOFF, 220.0, 40.0, 30.0, params=(12.0, 0.0, 0.0, 0.0)),
             waypoint(620.0, 230.0, 70.0),
             waypoint(720.0, 640.0, 70.0),
             waypoint(320.0, 860.0, 70.0),
             waypoint(-60.0, 480.0, 70.0),
             command(C.MAV_CMD_DO_JUMP, 1.0, 2.0),
             nav(C.MAV_CMD_DO_LAND_START, -250.0, 220.0, 60.0),
             waypoint(-380.0, -20.0, 45.0),
             waypoint(-160.0, -170.0, 25.0),
             nav(C.MAV_CMD_NAV_LAND, 160.0, -70.0, 0.0)]
    return wpl_mission(items)


def no_home_row() -> Mission:
    """A Mission Planner file without a home row (seq 0 is a NAV_TAKEOFF, marked current; MAV_FRAME
    GLOBAL_RELATIVE_ALT_INT; no final newline): the planner's origin is the takeoff position."""
    C = mavlink2
    rel_int = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items = [_at(C.MAV_CMD_NAV_TAKEOFF, 150.0, 20.0, 40.0, frame=rel_int, params=(12.0, 0.0, 0.0, 0.0),
                 current=1),
             _at(C.MAV_CMD_NAV_WAYPOINT, 520.0, 230.0, 60.0, frame=rel_int),
             _at(C.MAV_CMD_NAV_WAYPOINT, 330.0, 580.0, 60.0, frame=rel_int),
             _at(C.MAV_CMD_NAV_WAYPOINT, -120.0, 420.0, 60.0, frame=rel_int),
             MissionItem(seq=0, frame=rel_int, command=C.MAV_CMD_NAV_RETURN_TO_LAUNCH)]
    return wpl_mission(items, with_home=False)


# ------------------------------------------------------------------ fenced missions


def _fence(zones: list[tuple[int, list[tuple[float, float]], float]]) -> list[MissionItem]:
    """Fence items, QGroundControl's upload form: per zone (command, ENU points, radius): a polygon's vertices
    each carrying the vertex count in param1, or a circle's centre with its radius in param1."""
    items = []
    for command_id, points, radius in zones:
        param1 = radius if radius else float(len(points))
        for east, north in points:
            x, y = _degE7(east, north)
            items.append(MissionItem(seq=0, frame=mavlink2.MAV_FRAME_GLOBAL, command=command_id, autocontinue=0,
                                     param1=param1, x=x, y=y, z=0.0))
    return numbered(items, mavlink2.MAV_MISSION_TYPE_FENCE)


def _rally(points: list[tuple[float, float]], alt_m: float = ALTITUDE_M) -> list[MissionItem]:
    return numbered([nav(mavlink2.MAV_CMD_NAV_RALLY_POINT, e, n, alt_m) for e, n in points],
                    mavlink2.MAV_MISSION_TYPE_RALLY)


SURVEY_L_FENCE = [(-90.0, -80.0), (100.0, -80.0), (100.0, 205.0), (470.0, 205.0), (470.0, 455.0), (-90.0, 455.0)]
"""The fenced survey's inclusion polygon (ENU m): an L, its west arm holding home, its north arm the three
survey lines with 30 m beyond their ends (25 m beyond the 5 m default margin)."""


def fenced_survey() -> Mission:
    """Three 500 m survey lines 80 m apart with hairpin turns, inside a tight L-shaped inclusion fence (30 m
    beyond the line ends, where an unfenced plan swings out about 30 m), camera trigger on the lines, a return
    leg inside the L, RTL; one rally point."""
    C = mavlink2
    lines = [((-60.0, 250.0), (440.0, 250.0)), ((440.0, 330.0), (-60.0, 330.0)), ((-60.0, 410.0), (440.0, 410.0))]
    items = [waypoint(*lines[0][0], 80.0), command(C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 40.0, 0.0, 1.0)]
    items.append(waypoint(*lines[0][1], 80.0))
    for a, b in lines[1:]:
        items += [waypoint(*a, 80.0), waypoint(*b, 80.0)]
    items += [command(C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 0.0), waypoint(0.0, 300.0, 80.0),
              command(C.MAV_CMD_NAV_RETURN_TO_LAUNCH)]  # MAV_FRAME_MISSION, as QGroundControl writes RTL
    result = mission(items)
    result.fence = _fence([(C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, SURVEY_L_FENCE, 0.0)])
    result.rally = _rally([(0.0, 100.0)])
    result.validate()
    return result


CIRCUIT_FIELD = [(-650.0, -450.0), (700.0, -450.0), (700.0, 850.0), (-650.0, 850.0)]
"""The fenced circuit's field boundary (inclusion polygon, ENU m)."""
CIRCUIT_KEEP_OUT = [(470.0, 330.0), (540.0, 330.0), (540.0, 460.0), (470.0, 460.0)]
"""A farmyard east of the drawn leg from item 1 to item 2 (43 m from it), where an unfenced plan swings 80 m east
of that leg (exclusion polygon, ENU m)."""
NO_FLY_CIRCLE = ((50.0, 695.0), 70.0)
"""A no-fly circle (centre ENU m, radius m) that the drawn leg from item 2 to item 3 crosses 45 m from its centre,
and an unfenced plan, bulging 90 m north of that leg, too."""


def fenced_circuit() -> Mission:
    """A five-waypoint circuit inside a field boundary (inclusion polygon) with a keep-out polygon that the drawn
    legs avoid but an unfenced plan's turns swing through, and a no-fly circle that a drawn leg crosses; RTL."""
    C = mavlink2
    corners = [(400.0, 100.0), (450.0, 650.0), (-350.0, 650.0), (-450.0, -100.0), (100.0, -300.0)]
    items = [waypoint(*p, 80.0) for p in corners] + [command(C.MAV_CMD_NAV_RETURN_TO_LAUNCH)]
    result = mission(items)
    (cx, cy), radius = NO_FLY_CIRCLE
    result.fence = _fence([(C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, CIRCUIT_FIELD, 0.0),
                           (C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, CIRCUIT_KEEP_OUT, 0.0),
                           (C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, [(cx, cy)], radius)])
    result.validate()
    return result


# ------------------------------------------------------------------ the hand-written PX4-style .plan

PX4_POSITIONS = {  # name -> ENU (east, north) metres from HOME
    "takeoff": (260.0, 30.0), "wp1": (650.0, 250.0), "wp2": (700.0, 650.0), "loiter": (350.0, 820.0),
    "land": (-60.0, 20.0),
    "fence0": (-400.0, -250.0), "fence1": (1000.0, -250.0), "fence2": (1000.0, 1100.0), "fence3": (-400.0, 1100.0),
    "keepout": (420.0, 430.0), "rally0": (-150.0, 350.0), "rally1": (600.0, -120.0),
}
PX4_CRUISE_SPEED_M_S = 14.0
"""Below the SwitchBlade-class 15 m/s minimum airspeed: the planner raises it and says so."""
KEEPOUT_RADIUS_M = 60.0

PX4_PLAN_TEMPLATE = """\
{
    // A PX4 fixed-wing mission written by hand (as PX4's own test missions are), with // comments,
    // which QGroundControl does not write: wayfinder reads them and writes them back without.
    "fileType": "Plan",
    "geoFence": {
        "circles": [
            // keep out of the clubhouse
            {"circle": {"center": [$keepout_lat, $keepout_lon], "radius": 60}, "inclusion": false, "version": 1}
        ],
        "polygons": [
            {
                "inclusion": true,  // stay inside the field
                "polygon": [
                    [$fence0_lat, $fence0_lon],
                    [$fence1_lat, $fence1_lon],
                    [$fence2_lat, $fence2_lon],
                    [$fence3_lat, $fence3_lon]
                ],
                "version": 1
            }
        ],
        "version": 2
    },
    "groundStation": "wayfinder",
    "mission": {
        "cruiseSpeed": 14,  // m/s
        "firmwareType": 12,  // MAV_AUTOPILOT_PX4
        "globalPlanAltitudeMode": 1,
        "hoverSpeed": 5,
        "items": [
            {
                "AMSLAltAboveTerrain": null,
                "Altitude": 40,
                "AltitudeMode": 1,
                "autoContinue": true,
                "command": 22,
                "doJumpId": 1,
                "frame": 3,
                "params": [12, 0, 0, null, $takeoff_lat, $takeoff_lon, 40],  // pitch 12 deg, climb out east
                "type": "SimpleItem"
            },
            {
                "AMSLAltAboveTerrain": null,
                "Altitude": 60,
                "AltitudeMode": 1,
                "autoContinue": true,
                "command": 16,
                "doJumpId": 2,
                "frame": 3,
                "params": [0, 0, 0, null, $wp1_lat, $wp1_lon, 60],
                "type": "SimpleItem"
            },
            {
                "autoContinue": true,
                "command": 2000,
                "doJumpId": 3,
                "frame": 2,
                "params": [0, 2, 0, 0, 0, 0, 0],  // IMAGE_START_CAPTURE: every 2 s until stopped
                "type": "SimpleItem"
            },
            {
                "AMSLAltAboveTerrain": null,
                "Altitude": 60,
                "AltitudeMode": 1,
                "autoContinue": true,
                "command": 16,
                "doJumpId": 4,
                "frame": 3,
                "params": [0, 0, 0, null, $wp2_lat, $wp2_lon, 60],
                "type": "SimpleItem"
            },
            {
                "autoContinue": true,
                "command": 2001,
                "doJumpId": 5,
                "frame": 2,
                "params": [0, 0, 0, 0, 0, 0, 0],  // IMAGE_STOP_CAPTURE
                "type": "SimpleItem"
            },
            {
                "AMSLAltAboveTerrain": null,
                "Altitude": 90,
                "AltitudeMode": 1,
                "autoContinue": true,
                "command": 31,
                "doJumpId": 6,
                "frame": 3,
                "params": [0, 80, 0, null, $loiter_lat, $loiter_lon, 90],  // LOITER_TO_ALT: radius 80 m, clockwise
                "type": "SimpleItem"
            },
            {
                "AMSLAltAboveTerrain": null,
                "Altitude": 0,
                "AltitudeMode": 1,
                "autoContinue": true,
                "command": 21,
                "doJumpId": 7,
                "frame": 3,
                "params": [0, 0, 0, null, $land_lat, $land_lon, 0],
                "type": "SimpleItem"
            }
        ],
        "plannedHomePosition": [$home_lat, $home_lon, 584],
        "vehicleType": 1,  // MAV_TYPE_FIXED_WING
        "version": 2
    },
    "rallyPoints": {
        "points": [
            [$rally0_lat, $rally0_lon, 50],  // north-west of the strip
            [$rally1_lat, $rally1_lon, 50]
        ],
        "version": 2
    },
    "version": 1
}
"""


def px4_plan_text() -> str:
    """The hand-written PX4-style .plan (with ``//`` comments), positions filled in from ``PX4_POSITIONS``."""
    from string import Template

    values = {"home_lat": format_position(home_item().x, REL), "home_lon": format_position(home_item().y, REL)}
    for name, (east, north) in PX4_POSITIONS.items():
        x, y = _degE7(east, north)
        values[f"{name}_lat"], values[f"{name}_lon"] = format_position(x, REL), format_position(y, REL)
    return Template(PX4_PLAN_TEMPLATE).substitute(values)


def px4_fixed_wing() -> Mission:
    """What ``px4_plan_text`` holds, built item by item (the test compares the two): PX4 fixed-wing, takeoff,
    two waypoints with image capture between them, a LOITER_TO_ALT climb, NAV_LAND; a fence (an inclusion polygon
    and a keep-out circle) and two rally points."""
    C = mavlink2
    nan = math.nan
    P = PX4_POSITIONS
    items = [nav(C.MAV_CMD_NAV_TAKEOFF, *P["takeoff"], 40.0, params=(12.0, 0.0, 0.0, nan)),
             nav(C.MAV_CMD_NAV_WAYPOINT, *P["wp1"], 60.0, params=(0.0, 0.0, 0.0, nan)),
             command(C.MAV_CMD_IMAGE_START_CAPTURE, 0.0, 2.0),
             nav(C.MAV_CMD_NAV_WAYPOINT, *P["wp2"], 60.0, params=(0.0, 0.0, 0.0, nan)),
             command(C.MAV_CMD_IMAGE_STOP_CAPTURE),
             nav(C.MAV_CMD_NAV_LOITER_TO_ALT, *P["loiter"], 90.0, params=(0.0, 80.0, 0.0, nan)),
             nav(C.MAV_CMD_NAV_LAND, *P["land"], 0.0, params=(0.0, 0.0, 0.0, nan))]

    def fence_item(command_id: int, name: str, param1: float) -> MissionItem:
        x, y = _degE7(*P[name])
        return MissionItem(seq=0, frame=C.MAV_FRAME_GLOBAL, command=command_id, autocontinue=0, param1=param1,
                           x=x, y=y, z=0.0)

    fence = [fence_item(C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, f"fence{k}", 4.0) for k in range(4)]
    fence.append(fence_item(C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, "keepout", KEEPOUT_RADIUS_M))
    rally = [nav(C.MAV_CMD_NAV_RALLY_POINT, *P[name], 50.0) for name in ("rally0", "rally1")]
    info = PlanInfo(ground_station="wayfinder", firmware_type=C.MAV_AUTOPILOT_PX4,
                    vehicle_type=C.MAV_TYPE_FIXED_WING, global_plan_altitude_mode=1)
    result = Mission(items=numbered(items), home=home_item(), fence=numbered(fence, C.MAV_MISSION_TYPE_FENCE),
                     rally=numbered(rally, C.MAV_MISSION_TYPE_RALLY), cruise_speed=PX4_CRUISE_SPEED_M_S,
                     hover_speed=5.0, plan_info=info)
    result.validate()
    return result


def all_missions() -> dict[str, Mission]:
    """File name -> mission, every example shipped."""
    out = {"paper_scenario2.plan": scenario2()}
    for k in range(1, 6):
        out[f"paper_scenario1_case{k}.plan"] = scenario1_case(k)
    out["survey_lawnmower.plan"] = survey_lawnmower()
    out["perimeter_patrol.plan"] = perimeter_patrol()
    out["takeoff_loiter_land.plan"] = takeoff_loiter_land()
    out["circuit.waypoints"] = circuit()
    out["speed_changes.txt"] = speed_changes()
    out["loiter_to_alt.plan"] = loiter_to_alt()
    out["do_jump_loop.waypoints"] = do_jump_loop()
    out["no_home_row.txt"] = no_home_row()
    out["px4_fixed_wing.plan"] = px4_fixed_wing()
    out["fenced_survey.plan"] = fenced_survey()
    out["fenced_circuit.plan"] = fenced_circuit()
    return out


def file_texts() -> dict[str, str]:
    """File name -> exact text, for the files written as text rather than by ``write_mission`` (each reads back
    as ``all_missions()[name]``)."""
    return {
        "speed_changes.txt": format_wpl(speed_changes()).replace("\n", "\r\n"),  # CRLF, as Windows tools write
        "no_home_row.txt": format_wpl(no_home_row()).rstrip("\n"),  # no final newline
        "px4_fixed_wing.plan": px4_plan_text(),  # // comments
    }


def main() -> None:
    texts = file_texts()
    for name, m in all_missions().items():
        if name in texts:
            (OUT_DIR / name).write_bytes(texts[name].encode())  # bytes: CRLF and the missing newline kept
        else:
            write_mission(m, OUT_DIR / name)
        print(f"wrote {name}: {len(m.items)} items")


if __name__ == "__main__":
    main()
