"""Opening a MAVLink 2 connection that owns its codec: the ground station and the simulated vehicle alike.

pymavlink's ``mavlink_connection`` builds its codec from a process-wide dialect module, which it switches to
MAVLink 2 by setting the ``MAVLINK20`` environment variable when it first sees a MAVLink 2 frame. A
connection opened here gets its own MAVLink 2 ``ardupilotmega`` codec (which includes ``common``) at once and
never touches that global state, so importing or using this project leaves other pymavlink users alone.

The codec (:class:`Codec`) differs from pymavlink's in three ways, each a fault pymavlink 2.4.50 has:

- **UDP: a datagram is a frame boundary.** pymavlink keeps one byte buffer per connection and appends every
  datagram to it, so a short datagram that announces a long frame (``FD FF 00``: a MAVLink 2 frame of 255
  payload bytes) makes the parser swallow the next ~267 bytes, whoever sent them. On UDP every datagram is
  parsed on its own: the frames it holds are returned, whatever is left of it is dropped. Each message parsed
  from a datagram carries the sender's address as ``link_source`` (``"HOST:PORT"``).
- **Signing: a timestamp is recorded only for a frame whose signature verifies.** pymavlink's
  ``check_signature`` stores the frame's timestamp for its stream before it compares the signature, so one
  forged frame with the wrong key and timestamp 2^48 - 1 locks the real sender out. Here the signature is
  checked first; the timestamp then goes through a :class:`~mavlink_mission.signing.ReplayGuard`, one table
  that may be shared by every endpoint of a system.
- **Signing: the outgoing timestamp follows the clock.** pymavlink starts it at the time ``setup_signing`` is
  called and then only adds 1 a message, so a long-running sender falls behind the wall clock and a receiver
  started later (whose table starts at its own start) would refuse it. The MAVLink signing guide asks for a
  timestamp in 10 µs units since 2015-01-01 that never goes back: it is ``max(last + 1, now)`` here.
"""
from __future__ import annotations

import collections
import contextlib
import errno
import hashlib
import socket
import sys
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.signing import ReplayGuard, signing_timestamp_now


class Codec(mavlink2.MAVLink):
    """pymavlink's MAVLink 2 codec, parsing per datagram on UDP and checking signatures before timestamps.

    ``datagrams``: the transport keeps message boundaries (UDP); each non-empty chunk handed to
    ``parse_char`` is then one whole datagram. ``replay_guard`` (set by ``require_signing``) keeps the signed
    streams' timestamps; without one, a guard of this codec's own is made when signing is first checked.
    """

    def __init__(self, file: Any, srcSystem: int = 0, srcComponent: int = 0, *, datagrams: bool = False) -> None:
        super().__init__(file, srcSystem=srcSystem, srcComponent=srcComponent)
        self.datagrams = datagrams
        self.datagram_source: str | None = None
        self.replay_guard: ReplayGuard | None = None
        self.signature_failed = False
        self.signatures_refused = 0  # frames refused for a wrong signature or a replayed timestamp, ever
        self._pending: collections.deque = collections.deque()

    # ------------------------------------------------------------------------------------ parsing
    def parse_char(self, c):
        """One message from the bytes received so far (``c`` added), or None; on UDP ``c`` is one datagram."""
        if not self.datagrams:
            return super().parse_char(c)
        if c:
            self._pending.extend(self._parse_datagram(c))
        return self._pending.popleft() if self._pending else None

    def _parse_datagram(self, data) -> list:
        """Every frame of one datagram; the parser starts clean at the next one (what is left is dropped)."""
        out = []
        msg = super().parse_char(data)
        while msg is not None:
            msg.link_source = self.datagram_source
            out.append(msg)
            msg = super().parse_char(b"")
        if self.buf_len() > 0:
            self.total_receive_errors += 1
        self.buf = bytearray()
        self.buf_index = 0
        self.expected_length = mavlink2.HEADER_LEN_V1 + 2
        return out

    def decode(self, msgbuf):
        self.signature_failed = False
        return super().decode(msgbuf)

    # ------------------------------------------------------------------------------------ signing
    def check_signature(self, msgbuf, srcSystem: int, srcComponent: int) -> bool:
        """True for a frame signed with our key whose timestamp the replay guard accepts (and then records)."""
        digest = hashlib.sha256(self.signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if digest != bytes(msgbuf[-6:]):
            self.signature_failed = True
            self.signatures_refused += 1
            return False
        low, high = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        timestamp = low + (high << 32)
        if self.replay_guard is None:
            self.replay_guard = ReplayGuard()
        if not self.replay_guard.accept((msgbuf[-13], srcSystem, srcComponent), timestamp):
            self.signature_failed = True
            self.signatures_refused += 1
            return False
        self.signing.timestamp = max(self.signing.timestamp, timestamp)
        return True

    def send(self, mavmsg, force_mavlink1: bool = False) -> None:
        if self.signing.sign_outgoing:
            self.signing.timestamp = max(self.signing.timestamp, signing_timestamp_now())
        super().send(mavmsg, force_mavlink1=force_mavlink1)


def _recv_datagram(conn: Any, n: int | None = None):
    """pymavlink's ``mavudp.recv`` that also tells the codec where the datagram came from."""
    try:
        data, address = conn.port.recvfrom(mavutil.UDP_MAX_PACKET_LEN)
    except socket.error as exc:
        if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.ECONNREFUSED):
            return b""
        raise
    if conn.udp_server:
        conn.clients.add(address)
        conn.clients_last_alive[address] = mavutil.time.time()
    elif conn.broadcast:
        conn.last_address = address
    conn.mav.datagram_source = f"{address[0]}:{address[1]}"
    return data


