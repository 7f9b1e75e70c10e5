"""Fly the paper's scenario 2 on the embedded simulated vehicle and save a rerun recording of it.

    python examples/fly_and_record.py [OUT.rrd]       (then: gcs-planner view OUT.rrd)
"""
import sys
from pathlib import Path

from gcs_planner.flight import fly_mission, format_report
from gcs_planner.viewer import finish, open_viewer
from mavlink_mission.wind import Wind

MISSION = Path(__file__).resolve().parents[1] / "missions" / "paper_scenario2.plan"


def main(out: str) -> None:
    viewer = open_viewer("save", out)
    result = fly_mission(MISSION, speedup=50.0, wind=Wind(5.0, 270.0), viewer=viewer)
    finish(viewer)
    print(format_report(result))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "scenario2-flight.rrd")
