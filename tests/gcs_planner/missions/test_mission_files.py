"""Mission files: our example missions and the real public files, round trips through both formats, quirks
accepted, bad input refused."""
from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import pytest

from gcs_planner.missions import Mission
from mavlink_mission.item import MissionItem
from gcs_planner.missions import MissionFileError, read_mission, write_mission
from gcs_planner.missions.plan_file import format_plan, parse_plan, strip_line_comments
from gcs_planner.missions.wpl_file import format_wpl, parse_wpl
from locations import ALL_FILES, file_id, over_shape, own_or_real

CMAC = (-35.363261, 149.165230, 584.0)
# What each file holds, read off the files by eye (not by the parser under test).
# name fragment -> (home (lat, lon, alt) from the home row / plannedHomePosition, or None; mission item commands)
EXPECTED = {
    # ours (missions/)
    "/circuit.waypoints": (CMAC, [22, 16, 16, 16, 16, 16, 21]),
    "/do_jump_loop.waypoints": (CMAC, [22, 16, 16, 16, 16, 177, 189, 16, 16, 21]),
    "/loiter_to_alt.plan": (CMAC, [22, 16, 31, 16, 16, 31, 16, 17, 16, 21]),
    "/no_home_row.txt": (None, [22, 16, 16, 16, 20]),
    "/paper_scenario1_case1.plan": (CMAC, [16, 16]),
    "/paper_scenario1_case2.plan": (CMAC, [16, 16]),
    "/paper_scenario1_case3.plan": (CMAC, [16, 16]),
    "/paper_scenario1_case4.plan": (CMAC, [16, 16]),
    "/paper_scenario1_case5.plan": (CMAC, [16, 16]),
    "/paper_scenario2.plan": (CMAC, [16, 16, 16]),
    "/perimeter_patrol.plan": (CMAC, [16, 16, 16, 16, 16, 16, 177, 20]),
    "/px4_fixed_wing.plan": (CMAC, [22, 16, 2000, 16, 2001, 31, 21]),
    "/speed_changes.txt": (CMAC, [16, 178, 16, 16, 178, 16, 178, 16, 16]),
    "/survey_lawnmower.plan": (CMAC, [22, 178, 16, 206] + [16] * 11 + [206, 20]),
    "/takeoff_loiter_land.plan": (CMAC, [22, 16, 16, 16, 18, 16, 16, 16, 21]),
    "/fenced_survey.plan": (CMAC, [16, 206, 16, 16, 16, 16, 16, 206, 16, 20]),
    "/fenced_circuit.plan": (CMAC, [16, 16, 16, 16, 16, 20]),
    # the real public files (../shared/missions-real)
    "cmac-foamy-mission-cw.txt": ((-35.363262, 149.165237, 584.039978), [22, 16, 16, 16, 16, 177, 189, 16, 16, 16, 21]),
    "Circuit_ap-circuit.txt": ((-35.363262, 149.165237, 584.090027), [22, 16, 16, 16, 16, 16, 21]),
    "DO_CHANGE_SPEED_mission.txt": ((-35.363262, 149.165237, 584.089966), [16, 178, 16, 178, 16, 178, 16, 16]),
    "LOITER_TO_ALT_mission.txt": ((-27.274439, 151.290064, 343.100006), [84, 16, 31, 17, 31, 16, 16, 85]),
    "MainFlight_ap1.txt": ((-35.362881, 149.165222, 582.0), [16, 16, 16, 178, 16, 16, 21]),
    "mission_planner_sample.txt": (None, [22, 16, 16, 20]),
    "MissionPlanner.waypoints": ((47.660459, -122.103167, 5.21), [16, 16, 16, 16, 16]),
    "fw_mission.plan": ((47.3977525, 8.5456078, 0.0), [22, 16, 16, 31, 21]),
    "example-mission.plan": ((47.397763168426465, 8.545600849401296, math.nan), [22, 16, 16, 16, 20]),
    "qgroundcontrol_sample.plan": ((47.3977507, 8.5456075, 488.93101752001763), [22, 16, 2000, 16, 16, 20]),
}


