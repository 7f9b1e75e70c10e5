"""Mission protocol state machine, vehicle side: every rule, without sockets."""
import pytest
from pymavlink.dialects.v20 import common as m2

from mavlink_mission.item import MissionItem
from sitl_bridge.mission_server import MissionServer, Peer

GCS = Peer(255, 190, 0)
OTHER = Peer(254, 190, 1)
LAT, LON = 473977420, 85455940


def item_int(seq, mission_type=0, command=m2.MAV_CMD_NAV_WAYPOINT):
    return m2.MAVLink_mission_item_int_message(1, 1, seq, m2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, 0, 1,
                                               0.0, 5.0, 0.0, 0.0, LAT + 1000 * seq, LON + 1000 * seq,
                                               50.0 + seq, mission_type)


def count(n, mission_type=0):
    return m2.MAVLink_mission_count_message(1, 1, n, mission_type)


def types(outs):
    return [o.message.get_type() for o in outs]


def upload(srv, n, peer=GCS, mission_type=0, t=0.0):
    outs = srv.handle(count(n, mission_type), t, peer)
    for seq in range(n):
        assert types(outs) == ["MISSION_REQUEST_INT"] and outs[0].message.seq == seq
        assert outs[0].peer == peer
        outs = srv.handle(item_int(seq, mission_type), t, peer)
    return outs


def test_upload_swaps_in_on_completion_and_acks():
    srv = MissionServer()
    outs = srv.handle(count(3), 0.0, GCS)
    srv.handle(item_int(0), 0.0, GCS)
    srv.handle(item_int(1), 0.0, GCS)
    assert srv.items() == ()  # staging only
    outs = srv.handle(item_int(2), 0.0, GCS)
    assert types(outs) == ["MISSION_ACK"] and outs[0].message.type == m2.MAV_MISSION_ACCEPTED
    assert [it.seq for it in srv.items()] == [0, 1, 2]
    # stored as ArduPlane stores it: the relative frame's _INT variant reads back as GLOBAL_RELATIVE_ALT (3)
    assert srv.items()[1] == MissionItem(1, 3, 16, 0, 1, 0.0, 5.0, 0.0, 0.0, LAT + 1000, LON + 1000, 51.0, 0)
    assert srv.revision == 1 and srv.current_seq == 0


def test_an_item_the_autopilot_refuses_ends_the_upload_with_its_result_and_keeps_the_old_plan():
    srv = MissionServer()
    upload(srv, 2)
    old = srv.items()
    srv.handle(count(3), 1.0, GCS)
    srv.handle(item_int(0), 1.0, GCS)
    bad = item_int(1)
    bad.x = 95 * 10**7  # latitude 95 deg
    outs = srv.handle(bad, 1.0, GCS)
    assert types(outs) == ["MISSION_ACK"] and outs[0].message.type == m2.MAV_MISSION_INVALID_PARAM5_X
    assert srv.items() == old and not srv.uploading


def test_download_of_seq_0_returns_the_vehicles_home_on_ardupilot():
    home = MissionItem(0, 0, 16, x=LAT - 5, y=LON - 5, z=488.0)
    srv = MissionServer(home_row=lambda: home)
    upload(srv, 3)
    outs = srv.handle(m2.MAVLink_mission_request_int_message(1, 1, 0, 0), 2.0, GCS)
    assert (outs[0].message.x, outs[0].message.y, outs[0].message.z) == (LAT - 5, LON - 5, 488.0)


def test_failed_upload_keeps_old_mission_and_cancels_after_retries():
    srv = MissionServer(timeout_s=1.0, max_retries=3)
    upload(srv, 2)
    old = srv.items()
    srv.handle(count(4), 10.0, GCS)
    srv.handle(item_int(0), 10.0, GCS)
    assert srv.poll(10.5) == []
    resent = []
    t = 10.0
    for _ in range(3):
        t += 1.0
        outs = srv.poll(t)
        assert types(outs) == ["MISSION_REQUEST_INT"] and outs[0].message.seq == 1
        resent.append(outs)
    outs = srv.poll(t + 1.0)
    assert types(outs) == ["MISSION_ACK"]
    assert outs[0].message.type == m2.MAV_MISSION_OPERATION_CANCELLED
    assert srv.items() == old and not srv.uploading
    assert srv.poll(t + 10.0) == []


