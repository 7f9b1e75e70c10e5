"""Interoperability with MAVSDK (the native ``mavsdk`` 4.x binding, a MAVLink client nobody here wrote).

MAVSDK listens on a free loopback UDP port; the vehicle sends to it (udpout), as PX4/ArduPilot SITL do. Both
personalities: MAVSDK recognises each from its HEARTBEAT and drives it with that autopilot's conventions
(ArduPlane's mode numbers or PX4's main/sub modes); MissionRaw moves items as they are, so the ArduPilot upload
carries its home row and the download shows what the vehicle stores.
"""
import asyncio
import time

import pytest

from mavlink_mission.autopilots import autopilot_named
from mavlink_mission.item import item_from_message
from sitl_support import HOME, free_port, mission_items
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

mavsdk_asyncio = pytest.importorskip("mavsdk.asyncio")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync  # noqa: E402
from mavsdk.plugins.mission_raw import MissionItem  # noqa: E402

POINTS = [(300.0, 0.0), (300.0, 300.0), (0.0, 300.0)]


def raw_items(autopilot):
    """MAVSDK MissionItems identical to our MISSION_ITEM_INT waypoints (a home row first on ArduPilot)."""
    out = []
    for m in mission_items(POINTS, home_row=autopilot.home_at_seq0):
        out.append(MissionItem(seq=m.seq, frame=m.frame, command=m.command, current=1 if m.seq == 0 else 0,
                               autocontinue=m.autocontinue, param1=m.param1, param2=m.param2, param3=m.param3,
                               param4=m.param4, x=m.x, y=m.y, z=m.z, mission_type=m.mission_type))
    return out


def fields(item):
    return (item.seq, item.frame, item.command, item.autocontinue, item.param1, item.param2, item.param3,
            item.param4, item.x, item.y, item.z, item.mission_type)


def stored_fields(autopilot):
    """What a download returns: each item as the autopilot stores it, seq 0 the vehicle's home on ArduPilot."""
    messages = mission_items(POINTS, home_row=autopilot.home_at_seq0)
    stored = [autopilot.store(item_from_message(m), len(messages)) for m in messages]
    if autopilot.home_at_seq0:
        stored[0] = autopilot.home_row(round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7), HOME.alt_m)
    return [(i.seq, i.frame, i.command, i.autocontinue, i.param1, i.param2, i.param3, i.param4, i.x, i.y,
             pytest.approx(i.z, abs=1e-4), i.mission_type) for i in stored]


async def fly_with_mavsdk(port: int, autopilot) -> list:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=10.0)
        assert system is not None, "MAVSDK found no autopilot"
        mission = MissionRawAsync(system)
        action = ActionAsync(system)
        items = raw_items(autopilot)
        await asyncio.wait_for(mission.upload_mission(items), 15.0)
        downloaded = await asyncio.wait_for(mission.download_mission(), 15.0)
        assert [fields(i) for i in downloaded] == stored_fields(autopilot)
        await asyncio.wait_for(action.arm(), 10.0)
        await asyncio.wait_for(mission.start_mission(), 10.0)
        progress = []

        async def watch():
            async for p in mission.subscribe_mission_progress():
                progress.append((p.current, p.total))
                if p.current == p.total == len(items):  # MAVSDK counts the items it uploaded, home included
                    return

        await asyncio.wait_for(watch(), 20.0)
        return progress


@pytest.mark.interop
@pytest.mark.timeout(90)
@pytest.mark.parametrize("name", ["ardupilot", "px4"])
def test_mavsdk_upload_download_arm_start_progress_to_the_end(name):
    autopilot = autopilot_named(name)
    port = free_port()
    cfg = VehicleConfig(home=HOME, endpoints=(f"udpout:127.0.0.1:{port}",), speedup=20.0, autopilot=autopilot)
    started = time.monotonic()
    with SimulatedVehicle(cfg) as vehicle:
        progress = asyncio.run(fly_with_mavsdk(port, autopilot))
        first = 1 if autopilot.home_at_seq0 else 0
        assert vehicle.reached == [first, first + 1, first + 2]
    uploaded = len(POINTS) + (1 if autopilot.home_at_seq0 else 0)
    assert progress[-1] == (uploaded, uploaded)
    assert time.monotonic() - started < 60.0
