"""The design's boundaries, checked on what each package actually imports (in a fresh interpreter)."""
import subprocess
import sys

import pytest

CASES = [
    # (module imported, modules that must not be loaded by it)
    ("solver", ["pymavlink", "rerun", "gcs_planner", "sitl_bridge", "mavlink_mission", "casadi", "numba"]),
    ("solver.api", ["pymavlink", "rerun", "gcs_planner", "sitl_bridge", "mavlink_mission", "casadi"]),
    ("sitl_bridge.vehicle", ["solver", "rerun", "gcs_planner", "numba"]),
    ("mavlink_mission", ["solver", "rerun", "gcs_planner", "sitl_bridge", "numba"]),
    # the CLI starts without the solver's numba, the viewer's rerun or the simulated vehicle: they load when a
    # command needs them
    ("gcs_planner.cli", ["numba", "rerun", "sitl_bridge", "casadi", "distributed", "matplotlib"]),
    # a campaign's runs, summary and files know nothing of Dask: only the engine does
    ("gcs_planner.flight.campaign_outputs", ["distributed", "matplotlib", "numba", "sitl_bridge"]),
    ("gcs_planner.planning", ["numba", "rerun", "sitl_bridge"]),
    ("gcs_planner.link", ["solver", "rerun", "sitl_bridge", "numba"]),
]


def _loaded(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()


@pytest.mark.parametrize("module, forbidden", CASES)
def test_module_does_not_import_what_it_must_not_know(module, forbidden):
    loaded = _loaded(f"import sys, {module}; print(','.join(m for m in {forbidden!r} if m in sys.modules))")
    assert loaded == "", f"{module} loads {loaded}"


def test_the_link_leaves_pymavlink_process_state_alone():
    """Importing the link and speaking MAVLink 2 through it sets no environment variable and no global dialect."""
    code = (
        "import os, socket\n"
        "from pymavlink import mavutil\n"
        "before = (os.environ.get('MAVLINK20'), mavutil.current_dialect, mavutil.mavlink.WIRE_PROTOCOL_VERSION)\n"
        "import gcs_planner.link\n"
        "from mavlink_mission.connection import open_connection, local_port\n"
        "rx = open_connection('udpin:127.0.0.1:0', system_id=255, component_id=190)\n"
        "tx = open_connection(f'udpout:127.0.0.1:{local_port(rx)}', system_id=1, component_id=1)\n"
        "tx.mav.heartbeat_send(1, 3, 0, 0, 0)\n"
        "msg = rx.recv_match(type='HEARTBEAT', blocking=True, timeout=5)\n"
        "after = (os.environ.get('MAVLINK20'), mavutil.current_dialect, mavutil.mavlink.WIRE_PROTOCOL_VERSION)\n"
        "print(msg is not None and msg.get_msgbuf()[0] == 0xFD, before == after, before)\n"
    )
    got_v2, unchanged, before = _loaded(code).split(" ", 2)
    assert got_v2 == "True" and unchanged == "True", before