def expected_for(path: Path) -> tuple:
    matches = [v for k, v in EXPECTED.items() if ("/" + path.name).endswith(k)]
    assert len(matches) == 1, f"no expectation written for {path.name}"
    return matches[0]


def e7(deg: float) -> int:
    return round(deg * 1e7)


def same_float(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def independent_rows(path: Path) -> list[list[str]]:
    """The item rows of a QGC WPL file, split the simplest way (header and blank lines dropped)."""
    lines = [line for line in path.read_text().splitlines()[1:] if line.strip()]
    return [line.split() for line in lines]


def independent_plan(path: Path) -> dict:
    return json.loads(re.sub(r"//[^\n]*", "", path.read_text()))


def without_current(items: list[MissionItem]) -> list[MissionItem]:
    return [dataclasses.replace(item, current=0) for item in items]


# ------------------------------------------------------------------ our missions and the real files


def test_every_file_has_an_expectation() -> None:
    for path in ALL_FILES:
        expected_for(path)


@pytest.mark.parametrize("path", ALL_FILES, ids=file_id)
def test_mission_file_reads_with_the_items_it_holds(path: Path) -> None:
    home, commands = expected_for(path)
    mission = read_mission(path)
    assert [item.command for item in mission.items] == commands
    assert [item.seq for item in mission.items] == list(range(len(commands)))
    if home is None:
        assert mission.home is None
    else:
        assert mission.home is not None
        assert (mission.home.x, mission.home.y) == (e7(home[0]), e7(home[1]))
        assert same_float(mission.home.z, home[2])
    if path.suffix == ".plan":
        items = independent_plan(path)["mission"]["items"]
        assert len(items) == len(mission.items)
        for item, raw in zip(mission.items, items):
            assert item.frame == raw["frame"]
            assert item.autocontinue == int(raw["autoContinue"])
            params = [math.nan if v is None else float(v) for v in raw["params"]]
            if item.frame != 2:
                assert (item.x, item.y) == (e7(params[4]), e7(params[5]))
            if item.command == 177:  # the file's DO_JUMP names a doJumpId, the item the target's seq
                assert params[0] == items[int(item.param1)]["doJumpId"]
                params[0] = item.param1
            assert all(same_float(a, b) for a, b in zip(
                [item.param1, item.param2, item.param3, item.param4, item.z], params[:4] + [params[6]]))
    else:
        rows = independent_rows(path)
        mission_rows = rows[1:] if home is not None else rows
        assert len(mission_rows) == len(mission.items)
        for item, row in zip(mission.items, mission_rows):
            assert (item.current, item.frame, item.command, item.autocontinue) == tuple(
                int(row[i]) for i in (1, 2, 3, 11))
            assert (item.x, item.y) == (e7(float(row[8])), e7(float(row[9])))
            assert item.z == float(row[10])
            if item.command != 177:
                assert [item.param1, item.param2, item.param3, item.param4] == [float(v) for v in row[4:8]]


@pytest.mark.parametrize("path", ALL_FILES, ids=file_id)
def test_mission_file_round_trips_in_its_own_format(path: Path, tmp_path: Path) -> None:
    mission = read_mission(path)
    out = tmp_path / path.name
    write_mission(mission, out)
    assert read_mission(out) == mission


@pytest.mark.parametrize("path", ALL_FILES, ids=file_id)
def test_mission_file_round_trips_through_the_other_format(path: Path, tmp_path: Path) -> None:
    mission = read_mission(path)
    if path.suffix == ".plan":
        if mission.rally or mission.fence:
            with pytest.raises(MissionFileError, match="rally"):
                write_mission(mission, tmp_path / "x.waypoints")
            mission = dataclasses.replace(mission, rally=[], fence=[])
        write_mission(mission, tmp_path / "x.waypoints")
        back = read_mission(tmp_path / "x.waypoints")
        assert back.items == mission.items
        assert back.home == mission.home
        write_mission(back, tmp_path / "again.plan")
        assert read_mission(tmp_path / "again.plan").items == mission.items
    else:
        write_mission(mission, tmp_path / "x.plan")
        back = read_mission(tmp_path / "x.plan")
        assert back.items == without_current(mission.items)  # a .plan has no 'current' flag
        if mission.home is None:
            assert back.home is None
        else:
            assert (back.home.x, back.home.y, back.home.z) == (mission.home.x, mission.home.y, mission.home.z)


@over_shape("do_jump")
def test_do_jump_keeps_pointing_at_the_same_item(path: Path) -> None:
    mission = read_mission(path)
    jump = mission.items[5]
    assert jump.command == 177 and jump.param2 == own_or_real(path, own=2.0, real=-1.0)  # repeats (-1: forever)
    # In the file DO_JUMP targets seq 2 with home at seq 0; without the home row that item is seq 1.
    target = mission.items[int(jump.param1)]
    assert int(jump.param1) == 1
    expected = own_or_real(path, own=(-35.3611879, 149.1720512, 70.0), real=(-35.364563, 149.163773, 60.0))
    assert (target.x, target.y, target.z) == (e7(expected[0]), e7(expected[1]), expected[2])
    rows = format_wpl(mission).splitlines()
    assert rows[7].split("\t")[3] == "177" and float(rows[7].split("\t")[4]) == 2.0


@over_shape("px4_fixed_wing")
def test_plan_keeps_cruise_speed_and_metadata(path: Path) -> None:
    fw = read_mission(path)
    assert fw.cruise_speed == own_or_real(path, own=14.0, real=12.0) and fw.hover_speed == 5.0
    assert fw.plan_info.firmware_type == 12 and fw.plan_info.vehicle_type == 1  # PX4, fixed wing
    loiter = fw.items[own_or_real(path, own=5, real=3)]
    assert loiter.command == 31
    assert (loiter.param1, loiter.param2) == own_or_real(path, own=(0.0, 80.0), real=(75.0, 1.0))
    assert math.isnan(loiter.param4)  # null in the file


@over_shape("rally")
def test_plan_keeps_rally_points(path: Path) -> None:
    example = read_mission(path)
    points = own_or_real(path, own=[(-35.3601066, 149.1635797, 50.0), (-35.3643423, 149.1718314, 50.0)],
                         real=[(47.3975777095593, 8.545262530782963, 0.0), (47.39882862292046, 8.545234383318984, 0.0)])
    assert [(r.x, r.y, r.z, r.command, r.mission_type) for r in example.rally] == [
        (e7(lat), e7(lon), alt, 5100, 2) for lat, lon, alt in points]
    home_alt = own_or_real(path, own=584.0, real=math.nan)  # the real example's home altitude is null
    assert same_float(example.home.z, home_alt)


@over_shape("px4_fixed_wing")
def test_plan_keeps_an_inclusion_polygon_and_an_exclusion_circle(path: Path) -> None:
    fence = read_mission(path).fence
    raw = independent_plan(path)["geoFence"]
    polygons, circles = raw["polygons"], raw["circles"]
    expected = []
    for polygon in polygons:
        command = 5001 if polygon["inclusion"] else 5002
        expected += [(command, float(len(polygon["polygon"])), e7(lat), e7(lon)) for lat, lon in polygon["polygon"]]
    for circle in circles:
        lat, lon = circle["circle"]["center"]
        expected.append((5003 if circle["inclusion"] else 5004, float(circle["circle"]["radius"]), e7(lat), e7(lon)))
    assert [(f.command, f.param1, f.x, f.y) for f in fence] == expected
    assert all(f.mission_type == 1 for f in fence)
    if own_or_real(path, own=True, real=False):  # ours holds both kinds (the real file's fence is empty)
        assert [p["inclusion"] for p in polygons] == [True] and [c["inclusion"] for c in circles] == [False]


# ------------------------------------------------------------------ QGC WPL quirks accepted

WPL_BASIC = (
    "QGC WPL 110\n"
    "0\t1\t0\t16\t0\t0\t0\t0\t-35.3632621\t149.1652374\t584.0\t1\n"
    "1\t0\t3\t22\t15.0\t0\t0\t0\t0\t0\t80\t1\n"
    "2\t0\t3\t16\t0\t0\t0\tnan\t-35.3599180\t149.1648620\t100.0\t1\n"
    "3\t0\t3\t21\t0\t0\t0\t1\t-35.3629110\t149.1652220\t0.0\t1\n"
)


def test_wpl_quirks_give_the_same_mission() -> None:
    plain = parse_wpl(WPL_BASIC, "a.txt")
    quirky = ("\ufeff# written by hand\r\n" + WPL_BASIC.replace("\t", "  ").replace("\n", "\r\n")
              .replace("nan", "NaN").replace("0\r\n1  0  3  22", "0\r\n\r\n# takeoff\r\n1 0 3 22"))
    quirky = quirky.rstrip("\r\n")  # no final newline
    assert parse_wpl(quirky, "b.txt") == plain
    assert len(plain.items) == 3 and plain.home is not None
    assert math.isnan(plain.items[1].param4)
    assert (plain.home.x, plain.home.y) == (-353632621, 1491652374)


def test_wpl_without_home_row_keeps_seq_zero_item() -> None:
    text = "QGC WPL 110\n0\t1\t3\t22\t0\t0\t0\t0\t47.3978101\t8.5455380\t15\t1"
    mission = parse_wpl(text, "t.txt")
    assert mission.home is None
    assert mission.items[0].command == 22 and mission.items[0].current == 1
    assert parse_wpl(format_wpl(mission), "t.txt") == mission
    assert format_wpl(mission).splitlines()[1].startswith("0\t1\t3\t22")


def test_wpl_writes_exact_positions_and_floats(tmp_path: Path) -> None:
    item = MissionItem(seq=0, frame=3, command=16, param1=0.1 + 0.2, param2=1e-9, x=-353632621, y=1491652379,
                       z=100.123456789)
    mission = Mission(items=[item])
    write_mission(mission, tmp_path / "m.waypoints")
    text = (tmp_path / "m.waypoints").read_text()
    assert "-35.3632621\t149.1652379" in text
    back = read_mission(tmp_path / "m.waypoints")
    assert back.items[0].param1 == 0.1 + 0.2 and back.items[0].z == 100.123456789
    assert back == mission


# ------------------------------------------------------------------ QGC WPL refused


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode())
    return path


