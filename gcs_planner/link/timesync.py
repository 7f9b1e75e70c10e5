"""The ground station's side of the MAVLink timesync protocol (https://mavlink.io/en/services/timesync.html).

A component that receives a TIMESYNC request (``tc1 == 0``) answers with ``tc1`` = its own clock and ``ts1``
echoed, so that the requester learns the round trip. The ground station answers as soon as it reads the
request, so an echo also tells the vehicle that everything it sent before the request has been read: the
embedded simulated vehicle paces itself on that (``sitl_bridge.vehicle``, ``consumer_lead_s``) instead of
filling a socket buffer faster than the ground station empties it.
"""
from __future__ import annotations

import time
from typing import Any


class TimesyncResponder:
    """A pymavlink message hook that answers the TIMESYNC requests of the peers of ``conn``.

    ``answered`` counts the answers sent. Replies (``tc1 != 0``) are not answered: this ground station never
    sends requests of its own.
    """

    def __init__(self) -> None:
        self.answered = 0

    def __call__(self, conn: Any, msg: Any) -> None:
        if msg.get_type() != "TIMESYNC" or msg.tc1 != 0:
            return
        conn.mav.timesync_send(max(time.monotonic_ns(), 1), msg.ts1)
        self.answered += 1


def answer_timesync(conn: Any) -> TimesyncResponder:
    """Install a TimesyncResponder on the pymavlink connection ``conn`` (once) and return it."""
    for hook in conn.message_hooks:
        if isinstance(hook, TimesyncResponder):
            return hook
    responder = TimesyncResponder()
    conn.message_hooks.append(responder)
    return responder
