"""gcs_planner.link against a scripted fake vehicle on loopback: the protocol, ArduPilot's home row, faults."""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest

from gcs_planner import link
from mavlink_mission.autopilots import ARDUPLANE, GENERIC, Autopilot
from gcs_planner.link.errors import (
    CommandRejected,
    ConnectionFailed,
    InvalidMissionInput,
    LinkError,
    LinkTimeout,
    MissionProtocolError,
    MissionRejected,
    NoHeartbeat,
    VerificationFailed,
)
from mavlink_mission.item import MissionItem
from loopback import free_port
from test_link_fakes import VEHICLE_HOME, Behaviour, FakeVehicle, waypoints

from pymavlink.dialects.v20 import ardupilotmega as mavlink
pytestmark = pytest.mark.timeout(60)

FAST = {"ack_timeout_s": 0.3, "item_timeout_s": 0.1}
"""Shorter timeouts for fault tests that must wait them out (the default-timeout bound is tested once)."""


def _jump(seq: int, target: int, repeat: int = 2) -> MissionItem:
    return MissionItem(seq=seq, frame=mavlink.MAV_FRAME_MISSION, command=mavlink.MAV_CMD_DO_JUMP,
                       param1=float(target), param2=float(repeat))


def _same(received: list[MissionItem], sent: list[MissionItem], model: Autopilot = GENERIC) -> bool:
    """``received`` is ``sent`` as ``model`` stores it (``current`` ignored), the verifier's comparison."""
    count = len(sent) + (1 if model.home_at_seq0 else 0)
    expected = [model.store(item, count) for item in sent]
    return link.first_difference(expected, received) is None


# ------------------------------------------------------------------------------- pure functions


def test_every_mission_result_has_a_name_from_pymavlink() -> None:
    for code, entry in mavlink.enums["MAV_MISSION_RESULT"].items():
        name, _ = link.mission_result_name(code)
        if not entry.name.endswith("ENUM_END"):
            assert name == entry.name
    assert link.mission_result_name(4)[0] == "MAV_MISSION_NO_SPACE"
    assert link.mission_result_name(200)[0] == "MAV_MISSION_RESULT(200)"


def test_home_row_and_do_jump_shift_round_trip() -> None:
    items = waypoints(3) + [_jump(3, 1)]
    wire = link.to_wire_items(items, home_at_seq0=True)
    assert [w.seq for w in wire] == [0, 1, 2, 3, 4]
    assert wire[0].command == mavlink.MAV_CMD_NAV_WAYPOINT and wire[0].x == 0
    assert wire[4].param1 == 2.0  # jump to item 1 is jump to wire seq 2
    back, home = link.from_wire_items(wire, home_at_seq0=True)
    assert back == items and home == wire[0]
    assert link.to_wire_items(items) == items  # no home row for other autopilots
    fence = [replace(i, mission_type=1) for i in waypoints(2)]
    assert link.to_wire_items(fence, mission_type=1, home_at_seq0=True) == fence  # fences have no home row


def test_items_out_of_order_or_of_another_type_are_refused() -> None:
    items = waypoints(3)
    with pytest.raises(InvalidMissionInput, match="position 1 has seq 2"):
        link.to_wire_items([items[0], items[2]])
    with pytest.raises(InvalidMissionInput, match="mission_type"):
        link.to_wire_items(items, mission_type=1)
    with pytest.raises(InvalidMissionInput, match="item 1 field x: 2147483648 does not fit int32; nothing was sent"):
        link.to_wire_items([items[0], replace(items[1], x=2**31)])
    with pytest.raises(InvalidMissionInput, match="item 2 field z: altitude nan is not a number"):
        link.to_wire_items([items[0], items[1], replace(items[2], z=float("nan"))])
    with pytest.raises(InvalidMissionInput, match="item 0 field x: latitude 95.0000000 is outside"):
        link.to_wire_items([replace(items[0], x=95 * 10**7)] + items[1:])