def wpl_with_line(line: str) -> str:
    """WPL_BASIC with its fourth line (line 4 of the file, the item at seq 2) replaced."""
    lines = WPL_BASIC.splitlines()
    lines[3] = line
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("line", "field", "reason"),
    [
        ("2\t0\t3\t99999\t0\t0\t0\t0\t-35.36\t149.16\t100\t1", "command", "unknown MAV_CMD 99999"),
        ("2\t0\t42\t16\t0\t0\t0\t0\t-35.36\t149.16\t100\t1", "frame", "unknown MAV_FRAME 42"),
        ("2\t0\t3\t16\t0\tfast\t0\t0\t-35.36\t149.16\t100\t1", "param2", "not a number: 'fast'"),
        ("2\t0\t3\t16.5\t0\t0\t0\t0\t-35.36\t149.16\t100\t1", "command", "not an integer"),
        ("2\t0\t3\t16\t0\t0\t0\t0\t-95.36\t149.16\t100\t1", "x", "outside [-90, 90]"),
        ("2\t0\t3\t16\t0\t0\t0\t0\tnan\t149.16\t100\t1", "x", "cannot be carried"),
        ("2\t0\t3\t16\t0\t0\t0\t0\t-35.36\t149.16\tinf\t1", "z", "not finite"),
        ("2\t0\t3\t16\t0\t0\t0\t0\t-35.36\t149.16\t100\t7", "autocontinue", "not 0 or 1"),
        ("5\t0\t3\t16\t0\t0\t0\t0\t-35.36\t149.16\t100\t1", "seq", "seq 5 where 2 was expected"),
        ("2\t0\t2\t178\t0\t12\t0\t0\t0.5\t0\t0\t1", "x", "not an integer"),
        ("2\t0\t2\t177\t0\t3\t0\t0\t0\t0\t0\t1", "param1", "home row"),
        ("2\t0\t2\t177\t9\t3\t0\t0\t0\t0\t0\t1", "param1", "DO_JUMP target 9"),
    ],
)
def test_wpl_bad_value_names_file_line_and_field(tmp_path: Path, line: str, field: str, reason: str) -> None:
    path = write(tmp_path, "ap1.txt", wpl_with_line(line))
    with pytest.raises(MissionFileError) as info:
        read_mission(path)
    message = str(info.value)
    assert message.startswith(f"ap1.txt:4: field '{field}': ")
    assert reason in message
    assert (info.value.line, info.value.field) == (4, field)


