"""The design's boundaries, checked on what each package actually imports (in a fresh interpreter)."""
import subprocess
import sys

import pytest

CASES = [
    # (package imported, modules that must not be loaded by it)
    ("solver", ["pymavlink", "rerun", "gcs_planner", "sitl_bridge", "casadi"]),
    ("sitl_bridge.vehicle", ["solver", "rerun", "gcs_planner", "numba"]),
]


@pytest.mark.parametrize("package, forbidden", CASES)
def test_package_does_not_import_what_it_must_not_know(package, forbidden):
    code = (f"import sys, {package}; "
            f"print(','.join(m for m in {forbidden!r} if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert loaded == "", f"{package} loads {loaded}"
