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