def test_comparison_is_exactly_as_strict_as_the_storage() -> None:
    """A read-back one storage unit off is caught in every field; one that equals the stored form passes."""
    a = waypoints(2)
    stored = [replace(i, param1=float(np.float32(i.param1)), param2=float(np.float32(i.param2)),
                      z=float(np.float32(i.z))) for i in a]
    assert link.first_difference(stored, stored) is None
    assert link.first_difference(stored, [replace(stored[0], current=0), replace(stored[1], current=1)]) is None
    one_ulp = float(np.nextafter(np.float32(stored[1].z), np.float32(1e9)))
    for field, value in [("z", one_ulp), ("x", stored[1].x + 1), ("y", stored[1].y - 1), ("param4", 0.0),
                         ("param2", float(np.nextafter(np.float32(stored[1].param2), np.float32(0.0)))),
                         ("frame", mavlink.MAV_FRAME_GLOBAL_INT), ("autocontinue", 0)]:
        d = link.first_difference(stored, [stored[0], replace(stored[1], **{field: value})])
        assert (d.seq, d.field) == (1, field), field
    # ArduPilot keeps centimetres: the same centimetre matches, the next one does not
    cm = replace(stored[1], seq=0, z=50.25)
    assert link.first_difference([cm], [replace(cm, z=float(np.float32(50.25)))], centimetre_altitude=True) is None
    d = link.first_difference([cm], [replace(cm, z=50.26)], centimetre_altitude=True)
    assert (d.seq, d.field) == (0, "z")
    assert link.first_difference(stored, stored[:1]).field == "item count"
    assert set(link.FIELD_RULES) >= {"x", "y", "z", "param1", "param2", "param3", "param4", "frame", "command"}


def test_auto_mode_per_autopilot() -> None:
    plane = link.VehicleInfo(1, 1, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_FIXED_WING)
    copter = replace(plane, mav_type=mavlink.MAV_TYPE_QUADROTOR)
    px4 = replace(plane, autopilot=mavlink.MAV_AUTOPILOT_PX4)
    generic = replace(plane, autopilot=mavlink.MAV_AUTOPILOT_GENERIC)
    assert link.auto_mode_params(plane) == (1.0, 10.0, 0.0)
    assert link.auto_mode_params(copter) == (1.0, 3.0, 0.0)
    assert link.auto_mode_params(px4) == (1.0, 4.0, 4.0)
    assert link.auto_mode_params(generic) == (float(mavlink.MAV_MODE_FLAG_AUTO_ENABLED), 0.0, 0.0)


# ------------------------------------------------------------------------------- connect


def test_connect_learns_ids_and_autopilot_and_ignores_ground_stations() -> None:
    other_gcs = FakeVehicle(Behaviour(autopilot=mavlink.MAV_AUTOPILOT_INVALID, mav_type=mavlink.MAV_TYPE_GCS),
                            system_id=7)
    with other_gcs:
        started = time.monotonic()
        with pytest.raises(NoHeartbeat, match="no vehicle heartbeat"):
            link.connect(other_gcs.url, timeout_s=0.8)
        assert time.monotonic() - started < 3
    with FakeVehicle(Behaviour(autopilot=mavlink.MAV_AUTOPILOT_PX4), system_id=42, component_id=1) as vehicle:
        with link.connect(vehicle.url, timeout_s=5) as gcs:
            assert (gcs.info.system_id, gcs.info.component_id) == (42, 1)
            assert gcs.info.is_px4 and not gcs.info.home_at_seq0
            assert gcs.info.autopilot_name == "MAV_AUTOPILOT_PX4"


@pytest.mark.parametrize("transport", ["tcp", "udpin"])
def test_other_transports(transport: str) -> None:
    listen = "tcpin:127.0.0.1:0" if transport == "tcp" else f"udpout:127.0.0.1:{free_port()}"
    items = waypoints(30)
    with FakeVehicle(listen=listen) as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        assert vehicle.url.startswith(f"{transport}:")
        gcs.upload_and_verify(items)
    assert _same(vehicle.missions[0], items)


