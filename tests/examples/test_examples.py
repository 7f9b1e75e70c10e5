"""The examples run as a user runs them (a fresh interpreter each) and print what they promise."""
import subprocess
import sys
from pathlib import Path

import pytest
from locations import EXAMPLES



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
    assert rrd.stat().st_size > 0