NETWORK_SCHEMES = ("udpin", "udpout", "udpbcast", "udp", "tcpin", "tcp")
"""pymavlink's network connection prefixes (``mavutil.mavlink_connection``); anything else is a serial device
(or a log file, which a link never opens)."""


def check_url(url: str) -> str:
    """``url`` itself if pymavlink can open it as given; ValueError naming what is wrong otherwise.

    A network URL is ``SCHEME:HOST:PORT`` (SCHEME one of NETWORK_SCHEMES) with PORT 0-65535 (0 only for a port
    that listens: udpin, tcpin, udp). pymavlink opens a bare ``HOST:PORT`` as UDP, and reports a bad port with a
    traceback (an OverflowError from ``bind``, or ``invalid literal for int()``); this says it in words first.
    Anything without a colon is a serial device path (e.g. /dev/ttyUSB0, COM3), left to the OS to find.
    """
    text = url.strip()
    if ":" not in text:
        return url
    scheme, _, rest = text.partition(":")
    bare = scheme.lower() not in NETWORK_SCHEMES
    if bare:
        if "/" in text or "\\" in text:  # a serial device path with a colon in it (rare), or a Windows path
            return url
        scheme, rest = "udp", text  # pymavlink's reading of a bare HOST:PORT
    host, sep, port_text = rest.rpartition(":")
    if bare and (text.count(":") != 1 or not port_text.strip().isdigit()):
        raise ValueError("not a connection URL: give udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
                         "tcpin:HOST:PORT or a serial device")
    if not sep or not host:
        raise ValueError(f"a {scheme} connection needs HOST:PORT after '{scheme}:'")
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"the port must be a number 0-65535, got {port_text!r}") from None
    lowest = 0 if scheme.lower() in ("udpin", "tcpin", "udp") else 1
    if not lowest <= port <= 65535:
        raise ValueError(f"the port must be {lowest}-65535, got {port}")
    return url


def open_connection(url: str, *, system_id: int, component_id: int, baud: int = 57600) -> Any:
    """A pymavlink connection for ``url`` (udpin:, udpout:, tcp:, tcpin:, a serial device at ``baud``)
    speaking MAVLink 2 as (``system_id``, ``component_id``), with a :class:`Codec` of its own.

    Raises ValueError for a URL that cannot name a connection (``check_url``), and what pymavlink raises for
    one that cannot be opened (OSError, ImportError for a serial device without pyserial).
    """
    check_url(url)
    with contextlib.redirect_stdout(sys.stderr):  # pymavlink prints its TCP retries ("... sleeping") to stdout
        conn = mavutil.mavlink_connection(url, baud=baud, source_system=system_id, source_component=component_id)
    datagrams = isinstance(conn, mavutil.mavudp)
    conn.mav = Codec(conn, srcSystem=system_id, srcComponent=component_id, datagrams=datagrams)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    conn.first_byte = False  # never let pymavlink's auto-detection switch the global dialect
    if datagrams:
        conn.recv = lambda n=None: _recv_datagram(conn, n)
    return conn


def local_port(conn: Any) -> int:
    """The local port a UDP or TCP connection is bound to (e.g. after opening ``udpin:127.0.0.1:0``)."""
    return int(conn.port.getsockname()[1])
