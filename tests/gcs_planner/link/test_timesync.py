"""The ground station answers TIMESYNC requests (the MAVLink timesync protocol), and only requests."""
from types import SimpleNamespace

from gcs_planner.link.timesync import TimesyncResponder, answer_timesync


class _Conn:
    def __init__(self):
        self.sent = []
        self.message_hooks = []
        self.mav = SimpleNamespace(timesync_send=lambda tc1, ts1: self.sent.append((tc1, ts1)))


def _timesync(tc1, ts1):
    return SimpleNamespace(get_type=lambda: "TIMESYNC", tc1=tc1, ts1=ts1)


def test_a_request_is_answered_with_our_clock_and_its_stamp_echoed():
    conn = _Conn()
    responder = answer_timesync(conn)
    assert answer_timesync(conn) is responder and conn.message_hooks == [responder]  # installed once
    responder(conn, _timesync(0, 4_200_000_000))
    responder(conn, _timesync(77, 4_200_000_000))  # a reply to someone's request: not answered
    responder(conn, SimpleNamespace(get_type=lambda: "HEARTBEAT"))
    assert len(conn.sent) == 1 and responder.answered == 1
    tc1, ts1 = conn.sent[0]
    assert ts1 == 4_200_000_000 and tc1 > 0
    assert isinstance(responder, TimesyncResponder)
