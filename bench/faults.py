"""Benchmark: the link under faults, against the simulated vehicle on loopback (issues 13, 16 and 15 §4).

Every upload case is seeded trials of ``upload_and_verify`` through the fault proxy of the tests
(``tests/fault_proxy.py``), judged by an independent observer: the vehicle's own store, read from the vehicle
object (not over the link). Columns:

- verified: the ground station reported success and the vehicle holds the new mission;
- false success: it reported success and the vehicle does not hold the new mission (must be 0);
- new held: it reported a failure while the vehicle holds the new mission, and whether the report said so
  (``ok/n``: of n such failures, ok said "NEW" or "unknown", never "previous" or "neither");
- wrong: a failure whose report contradicts what the vehicle holds (must be 0);
- partial or mixed: the vehicle holds neither the old nor the new mission (a single uploader: must be 0);
- median time: of the trials, wall seconds from the call to its return (reading the old mission, uploading,
  verifying; on a failure also finding out what the vehicle holds).

The other cases print their own figures: upload speed on loopback (items/s) and over a 57600-baud radio
(a proxy limiting each direction to 5760 bytes/s), command probes answered under 1 MB/s of garbage and under
junk datagrams, heartbeat and position rates under garbage, a 354-item fly under a flood of 1000 telemetry
requests a second, two ground stations at once, replayed signed commands, and RSS over a 10-hour simulated
flight.

    python bench/faults.py [--quick] [--trials N] [--parallel P] [--case NAME ...]

``--quick`` runs the short cases the tests also run (a few trials each); the default is the full bench.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import os
import random
import socket
import statistics
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]
sys.path += [str(ROOT / "tests")]  # the fault proxy lives with the tests

from fault_proxy import DOWN, FaultProxy  # noqa: E402
from gcs_planner import link  # noqa: E402
from gcs_planner.link import LinkError, VehicleHolds  # noqa: E402
from mavlink_mission.autopilots import ARDUPLANE, PX4_FIXED_WING  # noqa: E402
from mavlink_mission.geodesy import EnuOrigin  # noqa: E402
from mavlink_mission.item import MissionItem  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as m2  # noqa: E402
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig  # noqa: E402

HOME = EnuOrigin(47.397742, 8.545594, 488.0)
RADIO_BYTES_PER_S = 57600 / 10  # 8N1: ten bits a byte


def mission(n: int, shift: int = 0) -> list[MissionItem]:
    """``n`` distinct NAV_WAYPOINT items ~100 m apart (``shift`` moves them: another mission of the same size)."""
    rel = m2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    return [MissionItem(seq=i, frame=rel, command=m2.MAV_CMD_NAV_WAYPOINT, param2=2.0,
                        x=473977418 + 9000 * (i % 20) + 7 * shift, y=85455939 + 9000 * (i // 20) - 11 * shift,
                        z=50.0 + 0.25 * (i % 40))
            for i in range(n)]


def holds(vehicle: SimulatedVehicle, items: list[MissionItem]) -> bool:
    """The observer: the vehicle's store is ``items`` as its autopilot stores them."""
    model = vehicle.config.autopilot
    stored = list(vehicle.mission_items)[1 if model.home_at_seq0 else 0:]
    stored = [replace(item, seq=i, current=0) for i, item in enumerate(stored)]
    return link.first_difference(model.stored_mission(items), stored, centimetre_altitude=model is ARDUPLANE) is None


def vehicle(autopilot=ARDUPLANE, **kw) -> SimulatedVehicle:
    return SimulatedVehicle(VehicleConfig(home=HOME, endpoints=("udpin:127.0.0.1:0",), speedup=1.0,
                                          autopilot=autopilot, **kw))


# ------------------------------------------------------------------------------------------- upload trials


@dataclass
class Trial:
    """One upload: what the ground station said, what the vehicle held, how long it took (s)."""

    success: bool
    truth: str  # "new", "old", "other"
    holds: VehicleHolds | None
    seconds: float
    message: str = ""
    datagrams: int = 0


@dataclass
class UploadCase:
    """A fault case: proxy settings, mission size, trials."""

    name: str
    items: int
    proxy: dict = field(default_factory=dict)
    trials: int = 20
    autopilot: object = ARDUPLANE
    outage_after_last_item: bool = False


