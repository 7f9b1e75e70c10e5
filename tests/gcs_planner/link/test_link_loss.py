"""Upload and verify through a loopback proxy that drops 10 % of the datagrams in each direction (seeded)."""
from __future__ import annotations

import pytest

from gcs_planner import link
from mavlink_mission.autopilots import ARDUPLANE, GENERIC
from mavlink_mission.item import MissionItem
from test_link_fakes import Behaviour, FakeVehicle, LossyUdpProxy, waypoints
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

pytestmark = pytest.mark.timeout(90)


def _jumpy_mission(n: int) -> list[MissionItem]:
    items = waypoints(n)
    jump = MissionItem(seq=n // 2, frame=mavlink2.MAV_FRAME_MISSION, command=mavlink2.MAV_CMD_DO_JUMP,
                            param1=3.0, param2=1.0)
    items[n // 2] = jump
    return items


@pytest.mark.parametrize("seed", [1])
def test_upload_of_100_items_completes_and_verifies_with_10_percent_loss(seed: int) -> None:
    items = _jumpy_mission(100)
    with FakeVehicle() as vehicle, LossyUdpProxy(vehicle.port, loss=0.1, seed=seed) as proxy:
        with link.connect(proxy.url, timeout_s=10) as gcs:
            result = gcs.upload_and_verify(items)
    expected = [GENERIC.store(item, len(items)) for item in items]
    assert link.first_difference(expected, vehicle.missions[0]) is None
    assert link.first_difference(expected, result.downloaded.items) is None
    # the proxy did drop traffic both ways, and the link recovered from it
    assert proxy.dropped["up"] >= 5 and proxy.dropped["down"] >= 5
    assert result.upload.rerequests + result.upload.item_resends + result.downloaded.item_retries > 0


def test_ardupilot_upload_with_loss_and_invalid_sequence_acks() -> None:
    items = _jumpy_mission(100)
    behaviour = Behaviour(autopilot=mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, invalid_sequence_on_duplicate=True)
    with FakeVehicle(behaviour) as vehicle, LossyUdpProxy(vehicle.port, loss=0.1, seed=3) as proxy:
        with link.connect(proxy.url, timeout_s=10) as gcs:
            result = gcs.upload_and_verify(items)
    assert result.upload.home_inserted
    assert vehicle.missions[0][items[50].seq + 1].param1 == 4.0  # DO_JUMP to item 3 is wire seq 4
    expected = [ARDUPLANE.store(item, len(items) + 1) for item in items]  # as ArduPlane stores them
    assert link.first_difference(expected, result.downloaded.items, centimetre_altitude=True) is None
