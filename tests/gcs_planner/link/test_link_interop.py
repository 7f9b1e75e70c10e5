"""gcs_planner.link against MAVSDK's MissionRawServer: the vehicle side of the mission protocol, written by others.

mavsdk 4.x is a ctypes binding of the MAVSDK C++ library (libcmavsdk.so inside the wheel; there is no separate
mavsdk_server process any more). A ``Mavsdk`` configured with ``ComponentType.AUTOPILOT`` heartbeats as an
autopilot (MAV_AUTOPILOT_GENERIC) and its server component carries the MissionRawServer plugin.
"""
from __future__ import annotations

import threading
import time
from dataclasses import replace

import pytest

from gcs_planner import link
from mavlink_mission.item import MissionItem

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw_server import MissionRawServer  # noqa: E402
from locations import MISSIONS
from loopback import free_port

from pymavlink.dialects.v20 import ardupilotmega as mavlink
pytestmark = [pytest.mark.interop, pytest.mark.timeout(60)]


class MavsdkVehicle:
    """MAVSDK as an autopilot on ``udpin://127.0.0.1:<port>``, recording what its MissionRawServer receives."""

    def __init__(self) -> None:
        self.port = free_port()
        self.url = f"udpout:127.0.0.1:{self.port}"
        self.incoming: list[tuple[object, list]] = []
        self.cleared: list[int] = []
        self._event = threading.Event()

    def __enter__(self) -> MavsdkVehicle:
        config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.AUTOPILOT)
        self.sdk = mavsdk.Mavsdk(config)
        result = self.sdk.add_any_connection(f"udpin://127.0.0.1:{self.port}")
        assert result == mavsdk.ConnectionResult.SUCCESS, result
        self.server = MissionRawServer(self.sdk.server_component())
        self.server.subscribe_incoming_mission(self._on_mission)
        self.server.subscribe_clear_all(lambda mission_type, _ud: self.cleared.append(mission_type))
        return self

    def __exit__(self, *exc: object) -> None:
        self.sdk.destroy()

    def _on_mission(self, result, plan, _user_data) -> None:
        self.incoming.append((result, list(plan.mission_items)))
        self._event.set()

    def wait_cleared(self, timeout_s: float = 5.0) -> list[int]:
        """The mission types MAVSDK reported cleared, waiting (bounded) for its callback thread."""
        deadline = time.monotonic() + timeout_s
        while not self.cleared and time.monotonic() < deadline:
            time.sleep(0.01)
        return list(self.cleared)

    def wait_mission(self, timeout_s: float = 5.0) -> list[MissionItem]:
        assert self._event.wait(timeout_s), "MissionRawServer reported no incoming mission"
        result, items = self.incoming[-1]
        assert result.name == "SUCCESS", result
        return [MissionItem(seq=i.seq, frame=i.frame, command=i.command, current=i.current,
                            autocontinue=i.autocontinue, param1=i.param1, param2=i.param2, param3=i.param3,
                            param4=i.param4, x=i.x, y=i.y, z=i.z, mission_type=i.mission_type) for i in items]


def _realistic_mission() -> list[MissionItem]:
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items = [
        MissionItem(0, rel, mavlink.MAV_CMD_NAV_TAKEOFF, current=1, param1=15.0, param4=float("nan"),
                    x=473977418, y=85455939, z=40.0),
        MissionItem(1, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_CHANGE_SPEED, param1=0.0, param2=22.5,
                    param3=-1.0),
    ]
    for k in range(12):
        items.append(MissionItem(len(items), rel, mavlink.MAV_CMD_NAV_WAYPOINT, param2=5.0,
                                 x=473977418 + 1031 * k, y=85455939 + 977 * (k % 3), z=60.0 + 0.5 * k))
    items.append(MissionItem(len(items), rel, mavlink.MAV_CMD_NAV_LOITER_TIME, param1=30.0, param3=-80.0,
                             x=473990000, y=85460000, z=70.0))
    items.append(MissionItem(len(items), mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_JUMP, param1=2.0,
                             param2=1.0))
    items.append(MissionItem(len(items), mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_CMD_NAV_LAND,
                             param4=float("nan"), x=473977418, y=85455939, z=488.25))
    return items