def run_trial(case: UploadCase, seed: int) -> Trial:
    old, new = mission(5, shift=1000 + seed), mission(case.items, shift=seed)
    with vehicle(case.autopilot) as v:
        with link.connect(f"udpout:127.0.0.1:{v.local_ports[0]}", timeout_s=10) as gcs:
            gcs.upload_and_verify(old)
        with FaultProxy(v.local_ports[0], seed=seed, **case.proxy) as proxy:
            if case.outage_after_last_item:
                armed = {"on": False}
                proxy.watch(lambda d, types: (armed.update(on=False), proxy.cut()) if armed["on"] and d == DOWN
                            and "MISSION_ACK" in types else None)
            started = time.monotonic()
            with link.connect(proxy.url, timeout_s=20) as gcs:
                if case.outage_after_last_item:
                    upload = gcs.upload_mission

                    def watched(*a, **k):
                        armed["on"] = True
                        return upload(*a, **k)
                    gcs.upload_mission = watched
                try:
                    gcs.upload_and_verify(new)
                    success, said, message = True, None, ""
                except LinkError as exc:
                    success, said, message = False, exc.holds, str(exc)
            seconds = time.monotonic() - started
            datagrams = proxy.received["up"] + proxy.received["down"]
        truth = "new" if holds(v, new) else "old" if holds(v, old) else "other"
    return Trial(success, truth, said, seconds, message, datagrams)


def judge(trials: list[Trial]) -> dict:
    verified = sum(t.success and t.truth == "new" for t in trials)
    false_success = sum(t.success and t.truth != "new" for t in trials)
    new_failed = [t for t in trials if not t.success and t.truth == "new"]
    told = sum(t.holds in (VehicleHolds.NEW_UNVERIFIED, VehicleHolds.UNKNOWN) for t in new_failed)
    right = {"new": (VehicleHolds.NEW_UNVERIFIED, VehicleHolds.UNKNOWN),
             "old": (VehicleHolds.PREVIOUS, VehicleHolds.UNKNOWN, None),
             "other": (VehicleHolds.NEITHER, VehicleHolds.UNKNOWN)}
    wrong = sum(not t.success and t.holds not in right[t.truth] for t in trials)
    return {"verified": verified, "false": false_success, "new_held": f"{told}/{len(new_failed)}",
            "wrong": wrong, "mixed": sum(t.truth == "other" for t in trials),
            "median_s": statistics.median(t.seconds for t in trials),
            "datagrams": statistics.median(t.datagrams for t in trials)}


def upload_cases(quick: bool, trials: int | None) -> list[UploadCase]:
    n = trials or (3 if quick else 20)
    cases = [
        UploadCase("no faults, 100 items", 100, trials=min(n, 5)),
        UploadCase("10 % loss each way, 100 items", 100, {"loss": 0.1}, n),
        UploadCase("30 % loss each way, 100 items", 100, {"loss": 0.3}, n),
        UploadCase("20 % dup + 20 % delayed 0-200 ms, 100 items", 100,
                   {"duplicate": 0.2, "delay_s": (0.0, 0.2), "delayed": 0.2}, n),
        UploadCase("5 % dup, 100 items", 100, {"duplicate": 0.05}, n),
        UploadCase("2 % bit flips, 100 items", 100, {"corrupt": 0.02}, n),
        UploadCase("outage just after the last item, 100 items", 100, {}, min(n, 5), outage_after_last_item=True),
        UploadCase("30 % loss each way, 100 items, PX4", 100, {"loss": 0.3}, min(n, 10), PX4_FIXED_WING),
    ]
    if not quick:
        cases += [UploadCase("20 % dup + every datagram delayed 0-200 ms, 100 items", 100,
                             {"duplicate": 0.2, "delay_s": (0.0, 0.2)}, n),
                  UploadCase("20 % dup + 20 % delayed 0-200 ms, 500 items", 500,
                             {"duplicate": 0.2, "delay_s": (0.0, 0.2), "delayed": 0.2}, n),
                  UploadCase("40 % loss each way, 500 items", 500, {"loss": 0.4}, 2)]
    return cases


