"""Mission protocol state machine, vehicle side: every rule, without sockets."""
import pytest
from pymavlink.dialects.v20 import common as m2

from mavlink_mission.item import MissionItem
from sitl_bridge.mission_server import MissionServer, Peer

GCS = Peer(255, 190, 0)
OTHER = Peer(254, 190, 1)
OTHER_ADDRESS = Peer(255, 190, 0, "127.0.0.1:6000")  # the ground station's ids from elsewhere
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
    """A whole upload of ``n`` items at time ``t``; the messages the last item was answered with."""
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


def test_failed_upload_keeps_old_mission_and_cancels_after_the_upload_timeout():
    srv = MissionServer(rerequest_s=1.0, upload_timeout_s=3.5)
    upload(srv, 2)
    old = srv.items()
    srv.handle(count(4), 10.0, GCS)
    srv.handle(item_int(0), 10.0, GCS)
    assert srv.poll(10.5) == []
    for t in (11.0, 12.0, 13.0):  # the pending item is requested again every rerequest_s
        outs = srv.poll(t)
        assert types(outs) == ["MISSION_REQUEST_INT"] and outs[0].message.seq == 1
        assert srv.poll(t + 0.5) == []
    outs = srv.poll(13.6)  # 3.5 s without a new item
    assert types(outs) == ["MISSION_ACK"]
    assert outs[0].message.type == m2.MAV_MISSION_OPERATION_CANCELLED
    assert srv.items() == old and not srv.uploading and srv.cancelled == 1
    assert srv.poll(t + 10.0) == []


def test_a_new_item_restarts_the_upload_timeout():
    srv = MissionServer(rerequest_s=1.0, upload_timeout_s=2.0)
    srv.handle(count(3), 0.0, GCS)
    assert types(srv.poll(1.0)) == ["MISSION_REQUEST_INT"]
    srv.handle(item_int(0), 1.5, GCS)
    assert types(srv.poll(2.6)) == ["MISSION_REQUEST_INT"]  # 2.6 s after the count, 1.1 s after the item
    assert srv.uploading
    assert srv.poll(3.6)[0].message.get_type() == "MISSION_ACK"


@pytest.mark.parametrize("name, rerequest_s, timeout_s", [("ardupilot", 1.0, 8.0), ("px4", 0.25, 5.0)])
def test_protocol_timing_is_the_firmwares(name, rerequest_s, timeout_s):
    from mavlink_mission.autopilots import autopilot_named

    srv = MissionServer(autopilot=autopilot_named(name))
    srv.handle(count(2), 0.0, GCS)
    assert srv.poll(rerequest_s * 0.9) == [] and types(srv.poll(rerequest_s)) == ["MISSION_REQUEST_INT"]
    t = rerequest_s
    while t < timeout_s - rerequest_s:
        t += rerequest_s
        assert types(srv.poll(t)) == ["MISSION_REQUEST_INT"]
    assert types(srv.poll(timeout_s + 0.01)) == ["MISSION_ACK"]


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
    upload(srv, 3)
    outs = srv.handle(item_int(2), 0.1, GCS)  # the GCS missed our ACK and repeats the last item
    assert types(outs) == ["MISSION_ACK"] and outs[0].message.type == m2.MAV_MISSION_ACCEPTED
    assert srv.handle(item_int(1), 0.1, GCS) == []  # not the last one: ignored
    changed = item_int(2)
    changed.z += 1.0
    assert srv.handle(changed, 0.1, GCS) == []  # not the item that completed the upload
    assert srv.revision == 1  # re-acknowledging did not store anything again


def _changed_first_item():
    other = item_int(0)
    other.x += 10  # the same seq from another uploader with the same ids
    return other


@pytest.mark.parametrize("anomaly", [
    lambda: item_int(2),  # an item for a seq not requested (seq 1 is)
    _changed_first_item,  # a re-sent item whose content changed
    lambda: count(2),  # a MISSION_COUNT during the transfer, another count
    lambda: (count(3), OTHER_ADDRESS),  # ... or the same count from another address
], ids=["not-requested", "changed-on-resend", "other-count", "same-count-elsewhere"])
def test_an_anomaly_cancels_the_upload_and_keeps_the_old_mission(anomaly):
    srv = MissionServer()
    upload(srv, 2)
    old = srv.items()
    srv.handle(count(3), 1.0, GCS)
    srv.handle(item_int(0), 1.0, GCS)
    message = anomaly()
    message, sender = message if isinstance(message, tuple) else (message, GCS)
    outs = srv.handle(message, 1.5, sender)
    assert outs[0].message.get_type() == "MISSION_ACK"
    assert {o.message.type for o in outs} == {m2.MAV_MISSION_OPERATION_CANCELLED}
    assert srv.items() == old and not srv.uploading and srv.cancelled == 1
    assert types(upload(srv, 2, t=2.0)) == ["MISSION_ACK"]  # a fresh upload then goes through