def test_unopenable_connection_is_a_link_error() -> None:
    with pytest.raises(ConnectionFailed, match="cannot open udpin:256.0.0.1:5: "):
        link.connect("udpin:256.0.0.1:5", timeout_s=1)
    with pytest.raises(ConnectionFailed, match="cannot open /nonexistent/tty: "):
        link.connect("/nonexistent/tty", timeout_s=1)  # no such device, or no pyserial: either is one line


def test_bad_signing_key_length_is_refused() -> None:
    with pytest.raises(ValueError, match="32 bytes"):
        link.connect("udpout:127.0.0.1:9", signing_key=b"short")


# ------------------------------------------------------------------------------- protocol


def test_upload_and_verify_round_trip_with_progress() -> None:
    items = waypoints(20) + [_jump(20, 3)]
    seen: list[tuple[int, int]] = []
    with FakeVehicle() as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        stages: list[str] = []
        result = gcs.upload_and_verify(items, progress=lambda sent, total: seen.append((sent, total)),
                                       stage=stages.append)
        assert _same(vehicle.missions[0], items)
        assert _same(gcs.download_mission(), items)
    assert result.upload.items == result.upload.sent_count == 21
    assert not result.upload.home_inserted
    assert seen == [(k, 21) for k in range(1, 22)] * 2  # the upload, then the read-back (the old mission was empty)
    assert stages == ["reading the vehicle's mission", "uploading", "verifying"]
    assert _same(result.downloaded.items, items)


def test_empty_upload_is_refused_before_anything_is_sent_and_fence_upload() -> None:
    fence = [replace(i, mission_type=mavlink.MAV_MISSION_TYPE_FENCE,
                     command=mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, param1=3.0)
             for i in waypoints(3)]
    items = waypoints(4)
    with FakeVehicle() as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        gcs.upload_and_verify(items)
        gcs.upload_and_verify(fence, mission_type=mavlink.MAV_MISSION_TYPE_FENCE)
        counts_before = vehicle.received_types.count("MISSION_COUNT")
        with pytest.raises(InvalidMissionInput, match="empty mission"):
            gcs.upload_mission([])
        assert vehicle.received_types.count("MISSION_COUNT") == counts_before  # nothing went on the wire
        assert _same(gcs.download_mission(), items)  # the vehicle keeps its mission
        assert _same(gcs.download_mission(mavlink.MAV_MISSION_TYPE_FENCE), fence)
        gcs.clear_mission()  # erasing is explicit
        assert gcs.download_mission() == []


def test_legacy_mission_request_is_answered_with_mission_item_int() -> None:
    items = waypoints(5)
    with FakeVehicle(Behaviour(legacy_requests=True)) as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        result = gcs.upload_and_verify(items)
        assert "MISSION_ITEM" not in vehicle.received_types
    assert result.upload.legacy_requests == 5


def test_rerequests_and_ardupilot_invalid_sequence_mid_transfer_are_tolerated() -> None:
    items = waypoints(10)
    behaviour = Behaviour(rerequest_seqs=frozenset({2, 5, 7}), invalid_sequence_on_duplicate=True)
    with FakeVehicle(behaviour) as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        result = gcs.upload_and_verify(items)
    assert result.upload.ignored_requests == 3  # each duplicated request was answered once
    assert result.upload.rerequests == 0 and result.upload.invalid_sequence_acks == 0  # so no item went twice
    assert _same(result.downloaded.items, items)


def test_request_beyond_count_fails() -> None:
    with FakeVehicle(Behaviour(request_beyond_count=True)) as vehicle, \
            link.connect(vehicle.url, timeout_s=5) as gcs:
        with pytest.raises(MissionProtocolError, match="requested item 4 of a 4-item mission"):
            gcs.upload_mission(waypoints(4))


