"""Benchmark: upload and verify (read back, compare) an 800-item mission over loopback UDP. Target: < 2 s.

Peers: ``fake`` is the scripted fake vehicle of the link tests (pure Python, in a thread of this process, so
both ends share one interpreter); ``mavsdk`` is MAVSDK's MissionRawServer (C++, its own threads).

    python bench/upload_speed.py [--peer fake|mavsdk|both] [--items 800] [--repeat 3]

Prints one line per run and exits 1 if the best run of a peer misses the target.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # before the tests' folders: their gcs_planner/ must not shadow the package
sys.path += [str(ROOT / "tests"), str(ROOT / "tests" / "gcs_planner" / "link")]  # the fake vehicle and
# the loopback-port helper live with the tests

from gcs_planner import link  # noqa: E402
from mavlink_mission.item import MissionItem
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

TARGET_S = 2.0


def mission(n: int) -> list[MissionItem]:
    """``n`` distinct NAV_WAYPOINT items."""
    rel = mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    return [MissionItem(seq=i, frame=rel, command=mavlink2.MAV_CMD_NAV_WAYPOINT, current=int(i == 0),
                        param2=2.0, x=473977418 + 97 * i, y=85455939 - 53 * i, z=50.0 + 0.1 * (i % 100))
            for i in range(n)]


@contextmanager
def fake_peer() -> Iterator[str]:
    """The link tests' fake vehicle; yields the URL to connect to."""
    from test_link_fakes import FakeVehicle

    with FakeVehicle() as vehicle:
        yield vehicle.url


@contextmanager
def mavsdk_peer() -> Iterator[str]:
    """MAVSDK configured as an autopilot with a MissionRawServer; yields the URL to connect to."""
    import mavsdk
    from mavsdk.plugins.mission_raw_server import MissionRawServer

    from loopback import free_port

    port = free_port()  # MAVSDK takes a port number, not a bound socket
    sdk = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.AUTOPILOT))
    try:
        if sdk.add_any_connection(f"udpin://127.0.0.1:{port}") != mavsdk.ConnectionResult.SUCCESS:
            raise RuntimeError(f"MAVSDK could not listen on udp port {port}")
        server = MissionRawServer(sdk.server_component())  # noqa: F841  (kept alive while the peer runs)
        yield f"udpout:127.0.0.1:{port}"
    finally:
        sdk.destroy()


PEERS: dict[str, Callable[[], Any]] = {"fake": fake_peer, "mavsdk": mavsdk_peer}


def run(peer: str, n_items: int, repeat: int) -> float:
    """Best upload+verify time in seconds over ``repeat`` runs against ``peer``; prints every run."""
    items = mission(n_items)
    times = []
    with PEERS[peer]() as url, link.connect(url, timeout_s=10) as gcs:
        for k in range(repeat):
            started = time.perf_counter()
            result = gcs.upload_and_verify(items)
            elapsed = time.perf_counter() - started
            times.append(elapsed)
            print(f"{peer:6s} run {k + 1}: {n_items} items upload+verify {elapsed:.3f} s "
                  f"(upload {result.upload.duration_s:.3f} s, read-back {result.downloaded.duration_s:.3f} s)")
    best = min(times)
    print(f"{peer:6s} best {best:.3f} s, median {statistics.median(times):.3f} s, target < {TARGET_S:.1f} s: "
          f"{'ok' if best < TARGET_S else 'MISSED'}")
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--peer", choices=["fake", "mavsdk", "both"], default="both")
    parser.add_argument("--items", type=int, default=800)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    peers = ["fake", "mavsdk"] if args.peer == "both" else [args.peer]
    missed = False
    for peer in peers:
        missed |= run(peer, args.items, args.repeat) >= TARGET_S
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
