"""Where things are, for tests: the repository, its missions and examples, and the real missions beside it."""
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MISSIONS = REPO / "missions"
EXAMPLES = REPO / "examples"
REAL_MISSIONS = REPO.parent / "shared" / "missions-real"
"""Real public mission files, present on the developers' machine beside the clone (an extra layer of tests)."""