@pytest.mark.parametrize("result", [
    mavlink.MAV_MISSION_NO_SPACE, mavlink.MAV_MISSION_DENIED, mavlink.MAV_MISSION_ERROR,
    mavlink.MAV_MISSION_INVALID_SEQUENCE, mavlink.MAV_MISSION_OPERATION_CANCELLED,
])
def test_vehicle_refusing_the_count_is_a_named_error(result: int) -> None:
    name = mavlink.enums["MAV_MISSION_RESULT"][result].name
    behaviour = Behaviour(reject_count=result, reject_text="Mission storage full")
    with FakeVehicle(behaviour) as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        with pytest.raises(MissionRejected) as caught:
            gcs.upload_and_verify(waypoints(3))
    error = caught.value
    assert error.result_name == name and error.result == result
    assert str(error).startswith(f"vehicle rejected the mission upload: {name} (")
    assert "Mission storage full" in str(error) and "\n" not in str(error)


@pytest.mark.parametrize("result", [mavlink.MAV_MISSION_INVALID, mavlink.MAV_MISSION_INVALID_PARAM1,
                                    mavlink.MAV_MISSION_UNSUPPORTED_FRAME, mavlink.MAV_MISSION_UNSUPPORTED])
def test_vehicle_refusing_an_item_names_the_item(result: int) -> None:
    with FakeVehicle(Behaviour(reject_item=(2, result))) as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        with pytest.raises(MissionRejected, match=r"at item 2: MAV_MISSION_") as caught:
            gcs.upload_mission(waypoints(5))
    assert caught.value.seq == 2


def test_quiet_link_fails_within_the_qgc_bound() -> None:
    """Default timings: MISSION_COUNT sent 1 + 5 times, 1.5 s each, then a LinkTimeout; never a success."""
    with FakeVehicle(Behaviour(quiet_after_items=0)) as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        started = time.monotonic()
        with pytest.raises(LinkTimeout, match="after 6 attempt") as caught:
            gcs.upload_mission(waypoints(3))
        elapsed = time.monotonic() - started
    assert elapsed >= 8.5  # each of the 6 attempts waited its 1.5 s acknowledgement timeout
    assert vehicle.received_types.count("MISSION_COUNT") == 6  # and no more: the retries are bounded
    assert "MISSION_REQUEST" in str(caught.value)


def test_link_going_quiet_mid_transfer_fails() -> None:
    with FakeVehicle(Behaviour(quiet_after_items=3)) as vehicle, \
            link.connect(vehicle.url, timeout_s=5, **FAST) as gcs:
        started = time.monotonic()
        with pytest.raises(LinkTimeout):
            gcs.upload_mission(waypoints(6))
        assert time.monotonic() - started < 0.3 * 6 + 1
        assert 0 not in vehicle.missions


def test_quiet_download_fails() -> None:
    with FakeVehicle(Behaviour(quiet_after_items=0)) as vehicle, \
            link.connect(vehicle.url, timeout_s=5, **FAST) as gcs:
        with pytest.raises(LinkTimeout, match="MISSION_COUNT"):
            gcs.download_mission()
        with pytest.raises(LinkTimeout, match="MISSION_ACK"):
            gcs.clear_mission()


def test_read_back_that_differs_fails_verification_naming_item_and_field() -> None:
    def corrupt(item: MissionItem) -> MissionItem:
        return replace(item, z=item.z + 5.0) if item.seq == 4 else item

    with FakeVehicle(Behaviour(corrupt_readback=corrupt)) as vehicle, \
            link.connect(vehicle.url, timeout_s=5) as gcs:
        with pytest.raises(VerificationFailed, match=r"item 4 field z: expected 51\.0, vehicle holds 56\.0") as caught:
            gcs.upload_and_verify(waypoints(8))
    assert (caught.value.seq, caught.value.field) == (4, "z")
    # neither what was sent nor what the vehicle held before (nothing): said plainly, with its own exit code
    assert "the vehicle now holds a mission that is neither: another ground station may be uploading" \
        in str(caught.value)
    assert caught.value.holds is link.VehicleHolds.NEITHER and caught.value.exit_code == 7


