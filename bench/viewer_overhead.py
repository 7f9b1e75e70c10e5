"""How much logging a flight to rerun slows the closed loop (floor: at most 10 %).

Part 1, the closed loop: a mission (default missions/survey_lawnmower.plan, ~170 s of flight, ~1700 samples)
planned once, then flown repeatedly by the embedded simulated vehicle
(in this process, as ``gcs-planner fly`` does) and recorded by ``gcs_planner.flight.recording.record_flight``,
alternately with the viewer off and saving to an .rrd through ``gcs_planner.viewer.TelemetryLogger`` (one
sample per GLOBAL_POSITION_INT, 10 Hz of simulated time). The figure is the median wall time of
``record_flight`` with the viewer over without it. Two speedups: ``--speedup`` (paced; the fly default is 100,
i.e. 1000 telemetry samples per wall second) and 0 (the vehicle runs as fast as it can: CPU-bound, the worst
case for the logger, which then competes with the vehicle thread for the GIL).

Part 2, per-sample cost of three ways to grow the track (synthetic samples, no flight): the whole track
re-logged every sample (O(n^2)), one ``rr.log`` call per entity per sample, and what the viewer does
(buffered, ``rr.send_columns`` per flush, track in blocks).

    python bench/viewer_overhead.py [--repeats 5] [--speedup 100] [--mission paper_scenario2]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np
from gcs_planner.planning import VehicleStart

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"


def fly_once(plan, mission, speedup: float, rrd: Path | None) -> tuple[float, int, bool]:
    """One flight; returns (wall s of record_flight, position samples, complete). ``rrd`` None: viewer off."""
    from gcs_planner import viewer as vw
    from gcs_planner.flight.recording import record_flight
    from gcs_planner.link import connect
    from mavlink_mission.geodesy import EnuOrigin
    from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

    origin = plan.runs[0].origin
    config = VehicleConfig(home=EnuOrigin(origin.lat_deg, origin.lon_deg, origin.alt_m),
                           endpoints=("udpin:127.0.0.1:0",), speedup=speedup, launch_heading=0.0)
    viewer = vw.open_viewer("off") if rrd is None else vw.open_viewer("save", rrd)
    with viewer, SimulatedVehicle(config) as sim, connect(f"udpout:127.0.0.1:{sim.local_ports[0]}") as link:
        hook = None
        if viewer.enabled:
            viewer.log_mission_plan(plan)
            hook = viewer.telemetry_hook(plan, seq_offset=1 if link.info.home_at_seq0 else 0,
                                         system_id=link.info.system_id, component_id=link.info.component_id)
            link.connection.message_hooks.append(hook)
        link.upload_and_verify(list(plan.timed.mission.items), home=mission.home)
        started = time.perf_counter()
        log = record_flight(link, timeout_s=120.0, origin=origin)
        wall = time.perf_counter() - started
        if hook is not None:
            link.connection.message_hooks.remove(hook)
    return wall, int(log.position_time_s.size), bool(log.complete)


def closed_loop(mission_name: str, repeats: int, speedup: float, workdir: Path) -> float:
    from gcs_planner.missions import read_mission
    from gcs_planner.planning import plan_mission

    mission = read_mission(MISSIONS / f"{mission_name}.plan")
    plan = plan_mission(mission, start=VehicleStart(course_rad=0.0))
    fly_once(plan, mission, speedup, None)  # warm up (imports, numba, sockets)
    fly_once(plan, mission, speedup, workdir / "warm.rrd")
    off, on, samples = [], [], []
    for i in range(repeats):
        for mode in ("off", "save"):
            wall, n, complete = fly_once(plan, mission, speedup, None if mode == "off" else workdir / f"{i}.rrd")
            if not complete:
                print(f"  warning: flight {i} ({mode}) did not complete", file=sys.stderr)
            (off if mode == "off" else on).append(wall)
            samples.append(n)
    ratio = statistics.median(on) / statistics.median(off)
    best = min(on) / min(off)
    print(f"{mission_name}, speedup {speedup:g}: {statistics.median(samples):.0f} samples a flight; record_flight "
          f"median {statistics.median(off):.3f} s off, {statistics.median(on):.3f} s saving (.rrd) -> ratio "
          f"{ratio:.3f} ({100 * (ratio - 1):+.1f} %); fastest of each {best:.3f} ({100 * (best - 1):+.1f} %)")
    print(f"  off  {' '.join(f'{w:.3f}' for w in off)}\n  save {' '.join(f'{w:.3f}' for w in on)}")
    return ratio


def strategies(n: int, workdir: Path) -> None:
    import rerun as rr

    from gcs_planner import viewer as vw

    rng = np.random.default_rng(0)
    pos = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    lat, lon = -35.36 + 1e-6 * pos[:, 1], 149.16 + 1e-6 * pos[:, 0]

    def naive() -> None:
        rec = rr.RecordingStream("wayfinder_bench", recording_id=uuid.uuid4())
        rec.save(workdir / "naive.rrd")
        for i in range(n):
            rec.set_time("sim_time", duration=0.1 * i)
            rec.log("world/flight/track", rr.LineStrips3D([pos[:i + 1]]))
            rec.log("map/flight/track", rr.GeoLineStrings(lat_lon=[np.column_stack([lat[:i + 1], lon[:i + 1]])]))
            rec.log("world/flight/vehicle", rr.Transform3D(translation=pos[i]))
            rec.log("plots/flight/cross_track_m", rr.Scalars(float(pos[i, 0])))
            rec.log("plots/flight/lateral_accel_m_s2", rr.Scalars(float(pos[i, 1])))
        rec.flush()
        rec.disconnect()

    def per_sample_log() -> None:
        rec = rr.RecordingStream("wayfinder_bench", recording_id=uuid.uuid4())
        rec.save(workdir / "per_sample.rrd")
        for i in range(n):
            rec.set_time("sim_time", duration=0.1 * i)
            rec.log("world/flight/track", rr.LineStrips3D([pos[max(i - 1, 0):i + 1]]))  # one segment a sample
            rec.log("map/flight/vehicle", rr.GeoPoints(lat_lon=[[lat[i], lon[i]]]))
            rec.log("world/flight/vehicle", rr.Transform3D(translation=pos[i]))
            rec.log("plots/flight/cross_track_m", rr.Scalars(float(pos[i, 0])))
            rec.log("plots/flight/lateral_accel_m_s2", rr.Scalars(float(pos[i, 1])))
        rec.flush()
        rec.disconnect()

    def viewer_batched() -> None:
        with vw.open_viewer("save", workdir / "viewer.rrd", blueprint=False) as viewer:
            for i in range(n):
                viewer.log_flight_sample(0.1 * i, pos[i], 0.0, 0.1, i // 100, float(pos[i, 0]), float(pos[i, 1]),
                                         float(lat[i]), float(lon[i]))

    print(f"per-sample cost, {n} synthetic samples (track, map, pose, 2 scalars):")
    for name, fn in (("whole track re-logged each sample (O(n^2))", naive),
                     ("one rr.log per entity per sample", per_sample_log),
                     ("gcs_planner.viewer (buffered send_columns, track blocks)", viewer_batched)):
        started = time.perf_counter()
        fn()
        dt = time.perf_counter() - started
        print(f"  {name:58s} {1e6 * dt / n:8.1f} us/sample")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--speedup", type=float, default=100.0)
    parser.add_argument("--samples", type=int, default=3000, help="synthetic samples for part 2")
    parser.add_argument("--mission", default="survey_lawnmower", help="a mission of missions/ (without .plan)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        ratios = [closed_loop(args.mission, args.repeats, args.speedup, workdir),
                  closed_loop(args.mission, args.repeats, 0.0, workdir)]
        strategies(args.samples, workdir)
    worst = max(ratios)
    verdict = "within" if worst <= 1.10 else "OVER"
    print(f"worst closed-loop ratio {worst:.3f}: {verdict} the 10 % floor")
    return 0 if worst <= 1.10 else 1


if __name__ == "__main__":
    sys.exit(main())
