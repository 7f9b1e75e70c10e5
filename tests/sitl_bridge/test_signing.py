"""MAVLink 2 signing: with a key, unsigned or wrongly signed uploads and commands are ignored."""
import hashlib

import pytest
from pymavlink.dialects.v20 import common as m2

from sitl_support import HOME, command, free_port, mission_items, recv, upload
from mavlink_mission.signing import key_from_text, load_signing_key, SigningKeyError
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig, open_link

KEY = hashlib.sha256(b"wayfinder test key").digest()
WRONG = hashlib.sha256(b"not the key").digest()


def test_key_file_formats(tmp_path):
    assert key_from_text(KEY.hex().encode() + b"\n") == KEY
    assert key_from_text(KEY) == KEY
    assert key_from_text(b"wayfinder test key\n") == KEY
    empty = tmp_path / "empty"
    empty.write_bytes(b"  \n")
    with pytest.raises(SigningKeyError):
        load_signing_key(empty)
    with pytest.raises(SigningKeyError, match="cannot read"):
        load_signing_key(tmp_path / "missing")


def test_unsigned_and_wrongly_signed_ignored_signed_accepted():
    port = free_port()
    cfg = VehicleConfig(home=HOME, endpoints=(f"udpout:127.0.0.1:{port}",), speedup=20.0, signing_key=KEY)
    unsigned = open_link(f"udpin:127.0.0.1:{port}", 255, 190, None)
    try:
        with SimulatedVehicle(cfg) as vehicle:
            hb = recv(unsigned, ["HEARTBEAT"])
            assert hb is not None and hb.get_header().incompat_flags & m2.MAVLINK_IFLAG_SIGNED  # vehicle signs
            items = mission_items([(300.0, 0.0), (300.0, 300.0)])
            assert upload(unsigned, items, timeout=1.5) is None  # no MISSION_REQUEST_INT comes back
            assert command(unsigned, m2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, timeout=1.0) is None
            assert vehicle.mission_items == () and not vehicle.armed
            unsigned.setup_signing(WRONG, sign_outgoing=True)
            assert upload(unsigned, items, timeout=1.5) is None
            assert vehicle.mission_items == ()
            unsigned.setup_signing(KEY, sign_outgoing=True)
            ack = upload(unsigned, items)
            assert ack is not None and ack.type == m2.MAV_MISSION_ACCEPTED
            assert len(vehicle.mission_items) == len(items)
            assert command(unsigned, m2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == m2.MAV_RESULT_ACCEPTED
            assert vehicle.armed
            assert vehicle.bad_frames > 0
    finally:
        unsigned.close()