def test_a_duplicate_is_ignored_soon_after_our_answer_and_answered_later():
    srv = MissionServer()
    srv.handle(count(3), 0.0, GCS)
    srv.handle(item_int(0), 0.0, GCS)  # answered with a request for seq 1 at t = 0
    assert srv.handle(item_int(0), 0.05, GCS) == []  # a network duplicate
    outs = srv.handle(item_int(0), 0.3, GCS)  # the uploader repeats it: our request must have been lost
    assert types(outs) == ["MISSION_REQUEST_INT"] and outs[0].message.seq == 1
    assert srv.handle(item_int(0), 0.31, GCS) == []
    srv.handle(item_int(1), 0.4, GCS)
    assert srv.handle(item_int(0), 1.0, GCS) == []  # older than the last item: never answered
    assert srv.uploading


def test_a_repeated_count_is_answered_with_the_request_again_before_any_item_and_ignored_after():
    srv = MissionServer()
    srv.handle(count(3), 0.0, GCS)
    assert srv.handle(count(3), 0.01, GCS) == []  # duplicated on the way
    outs = srv.handle(count(3), 1.6, GCS)  # the uploader's retry: request 0 was lost
    assert types(outs) == ["MISSION_REQUEST_INT"] and outs[0].message.seq == 0
    srv.handle(item_int(0), 1.7, GCS)
    assert srv.handle(count(3), 1.9, GCS) == []  # a late copy of the same count: delayed on the way
    assert srv.uploading
    assert types(upload_rest(srv, 1, 3)) == ["MISSION_ACK"]


def upload_rest(srv, first, n, peer=GCS, t=2.0):
    outs = []
    for seq in range(first, n):
        outs = srv.handle(item_int(seq), t, peer)
    return outs


def test_the_uploaders_ids_from_another_address_cancel_the_transfer():
    srv = MissionServer()
    upload(srv, 2)
    old = srv.items()
    here, there = Peer(255, 190, 0, "127.0.0.1:5000"), Peer(255, 190, 0, "127.0.0.1:6000")
    srv.handle(count(3), 1.0, here)
    srv.handle(item_int(0), 1.0, here)
    outs = srv.handle(item_int(1), 1.0, there)
    assert [o.message.type for o in outs] == [m2.MAV_MISSION_OPERATION_CANCELLED] * 2
    assert {o.peer for o in outs} == {here, there}
    assert srv.items() == old


@pytest.mark.parametrize("name, busy", [("ardupilot", m2.MAV_MISSION_DENIED), ("px4", m2.MAV_MISSION_ERROR)])
def test_second_uploader_gets_the_firmwares_busy_answer(name, busy):
    from mavlink_mission.autopilots import autopilot_named

    srv = MissionServer(autopilot=autopilot_named(name))
    srv.handle(count(2), 0.0, GCS)
    for msg, result in ((count(1), busy), (item_int(0), busy),
                        (m2.MAVLink_mission_request_list_message(1, 1, 0), m2.MAV_MISSION_DENIED)):
        outs = srv.handle(msg, 0.0, OTHER)
        assert types(outs) == ["MISSION_ACK"] and outs[0].message.type == result
        assert outs[0].peer == OTHER
    clear = srv.handle(m2.MAVLink_mission_clear_all_message(1, 1, 0), 0.0, OTHER)
    assert [o.message.type for o in clear] == ([m2.MAV_MISSION_ERROR] if name == "ardupilot" else [])
    outs = srv.handle(item_int(0), 0.0, GCS)
    assert outs[0].message.get_type() == "MISSION_REQUEST_INT" and outs[0].message.seq == 1
    assert types(srv.handle(item_int(1), 0.0, GCS)) == ["MISSION_ACK"]
    assert types(upload(srv, 1, peer=OTHER)) == ["MISSION_ACK"]  # free again once finished


