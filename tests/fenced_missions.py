"""Missions with a fence, built in the ENU plane of a home for tests: waypoints, polygon and circle zones."""
import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as m2

from gcs_planner.missions import Mission
from gcs_planner.planning.geodesy import xy_to_geodetic
from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.item import MissionItem

HOME = EnuOrigin(-35.363261, 149.165230, 584.0)
SQUARE = [(-100.0, -100.0), (600.0, -100.0), (600.0, 500.0), (-100.0, 500.0)]


def latlon(east, north):
    lat, lon = xy_to_geodetic(np.array([east], float), np.array([north], float), HOME)
    return round(float(lat[0]) * 1e7), round(float(lon[0]) * 1e7)


def waypoint(east, north):
    x, y = latlon(east, north)
    return MissionItem(seq=0, frame=m2.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=m2.MAV_CMD_NAV_WAYPOINT, x=x, y=y,
                       z=60.0)


def fence_item(command, east, north, param1):
    x, y = latlon(east, north)
    return MissionItem(seq=0, frame=m2.MAV_FRAME_GLOBAL, command=command, autocontinue=0, param1=param1, x=x, y=y,
                       mission_type=m2.MAV_MISSION_TYPE_FENCE)


def polygon(vertices, inclusion=True):
    command = m2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION if inclusion else m2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    return [fence_item(command, e, n, float(len(vertices))) for e, n in vertices]


def circle(east, north, radius, inclusion=False):
    command = m2.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION if inclusion else m2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
    return [fence_item(command, east, north, radius)]


def fenced(waypoints, fence, home=(0.0, 0.0)):
    hx, hy = latlon(*home)
    items = [MissionItem(**{**waypoint(*p).__dict__, "seq": i}) for i, p in enumerate(waypoints)]
    numbered = [MissionItem(**{**f.__dict__, "seq": i}) for i, f in enumerate(fence)]
    mission = Mission(items=items, home=MissionItem(seq=0, frame=m2.MAV_FRAME_GLOBAL, command=m2.MAV_CMD_NAV_WAYPOINT,
                                                    x=hx, y=hy, z=HOME.alt_m),
                      fence=numbered, first_number=1)
    mission.validate()
    return mission


L_SHAPE = [(-100.0, -60.0), (500.0, -60.0), (500.0, 60.0), (60.0, 60.0), (60.0, 500.0), (-100.0, 500.0)]
"""An L-shaped inclusion fence about home: a 120 m wide arm east, a 160 m wide arm north; reflex vertex (60, 60)."""
