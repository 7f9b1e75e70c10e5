"""The shipped example missions read back exactly as missions/make_missions.py generates them."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from gcs_planner.missions import read_mission
from locations import MISSIONS



def _generator():
    spec = importlib.util.spec_from_file_location("make_missions", MISSIONS / "make_missions.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


GENERATOR = _generator()


@pytest.mark.parametrize("name", sorted(GENERATOR.all_missions()))
def test_committed_plan_matches_the_generator(name):
    assert read_mission(MISSIONS / name) == GENERATOR.all_missions()[name]


def test_scenario2_waypoints_are_the_papers_in_enu():
    from mavlink_mission.geodesy import geodetic_to_enu

    mission = read_mission(MISSIONS / "paper_scenario2.plan")
    home = GENERATOR.HOME
    assert (mission.home.x, mission.home.y) == (-353632610, 1491652300)
    points = [geodetic_to_enu(i.x / 1e7, i.y / 1e7, home.alt_m, home) for i in mission.items]
    expected = [(90.0, 180.0), (360.0, 270.0), (450.0, 450.0)]
    for (e, n, _), (ex, ey) in zip(points, expected):
        assert (float(e), float(n)) == (pytest.approx(ex, abs=0.02), pytest.approx(ey, abs=0.02))
