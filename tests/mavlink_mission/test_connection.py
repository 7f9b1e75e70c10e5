"""The project's MAVLink 2 codec: a datagram is a frame boundary on UDP; a signature is checked before its
timestamp is recorded; one replay table may serve several connections; outgoing timestamps follow the clock."""
import hashlib
import re

import pytest

from pymavlink.dialects.v20 import ardupilotmega as m2

from mavlink_mission.connection import Codec, check_url
from mavlink_mission.signing import ReplayGuard, signing_timestamp_now

KEY = hashlib.sha256(b"codec test key").digest()
WRONG = hashlib.sha256(b"forger").digest()


class _Sink:
    """A file for a codec to write frames into."""

    def __init__(self):
        self.frames = []

    def write(self, data):
        self.frames.append(bytes(data))


def _sender(key=None, system=255, timestamp=None):
    sink = _Sink()
    codec = Codec(sink, srcSystem=system, srcComponent=190)
    if key is not None:
        codec.signing.secret_key = key
        codec.signing.sign_outgoing = True
        codec.signing.link_id = 1
        codec.signing.timestamp = signing_timestamp_now() if timestamp is None else timestamp
    return codec, sink


def _arm():
    return m2.MAVLink_command_long_message(1, 1, m2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)


def _receiver(key=None, guard=None, datagrams=True):
    codec = Codec(None, srcSystem=1, srcComponent=1, datagrams=datagrams)
    codec.robust_parsing = True
    if key is not None:
        codec.signing.secret_key = key
        codec.replay_guard = guard if guard is not None else ReplayGuard()
    return codec


def _types(codec, data):
    out = []
    msg = codec.parse_char(data)
    while msg is not None:
        out.append(msg.get_type())
        msg = codec.parse_char(b"")
    return out


def test_a_short_datagram_announcing_a_long_frame_swallows_nothing_that_follows():
    sender, sink = _sender()
    sender.send(_arm())
    good = sink.frames[-1]
    receiver = _receiver()
    assert _types(receiver, b"\xfd\xff\x00") == []
    assert _types(receiver, good) == ["COMMAND_LONG"]
    # pymavlink's own codec, fed the same datagrams, waits for the 255-byte frame and loses the command
    plain = m2.MAVLink(None)
    plain.robust_parsing = True
    assert plain.parse_buffer(b"\xfd\xff\x00") is None and plain.parse_buffer(good) is None


def test_every_frame_of_a_datagram_is_returned_and_a_stream_still_joins_chunks():
    sender, sink = _sender()
    for _ in range(3):
        sender.send(_arm())
    datagram = b"".join(sink.frames)
    assert _types(_receiver(), datagram) == ["COMMAND_LONG"] * 3
    stream = _receiver(datagrams=False)  # TCP or serial: a frame may come in pieces
    assert _types(stream, datagram[:7]) == []
    assert _types(stream, datagram[7:]) == ["COMMAND_LONG"] * 3


def test_a_forged_frame_with_the_largest_timestamp_changes_nothing():
    guard = ReplayGuard()
    receiver = _receiver(KEY, guard)
    forger, forged = _sender(WRONG, timestamp=2**48 - 1)
    forger.send(_arm())
    assert _types(receiver, forged.frames[-1]) == ["BAD_DATA"]
    assert guard.newest((1, 255, 190)) is None  # pymavlink would have recorded 2**48 - 1 here
    real, sink = _sender(KEY)
    real.send(_arm())
    assert _types(receiver, sink.frames[-1]) == ["COMMAND_LONG"]


def test_a_replay_is_refused_on_every_connection_sharing_the_table_and_after_a_restart():
    guard = ReplayGuard()
    first, second = _receiver(KEY, guard), _receiver(KEY, guard)
    sender, sink = _sender(KEY)
    sender.send(_arm())
    capture = sink.frames[-1]
    assert _types(first, capture) == ["COMMAND_LONG"]
    assert _types(first, capture) == ["BAD_DATA"]  # the same stream, the same timestamp
    assert _types(second, capture) == ["BAD_DATA"]  # the other endpoint shares the table
    restarted = _receiver(KEY, ReplayGuard(started=signing_timestamp_now() + 1))
    assert _types(restarted, capture) == ["BAD_DATA"]  # older than the start
    sender.signing.timestamp = signing_timestamp_now() + 10  # a fresh frame after the start
    sender.send(_arm())
    assert _types(restarted, sink.frames[-1]) == ["COMMAND_LONG"]


def test_a_new_stream_older_than_a_minute_is_refused_and_a_sender_follows_the_clock():
    guard = ReplayGuard(started=0)
    assert guard.accept((9, 9, 9), signing_timestamp_now() - 61 * 100_000) is False
    assert guard.accept((9, 9, 9), signing_timestamp_now()) is True
    behind, sink = _sender(KEY, timestamp=signing_timestamp_now() - 61 * 100_000)  # set up long ago
    behind.send(_arm())  # sending moves its timestamp up to the clock: the frame is fresh
    assert _types(_receiver(KEY, guard), sink.frames[-1]) == ["COMMAND_LONG"]


@pytest.mark.parametrize("url, says", [
    ("udpin:127.0.0.1:99999", "the port must be 0-65535, got 99999"),
    ("udpin:127.0.0.1:-1", "the port must be 0-65535, got -1"),
    ("udpout:127.0.0.1:0", "the port must be 1-65535, got 0"),
    ("tcp:", "a tcp connection needs HOST:PORT after 'tcp:'"),
    ("tcp:localhost:http", "the port must be a number 0-65535, got 'http'"),
    ("foo:bar", "not a connection URL: give udpin:HOST:PORT"),
    ("a:b:c", "not a connection URL"),
])
def test_a_url_pymavlink_cannot_open_is_named_in_words(url, says):
    """pymavlink answers these with an OverflowError from bind() or ``invalid literal for int()``."""
    with pytest.raises(ValueError, match=re.escape(says)):
        check_url(url)


@pytest.mark.parametrize("url", ["udpin:127.0.0.1:0", "udpout:10.0.0.1:14550", "tcp:localhost:5760",
                                 "tcpin:0.0.0.0:5760", "127.0.0.1:14550", "/dev/ttyUSB0", "COM3"])
def test_urls_pymavlink_opens_pass(url):
    assert check_url(url) == url