def test_upload_and_verify_against_mavsdk_mission_raw_server() -> None:
    items = _realistic_mission()
    with MavsdkVehicle() as vehicle, link.connect(vehicle.url, timeout_s=10) as gcs:
        assert gcs.info.autopilot == mavlink.MAV_AUTOPILOT_GENERIC and not gcs.info.home_at_seq0
        result = gcs.upload_and_verify(items)
        received = vehicle.wait_mission()
    # what MAVSDK received, item by item, every field (current included: it stores what was sent)
    assert len(received) == len(items)
    assert link.first_difference(items, received) is None
    assert [r.current for r in received] == [i.current for i in items]
    # and what our download read back from it
    assert link.first_difference(items, result.downloaded.items) is None
    assert result.upload.requests == len(items) and result.upload.rerequests == 0


def test_large_upload_clear_and_set_current_against_mavsdk() -> None:
    base = _realistic_mission()[2:14]
    items = [replace(base[k % len(base)], seq=k, x=base[k % len(base)].x + k) for k in range(400)]
    with MavsdkVehicle() as vehicle, link.connect(vehicle.url, timeout_s=10) as gcs:
        gcs.upload_and_verify(items)
        assert link.first_difference(items, vehicle.wait_mission()) is None
        # MAVSDK does not answer MAV_CMD_DO_SET_MISSION_CURRENT; the MISSION_SET_CURRENT fallback works
        gcs.set_current(5)
        gcs.clear_mission()
        # MAVSDK reports the clear from its own callback thread, possibly after acknowledging it
        assert vehicle.wait_cleared() == [mavlink.MAV_MISSION_TYPE_MISSION]


def test_the_fake_vehicle_of_the_link_tests_serves_mavsdk_as_ground_station() -> None:
    """Checks the test double itself: MAVSDK's own GCS side uploads to and downloads from FakeVehicle."""
    from mavsdk.plugins.mission_raw import MissionItem as RawItem
    from mavsdk.plugins.mission_raw import MissionRaw

    from test_link_fakes import FakeVehicle

    items = _realistic_mission()
    raw = [RawItem(i.seq, i.frame, i.command, i.current, i.autocontinue, i.param1, i.param2, i.param3, i.param4,
                   i.x, i.y, i.z, i.mission_type) for i in items]
    with FakeVehicle() as vehicle:
        sdk = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
        try:
            assert sdk.add_any_connection(f"udpout://127.0.0.1:{vehicle.port}") == mavsdk.ConnectionResult.SUCCESS
            system = sdk.first_autopilot(10.0)
            assert system is not None, "MAVSDK did not see the fake vehicle"
            mission_raw = MissionRaw(system)
            mission_raw.upload_mission(raw)
            back = mission_raw.download_mission()
        finally:
            sdk.destroy()
    assert link.first_difference(items, vehicle.missions[0]) is None
    assert link.first_difference(items, [MissionItem(b.seq, b.frame, b.command, b.current, b.autocontinue,
                                                     b.param1, b.param2, b.param3, b.param4, b.x, b.y, b.z,
                                                     b.mission_type) for b in back]) is None


def test_upload_optimized_mission_command_against_mavsdk(tmp_path) -> None:
    """``gcs-planner upload-optimized-mission`` end to end against MAVSDK's MissionRawServer: what MAVSDK
    received, item by item, is the timed mission the command saved."""

    from gcs_planner.cli import main
    from gcs_planner.missions import read_mission

    mission = MISSIONS / "paper_scenario2.plan"
    saved = tmp_path / "timed.plan"
    with MavsdkVehicle() as vehicle:
        assert main(["upload-optimized-mission", str(mission), "--connect", vehicle.url,
                     "--save-timed", str(saved)]) == 0
        received = vehicle.wait_mission()
    timed = read_mission(saved).items
    assert len(received) == len(timed) > len(read_mission(mission).items)
    assert link.first_difference(timed, received) is None
