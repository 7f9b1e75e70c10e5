"""Plan a mission file into a timed mission and upload it, verified, to a simulated vehicle (Python API).

    python examples/plan_and_upload.py [MISSION]      (default: missions/paper_scenario2.plan)

The same as ``gcs-planner upload-optimized-mission MISSION --connect ...`` against ``sitl-bridge``, step by step.
The simulated vehicle starts at the mission's home, so the mission must have one (with an altitude).
"""
import math
import sys
from pathlib import Path

from gcs_planner import link
from gcs_planner.missions import read_mission
from gcs_planner.planning import plan_mission
from mavlink_mission.geodesy import EnuOrigin
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

DEFAULT = Path(__file__).resolve().parents[1] / "missions" / "paper_scenario2.plan"


def main(path: Path) -> int:
    mission = read_mission(path)
    home = mission.home
    if home is None or not math.isfinite(home.z):
        print(f"{path.name}: the simulated vehicle starts at the mission's home, and this mission has "
              f"{'no home' if home is None else 'a home without an altitude'}", file=sys.stderr)
        return 1
    plan = plan_mission(mission)
    for run, solution in zip(plan.runs, plan.solutions):
        print(f"run from {run.start_label}: items {run.waypoint_items}, segment times "
              f"{[round(float(t), 2) for t in solution.segment_times]} s")
    timed = plan.timed
    print(f"timed mission: {len(timed.mission.items)} items ({timed.inserted_waypoints} inserted)")
    for row in timed.schedule[:5]:
        print(f"  seq {row.seq:3d}  t = {row.planned_time_s:7.2f} s  original {row.original_seq}")

    # the vehicle listens on a port the system picks; the ground station sends to it
    config = VehicleConfig(home=EnuOrigin(home.x / 1e7, home.y / 1e7, float(home.z)),
                           endpoints=("udpin:127.0.0.1:0",), speedup=10.0)
    with SimulatedVehicle(config) as sim, \
            link.connect(f"udpout:127.0.0.1:{sim.local_ports[0]}", timeout_s=10.0) as vehicle:
        print(f"connected to system {vehicle.info.system_id} ({vehicle.info.autopilot_name})")
        result = vehicle.upload_and_verify(timed.mission.items, home=timed.mission.home)
        print(f"uploaded {result.upload.items} items and read them back identical in {result.duration_s:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT))
