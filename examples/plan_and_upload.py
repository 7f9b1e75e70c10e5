"""Plan a mission file into a timed mission and upload it, verified, to a simulated vehicle (Python API).

    python examples/plan_and_upload.py [MISSION]      (default: missions/paper_scenario2.plan)

The same as ``gcs-planner upload-optimized-mission MISSION --connect ...`` against ``sitl-bridge``, step by step.
"""
import socket
import sys
from pathlib import Path

from gcs_planner import link
from gcs_planner.mission_files import read_mission
from gcs_planner.planning import plan_mission
from sitl_bridge.local_frame import Home
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

DEFAULT = Path(__file__).resolve().parents[1] / "missions" / "paper_scenario2.plan"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def main(path: Path) -> None:
    mission = read_mission(path)
    plan = plan_mission(mission)
    for run, solution in zip(plan.runs, plan.solutions):
        print(f"run from {run.start_label}: items {run.waypoint_items}, segment times "
              f"{[round(float(t), 2) for t in solution.segment_times]} s")
    timed = plan.timed
    print(f"timed mission: {len(timed.mission.items)} items ({timed.inserted_waypoints} inserted)")
    for row in timed.schedule[:5]:
        print(f"  seq {row.seq:3d}  t = {row.planned_time_s:7.2f} s  original {row.original_seq}")

    home = mission.home
    port = free_udp_port()
    config = VehicleConfig(home=Home(home.x / 1e7, home.y / 1e7, float(home.z)),
                           endpoints=(f"udpout:127.0.0.1:{port}",), speedup=10.0)
    with SimulatedVehicle(config), link.connect(f"udpin:127.0.0.1:{port}", timeout_s=10.0) as vehicle:
        print(f"connected to system {vehicle.info.system_id} ({vehicle.info.autopilot_name})")
        result = vehicle.upload_and_verify(timed.mission.items, home=timed.mission.home)
        print(f"uploaded {result.upload.items} items and read them back identical in {result.duration_s:.2f} s")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT)
