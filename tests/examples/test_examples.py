"""The examples run as a user runs them (a fresh interpreter each) and print what they promise."""
import subprocess
import sys

import numpy as np
import pytest
from locations import EXAMPLES, MISSIONS



def run(name: str, *args: str) -> str:
    done = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True,
                          timeout=180)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_solve_paper_scenario_reaches_the_reference_optimum():
    out = run("solve_paper_scenario.py")
    assert "C-PDDP   converged" in out and "J = 511.78" in out
    if "IPOPT    not installed" not in out:
        assert "Solve_Succeeded" in out


def test_plan_and_upload_reads_the_timed_mission_back():
    out = run("plan_and_upload.py")
    assert "timed mission:" in out and "read them back identical" in out


@pytest.mark.slow
def test_fly_and_record_writes_a_recording(tmp_path):
    rrd = tmp_path / "flight.rrd"
    out = run("fly_and_record.py", str(rrd))
    assert "optimized" in out and "complete  |         yes" in out
    from gcs_planner.flight.metrics import closest_approach
    from gcs_planner.missions import read_mission
    from gcs_planner.planning import plan_mission
    from gcs_planner.viewer import entities
    from rrd_reading import Recording

    rec = Recording(rrd)
    assert len(rec.recordings) == 1 and rec.recordings[0].application_id == "wayfinder"
    # the plan: the optimized path is the plan of scenario 2, re-planned here as gcs-planner plan plans it (fly's
    # embedded vehicle launches on the course that plan assumes: toward the first waypoint)
    plan = plan_mission(read_mission(MISSIONS / "paper_scenario2.plan"))
    _, (strips,) = rec.rows("/" + entities.PLAN_PATH, "LineStrips3D:strips")
    assert len(strips) == len(plan.solutions) == 1
    np.testing.assert_array_equal(np.asarray(strips[0], dtype=np.float32)[:, :2],
                                  plan.solutions[0].states[:, :2].astype(np.float32))
    _, (waypoints,) = rec.rows("/" + entities.PLAN_WAYPOINTS, "Points3D:positions")
    np.testing.assert_allclose(np.asarray(waypoints)[:, :2], [(90, 180), (360, 270), (450, 450)], atol=0.02)
    # a flown track: one growing strip per telemetry sample, from home through every waypoint (5 m/s wind: 10 m)
    blocks = sorted(e for e in rec.entities if e.startswith(f"/{entities.TRACK}/"))
    assert blocks
    track = [np.asarray(rec.rows(b, "LineStrips3D:strips", entities.SIM_TIME)[1][-1][0], dtype=float) for b in blocks]
    track = np.concatenate([track[0]] + [t[1:] for t in track[1:]])  # each block repeats the previous last point
    times, poses = rec.rows("/" + entities.VEHICLE, "Transform3D:translation", entities.SIM_TIME)
    assert len(track) == len(poses) > 200  # ~24 s of flight at 10 Hz
    assert np.all(np.diff(times) > 0)
    assert np.hypot(*track[0, :2]) < 5.0  # it starts at home
    for point in np.asarray(waypoints)[:, :2]:
        miss, _, _ = closest_approach(track[:, :2], np.arange(len(track), dtype=float), point)
        assert miss <= 10.0
