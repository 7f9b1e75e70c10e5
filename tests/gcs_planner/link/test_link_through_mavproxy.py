"""``gcs-planner upload-optimized-mission`` through MAVProxy running as a router, as in many field setups.

Three processes on loopback, each a command a user types: ``sitl-bridge`` (the vehicle, on two endpoints),
``mavproxy.py --master=<vehicle> --out=<us> --non-interactive`` (MAVProxy forwards every packet both ways
and also talks to the vehicle itself: its heartbeats, stream requests, home and parameter requests), and
``gcs-planner upload-optimized-mission --connect <MAVProxy's --out>``. The ground station reaches the vehicle
only through MAVProxy; the vehicle's second endpoint is for our own download afterwards, which must equal the
timed mission the command saved (the saved file is what the vehicle holds).
"""
from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs_planner.link import connect
from gcs_planner.missions import read_mission
from locations import MISSIONS
from loopback import free_port
from mavlink_mission.autopilots import autopilot_named
from mavlink_mission.item import on_wire
from mavproxy_peer import MavProxy, require_mavproxy

pytestmark = [pytest.mark.interop, pytest.mark.slow]

MISSION = MISSIONS / "paper_scenario2.plan"
"""The paper's scenario 2: the upload that once failed verification on an ArduPlane (NaN param4)."""
HOME = "-35.363261,149.165230,584"


def _end(proc: subprocess.Popen) -> None:
    """Stop a process we started: SIGTERM, SIGKILL after 5 s."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5.0)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("name", ["ardupilot", "px4"])
def test_upload_optimized_mission_through_mavproxy_verifies_and_the_vehicle_holds_it(name, tmp_path):
    require_mavproxy()
    autopilot = autopilot_named(name)
    vehicle_port, gcs_port, direct_port = free_port(), free_port(), free_port()
    saved = tmp_path / "timed.plan"
    vehicle_log = (tmp_path / "sitl-bridge.log").open("w")
    vehicle = subprocess.Popen(
        [sys.executable, "-m", "sitl_bridge.cli", "--connect", f"udpout:127.0.0.1:{vehicle_port}", "--connect",
         f"udpout:127.0.0.1:{direct_port}", f"--home={HOME}", "--speedup", "10", "--autopilot", name,
         "--duration", "90"],
        stdout=vehicle_log, stderr=subprocess.STDOUT)
    try:
        with MavProxy(f"udpin:127.0.0.1:{vehicle_port}", tmp_path / "mavproxy", outs=(f"udpout:127.0.0.1:{gcs_port}",),
                      interactive=False) as mavproxy:
            mavproxy.wait_for(r"Detected vehicle 1:1", timeout=20.0)
            since = mavproxy.mark()
            upload = subprocess.run(
                [sys.executable, "-m", "gcs_planner.cli", "upload-optimized-mission", str(MISSION), "--connect",
                 f"udpin:127.0.0.1:{gcs_port}", "--save-timed", str(saved), "--timeout", "10"],
                capture_output=True, text=True, timeout=90)
            assert upload.returncode == 0, upload.stderr
            assert f"({mavlink.enums['MAV_AUTOPILOT'][autopilot.mav_autopilot].name})" in upload.stdout
            assert "verified them by read-back" in upload.stdout
            # the upload went through MAVProxy: it saw the vehicle's MISSION_ACK to us go by
            mavproxy.wait_for(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", since, timeout=5.0)
            with connect(f"udpin:127.0.0.1:{direct_port}", timeout_s=10.0) as link:
                assert link.info.autopilot == autopilot.mav_autopilot
                held = link.download_mission()
    finally:
        _end(vehicle)
        vehicle_log.close()
    timed = read_mission(saved).items
    assert len(timed) > len(read_mission(MISSION).items)  # the inserted waypoints went up too
    assert [on_wire(replace(i, current=0)) for i in held] == [on_wire(replace(i, current=0)) for i in timed]
    assert [on_wire(i) for i in autopilot.stored_mission(timed)] == [on_wire(replace(i, current=0)) for i in timed]