def test_item_resets_retry_budget():
    srv = MissionServer(timeout_s=1.0, max_retries=1)
    srv.handle(count(3), 0.0, GCS)
    assert types(srv.poll(1.0)) == ["MISSION_REQUEST_INT"]
    srv.handle(item_int(0), 1.5, GCS)
    assert types(srv.poll(2.6)) == ["MISSION_REQUEST_INT"]  # budget restored by the item
    assert srv.uploading


def test_no_space():
    srv = MissionServer(capacity=5)
    upload(srv, 2)
    outs = srv.handle(count(6), 0.0, GCS)
    assert types(outs) == ["MISSION_ACK"] and outs[0].message.type == m2.MAV_MISSION_NO_SPACE
    assert len(srv.items()) == 2 and not srv.uploading
    assert types(upload(srv, 5)) == ["MISSION_ACK"]


def test_legacy_item_accepted_and_replies_are_int():
    srv = MissionServer()
    outs = srv.handle(count(1), 0.0, GCS)
    assert outs[0].message.get_type() == "MISSION_REQUEST_INT"
    legacy = m2.MAVLink_mission_item_message(1, 1, 0, m2.MAV_FRAME_GLOBAL_RELATIVE_ALT, 16, 0, 1, 0, 0, 0, 0,
                                            47.397742, 8.545594, 40.0, 0)
    outs = srv.handle(legacy, 0.0, GCS)
    assert outs[0].message.type == m2.MAV_MISSION_ACCEPTED
    assert (srv.items()[0].x, srv.items()[0].y) == (473977420, 85455940)
    outs = srv.handle(m2.MAVLink_mission_request_message(1, 1, 0, 0), 0.0, GCS)
    assert types(outs) == ["MISSION_ITEM_INT"] and outs[0].message.x == 473977420


def test_duplicate_last_item_reacked_only_after_complete_transfer():
    srv = MissionServer()
    srv.handle(count(3), 0.0, GCS)
    srv.handle(item_int(0), 0.0, GCS)
    # mid-transfer, an item that is the last one's seq is out of order: no ACK, the pending one is requested
    outs = srv.handle(item_int(2), 0.0, GCS)
    assert types(outs) == ["MISSION_REQUEST_INT"] and outs[0].message.seq == 1
    srv.handle(item_int(1), 0.0, GCS)
    assert types(srv.handle(item_int(2), 0.0, GCS)) == ["MISSION_ACK"]
    outs = srv.handle(item_int(2), 0.1, GCS)  # the GCS missed our ACK and repeats the last item
    assert types(outs) == ["MISSION_ACK"] and outs[0].message.type == m2.MAV_MISSION_ACCEPTED
    assert srv.handle(item_int(1), 0.1, GCS) == []  # not the last one: ignored
    assert srv.revision == 1  # re-acknowledging did not store anything again


def test_repeated_earlier_item_rerequests_pending():
    srv = MissionServer()
    srv.handle(count(3), 0.0, GCS)
    srv.handle(item_int(0), 0.0, GCS)
    outs = srv.handle(item_int(0), 0.0, GCS)
    assert types(outs) == ["MISSION_REQUEST_INT"] and outs[0].message.seq == 1


def test_second_uploader_denied():
    srv = MissionServer()
    srv.handle(count(2), 0.0, GCS)
    for msg in (count(1), item_int(0), m2.MAVLink_mission_request_list_message(1, 1, 0),
                m2.MAVLink_mission_clear_all_message(1, 1, 0)):
        outs = srv.handle(msg, 0.0, OTHER)
        assert types(outs) == ["MISSION_ACK"] and outs[0].message.type == m2.MAV_MISSION_DENIED
        assert outs[0].peer == OTHER
    outs = srv.handle(item_int(0), 0.0, GCS)
    assert outs[0].message.get_type() == "MISSION_REQUEST_INT" and outs[0].message.seq == 1
    assert types(srv.handle(item_int(1), 0.0, GCS)) == ["MISSION_ACK"]
    assert types(upload(srv, 1, peer=OTHER)) == ["MISSION_ACK"]  # free again once finished


def test_same_peer_restarting_upload_starts_over():
    srv = MissionServer()
    srv.handle(count(3), 0.0, GCS)
    srv.handle(item_int(0), 0.0, GCS)
    outs = srv.handle(count(2), 0.0, GCS)
    assert outs[0].message.seq == 0
    assert types(upload(srv, 2)) == ["MISSION_ACK"]
    assert len(srv.items()) == 2