def test_wpl_wrong_column_count(tmp_path: Path) -> None:
    path = write(tmp_path, "cols.waypoints", wpl_with_line("2\t0\t3\t16\t0\t0\t0\t0\t-35.36\t149.16\t100"))
    with pytest.raises(MissionFileError, match=r"^cols.waypoints:4: expected 12 columns .* found 11$"):
        read_mission(path)


@pytest.mark.parametrize(
    ("text", "reason"),
    [("QGC WPL 100\n0\t1\t0\t16\t0\t0\t0\t0\t1\t1\t1\t1\n", "unsupported format 'QGC WPL 100'"),
     ("", "empty file"), ("hello\n", "not a QGC WPL file: first line is 'hello'")],
)
def test_wpl_bad_header(tmp_path: Path, text: str, reason: str) -> None:
    with pytest.raises(MissionFileError, match=re.escape(reason)) as info:
        read_mission(write(tmp_path, "h.txt", text))
    assert str(info.value).startswith("h.txt")


def test_unknown_content_and_extension(tmp_path: Path) -> None:
    with pytest.raises(MissionFileError, match=r"^m.kml:1: neither a QGroundControl .plan"):
        read_mission(write(tmp_path, "m.kml", "<kml/>"))


def test_not_utf8_is_refused_with_its_line(tmp_path: Path) -> None:
    path = tmp_path / "bin.txt"
    path.write_bytes(b"QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t1\t1\t1\n\xff\xfe\n")
    with pytest.raises(MissionFileError, match=r"^bin.txt:3: not UTF-8"):
        read_mission(path)