def test_what_the_vehicle_holds_is_told_by_the_read_backs_alone() -> None:
    old, new = waypoints(3), waypoints(4, lat0=473990000)
    holds = link.vehicle_holds
    assert holds(new, old, new, accepted=False) is link.VehicleHolds.NEW_UNVERIFIED
    assert holds(new, old, old, accepted=True) is link.VehicleHolds.PREVIOUS  # an ACCEPTED ack is not the truth
    assert holds(new, old, new[:2] + old[2:], accepted=True) is link.VehicleHolds.NEITHER
    assert holds(new, old, None, accepted=True) is link.VehicleHolds.NEW_UNVERIFIED
    assert holds(new, old, None, accepted=False) is link.VehicleHolds.UNKNOWN
    assert {h.exit_code for h in link.VehicleHolds} == {5, 6, 7, 8}


def test_read_back_with_fewer_items_fails_verification() -> None:
    with FakeVehicle(Behaviour(readback_limit=3)) as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        with pytest.raises(VerificationFailed, match="item count: expected 4, vehicle holds 3"):
            gcs.upload_and_verify(waypoints(4))


# ------------------------------------------------------------------------------- ArduPilot


def test_ardupilot_home_at_seq0_and_do_jump_remap() -> None:
    items = waypoints(4) + [_jump(4, 1, repeat=3)] + waypoints(6)[5:]
    items = [replace(item, seq=i) for i, item in enumerate(items)]
    home = MissionItem(seq=0, frame=mavlink.MAV_FRAME_GLOBAL, command=mavlink.MAV_CMD_NAV_WAYPOINT,
                       x=473977418, y=85455939, z=488.0)
    behaviour = Behaviour(autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, invalid_sequence_on_duplicate=True)
    with FakeVehicle(behaviour) as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        assert gcs.info.home_at_seq0
        result = gcs.upload_and_verify(items, home=home)
        wire = vehicle.missions[0]
        gcs.set_current(2)
        assert vehicle.current_seq == 3
    assert result.upload.home_inserted and result.upload.sent_count == len(items) + 1
    assert wire[0] == home
    assert [w.seq for w in wire] == list(range(len(items) + 1))
    assert wire[5].command == mavlink.MAV_CMD_DO_JUMP and wire[5].param1 == 2.0 and wire[5].param2 == 3.0
    assert _same(result.downloaded.items, items, ARDUPLANE)  # stripped and shifted back, as ArduPlane stores them
    assert result.downloaded.home.x == VEHICLE_HOME.x  # the vehicle's own home, not what we sent


