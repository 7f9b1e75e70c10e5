"""A seeded UDP proxy between a ground station and a vehicle on loopback, for the fault tests and bench/faults.py.

Each datagram, in each direction, is dropped (``loss``), corrupted (``corrupt``: one bit flipped), delayed by a
uniform ``delay_s`` range (a fraction ``delayed`` of them; the delays reorder datagrams), and sent twice
(``duplicate``, the copy with a delay of its own); ``byte_rate`` (bytes/s) makes each direction a serial line: a datagram leaves when the line is free, after
the previous one's bytes (a telemetry radio: 57600 baud 8N1 carries 5760 bytes/s). ``cut()`` drops everything
until ``restore()``; ``watch(callback)`` calls ``callback(direction, types)`` with the MAVLink message types of
each datagram before it is forwarded (a test can cut the link at a chosen moment).

The ground station sends to ``url`` (``udpout:127.0.0.1:<front port>``); the proxy forwards to ``vehicle_port``
and sends the vehicle's replies to the last ground-station address it saw. A single thread, every wait a
bounded select; it stops with the context manager.
"""
from __future__ import annotations

import heapq
import random
import select
import socket
import threading
import time
from collections.abc import Callable

from mavlink_mission.connection import Codec

UP, DOWN = "up", "down"


class FaultProxy:
    """Forwards UDP datagrams between a ground station and a vehicle with seeded faults (see the module docstring)."""

    def __init__(self, vehicle_port: int, *, loss: float = 0.0, duplicate: float = 0.0,
                 delay_s: tuple[float, float] = (0.0, 0.0), delayed: float = 1.0, corrupt: float = 0.0,
                 byte_rate: float | None = None, seed: int = 1) -> None:
        self.loss, self.duplicate, self.delay_s, self.corrupt = loss, duplicate, delay_s, corrupt
        self.delayed = delayed
        self.byte_rate = byte_rate
        self._rng = {UP: random.Random(seed), DOWN: random.Random(seed + 1)}
        self._front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._front.bind(("127.0.0.1", 0))
        self._back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._back.connect(("127.0.0.1", vehicle_port))
        self.url = f"udpout:127.0.0.1:{self._front.getsockname()[1]}"
        self.received = {UP: 0, DOWN: 0}
        self.forwarded = {UP: 0, DOWN: 0}
        self.dropped = {UP: 0, DOWN: 0}
        self.duplicated = {UP: 0, DOWN: 0}
        self.bytes_forwarded = {UP: 0, DOWN: 0}
        self._line_free = {UP: 0.0, DOWN: 0.0}
        self._queue: list[tuple[float, int, str, bytes]] = []
        self._order = 0
        self._cut = False
        self._watchers: list[Callable[[str, list[str]], None]] = []
        self._codec = Codec(None, datagrams=True)
        self._codec.robust_parsing = True
        self._gcs_addr: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fault-proxy", daemon=True)

    def __enter__(self) -> FaultProxy:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self._front.close()
        self._back.close()

    def cut(self) -> None:
        """Drop everything, both ways, from now on (a link outage)."""
        self._cut = True

    def restore(self) -> None:
        """End an outage."""
        self._cut = False

    def watch(self, callback: Callable[[str, list[str]], None]) -> None:
        """Call ``callback(direction, message types)`` for each datagram received, before its faults."""
        self._watchers.append(callback)

    # ------------------------------------------------------------------ loop

    def _run(self) -> None:
        while not self._stop.is_set():
            now = time.monotonic()
            while self._queue and self._queue[0][0] <= now:
                _, _, direction, data = heapq.heappop(self._queue)
                self._send(direction, data)
            wait = 0.05 if not self._queue else min(max(self._queue[0][0] - now, 0.0), 0.05)
            readable, _, _ = select.select([self._front, self._back], [], [], wait)
            for sock in readable:
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if sock is self._front:
                    self._gcs_addr = addr
                    self._arrive(UP, data)
                elif self._gcs_addr is not None:
                    self._arrive(DOWN, data)

    def _types(self, data: bytes) -> list[str]:
        out = []
        msg = self._codec.parse_char(data)
        while msg is not None:
            out.append(msg.get_type())
            msg = self._codec.parse_char(b"")
        return out

    def _arrive(self, direction: str, data: bytes) -> None:
        self.received[direction] += 1
        if self._watchers:
            types = self._types(data)
            for callback in self._watchers:
                callback(direction, types)
        rng = self._rng[direction]  # a fault that is off draws nothing: each fault's draws stay its own
        if self._cut or (self.loss and rng.random() < self.loss):
            self.dropped[direction] += 1
            return
        if self.corrupt and rng.random() < self.corrupt:
            data = bytearray(data)
            bit = rng.randrange(len(data) * 8)
            data[bit // 8] ^= 1 << (bit % 8)
            data = bytes(data)
        copies = 2 if self.duplicate and rng.random() < self.duplicate else 1
        self.duplicated[direction] += copies - 1
        for _ in range(copies):
            delayed = self.delay_s[1] > 0 and rng.random() < self.delayed
            self._schedule(direction, data, time.monotonic() + (rng.uniform(*self.delay_s) if delayed else 0.0))

    def _schedule(self, direction: str, data: bytes, at: float) -> None:
        if self.byte_rate is not None:  # a serial line: one datagram after the other
            at = max(at, self._line_free[direction]) + len(data) / self.byte_rate
            self._line_free[direction] = at
        if at <= time.monotonic() and not self._queue:
            self._send(direction, data)
            return
        self._order += 1
        heapq.heappush(self._queue, (at, self._order, direction, data))

    def _send(self, direction: str, data: bytes) -> None:
        try:
            if direction == UP:
                self._back.send(data)
            else:
                self._front.sendto(data, self._gcs_addr)
        except OSError:
            return
        self.forwarded[direction] += 1
        self.bytes_forwarded[direction] += len(data)
