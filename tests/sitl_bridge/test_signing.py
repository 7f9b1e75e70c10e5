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


def _signed_frame(msg, key=KEY, system=255):
    """The bytes of ``msg`` signed now with ``key``, as a ground station would send them (a capture)."""
    from mavlink_mission.connection import Codec
    from mavlink_mission.signing import signing_timestamp_now

    frames = []

    class Sink:
        def write(self, data):
            frames.append(bytes(data))

    codec = Codec(Sink(), srcSystem=system, srcComponent=190)
    codec.signing.secret_key, codec.signing.sign_outgoing, codec.signing.link_id = key, True, 3
    codec.signing.timestamp = signing_timestamp_now()
    codec.send(msg)
    return frames[-1]


def _arm(on: bool):
    return m2.MAVLink_command_long_message(1, 1, m2.MAV_CMD_COMPONENT_ARM_DISARM, 0, float(on), 0, 0, 0, 0, 0, 0)


def _send_raw(port, data):
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(data, ("127.0.0.1", port))


def _wait(condition, timeout=3.0):
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not condition():
        time.sleep(0.01)
    return condition()


def test_a_captured_signed_command_replayed_on_either_endpoint_or_after_a_restart_is_refused():
    cfg = VehicleConfig(home=HOME, endpoints=("udpin:127.0.0.1:0", "udpin:127.0.0.1:0"), speedup=20.0,
                        signing_key=KEY)
    with SimulatedVehicle(cfg) as vehicle:
        first, second = vehicle.local_ports
        arm = _signed_frame(_arm(True))  # what a listener on the radio captures
        _send_raw(first, arm)
        assert _wait(lambda: vehicle.armed)
        _send_raw(first, _signed_frame(_arm(False)))
        assert _wait(lambda: not vehicle.armed)
        refused = vehicle.bad_frames
        _send_raw(first, arm)  # replay, same endpoint
        _send_raw(second, arm)  # replay, the other endpoint
        assert _wait(lambda: vehicle.bad_frames >= refused + 2)
        assert not vehicle.armed and vehicle.replay_guard.refused >= 2
    with SimulatedVehicle(cfg) as restarted:
        _send_raw(restarted.local_ports[0], arm)  # replay after a restart from scratch
        assert _wait(lambda: restarted.bad_frames >= 1)
        assert not restarted.armed
        _send_raw(restarted.local_ports[1], _signed_frame(_arm(True)))  # a fresh signed command
        assert _wait(lambda: restarted.armed)


def test_a_forged_frame_with_the_largest_timestamp_does_not_lock_the_ground_station_out():
    from mavlink_mission.connection import Codec

    forged = []

    class Sink:
        def write(self, data):
            forged.append(bytes(data))

    forger = Codec(Sink(), srcSystem=255, srcComponent=190)
    forger.signing.secret_key, forger.signing.sign_outgoing, forger.signing.link_id = WRONG, True, 3
    forger.signing.timestamp = 2**48 - 1
    forger.send(_arm(True))
    cfg = VehicleConfig(home=HOME, endpoints=("udpin:127.0.0.1:0",), speedup=20.0, signing_key=KEY)
    with SimulatedVehicle(cfg) as vehicle:
        _send_raw(vehicle.local_ports[0], forged[-1])
        assert _wait(lambda: vehicle.bad_frames >= 1) and not vehicle.armed
        _send_raw(vehicle.local_ports[0], _signed_frame(_arm(True)))  # the real ground station, same stream
        assert _wait(lambda: vehicle.armed)