def test_mission_fence_rally_stored_separately():
    srv = MissionServer()
    upload(srv, 3, mission_type=0)
    upload(srv, 4, mission_type=m2.MAV_MISSION_TYPE_FENCE)
    upload(srv, 2, mission_type=m2.MAV_MISSION_TYPE_RALLY)
    assert [len(srv.items(t)) for t in (0, 1, 2)] == [3, 4, 2]
    assert all(it.mission_type == 1 for it in srv.items(1))
    outs = srv.handle(m2.MAVLink_mission_request_list_message(1, 1, 1), 0.0, GCS)
    assert outs[0].message.get_type() == "MISSION_COUNT" and outs[0].message.count == 4
    assert outs[0].message.mission_type == 1
    outs = srv.handle(m2.MAVLink_mission_clear_all_message(1, 1, 2), 0.0, GCS)
    assert outs[0].message.type == m2.MAV_MISSION_ACCEPTED and outs[0].message.mission_type == 2
    assert [len(srv.items(t)) for t in (0, 1, 2)] == [3, 4, 0]
    assert srv.revision == 1  # fence/rally changes do not touch the flown mission


def test_fence_item_in_mission_upload_is_invalid():
    srv = MissionServer()
    srv.handle(count(2), 0.0, GCS)
    outs = srv.handle(item_int(0, mission_type=1), 0.0, GCS)
    assert outs[0].message.type == m2.MAV_MISSION_INVALID


def test_download_round_trip():
    srv = MissionServer()
    upload(srv, 3)
    outs = srv.handle(m2.MAVLink_mission_request_list_message(1, 1, 0), 0.0, GCS)
    assert types(outs) == ["MISSION_COUNT"] and outs[0].message.count == 3
    got = []
    for seq in range(3):
        outs = srv.handle(m2.MAVLink_mission_request_int_message(1, 1, seq, 0), 0.0, GCS)
        assert types(outs) == ["MISSION_ITEM_INT"]
        m = outs[0].message
        assert (m.target_system, m.target_component) == (255, 190)
        got.append((m.seq, m.x, m.y, m.z, m.param2))
    assert got == [(s, LAT + 1000 * s, LON + 1000 * s, 50.0 + s, 5.0) for s in range(3)]
    assert srv.handle(m2.MAVLink_mission_ack_message(1, 1, 0, 0), 0.0, GCS) == []
    outs = srv.handle(m2.MAVLink_mission_request_int_message(1, 1, 7, 0), 0.0, GCS)
    assert outs[0].message.type == m2.MAV_MISSION_INVALID_SEQUENCE


def test_empty_download_and_zero_count_upload_clears():
    srv = MissionServer()
    outs = srv.handle(m2.MAVLink_mission_request_list_message(1, 1, 0), 0.0, GCS)
    assert outs[0].message.count == 0
    upload(srv, 2)
    outs = srv.handle(count(0), 0.0, GCS)
    assert outs[0].message.type == m2.MAV_MISSION_ACCEPTED and srv.items() == ()


def test_clear_all():
    srv = MissionServer()
    upload(srv, 2)
    upload(srv, 2, mission_type=1)
    outs = srv.handle(m2.MAVLink_mission_clear_all_message(1, 1, 0), 0.0, GCS)
    assert outs[0].message.type == m2.MAV_MISSION_ACCEPTED
    assert srv.items(0) == () and len(srv.items(1)) == 2
    srv.handle(m2.MAVLink_mission_clear_all_message(1, 1, m2.MAV_MISSION_TYPE_ALL), 0.0, GCS)
    assert srv.items(1) == ()


def test_set_current():
    srv = MissionServer()
    upload(srv, 3)
    rev = srv.current_revision
    assert srv.handle(m2.MAVLink_mission_set_current_message(1, 1, 2), 0.0, GCS) == []
    assert srv.current_seq == 2 and srv.current_revision == rev + 1
    srv.handle(m2.MAVLink_mission_set_current_message(1, 1, 9), 0.0, GCS)
    assert srv.current_seq == 2 and srv.current_revision == rev + 1
    assert srv.set_current(1) and srv.current_seq == 1
    assert not srv.set_current(-1)


def test_messages_for_other_systems_ignored():
    srv = MissionServer()
    assert srv.handle(m2.MAVLink_mission_count_message(7, 1, 2, 0), 0.0, GCS) == []
    assert srv.handle(m2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), 0.0, GCS) == []
    assert not srv.uploading


def test_unsupported_mission_type():
    srv = MissionServer()
    outs = srv.handle(count(1, mission_type=7), 0.0, GCS)
    assert outs[0].message.type == m2.MAV_MISSION_UNSUPPORTED