def test_wpl_writer_refuses_what_it_cannot_hold(tmp_path: Path) -> None:
    rally = [MissionItem(seq=0, frame=3, command=5100, x=1, y=1, mission_type=2)]
    with pytest.raises(MissionFileError, match="fence or rally"):
        write_mission(Mission(items=[], rally=rally), tmp_path / "r.txt")
    looks_like_home = [MissionItem(seq=0, frame=0, command=16, x=10, y=10, z=5.0)]
    with pytest.raises(MissionFileError, match="home row"):
        write_mission(Mission(items=looks_like_home), tmp_path / "h.txt")
    with pytest.raises(MissionFileError, match="unknown mission file extension"):
        write_mission(Mission(), tmp_path / "m.kml")
    assert not (tmp_path / "r.txt").exists() and not (tmp_path / "h.txt").exists()


# ------------------------------------------------------------------ .plan


def plan_text(items: list[dict], **extra: object) -> str:
    root = {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
        "mission": {"version": 2, "firmwareType": 3, "vehicleType": 1, "cruiseSpeed": 22,
                    "plannedHomePosition": [47.1, 8.1, 400], "items": items},
    }
    root.update(extra)
    return json.dumps(root, indent=4)


def simple(command: int, params: list, frame: int = 3, jump_id: int | None = None, **extra: object) -> dict:
    item = {"type": "SimpleItem", "command": command, "frame": frame, "autoContinue": True, "params": params}
    if jump_id is not None:
        item["doJumpId"] = jump_id
    item.update(extra)
    return item


WP = [0, 0, 0, None, 47.1, 8.1, 50]


def test_plan_do_jump_uses_do_jump_ids() -> None:
    text = plan_text([simple(22, [0, 0, 0, None, 47.1, 8.1, 50], jump_id=7),
                      simple(16, WP, jump_id=8), simple(177, [8, 3, 0, 0, 0, 0, 0], frame=2, jump_id=9)])
    mission = parse_plan(text, "j.plan")
    assert mission.items[2].param1 == 1.0  # doJumpId 8 is the item at seq 1
    written = json.loads(format_plan(mission))
    assert [i["doJumpId"] for i in written["mission"]["items"]] == [1, 2, 3]
    assert written["mission"]["items"][2]["params"][0] == 2.0
    assert parse_plan(format_plan(mission), "j.plan") == mission