@pytest.mark.parametrize("seed", range(40))
@pytest.mark.parametrize("same_address", [True, False])
def test_two_uploaders_with_the_same_ids_never_leave_a_mix(seed, same_address):
    """Two ground stations with the same ids (QGroundControl's defaults) upload different missions at once to one
    endpoint, each answering the requests it hears as ``gcs_planner.link`` does (once each, never one older than
    the newest it answered nor one beyond the next, none after a MISSION_ACK), with random loss: the vehicle ends
    with the old mission, A's or B's, never anything else. From two addresses (two laptops on one UDP endpoint)
    this holds whatever the order of arrival; from one address (one radio) it holds for a link that keeps each
    sender's order, as a serial radio does: with reordering, an answer of one uploader overtaken by the other's
    answer to the next request is indistinguishable from it (the protocol carries no transfer id), and only the
    read-back tells each ground station what the vehicle holds. One residue on one address: over 10,000 seeds one
    mixed, where a sender whose final MISSION_ACK was lost re-sent its last item into the other's transfer of the
    same size, the very next one."""
    import random

    rng = random.Random(seed)
    srv = MissionServer(rerequest_s=0.3, upload_timeout_s=2.0)
    upload(srv, 2)
    stored = lambda: [(it.x, it.z) for it in srv.items()]  # noqa: E731
    old = stored()
    peers = [Peer(255, 190, 0, "a"), Peer(255, 190, 0, "a" if same_address else "b")]
    missions = []
    for k, n in enumerate((rng.randint(2, 6), rng.randint(2, 6))):
        items = []
        for seq in range(n):
            msg = item_int(seq)
            msg.z = 100.0 * (k + 1) + seq
            items.append(msg)
        missions.append(items)
    queue = [(rng.random() * 0.1, k, count(len(missions[k]))) for k in (0, 1)]
    last_sent = [at for at, _, _ in queue]
    newest, done = [-1, -1], [False, False]
    t = 0.0
    for _ in range(400):
        outs = []
        if queue and rng.random() < 0.8:
            queue.sort(key=lambda e: e[0])
            at, k, msg = queue.pop(0 if same_address else rng.randrange(min(2, len(queue))))
            t = max(t, at)
            outs = srv.handle(msg, t, peers[k])
        else:
            t += 0.1
            outs = srv.poll(t)
        for out in outs:  # a radio: both ground stations hear every reply to their ids
            if rng.random() < 0.2:
                continue
            kind, seq = out.message.get_type(), getattr(out.message, "seq", None)
            for k in (0, 1):
                if done[k]:
                    continue
                if kind == "MISSION_ACK" or (kind == "MISSION_REQUEST_INT" and seq > newest[k] + 1):
                    done[k] = True  # its upload ends (accepted, refused, or a request that is not its transfer)
                    continue
                if kind != "MISSION_REQUEST_INT" or seq < newest[k] or seq >= len(missions[k]):
                    continue
                newest[k] = seq
                at = t + rng.random() * 0.05
                if same_address:  # a radio keeps each sender's order
                    at = last_sent[k] = max(at, last_sent[k])
                queue.append((at, k, missions[k][seq]))
    expected = [old] + [[(m.x, m.z) for m in mission] for mission in missions]
    assert stored() in expected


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


def test_fence_item_in_mission_upload_cancels_it():
    srv = MissionServer()
    srv.handle(count(2), 0.0, GCS)
    outs = srv.handle(item_int(0, mission_type=1), 0.0, GCS)
    assert outs[0].message.type == m2.MAV_MISSION_OPERATION_CANCELLED and not srv.uploading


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


@pytest.mark.parametrize("name", ["ardupilot", "px4"])
def test_clear_and_empty_upload_of_a_mission_being_flown_as_the_firmware(name):
    """ArduPilot refuses MISSION_CLEAR_ALL of a running mission (AP_Mission::clear) but takes a count of 0
    (truncate); PX4 takes both."""
    from mavlink_mission.autopilots import autopilot_named

    running = [True]
    srv = MissionServer(autopilot=autopilot_named(name), mission_running=lambda: running[0])
    upload(srv, 3)
    outs = srv.handle(m2.MAVLink_mission_clear_all_message(1, 1, 0), 0.0, GCS)
    if name == "ardupilot":
        assert outs[0].message.type == m2.MAV_MISSION_ERROR and len(srv.items()) == 3
        outs = srv.handle(m2.MAVLink_mission_clear_all_message(1, 1, m2.MAV_MISSION_TYPE_ALL), 0.0, GCS)
        assert outs[0].message.type == m2.MAV_MISSION_ERROR and len(srv.items()) == 3
        outs = srv.handle(count(0), 0.0, GCS)
    assert outs[0].message.type == m2.MAV_MISSION_ACCEPTED and srv.items() == ()
    upload(srv, 3)
    running[0] = False  # landed, or another mode: the clear goes through on both
    outs = srv.handle(m2.MAVLink_mission_clear_all_message(1, 1, 0), 0.0, GCS)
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