def test_ardupilot_placeholder_home_when_none_given() -> None:
    behaviour = Behaviour(autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    with FakeVehicle(behaviour) as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        gcs.upload_and_verify(waypoints(2))
        assert vehicle.missions[0][0].x == 0 and vehicle.missions[0][0].seq == 0
        assert _same([replace(i, seq=i.seq - 1) for i in vehicle.missions[0][1:]], waypoints(2))


# ------------------------------------------------------------------------------- signing


def test_signed_link_everything_sent_is_signed() -> None:
    key = bytes(range(32))
    with FakeVehicle(Behaviour(signing_key=key)) as vehicle, \
            link.connect(vehicle.url, timeout_s=5, signing_key=key) as gcs:
        gcs.upload_and_verify(waypoints(5))
        gcs.set_current(1)
    assert vehicle.unsigned_rejected == 0
    assert vehicle.signed_received == len(vehicle.received_types) > 10


def test_unsigned_ground_station_is_ignored_by_a_signing_vehicle() -> None:
    key = bytes(range(32))
    with FakeVehicle(Behaviour(signing_key=key)) as vehicle:
        with link.connect(vehicle.url, timeout_s=5, **FAST) as gcs, pytest.raises(LinkTimeout):
            gcs.upload_mission(waypoints(2))
        with pytest.raises(NoHeartbeat):  # wrong key: the vehicle's signed heartbeats are refused too
            link.connect(vehicle.url, timeout_s=2, signing_key=bytes(32), **FAST)
    assert vehicle.unsigned_rejected > 0 and 0 not in vehicle.missions


# ------------------------------------------------------------------------------- clear, current, commands


def test_clear_set_current_and_commands() -> None:
    with FakeVehicle() as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        gcs.upload_mission(waypoints(5))
        gcs.set_current(3)
        assert vehicle.current_seq == 3
        gcs.set_auto_mode()
        gcs.arm()
        gcs.start_mission()
        gcs.clear_mission()
        assert gcs.download_mission() == []
    commands = [c for c, _ in vehicle.commands]
    assert commands == [mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, mavlink.MAV_CMD_DO_SET_MODE,
                        mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_MISSION_START]
    assert vehicle.commands[2][1][0] == 1.0


def test_set_current_falls_back_to_mission_set_current() -> None:
    unsupported = {mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: mavlink.MAV_RESULT_UNSUPPORTED}
    with FakeVehicle(Behaviour(command_results=unsupported)) as vehicle, \
            link.connect(vehicle.url, timeout_s=5) as gcs:
        gcs.upload_mission(waypoints(5))
        gcs.set_current(4)
        assert vehicle.current_seq == 4
        assert "MISSION_SET_CURRENT" in vehicle.received_types


def test_set_current_on_a_vehicle_that_ignores_the_command() -> None:
    ignored = frozenset({mavlink.MAV_CMD_DO_SET_MISSION_CURRENT})
    with FakeVehicle(Behaviour(ignore_commands=ignored)) as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        gcs.upload_mission(waypoints(5))
        started = time.monotonic()
        gcs.set_current(2)
        assert time.monotonic() - started < 2 * link.ACK_TIMEOUT_S
        assert vehicle.current_seq == 2


def test_command_with_no_answer_times_out() -> None:
    ignored = frozenset({mavlink.MAV_CMD_MISSION_START})
    with FakeVehicle(Behaviour(ignore_commands=ignored)) as vehicle, \
            link.connect(vehicle.url, timeout_s=5, **FAST) as gcs:
        with pytest.raises(LinkTimeout, match="MAV_CMD_MISSION_START failed: no COMMAND_ACK"):
            gcs.start_mission()
    confirmations = [c for c, _ in vehicle.commands if c == mavlink.MAV_CMD_MISSION_START]
    assert len(confirmations) == 1 + link.MAX_RETRIES


def test_refused_command_is_a_named_error() -> None:
    denied = {mavlink.MAV_CMD_COMPONENT_ARM_DISARM: mavlink.MAV_RESULT_DENIED}
    with FakeVehicle(Behaviour(command_results=denied)) as vehicle, link.connect(vehicle.url, timeout_s=5) as gcs:
        with pytest.raises(CommandRejected, match="vehicle refused MAV_CMD_COMPONENT_ARM_DISARM: MAV_RESULT_DENIED"):
            gcs.arm()


def test_every_error_is_a_link_error_with_one_line() -> None:
    errors = [NoHeartbeat("udpin:x", 1), ConnectionFailed("udpin:x", OSError("busy")), LinkTimeout("upload", "X", 6, 1.5),
              MissionRejected("MAV_MISSION_DENIED", result=14, operation="mission upload"),
              MissionProtocolError("x"), CommandRejected("C", "R", result=2), VerificationFailed("d"),
              InvalidMissionInput("x")]
    for error in errors:
        assert isinstance(error, LinkError) and "\n" not in str(error)