def bench_uploads(quick: bool, trials: int | None, parallel: int, only: str | None = None) -> None:
    print(f"{'case':<48} {'trials':>6} {'verified':>8} {'false':>6} {'new held':>9} {'wrong':>6} {'mixed':>6} "
          f"{'median s':>9} {'datagrams':>9}")
    for case in upload_cases(quick, trials):
        if only is not None and only not in case.name:
            continue
        with concurrent.futures.ThreadPoolExecutor(max_workers=parallel) as pool:
            results = list(pool.map(lambda seed: run_trial(case, seed), range(1, case.trials + 1)))
        j = judge(results)
        print(f"{case.name:<48} {case.trials:>6} {j['verified']:>8} {j['false']:>6} {j['new_held']:>9} "
              f"{j['wrong']:>6} {j['mixed']:>6} {j['median_s']:>9.1f} {j['datagrams']:>9.0f}", flush=True)
        for t in results:
            if not t.success:
                print(f"    failed ({t.truth} held): {t.message[:160]}")


# ------------------------------------------------------------------------------------------- speed


@contextmanager
def sitl_bridge_process(autopilot, capacity: int):
    """``sitl-bridge`` in a process of its own (as a real autopilot is), sending to a free loopback port; yields
    the ground station's URL."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "sitl_bridge.cli", "--connect", f"udpout:127.0.0.1:{port}",
                             "--home", f"{HOME.lat_deg},{HOME.lon_deg},{HOME.alt_m}", "--autopilot", autopilot.name,
                             "--mission-capacity", str(capacity)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        yield f"udpin:127.0.0.1:{port}"
    finally:
        proc.terminate()
        proc.wait(10)


def bench_speed(quick: bool) -> None:
    """Upload + verify on loopback (items/s): the vehicle as its own process (sitl-bridge), and in this one (a
    thread: both ends then share one interpreter); and over a 57600-baud radio."""
    sizes = (500,) if quick else (500, 2000)
    for autopilot in (ARDUPLANE, PX4_FIXED_WING):
        with sitl_bridge_process(autopilot, max(max(sizes) + 1, 724)) as url, \
                link.connect(url, timeout_s=20) as gcs:
            gcs.upload_and_verify(mission(3))
            for n in sizes:
                result = gcs.upload_and_verify(mission(n))
                both = result.upload.duration_s + result.downloaded.duration_s
                print(f"loopback, sitl-bridge process, {autopilot.name}, {n} items: upload + verify {both:.2f} s = "
                      f"{n / both:.0f} items/s (upload {n / result.upload.duration_s:.0f}/s, read-back "
                      f"{n / result.downloaded.duration_s:.0f}/s)", flush=True)
    for autopilot in (ARDUPLANE, PX4_FIXED_WING):
        for n in sizes:
            items = mission(n)
            with vehicle(autopilot, mission_capacity=max(n + 1, 724)) as v, \
                    link.connect(f"udpout:127.0.0.1:{v.local_ports[0]}", timeout_s=10) as gcs:
                gcs.upload_and_verify(mission(3))
                started = time.monotonic()
                result = gcs.upload_and_verify(items)
                total = time.monotonic() - started
            both = result.upload.duration_s + result.downloaded.duration_s
            print(f"loopback, in-process thread, {autopilot.name}, {n} items: upload + verify {both:.2f} s = {n / both:.0f} items/s "
                  f"(upload {n / result.upload.duration_s:.0f}/s, read-back {n / result.downloaded.duration_s:.0f}/s);"
                  f" with the read of the old mission {total:.2f} s", flush=True)
    for n in ((100,) if quick else (100, 500)):
        items = mission(n)
        with vehicle() as v, FaultProxy(v.local_ports[0], byte_rate=RADIO_BYTES_PER_S) as proxy, \
                link.connect(proxy.url, timeout_s=20) as gcs:
            gcs.upload_and_verify(mission(3))
            started = time.monotonic()
            result = gcs.upload_and_verify(items)
            total = time.monotonic() - started
        print(f"57600 baud, {n} items: upload {result.upload.duration_s:.1f} s, read-back "
              f"{result.downloaded.duration_s:.1f} s, the whole command {total:.1f} s "
              f"({n / result.upload.duration_s:.0f} items/s up)", flush=True)


# ------------------------------------------------------------------------------------------- floods


def _probe(gcs, timeout_s: float = 1.0) -> bool:
    """A command probe (REQUEST_MESSAGE HOME_POSITION) answered within ``timeout_s``."""
    from sitl_support import command  # noqa: PLC0415 - the tests' minimal client

    return command(gcs, m2.MAV_CMD_REQUEST_MESSAGE, float(m2.MAVLINK_MSG_ID_HOME_POSITION),
                   timeout=timeout_s) == m2.MAV_RESULT_ACCEPTED


def _rates(gcs, seconds: float) -> dict[str, float]:
    counts: dict[str, int] = {}
    until = time.monotonic() + seconds
    while time.monotonic() < until:
        msg = gcs.recv_match(type=["HEARTBEAT", "GLOBAL_POSITION_INT"], blocking=True, timeout=0.1)
        if msg is not None:
            counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
    return {k: v / seconds for k, v in counts.items()}


def bench_floods(quick: bool) -> None:
    sys.path.append(str(ROOT / "tests" / "sitl_bridge"))
    from sitl_bridge.vehicle import open_link

    seconds = 5.0 if quick else 10.0
    window = 4.0 if quick else 10.0  # rates are counted over this long (s): the heartbeat is 1 Hz
    for label, payload, rate in (("1 MB/s of random bytes", None, 1_000_000),
                                 ("20 junk datagrams/s (FD FF 00)", b"\xfd\xff\x00", 20)):
        with vehicle() as v:
            port = v.local_ports[0]
            gcs = open_link(f"udpout:127.0.0.1:{port}", 255, 190, None)
            try:
                _probe(gcs, 2.0)
                normal = _rates(gcs, window)
                stop = threading.Event()
                sent = {"bytes": 0, "since": time.monotonic()}

                def flood() -> None:
                    rng = random.Random(1)
                    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                    size = 1000 if payload is None else len(payload)
                    period = size / rate if payload is None else 1.0 / rate  # bytes/s, or datagrams/s
                    next_at = time.monotonic()
                    while not stop.is_set():
                        data = payload or bytes(rng.getrandbits(8) for _ in range(size))
                        sock.sendto(data, ("127.0.0.1", port))
                        sent["bytes"] += len(data)
                        next_at += period
                        time.sleep(max(next_at - time.monotonic(), 0.0))
                    sock.close()

                flooder = threading.Thread(target=flood, daemon=True)
                flooder.start()
                answered = probes = 0
                until = time.monotonic() + seconds
                while time.monotonic() < until:
                    probes += 1
                    answered += _probe(gcs)
                flooded = _rates(gcs, window)
                stop.set()
                flood_rate = sent["bytes"] / (time.monotonic() - sent["since"])
                flooder.join(2)
            finally:
                gcs.close()
        ratios = ", ".join(f"{k} {flooded.get(k, 0) / normal[k]:.2f}x" for k in sorted(normal))
        print(f"{label} (sent {flood_rate:,.0f} B/s): {answered}/{probes} command probes answered within 1 s; "
              f"rates under it: {ratios}; "
              f"{v.bad_frames} bad frames, {v.errors} errors", flush=True)


def bench_request_flood(quick: bool) -> None:
    """A 354-item mission uploaded, verified and flown at 50x while a second client sends 1000 telemetry
    requests (REQUEST_MESSAGE) a second."""
    from gcs_planner.flight.recording import record_flight
    from sitl_bridge.vehicle import open_link

    n = 354
    items = [replace(item, seq=i) for i, item in enumerate(mission(n))]
    config = VehicleConfig(home=HOME, endpoints=("udpin:127.0.0.1:0", "udpin:127.0.0.1:0"), speedup=50.0)
    with SimulatedVehicle(config) as v:
        flooder_conn = open_link(f"udpout:127.0.0.1:{v.local_ports[1]}", 254, 190, None)
        stop = threading.Event()

        def flood() -> None:
            next_at = time.monotonic()
            while not stop.is_set():
                flooder_conn.mav.command_long_send(1, 1, m2.MAV_CMD_REQUEST_MESSAGE, 0,
                                                   float(m2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT), 0, 0, 0, 0, 0, 0)
                while flooder_conn.recv_msg() is not None:
                    pass
                next_at += 0.001
                time.sleep(max(next_at - time.monotonic(), 0.0))

        flooder = threading.Thread(target=flood, daemon=True)
        flooder.start()
        started = time.monotonic()
        try:
            with link.connect(f"udpout:127.0.0.1:{v.local_ports[0]}", timeout_s=10) as gcs:
                result = gcs.upload_and_verify(items)
                uploaded = time.monotonic() - started
                log = record_flight(gcs, timeout_s=120.0 if quick else 600.0, until_seq=n - 1)
        finally:
            stop.set()
            flooder.join(2)
            flooder_conn.close()
    print(f"354 items under 1000 requests/s: upload + verify {uploaded:.1f} s ({result.upload.rerequests} "
          f"re-requests, {result.downloaded.item_retries} read-back retries); flight "
          f"{'complete' if log.complete else 'NOT complete: ' + log.end_reason}, {log.last_time_s:.0f} s simulated "
          f"in {log.wall_time_s:.1f} s wall", flush=True)


def bench_two_ground_stations(quick: bool, parallel: int) -> None:
    trials = 5 if quick else 20
    for label, ids in (("other ids", (255, 254)), ("same ids, two addresses", (255, 255))):
        mixed = false = wrong = 0
        outcomes: list[str] = []

        def trial(seed: int):
            old, missions = mission(5, shift=999), [mission(40, shift=seed), mission(60, shift=-seed)]
            with vehicle() as v:
                url = f"udpout:127.0.0.1:{v.local_ports[0]}"
                with link.connect(url, timeout_s=10) as gcs:
                    gcs.upload_and_verify(old)
                said: list[object] = [None, None]

                def upload(k: int) -> None:
                    with link.connect(url, timeout_s=10, source_system=ids[k]) as gcs:
                        try:
                            gcs.upload_and_verify(missions[k])
                            said[k] = "verified"
                        except LinkError as exc:
                            said[k] = exc.holds
                threads = [threading.Thread(target=upload, args=(k,)) for k in (0, 1)]
                for t in threads:
                    t.start()
                for t in threads:
                    t.join(120)
                held = [name for name, m in (("old", old), ("A", missions[0]), ("B", missions[1])) if holds(v, m)]
            return held, said

        with concurrent.futures.ThreadPoolExecutor(max_workers=parallel) as pool:
            results = list(pool.map(trial, range(1, trials + 1)))
        for held, said in results:
            if len(held) != 1:
                mixed += 1
                continue
            for k, own in enumerate(("A", "B")):
                if said[k] == "verified" and held[0] not in ("A", "B"):
                    false += 1
                truth = {"old": VehicleHolds.PREVIOUS, own: VehicleHolds.NEW_UNVERIFIED}.get(held[0],
                                                                                            VehicleHolds.NEITHER)
                if said[k] not in ("verified", truth, VehicleHolds.UNKNOWN, None):
                    wrong += 1
            outcomes.append(f"{held[0]}:{'/'.join(str(getattr(s, 'name', s)) for s in said)}")
        print(f"two ground stations ({label}): {trials} trials, {mixed} mixed, {false} false successes, {wrong} "
              f"wrong reports; outcomes {', '.join(sorted(set(outcomes)))}", flush=True)


def bench_replay() -> None:
    """A signed ARM captured and replayed on the same endpoint, the other one, and after a restart."""
    import hashlib

    from mavlink_mission.connection import Codec
    from mavlink_mission.signing import signing_timestamp_now

    key = hashlib.sha256(b"bench key").digest()
    frames: list[bytes] = []

    class Sink:
        def write(self, data):
            frames.append(bytes(data))

    def signed(on: float) -> bytes:
        codec = Codec(Sink(), srcSystem=255, srcComponent=190)
        codec.signing.secret_key, codec.signing.sign_outgoing, codec.signing.link_id = key, True, 2
        codec.signing.timestamp = signing_timestamp_now()
        codec.send(m2.MAVLink_command_long_message(1, 1, m2.MAV_CMD_COMPONENT_ARM_DISARM, 0, on, 0, 0, 0, 0, 0, 0))
        return frames[-1]

    def send(port, data):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(data, ("127.0.0.1", port))
        time.sleep(0.3)

    cfg = VehicleConfig(home=HOME, endpoints=("udpin:127.0.0.1:0", "udpin:127.0.0.1:0"), signing_key=key)
    armed = {}
    with SimulatedVehicle(cfg) as v:
        capture = signed(1.0)
        send(v.local_ports[0], capture)
        armed["fresh"] = v.armed
        send(v.local_ports[0], signed(0.0))
        send(v.local_ports[0], capture)
        armed["replay, same endpoint"] = v.armed
        send(v.local_ports[1], capture)
        armed["replay, other endpoint"] = v.armed
    with SimulatedVehicle(cfg) as v:
        send(v.local_ports[0], capture)
        armed["replay after a restart"] = v.armed
        send(v.local_ports[0], signed(1.0))
        armed["fresh after a restart"] = v.armed
    print("signed ARM: " + ", ".join(f"{k} {'armed' if a else 'refused'}" for k, a in armed.items()), flush=True)


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def bench_memory(quick: bool) -> None:
    """RSS over a long simulated flight (synchronous steps, telemetry sent to a loopback sink)."""
    hours = 1 if quick else 10
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    v = SimulatedVehicle(VehicleConfig(home=HOME, endpoints=(f"udpout:127.0.0.1:{sink.getsockname()[1]}",)))
    v.open()
    from mavlink_mission.item import MissionItem as Item
    loiter = Item(seq=1, frame=m2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=m2.MAV_CMD_NAV_LOITER_UNLIM,
                  x=473987742, y=85455940, z=80.0)
    v.server._commit(0, (ARDUPLANE.home_row(0, 0, 0.0), ARDUPLANE.store(loiter, 2)))
    v.command(m2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0, 0, 0])
    v.command(m2.MAV_CMD_MISSION_START, [0.0, 0, 0, 0])
    samples = [_rss_mb()]
    started = time.monotonic()
    for _ in range(hours):
        v.run_for(3600.0)
        while True:  # drain the sink so the kernel does not hold the telemetry
            sink.setblocking(False)
            try:
                sink.recv(65535)
            except BlockingIOError:
                break
        samples.append(_rss_mb())
    v.close()
    sink.close()
    growth = (max(samples) - samples[1]) / samples[1] * 100 if len(samples) > 1 else 0.0
    print(f"RSS over {hours} simulated hour(s) ({time.monotonic() - started:.0f} s wall): "
          f"{' '.join(f'{s:.0f}' for s in samples)} MB; after the first hour it varies by {growth:.1f} %; "
          f"flying: {v.flying}, {v.errors} errors", flush=True)


CASES = {"uploads": bench_uploads, "speed": bench_speed, "floods": bench_floods, "requests": bench_request_flood,
         "two": bench_two_ground_stations, "replay": bench_replay, "memory": bench_memory}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the short cases (a few trials each)")
    parser.add_argument("--trials", type=int, default=None, help="trials of each upload case (default 20, quick 3)")
    parser.add_argument("--parallel", type=int, default=4, help="trials run at once (they mostly wait)")
    parser.add_argument("--case", action="append", choices=sorted(CASES), help="run only these (repeatable)")
    parser.add_argument("--only", default=None, metavar="TEXT", help="upload cases whose name holds TEXT")
    args = parser.parse_args()
    for name in args.case or list(CASES):
        started = time.monotonic()
        if name == "uploads":
            bench_uploads(args.quick, args.trials, args.parallel, args.only)
        elif name == "two":
            bench_two_ground_stations(args.quick, args.parallel)
        elif name == "replay":
            bench_replay()
        else:
            CASES[name](args.quick)
        print(f"  ({name}: {time.monotonic() - started:.0f} s)\n", flush=True)


if __name__ == "__main__":
    main()