def test_plan_survey_is_expanded_from_its_generated_items() -> None:
    survey = {"type": "ComplexItem", "complexItemType": "survey", "version": 5,
              "TransectStyleComplexItem": {"Items": [simple(16, WP, jump_id=2), simple(206, [25, 0, 1, 0, 0, 0, 0],
                                                                                       frame=2, jump_id=3),
                                                     simple(16, [0, 0, 0, None, 47.2, 8.2, 50], jump_id=4)]},
              "polygon": [[47.1, 8.1], [47.2, 8.1], [47.2, 8.2]]}
    mission = parse_plan(plan_text([simple(22, WP, jump_id=1), survey, simple(21, WP, jump_id=5)]), "s.plan")
    assert [i.command for i in mission.items] == [22, 16, 206, 16, 21]
    assert mission.items[3].x == 472000000


def test_plan_complex_item_without_generated_items_is_refused() -> None:
    structure = {"type": "ComplexItem", "complexItemType": "StructureScan", "version": 2, "polygon": []}
    with pytest.raises(MissionFileError) as info:
        parse_plan(plan_text([simple(22, WP), structure]), "s.plan")
    assert str(info.value).startswith("s.plan: mission.items[1]: field 'TransectStyleComplexItem': ")
    assert "'StructureScan' has no generated items" in str(info.value)


def test_plan_fence_and_rally_round_trip() -> None:
    fence = {"version": 2,
             "polygons": [{"inclusion": True, "polygon": [[47.1, 8.1], [47.2, 8.1], [47.2, 8.2]], "version": 1},
                          {"inclusion": False, "polygon": [[47.15, 8.15], [47.16, 8.15], [47.16, 8.16], [47.15, 8.16]],
                           "version": 1}],
             "circles": [{"circle": {"center": [47.12, 8.12], "radius": 150.5}, "inclusion": False, "version": 1}],
             "breachReturn": [47.11, 8.11, 60]}
    rally = {"version": 2, "points": [[47.13, 8.13, 40], [47.14, 8.14, 45.5]]}
    mission = parse_plan(plan_text([simple(16, WP)], geoFence=fence, rallyPoints=rally), "f.plan")
    assert [i.command for i in mission.fence] == [5001] * 3 + [5002] * 4 + [5004, 5000]
    assert [i.param1 for i in mission.fence[:8]] == [3.0] * 3 + [4.0] * 4 + [150.5]
    assert all(i.mission_type == 1 for i in mission.fence) and [i.seq for i in mission.fence] == list(range(9))
    assert [(r.x, r.z) for r in mission.rally] == [(471300000, 40.0), (471400000, 45.5)]
    again = parse_plan(format_plan(mission), "f.plan")
    assert again == mission
    assert json.loads(format_plan(mission))["geoFence"]["circles"][0]["circle"]["radius"] == 150.5


def test_plan_writer_refuses_a_fence_it_cannot_store() -> None:
    circle = MissionItem(seq=0, frame=0, command=5003, param1=100.0, x=471000000, y=81000000, z=30.0, mission_type=1)
    with pytest.raises(MissionFileError, match=r"cannot hold this mission unchanged: fence\[0\]"):
        format_plan(Mission(fence=[circle]), "f.plan")
    vertex = MissionItem(seq=0, frame=0, command=5001, param1=3.0, x=471000000, y=81000000, mission_type=1)
    with pytest.raises(MissionFileError, match="vertex count"):
        format_plan(Mission(fence=[vertex]), "f.plan")


def test_plan_comments_outside_strings_only() -> None:
    text = '{"a": "http://x", // note\n "b": 1}'
    assert json.loads(strip_line_comments(text)) == {"a": "http://x", "b": 1}
    mission = parse_plan(plan_text([simple(16, WP)]).replace('"version": 1\n}', '"version": 1 // v1\n}'), "c.plan")
    assert mission.plan_info.ground_station == "QGroundControl"


def _set(path: tuple, value: object):
    """A mutation that sets root[path...] = value in a .plan's JSON."""
    def mutate(root: dict) -> None:
        target = root
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return mutate


