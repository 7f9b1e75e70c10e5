"""Where things are, for tests: the repository, its missions and examples, and the real missions beside it."""
import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MISSIONS = REPO / "missions"
EXAMPLES = REPO / "examples"


def _real_missions() -> Path:
    """``$WAYFINDER_REAL_MISSIONS`` (a directory, or ``none`` to run as a clone without it), else ../shared/missions-real."""
    chosen = os.environ.get("WAYFINDER_REAL_MISSIONS", "").strip()
    if chosen.lower() == "none":
        return REPO / ".no-real-missions"  # never created: every test runs as in a clone without ../shared
    if chosen:
        return Path(chosen).expanduser().resolve()
    return REPO.parent / "shared" / "missions-real"


REAL_MISSIONS = _real_missions()
"""Real public mission files, present on the developers' machine beside the clone (an extra layer of tests).
``WAYFINDER_REAL_MISSIONS=none`` hides them (what CI sees); ``WAYFINDER_REAL_MISSIONS=/path`` points elsewhere."""

MISSION_SUFFIXES = (".plan", ".waypoints", ".txt")
OWN_FILES = sorted(p for p in MISSIONS.iterdir() if p.suffix in MISSION_SUFFIXES)
"""The project's own example missions (always present)."""
REAL_FILES = sorted(p for p in REAL_MISSIONS.iterdir() if p.suffix in MISSION_SUFFIXES and p.is_file()) \
    if REAL_MISSIONS.is_dir() else []
"""The real public mission files, [] when the directory is absent."""
ALL_FILES = OWN_FILES + REAL_FILES

SHAPES = {
    # shape: (our mission, the real file of that shape)
    "circuit": ("circuit.waypoints", "ArduPilot_ardupilot__Tools_autotest_ArduPlane_Tests_Circuit_ap-circuit.txt"),
    "speeds": ("speed_changes.txt", "ArduPilot_ardupilot__Tools_autotest_ArduPlane_Tests_DO_CHANGE_SPEED_mission.txt"),
    "loiter_to_alt": ("loiter_to_alt.plan",
                      "ArduPilot_ardupilot__Tools_autotest_ArduPlane_Tests_MAV_CMD_NAV_LOITER_TO_ALT_mission.txt"),
    "do_jump": ("do_jump_loop.waypoints", "ArduPilot_MAVProxy__MAVProxy_modules_mavproxy_fieldcheck_cmac-foamy-mission-cw.txt"),
    "no_home_row": ("no_home_row.txt", "mavlink_MAVSDK__cpp_src_mavsdk_plugins_mission_raw_test_plans_mission_planner_sample.txt"),
    "px4_fixed_wing": ("px4_fixed_wing.plan", "PX4_PX4-Autopilot__test_mavsdk_tests_fw_mission.plan"),
    "rally": ("px4_fixed_wing.plan", "mavlink_MAVSDK-Python__examples_example-mission.plan"),
}
"""Which of our missions stands for which real file: the tests of a shape run on ours, and on the real file too
when ``REAL_MISSIONS`` is present."""


def file_id(path: Path) -> str:
    """A short test id: ``own:NAME`` or ``real:...TAIL``."""
    return f"own:{path.name}" if path.parent == MISSIONS else f"real:{path.name[-40:]}"


def shape_files(shape: str) -> list[Path]:
    """Our mission of ``shape``, then the real file of that shape if present."""
    own, real = SHAPES[shape]
    paths = [MISSIONS / own]
    if (REAL_MISSIONS / real).is_file():
        paths.append(REAL_MISSIONS / real)
    return paths


def over_shape(shape: str, argname: str = "path"):
    """``pytest.mark.parametrize`` over ``shape_files(shape)``."""
    import pytest

    return pytest.mark.parametrize(argname, shape_files(shape), ids=file_id)


def own_or_real(path: Path, own, real):
    """The expectation for ``path``: ``own`` for our mission, ``real`` for the real file of the same shape."""
    return own if path.parent == MISSIONS else real
