"""MAVLink 2 signing: key files, replay protection, and setting a connection up to require signatures.

Replay protection follows the signing section of the MAVLink guide (https://mavlink.io/en/guide/message_signing.html):
a timestamp is in 10 µs units since 2015-01-01 00:00 UTC; within one stream (link id, system, component) a
frame is accepted only if its timestamp is newer than the last one accepted; a new stream's first frame only
if it is at most a minute behind the receiver's time. On top of that, a :class:`ReplayGuard`:

- is one table for every endpoint it is given to (the simulated vehicle gives one to all of its endpoints), so
  a frame captured on one endpoint and replayed on another is as old there as on the first;
- starts at the current time when it is made (every start of the vehicle or of the ground station), so a frame
  captured before the start is refused even though the table has forgotten its stream;
- records a timestamp only when asked by a codec that has already verified the frame's signature
  (``mavlink_mission.connection.Codec``), so a forged frame changes nothing.
"""
from __future__ import annotations

import hashlib
import threading
import time
from pathlib import Path

SIGNING_EPOCH_UNIX_S = 1420070400
"""2015-01-01 00:00:00 UTC, the origin of MAVLink 2 signing timestamps (s since the Unix epoch)."""
TIMESTAMP_UNITS_PER_S = 100_000
"""Signing timestamps count 10 µs units."""
NEW_STREAM_WINDOW = 60 * TIMESTAMP_UNITS_PER_S
"""A new stream's first timestamp may be this far behind the receiver's time (one minute, as the guide says)."""


class SigningKeyError(ValueError):
    """The signing key file is missing, unreadable or empty."""


def signing_timestamp_now(unix_time_s: float | None = None) -> int:
    """The signing timestamp (10 µs units since 2015-01-01 UTC) of ``unix_time_s`` (default: now)."""
    now = time.time() if unix_time_s is None else unix_time_s
    return int(max(now - SIGNING_EPOCH_UNIX_S, 0.0) * TIMESTAMP_UNITS_PER_S)


class ReplayGuard:
    """The newest accepted timestamp of every signed stream, shared by all the endpoints it is given to.

    ``started``: the signing timestamp at which the table starts (default: now); no frame at or before it is
    accepted. Thread-safe.
    """

    def __init__(self, started: int | None = None) -> None:
        self.started = signing_timestamp_now() if started is None else int(started)
        self._streams: dict[tuple[int, int, int], int] = {}
        self._lock = threading.Lock()
        self.refused = 0

    def accept(self, stream: tuple[int, int, int], timestamp: int, now: int | None = None) -> bool:
        """True (and ``timestamp`` recorded) if a verified frame of ``stream`` (link id, system, component) with
        ``timestamp`` is not a replay; False (nothing recorded) if it is. ``now``: the receiver's time."""
        with self._lock:
            last = self._streams.get(stream)
            if last is not None:
                fresh = timestamp > last
            else:
                current = signing_timestamp_now() if now is None else now
                fresh = timestamp > self.started and timestamp + NEW_STREAM_WINDOW >= current
            if fresh:
                self._streams[stream] = timestamp
            else:
                self.refused += 1
            return fresh

    def newest(self, stream: tuple[int, int, int]) -> int | None:
        """The newest timestamp accepted for ``stream``, None if none."""
        with self._lock:
            return self._streams.get(stream)


def key_from_text(data: bytes) -> bytes:
    """The 32-byte secret key a key file's content means.

    64 hexadecimal digits are the key itself; exactly 32 other bytes are taken raw; anything else is a
    passphrase whose SHA-256 is the key (as MAVProxy's ``signing setup PASSPHRASE`` does).
    """
    text = data.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    if len(data) == 32:
        return bytes(data)
    if not text:
        raise SigningKeyError("signing key file is empty")
    return hashlib.sha256(text).digest()


def load_signing_key(path: str | Path) -> bytes:
    """Read a signing key file (see ``key_from_text``); SigningKeyError with a one-line reason on failure."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"cannot read signing key file {path}: {exc.strerror or exc}") from None
    return key_from_text(data)


def require_signing(connection, key: bytes, guard: ReplayGuard | None = None, *,
                    accept_unsigned: bool = False) -> ReplayGuard:
    """Make ``connection`` (opened by ``mavlink_mission.connection.open_connection``) sign what it sends and check
    what it receives against ``key`` and ``guard`` (a new one if None); returns the guard.

    A frame with a bad signature or a replayed timestamp is refused (pymavlink turns it into BAD_DATA).
    ``accept_unsigned``: also let frames without any signature through (a ground station talking to a vehicle
    that does not sign); a frame whose signature fails is refused all the same.
    """
    guard = guard if guard is not None else ReplayGuard()
    codec = connection.mav
    codec.replay_guard = guard
    allow = (lambda mav, _msg_id: not mav.signature_failed) if accept_unsigned else None
    connection.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=allow,
                             initial_timestamp=signing_timestamp_now())
    return guard
