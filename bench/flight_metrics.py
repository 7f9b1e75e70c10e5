"""The flight metric of a long flight: ``flight_metrics`` on a synthetic 1-hour flight, and the cross-track
search against the all-pairs comparison it replaced, in the same run.

    python bench/flight_metrics.py [--hours 1]

The flight: 30 m/s along a gently weaving planned path sampled at 0.1 s (the solver's node spacing), flown with
3 m of noise, telemetry at 10 Hz, 120 waypoints. Prints the time of the whole metric, and the k-d tree search
against the all-pairs one on a slice short enough for the latter (ratio = all-pairs / k-d tree, same slice).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs_planner.flight.metrics import PlannedFlight, PlannedPath, distances_to_polyline, flight_metrics  # noqa: E402
from gcs_planner.flight.recording import FlightEvent, FlightLog  # noqa: E402
from mavlink_mission.geodesy import EnuOrigin  # noqa: E402


def all_pairs(points: np.ndarray, polyline: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """The previous cross-track search: every sample against every segment (O(N M))."""
    a, ab = polyline[:-1], np.diff(polyline, axis=0)
    length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    out = np.empty(len(points))
    for start in range(0, len(points), chunk):
        p = points[start:start + chunk, None, :]
        u = np.clip(np.einsum("nmj,mj->nm", p - a[None], ab) / length2, 0.0, 1.0)
        d = p - (a[None] + u[..., None] * ab[None])
        out[start:start + chunk] = np.sqrt(np.min(np.einsum("nmj,nmj->nm", d, d), axis=1))
    return out


def synthetic(hours: float, seed: int = 0) -> tuple[PlannedFlight, FlightLog]:
    rng = np.random.default_rng(seed)
    t_plan = np.arange(0.0, hours * 3600.0, 0.1)
    path = np.column_stack([30.0 * t_plan, 400.0 * np.sin(t_plan / 60.0)])
    t = np.arange(0.0, hours * 3600.0, 0.1)
    track = np.interp(t, t_plan, path[:, 0]), np.interp(t, t_plan, path[:, 1])
    position = np.column_stack([track[0] + rng.normal(0, 3, len(t)), track[1] + rng.normal(0, 3, len(t)),
                                np.full(len(t), 100.0)])
    velocity = np.gradient(position[:, :2], t, axis=0)
    picks = np.linspace(10, len(t_plan) - 10, 120).astype(int)
    plan = PlannedFlight(label="synthetic", waypoint_seqs=tuple(range(120)), item_seqs=tuple(range(120)),
                         waypoints_enu_m=path[picks], planned_arrival_s=t_plan[picks],
                         runs=(PlannedPath(path, t_plan, tuple(range(120)), 0),), visits=(1,) * 120)
    reached = tuple(FlightEvent(float(t_plan[k]), i) for i, k in enumerate(picks))
    log = FlightLog(origin=EnuOrigin(0, 0, 0), position_time_s=t, position_enu_m=position, ground_velocity_m_s=velocity,
                    attitude_time_s=t, roll_rad=np.zeros(len(t)), airspeed_time_s=t, airspeed_m_s=np.full(len(t), 30.0),
                    reached=reached, current=(FlightEvent(0.0, 0),), launch_time_s=0.0, complete=True,
                    end_reason="mission complete", wall_time_s=0.0, messages=len(t))
    return plan, log


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0)
    args = parser.parse_args()
    plan, log = synthetic(args.hours)
    started = time.perf_counter()
    import scipy.spatial  # noqa: F401  (imported by the metric on its first large flight, once per process)
    print(f"scipy.spatial import: {time.perf_counter() - started:.3f} s (once per process)")
    started = time.perf_counter()
    report = flight_metrics(plan, log)
    whole = time.perf_counter() - started
    print(f"flight_metrics, {args.hours:g} h flight ({len(log.position_time_s)} samples, "
          f"{len(plan.runs[0].path_enu_m)}-point path): {whole:.3f} s (cross-track RMS {report.cross_track_rms_m:.2f} m)")
    samples = 6000  # 10 min of samples: what the all-pairs search can do in reasonable time
    points, path = log.position_enu_m[:samples, :2], plan.runs[0].path_enu_m
    started = time.perf_counter()
    fast = distances_to_polyline(points, path)
    tree_s = time.perf_counter() - started
    started = time.perf_counter()
    slow = all_pairs(points, path)
    pairs_s = time.perf_counter() - started
    assert np.allclose(fast, slow, atol=1e-9)
    print(f"cross-track of {samples} samples against the whole path: k-d tree {tree_s * 1e3:.1f} ms, all pairs "
          f"{pairs_s * 1e3:.0f} ms: ratio {pairs_s / tree_s:.0f}x (same distances to 1e-9 m)")


if __name__ == "__main__":
    main()