@pytest.mark.parametrize(
    ("mutate", "expected"),
    [
        (_set(("fileType",), "GeoFence"), "p.plan: field 'fileType': fileType 'GeoFence' is not 'Plan'"),
        (_set(("version",), 3), "p.plan: field 'version': version 3 is not supported (only 1)"),
        (_set(("mission", "version"), 1), "p.plan: mission: field 'version': version 1 is not supported (only 2)"),
        (_set(("mission", "items", 1, "command"), 99999),
         "p.plan: mission.items[1]: field 'command': unknown MAV_CMD 99999"),
        (_set(("mission", "items", 2, "frame"), 99), "p.plan: mission.items[2]: field 'frame': unknown MAV_FRAME 99"),
        (_set(("mission", "items", 0, "autoContinue"), 1),
         "p.plan: mission.items[0]: field 'autoContinue': expected a bool"),
        (_set(("mission", "items", 1, "params", 4), "north"),
         "p.plan: mission.items[1]: field 'params[4]': expected a number"),
        (_set(("mission", "items", 1, "Altitude"), 70),
         "p.plan: mission.items[1]: field 'Altitude': Altitude 70 disagrees with params[6] 55.0"),
        (_set(("mission", "items", 0, "type"), "FancyItem"),
         "p.plan: mission.items[0]: field 'type': unknown item type 'FancyItem'"),
        (_set(("mission", "plannedHomePosition"), [47.1, 8.1]),
         "p.plan: mission: field 'plannedHomePosition': expected [latitude, longitude, altitude]"),
        (_set(("rallyPoints", "points"), [[47.1, 8.1, 10], [91.0, 8.0, 10]]),
         "p.plan: rallyPoints.points[1]: field 'x': latitude 91.0000000 is outside"),
        (_set(("geoFence", "version"), 1), "p.plan: geoFence: field 'version': version 1 is not supported (only 2)"),
    ],
)
def test_plan_bad_value_names_file_path_and_field(tmp_path: Path, mutate, expected: str) -> None:
    root = json.loads(plan_text([simple(16, WP), simple(16, [0, 0, 0, None, 47.25, 8.2, 55], Altitude=55,
                                                        AltitudeMode=1), simple(16, WP)]))
    parse_plan(json.dumps(root), "p.plan")  # valid before the one change
    mutate(root)
    with pytest.raises(MissionFileError) as info:
        read_mission(write(tmp_path, "p.plan", json.dumps(root, indent=4)))
    assert str(info.value).startswith(expected)


def test_plan_bad_json_names_the_line(tmp_path: Path) -> None:
    text = plan_text([simple(16, WP)]).replace('"cruiseSpeed": 22,', '"cruiseSpeed": 22,,')
    line = next(i for i, l in enumerate(text.splitlines(), start=1) if ",," in l)
    with pytest.raises(MissionFileError, match=rf"^bad.plan:{line}: invalid JSON: "):
        read_mission(write(tmp_path, "bad.plan", text))


def test_plan_params_count_and_null_position(tmp_path: Path) -> None:
    with pytest.raises(MissionFileError, match=r"mission.items\[0\]: field 'params': expected 7 params"):
        parse_plan(plan_text([simple(16, [0, 0, 0, 0, 47.1, 8.1])]), "n.plan")
    with pytest.raises(MissionFileError, match=r"field 'params\[4\]': null cannot be carried"):
        parse_plan(plan_text([simple(16, [0, 0, 0, 0, None, 8.1, 10])]), "n.plan")
    with pytest.raises(MissionFileError, match=r"DO_JUMP to doJumpId 4, but no item has"):
        parse_plan(plan_text([simple(16, WP, jump_id=1), simple(177, [4, 1, 0, 0, 0, 0, 0], frame=2, jump_id=2)]),
                   "n.plan")


def test_content_decides_over_extension(tmp_path: Path) -> None:
    wpl_as_plan = write(tmp_path, "really_text.plan", WPL_BASIC)
    plan_as_txt = write(tmp_path, "really_json.txt", plan_text([simple(16, WP)]))
    assert len(read_mission(wpl_as_plan).items) == 3
    assert read_mission(plan_as_txt).cruise_speed == 22.0
    assert read_mission(plan_as_txt).source == str(plan_as_txt)
