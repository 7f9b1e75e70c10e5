"""The shipped example missions are exactly what missions/make_missions.py generates, and read back as it builds them."""
from __future__ import annotations

import importlib.util
import json
import re

import pytest

from gcs_planner.missions import read_mission
from gcs_planner.missions.plan_file import parse_plan
from locations import MISSIONS


def _generator():
    spec = importlib.util.spec_from_file_location("make_missions", MISSIONS / "make_missions.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


GENERATOR = _generator()
TEXTS = GENERATOR.file_texts()


@pytest.mark.parametrize("name", sorted(GENERATOR.all_missions()))
def test_committed_file_matches_the_generator(name):
    assert read_mission(MISSIONS / name) == GENERATOR.all_missions()[name]


def test_every_mission_file_in_the_directory_is_generated():
    shipped = {p.name for p in MISSIONS.iterdir() if p.suffix in (".plan", ".waypoints", ".txt")}
    assert shipped == set(GENERATOR.all_missions())


@pytest.mark.parametrize("name", sorted(TEXTS))
def test_files_written_as_text_are_byte_for_byte_the_generators(name):
    assert (MISSIONS / name).read_bytes() == TEXTS[name].encode()


def test_the_text_files_carry_the_quirks_they_are_there_for():
    speeds = (MISSIONS / "speed_changes.txt").read_bytes()
    assert speeds.count(b"\r\n") == speeds.count(b"\n") == 11  # header, home row, 9 items: all CRLF
    no_home = (MISSIONS / "no_home_row.txt").read_bytes()
    assert not no_home.endswith(b"\n")
    rows = no_home.decode().splitlines()
    assert rows[1].split("\t")[:4] == ["0", "1", "6", "22"]  # seq 0 is the TAKEOFF, current, no home row


def test_the_commented_plan_parses_to_the_mission_built_item_by_item_and_keeps_its_comments():
    text = (MISSIONS / "px4_fixed_wing.plan").read_text()
    comments = re.findall(r"//[^\n]*", text)
    assert len(comments) >= 8 and any("LOITER_TO_ALT" in c for c in comments)
    with pytest.raises(json.JSONDecodeError):
        json.loads(text)  # not plain JSON: a reader that ignores the comments would fail here
    mission = parse_plan(text, "px4_fixed_wing.plan")
    assert mission == GENERATOR.px4_fixed_wing()
    assert mission.plan_info.firmware_type == 12 and mission.plan_info.vehicle_type == 1
    assert [i.command for i in mission.fence] == [5001] * 4 + [5004]  # one inclusion polygon, one keep-out circle
    assert mission.fence[-1].param1 == GENERATOR.KEEPOUT_RADIUS_M and len(mission.rally) == 2


def test_scenario2_waypoints_are_the_papers_in_enu():
    from mavlink_mission.geodesy import geodetic_to_enu

    mission = read_mission(MISSIONS / "paper_scenario2.plan")
    home = GENERATOR.HOME
    assert (mission.home.x, mission.home.y) == (-353632610, 1491652300)
    points = [geodetic_to_enu(i.x / 1e7, i.y / 1e7, home.alt_m, home) for i in mission.items]
    expected = [(90.0, 180.0), (360.0, 270.0), (450.0, 450.0)]
    for (e, n, _), (ex, ey) in zip(points, expected):
        assert (float(e), float(n)) == (pytest.approx(ex, abs=0.02), pytest.approx(ey, abs=0.02))
