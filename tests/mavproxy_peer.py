"""MAVProxy (the ``MAVProxy`` package on PyPI, ArduPilot's command-line ground station) as a test peer.

A real ``mavproxy.py`` process, headless: its default modules only (no ``--console``/``--map``, so no wx GUI),
``--no-state`` (no logs written), HOME pointed at a scratch directory (no ``~/.mavproxyrc`` or
``~/.mavproxy/mavinit.scr`` of whoever runs the tests). Either driven by typed commands on stdin (MAVProxy's
interactive shell reads lines from a pipe as from a terminal; EOF ends it), or a router
(``--non-interactive``) that forwards between ``--master`` and each ``--out``.

Every wait is bounded and :meth:`MavProxy.close` (also on ``__exit__``) ends the process: SIGTERM (MAVProxy's
quit handler), then SIGKILL if it has not gone within a few seconds.
"""
from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest


def require_mavproxy() -> None:
    """Skip (with the reason) where MAVProxy is not installed; it is in the ``dev`` extra, so CI has it."""
    if importlib.util.find_spec("MAVProxy") is None:
        pytest.skip("MAVProxy is not installed (pip install -e '.[dev]')")


class MavProxy:
    """One ``mavproxy.py`` process: ``master`` the vehicle link, ``outs`` the ``--out`` endpoints (pymavlink URLs).

    ``interactive``: commands on stdin (:meth:`send`); else ``--non-interactive`` (a router). ``lines`` is every
    line it printed so far (stdout and stderr, prompts included).
    """

    def __init__(self, master: str, state_dir: Path, outs: tuple[str, ...] = (), interactive: bool = True,
                 extra_args: tuple[str, ...] = ()) -> None:
        state_dir.mkdir(parents=True, exist_ok=True)
        self.args = [sys.executable, "-m", "MAVProxy.mavproxy", f"--master={master}", "--no-state",
                     *(f"--out={out}" for out in outs), *extra_args]
        if not interactive:
            self.args.append("--non-interactive")
        self.interactive = interactive
        self.state_dir = state_dir
        self.lines: list[str] = []
        self._changed = threading.Condition()
        self.proc: subprocess.Popen | None = None

    def __enter__(self) -> MavProxy:
        env = dict(os.environ, HOME=str(self.state_dir), PYTHONUNBUFFERED="1")
        env.pop("DISPLAY", None)  # headless, whatever the developer's session has
        self.proc = subprocess.Popen(self.args, cwd=self.state_dir, env=env, text=True, bufsize=1,
                                     stdin=subprocess.PIPE if self.interactive else subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        threading.Thread(target=self._read, name="mavproxy-stdout", daemon=True).start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _read(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._changed:
                self.lines.append(line.rstrip("\n"))
                self._changed.notify_all()

    def mark(self) -> int:
        """A position in ``lines``: wait for what is printed after it."""
        with self._changed:
            return len(self.lines)

    def send(self, command: str) -> int:
        """Type ``command`` into MAVProxy's shell; returns the mark just before it."""
        assert self.proc is not None and self.proc.stdin is not None
        start = self.mark()
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return start

    def wait_for(self, pattern: str, since: int = 0, timeout: float = 10.0, count: int = 1) -> list[re.Match]:
        """The first ``count`` matches of regex ``pattern`` (searched in each line printed from ``since`` on),
        waiting at most ``timeout`` s; AssertionError with MAVProxy's recent output if they do not come."""
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout
        with self._changed:
            while True:
                found = [m for m in (regex.search(line) for line in self.lines[since:]) if m]
                if len(found) >= count:
                    return found[:count]
                left = deadline - time.monotonic()
                if left <= 0 or (self.proc is not None and self.proc.poll() is not None):
                    tail = "\n".join(self.lines[-40:])
                    raise AssertionError(f"MAVProxy printed {len(found)} of {count} lines matching {pattern!r} "
                                         f"within {timeout} s; its last output:\n{tail}")
                self._changed.wait(min(left, 0.2))

    def output(self, since: int = 0) -> str:
        with self._changed:
            return "\n".join(self.lines[since:])

    def close(self) -> None:
        """End MAVProxy: SIGTERM, then SIGKILL after 5 s; never raises."""
        proc = self.proc
        if proc is None or proc.poll() is not None:
            return
        try:
            proc.terminate()
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5.0)
        except OSError:
            pass
