"""A ground station without the vehicle's signing key is told so, not only that the vehicle timed out."""
from __future__ import annotations

import hashlib

import pytest
from pymavlink.dialects.v20 import ardupilotmega as m2

from gcs_planner.link import LinkTimeout, NoHeartbeat, connect
from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.item import MissionItem
from loopback import free_port
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

KEY = hashlib.sha256(b"wayfinder test key").digest()
WRONG = hashlib.sha256(b"not the key").digest()
HOME = EnuOrigin(-35.363261, 149.165230, 584.0)
ITEMS = [MissionItem(seq=0, frame=m2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=m2.MAV_CMD_NAV_WAYPOINT,
                     x=int((HOME.lat_deg + 0.003) * 1e7), y=int(HOME.lon_deg * 1e7), z=50.0)]


@pytest.mark.timeout(60)
def test_without_the_key_the_errors_say_the_vehicle_may_require_signing():
    """Unsigned: the vehicle's heartbeats arrive (signed) but nothing is answered: the timeout says why it may be.
    With the wrong key even the heartbeats are refused: the error says frames came signed with another key."""
    port = free_port()
    cfg = VehicleConfig(home=HOME, endpoints=(f"udpout:127.0.0.1:{port}",), speedup=20.0, signing_key=KEY)
    with SimulatedVehicle(cfg):
        with connect(f"udpin:127.0.0.1:{port}", timeout_s=5.0, ack_timeout_s=0.3, max_retries=1) as link:
            assert link.info.signs
            with pytest.raises(LinkTimeout, match="the vehicle signs its messages and may require MAVLink signing"):
                link.upload_and_verify(ITEMS)
        with pytest.raises(NoHeartbeat, match="came signed with another key or replayed: check --signing-key-file"):
            connect(f"udpin:127.0.0.1:{port}", timeout_s=1.5, signing_key=WRONG)
        with connect(f"udpin:127.0.0.1:{port}", timeout_s=5.0, signing_key=KEY) as link:
            link.upload_and_verify(ITEMS)  # with the key: answered and verified (it raises otherwise)
