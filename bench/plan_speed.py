"""Planning speed end to end: read a ~30-waypoint mission file, build problems, solve, timed mission, write.

No real mission in ../shared/missions-real has 30 waypoints, so one is generated here (never committed): a
survey-like pattern of 30 NAV_WAYPOINTs around the home of ArduPilot's CMAC test field (the home of
``ArduPlane_Tests_Circuit_ap-circuit.txt``), legs of 150-400 m with turns up to 110 degrees, between a
TAKEOFF and a LAND, with a DO_CHANGE_SPEED in the middle (so two runs). The timing is taken in a warm process
(the first call loads the compiled kernels) and the median of the repeats is printed; the target is < 1 s.

    python bench/plan_speed.py [--repeats 20] [--waypoints 30] [--seed 1]
"""
from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as m2

from mavlink_mission.geodesy import EnuOrigin
from gcs_planner.missions import Mission
from mavlink_mission.item import MissionItem
from gcs_planner.missions import read_mission, write_mission
from gcs_planner.planning import plan_mission
from gcs_planner.planning.geodesy import xy_to_geodetic
from gcs_planner.planning.timed_mission import write_timed_mission

CMAC_HOME = EnuOrigin(-35.363262, 149.165237, 584.09)


def generated_mission(num_waypoints: int, seed: int) -> Mission:
    """TAKEOFF, ``num_waypoints`` NAV_WAYPOINTs (a DO_CHANGE_SPEED to 25 m/s halfway), LAND; home at CMAC."""
    rng = np.random.default_rng(seed)
    heading = rng.uniform(-math.pi, math.pi)
    points = [(0.0, 0.0)]
    for _ in range(num_waypoints):
        heading += rng.uniform(-math.radians(110), math.radians(110))
        length = rng.uniform(150.0, 400.0)
        x, y = points[-1]
        points.append((x + length * math.cos(heading), y + length * math.sin(heading)))
    east, north = np.array(points[1:]).T
    lat, lon = xy_to_geodetic(east, north, CMAC_HOME)
    rel = m2.MAV_FRAME_GLOBAL_RELATIVE_ALT
    items = [MissionItem(seq=0, frame=rel, command=m2.MAV_CMD_NAV_TAKEOFF, param1=15.0, z=60.0)]
    for k, (a, b) in enumerate(zip(lat, lon)):
        if k == num_waypoints // 2:
            items.append(MissionItem(seq=0, frame=m2.MAV_FRAME_MISSION, command=m2.MAV_CMD_DO_CHANGE_SPEED,
                                     param1=0.0, param2=25.0, param3=-1.0))
        items.append(MissionItem(seq=0, frame=rel, command=m2.MAV_CMD_NAV_WAYPOINT, x=round(a * 1e7),
                                 y=round(b * 1e7), z=float(60 + 2 * k)))
    items.append(MissionItem(seq=0, frame=rel, command=m2.MAV_CMD_NAV_LAND, x=round(CMAC_HOME.lat_deg * 1e7),
                             y=round(CMAC_HOME.lon_deg * 1e7), z=0.0))
    items = [MissionItem(**{**item.__dict__, "seq": i}) for i, item in enumerate(items)]
    home = MissionItem(seq=0, frame=m2.MAV_FRAME_GLOBAL, command=m2.MAV_CMD_NAV_WAYPOINT,
                       x=round(CMAC_HOME.lat_deg * 1e7), y=round(CMAC_HOME.lon_deg * 1e7), z=CMAC_HOME.alt_m)
    return Mission(items=items, home=home)


def plan_file(source: Path, output: Path) -> int:
    """The timed work: read, plan (problems, solves, timed mission), write; returns the timed item count."""
    plan = plan_mission(read_mission(source))
    write_timed_mission(plan.timed, output)
    return len(plan.timed.mission.items)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--waypoints", type=int, default=30)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / "survey.waypoints"
        write_mission(generated_mission(args.waypoints, args.seed), source)
        output = Path(tmp) / "survey-timed.waypoints"
        started = time.perf_counter()
        items = plan_file(source, output)  # warm-up: loads the compiled kernels
        first = time.perf_counter() - started
        times = []
        for _ in range(args.repeats):
            started = time.perf_counter()
            plan_file(source, output)
            times.append(time.perf_counter() - started)
    median = statistics.median(times)
    print(f"{args.waypoints}-waypoint mission -> {items} timed items; first call {first:.3f} s (kernel load)")
    print(f"end-to-end planning, warm: median {median * 1000:.1f} ms, min {min(times) * 1000:.1f} ms, "
          f"max {max(times) * 1000:.1f} ms over {args.repeats} repeats; target < 1000 ms: "
          f"{'met' if median < 1.0 else 'NOT met'}")


if __name__ == "__main__":
    main()
