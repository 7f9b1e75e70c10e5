"""`upload-optimized-mission` on every mission, ours and the real ones, to both autopilot personalities.

The ground station plans for the autopilot it finds (HEARTBEAT), uploads, verifies by read-back, and saves the
timed file; a download afterwards is exactly that file (the planner emitted what survives storage). A mission
the autopilot cannot hold is refused before anything is sent, and the vehicle keeps what it had.
"""
from __future__ import annotations

import io
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as m2

from gcs_planner.cli import main
from gcs_planner.link import connect
from gcs_planner.missions import read_mission
from locations import ALL_FILES, MISSIONS, file_id
from loopback import free_port
from mavlink_mission.autopilots import autopilot_named
from mavlink_mission.item import on_wire
from mavlink_mission.geodesy import EnuOrigin

REFUSED = {
    # (file, autopilot): what the one-line refusal says (the autopilot cannot hold an item of it)
    ("px4_fixed_wing.plan", "ardupilot"): "ArduPlane refuses it",
    ("PX4_PX4-Autopilot__test_mavsdk_tests_fw_mission.plan", "ardupilot"): "ArduPlane refuses it",
    ("takeoff_loiter_land.plan", "px4"): "PX4 refuses it (MAV_MISSION_UNSUPPORTED: MAV_CMD_NAV_LOITER_TURNS",
    ("ArduPilot_MAVProxy__MAVProxy_modules_mavproxy_fieldcheck_cmac-foamy-mission-cw.txt", "px4"):
        "DO_JUMP repeats forever (-1), which PX4 cannot hold",
}
PREVIOUS = MISSIONS / "paper_scenario2.plan"
"""What the vehicle holds before each upload: a refused upload must leave it there."""


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    code = main(argv, out=out, err=err)
    return code, out.getvalue(), err.getvalue()


def _plain(items):
    """Items as they travel ('current' aside): float fields as float32 (a file writes 42.23 for float32 42.23)."""
    return [on_wire(replace(i, current=0)) for i in items]


@pytest.mark.slow
@pytest.mark.timeout(120)
@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
@pytest.mark.parametrize("path", ALL_FILES, ids=file_id)
def test_upload_verifies_and_the_vehicle_holds_the_saved_timed_file(path, autopilot, tmp_path):
    from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

    home = read_mission(PREVIOUS).home
    port = free_port()
    config = VehicleConfig(home=EnuOrigin(home.x / 1e7, home.y / 1e7, home.z),
                           endpoints=(f"udpout:127.0.0.1:{port}",), speedup=50.0, autopilot=autopilot_named(autopilot))
    url = f"udpin:127.0.0.1:{port}"
    saved = tmp_path / "timed.plan"
    with SimulatedVehicle(config):
        code, _, err = _run(["upload-optimized-mission", str(PREVIOUS), "--connect", url, "--timeout", "5"])
        assert code == 0, err
        with connect(url, timeout_s=5.0) as link:
            before = link.download_mission()
        code, stdout, err = _run(["upload-optimized-mission", str(path), "--connect", url, "--save-timed", str(saved),
                                  "--timeout", "5"])
        with connect(url, timeout_s=5.0) as link:
            held = link.download_mission()
    key = (path.name, autopilot)
    if key in REFUSED:
        assert code == 1 and REFUSED[key] in err and "Traceback" not in err, err
        assert _plain(held) == _plain(before)  # nothing was sent: the vehicle keeps its mission
        return
    assert code == 0, err
    assert "verified them by read-back" in stdout
    timed = read_mission(saved)
    assert _plain(held) == _plain(timed.items)  # the saved file is what a download returns, field for field
    planned_for = autopilot_named(autopilot)
    assert f"timed mission for {planned_for.label}" in stdout
    # and it is what that autopilot's storage makes of it: storing it again changes nothing
    assert _plain(planned_for.stored_mission(timed.items)) == _plain(timed.items)
    if autopilot == "ardupilot":
        assert all(i.frame in (m2.MAV_FRAME_GLOBAL, m2.MAV_FRAME_GLOBAL_RELATIVE_ALT, m2.MAV_FRAME_GLOBAL_TERRAIN_ALT)
                   for i in timed.items)  # AP_Mission's frames, whatever the file had
