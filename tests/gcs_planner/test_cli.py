"""gcs-planner: plan end to end on every mission file, one-line errors, hooks, upload to the simulated vehicle."""
import argparse
import csv
import io
import json
import math
import re
import socket
import sys
import types
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mavlink_mission.autopilots import ARDUPLANE, autopilot_named
from pymavlink.dialects.v20 import ardupilotmega as m2

from gcs_planner import cli
from gcs_planner.cli import RerunTarget, join_rerun_save, main, parse_wind
from mavlink_mission.wind import Wind
from gcs_planner.link import connect
from gcs_planner.missions import Mission
from mavlink_mission.item import MissionItem, on_wire, same_on_wire
from gcs_planner.missions import read_mission, write_mission
from gcs_planner.planning.geodesy import xy_to_geodetic
from mavlink_mission.geodesy import EnuOrigin
from locations import ALL_FILES, file_id, MISSIONS, over_shape, own_or_real, shape_files
from loopback import free_port
from gcs_planner.planning import PlanningOptions

each_circuit = pytest.mark.parametrize("circuit", shape_files("circuit"), ids=file_id)
"""Tests whose result depends on the circuit's content: on ours, and on ArduPilot's autotest circuit when present."""


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    code = main(argv, out=out, err=err)
    return code, out.getvalue(), err.getvalue()


def assert_same_on_wire(held, expected):
    """The vehicle's items are the file's, field for field, float32 fields as float32 ('current' aside)."""
    assert len(held) == len(expected)
    for a, b in zip(held, expected):
        assert same_on_wire(replace(a, current=0), replace(b, current=0)), (a, b)


def assert_one_line_error(code, err, *fragments):
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gcs-planner: error: "), err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


@pytest.fixture
def circuit():
    """Our circuit: for tests of the command line itself, where the mission file does not matter
    (``each_circuit`` replaces it by ours and the real one where it does)."""
    return MISSIONS / "circuit.waypoints"


def _key(item):
    """An item as the timed mission must keep it: all but its seq, a DO_JUMP's renumbered target and a
    waypoint's acceptance radius (the planner sets it where the mission left the autopilot's default); float
    fields as the float32 they travel as (a file shows float32 -0.03 as -0.03)."""
    wire = on_wire(item)
    return replace(wire, seq=0, current=0, param1=0.0 if item.command == m2.MAV_CMD_DO_JUMP else wire.param1,
                   param2=0.0 if item.command == m2.MAV_CMD_NAV_WAYPOINT else wire.param2)


def _stored(mission):
    """The mission's items as the autopilot it is planned for stores them (a .plan's firmwareType, else ArduPlane)."""
    firmware = mission.plan_info.firmware_type if mission.plan_info is not None else None
    return autopilot_named("px4" if firmware == m2.MAV_AUTOPILOT_PX4 else "ardupilot").stored_mission(mission.items)


@pytest.mark.parametrize("path", ALL_FILES, ids=file_id)
def test_plan_every_mission(path, tmp_path):
    out = tmp_path / "timed.plan"
    code, stdout, err = run_cli(["plan", str(path), "-o", str(out)])
    assert code == 0, err
    assert err == ""
    timed, original = read_mission(out), read_mission(path)
    # every original item is in the timed mission, in order, as the autopilot stores it: exact degE7 position,
    # frame, altitude, params
    keys = [_key(i) for i in timed.items]
    kept, at = [], -1
    for item in _stored(original):
        at = keys.index(_key(item), at + 1)
        kept.append(at)
    inserted = [i for seq, i in enumerate(timed.items) if seq not in kept]
    assert all(i.command in (m2.MAV_CMD_NAV_WAYPOINT, m2.MAV_CMD_DO_CHANGE_SPEED) for i in inserted)
    # the summary line adds up to what was written
    runs = re.findall(r"^run (\d+)/(\d+): .*?, ([\d.]+) m/s \(", stdout, flags=re.M)
    assert runs and [int(k) for k, _, _ in runs] == list(range(1, int(runs[0][1]) + 1))
    total, originals, waypoints, speeds = map(int, re.search(
        r"timed mission for [\w ]+: (\d+) items \((\d+) original, (\d+) inserted waypoints, (\d+) speed items?\)", stdout).groups())
    assert (total, originals) == (len(timed.items), len(original.items))
    # one speed item a run, but where the mission's own item right before it already asks that airspeed
    assert total == originals + waypoints + speeds and speeds <= len(runs) and speeds == sum(
        i.command == m2.MAV_CMD_DO_CHANGE_SPEED for i in inserted)
    # every leg row: length / time is the run's speed (constant-speed flight), and no shorter than as drawn
    for block in re.split(r"^run \d+/\d+: ", stdout, flags=re.M)[1:]:
        speed = float(re.search(r", ([\d.]+) m/s \(", block).group(1))
        for row in re.findall(r"^ +\d+ +\d+ +([\d.]+) +([\d.]+) +[\d.]+ +[\d.]+ +\| +([\d.]+) +([\d.]+)", block,
                              flags=re.M):
            time_s, length_m, drawn_s, drawn_m = map(float, row)
            assert length_m == pytest.approx(time_s * speed, abs=0.05 + 0.005 * speed)  # both printed rounded
            assert length_m >= drawn_m - 0.1
    # the schedule beside it: a row per visit, times never decreasing; on the first pass one row per item,
    # numbered as the .plan written (first item 1) and the originals as their own file numbers them
    with open(tmp_path / "timed.plan.schedule.csv", newline="") as handle:
        rows = list(csv.DictReader(line for line in handle if not line.startswith("#")))
    first = [r for r in rows if r["visit"] == "1"]
    assert sorted(int(r["seq"]) for r in first) == list(range(1, len(timed.items) + 1))
    times = [float(r["planned_time_s"]) for r in rows if r["planned_time_s"]]
    assert times and times == sorted(times) and times[0] >= 0.0
    assert sorted(int(r["original_seq"]) for r in first if r["original_seq"]) == [
        original.number(i) for i in range(len(original.items))]
    planned = float(re.search(r"planned time ([\d.]+) s", stdout).group(1))
    assert planned == pytest.approx(max(times), abs=0.05)


@each_circuit
def test_plan_table_numbers(circuit, tmp_path):
    code, stdout, _ = run_cli(["plan", str(circuit), "-o", str(tmp_path / "c.waypoints"), "--tolerance", "1"])
    assert code == 0
    lines = stdout.splitlines()
    header = next(i for i, line in enumerate(lines) if line.strip().startswith("leg"))
    rows = [line.split() for line in lines[header + 1:header + 6]]
    # the waypoints as the file numbers them (its seq column; the home row is 0)
    file_seqs = [int(line.split()[0]) for line in Path(circuit).read_text().splitlines()[1:]
                 if line.strip() and int(line.split()[3]) == m2.MAV_CMD_NAV_WAYPOINT and int(line.split()[0]) > 0]
    assert [int(r[1]) for r in rows] == file_seqs[:5]
    for r in rows:
        planned_s, length_m, error_m, off_m, drawn_s, drawn_m = map(float, (r[2], r[3], r[4], r[6], r[8], r[9]))
        assert length_m == pytest.approx(planned_s * 30.0, abs=0.2)  # constant 30 m/s (printed rounded)
        assert error_m < 0.01
        assert planned_s >= drawn_s - 1e-6 and length_m >= drawn_m - 1e-3  # nothing beats the straight line
        assert r[10] == "n/a"
        assert off_m >= 0.0
    assert "path within 1 m" in stdout


def test_a_runs_line_says_the_work_of_every_attempt_and_window():
    """One attempt: its iterations; a long run solved in windows first (or after fallback starts): the work in
    whole-run iterations too, so that "1 iterations" never hides the windows' work."""
    run = types.SimpleNamespace(problem=types.SimpleNamespace(num_steps=1000))
    alone = types.SimpleNamespace(iterations=12, step_iterations=12_000)
    windowed = types.SimpleNamespace(iterations=1, step_iterations=34_200)
    assert cli._iterations_text(run, alone) == "12 iterations"
    assert cli._iterations_text(run, windowed) == "1 iterations (34 in all, over every attempt and window)"


@each_circuit
def test_speed_option_changes_the_plan(circuit, tmp_path):
    code, stdout, _ = run_cli(["plan", str(circuit), "-o", str(tmp_path / "c.plan"), "--speed", "20"])
    assert code == 0 and "20 m/s (given speed)" in stdout
    speed_items = [i for i in read_mission(tmp_path / "c.plan").items if i.command == m2.MAV_CMD_DO_CHANGE_SPEED]
    assert [i.param2 for i in speed_items] == [20.0]


def test_missing_file(tmp_path):
    code, _, err = run_cli(["plan", str(tmp_path / "nope.plan"), "-o", str(tmp_path / "x.plan")])
    assert_one_line_error(code, err, "nope.plan", "No such file")


def test_malformed_file(tmp_path):
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\tabc\t8.5\t10\t1\n")
    code, _, err = run_cli(["plan", str(bad), "-o", str(tmp_path / "x.plan")])
    assert_one_line_error(code, err, "bad.waypoints:2")


def test_unknown_output_extension(circuit, tmp_path):
    code, _, err = run_cli(["plan", str(circuit), "-o", str(tmp_path / "x.kml")])
    assert_one_line_error(code, err, "unknown mission file extension")


def _mission_file(tmp_path, points, name="m.plan"):
    origin = EnuOrigin(47.397742, 8.545594, 488.0)
    east, north = np.array(points, float).T
    lat, lon = xy_to_geodetic(east, north, origin)
    items = [MissionItem(seq=i, frame=m2.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=m2.MAV_CMD_NAV_WAYPOINT,
                         x=round(a * 1e7), y=round(b * 1e7), z=50.0) for i, (a, b) in enumerate(zip(lat, lon))]
    home = MissionItem(seq=0, frame=m2.MAV_FRAME_GLOBAL, command=m2.MAV_CMD_NAV_WAYPOINT,
                       x=round(origin.lat_deg * 1e7), y=round(origin.lon_deg * 1e7), z=origin.alt_m)
    path = tmp_path / name
    write_mission(Mission(items=items, home=home), path)
    return path


def test_close_waypoints_one_line_planning_error(tmp_path):
    path = _mission_file(tmp_path, [(300, 0), (300.5, 0.1), (600, 200)])
    code, _, err = run_cli(["plan", str(path), "-o", str(tmp_path / "x.plan")])
    # numbered as QGroundControl numbers the .plan: Mission Start 0, the first waypoint 1
    assert_one_line_error(code, err, "item 1 and item 2 are 0.5", "m apart (less than 1 m)")
    assert not (tmp_path / "x.plan").exists()


def test_bad_command_line_exits_2(circuit, capsys):
    assert main(["plan", str(circuit), "-o", "x.plan", "--tolerance", "-1"]) == 2
    assert main(["plan", str(circuit)]) == 2  # -o missing
    assert main(["frobnicate"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "--tolerance must be positive" in err


def test_rerun_option_parsing(circuit, tmp_path):
    assert join_rerun_save(["plan", "--rerun", "save", "a.rrd", "m.plan"]) == ["plan", "--rerun", "save=a.rrd", "m.plan"]
    args = cli.build_parser().parse_args(join_rerun_save(["fly", "m.plan", "--rerun", "save", "r.rrd"]))
    assert args.rerun == RerunTarget("save", "r.rrd")
    args = cli.build_parser().parse_args(["upload-optimized-mission", "m.plan", "--rerun", "serve"])
    assert args.rerun == RerunTarget("serve")
    assert cli.build_parser().parse_args(["plan", "m", "-o", "x.plan"]).rerun == RerunTarget("off")
    assert main(["plan", str(circuit), "-o", "x.plan", "--rerun", "save"]) == 2  # no PATH
    assert main(["plan", str(circuit), "-o", "x.plan", "--rerun", "bogus"]) == 2
    out = tmp_path / "x.plan"
    assert run_cli(["plan", str(circuit), "-o", str(out), "--rerun", "off"])[0] == 0
    assert out.exists()


@each_circuit
def test_rerun_hook_called_with_the_plan(circuit, tmp_path, monkeypatch):
    calls = []
    fake = types.ModuleType("gcs_planner.viewer")
    fake.log_plan = lambda plan, rerun: calls.append((plan, rerun))
    monkeypatch.setitem(sys.modules, "gcs_planner.viewer", fake)
    rrd = str(tmp_path / "p.rrd")
    code, _, _ = run_cli(["plan", str(circuit), "-o", str(tmp_path / "x.plan"), "--rerun", "save", rrd])
    assert code == 0
    (plan, rerun), = calls
    assert rerun == RerunTarget("save", rrd) and len(plan.runs) == 1


def test_fly_hands_parsed_arguments_to_the_closed_loop(circuit, monkeypatch, tmp_path):
    seen = []

    def fake_plan(path, options, vehicle, **kwargs):
        seen.append((path, options, vehicle, kwargs))
        raise cli.CliError("stopped by the test")

    monkeypatch.setattr("gcs_planner.flight.plan_flight", fake_plan)
    report = str(tmp_path / "r.json")
    code, _, err = run_cli(["fly", str(circuit), "--speedup", "50", "--wind", "5,-90", "--report", report,
                            "--compare-as-drawn", "--tolerance", "1.5", "--time-weight", "20",
                            "--launch-heading", "180"])
    assert code == 1 and "stopped by the test" in err
    ((path, options, vehicle, kwargs),) = seen
    assert path == str(circuit) and vehicle.speedup == 50.0 and vehicle.wind == Wind(5.0, 270.0)
    assert vehicle.launch_heading_rad == pytest.approx(-math.pi / 2)  # 180 deg true: south
    assert kwargs["compare_as_drawn"] is True and kwargs["start"] is None
    # the simulated wind is planned for too (no --plan-wind): air moving east at 5 m/s
    assert options == PlanningOptions(tolerance_m=1.5, time_weight=20.0, wind_m_s=(5.0, 0.0))
    assert not Path(report).exists()
    assert main(["fly", str(circuit), "--wind", "east"]) == 2
    with pytest.raises(argparse.ArgumentTypeError, match="SPEED,FROM_DEG"):
        parse_wind("5")


@pytest.mark.parametrize("url, says", [("udpin:127.0.0.1:99999", "the port must be 0-65535, got 99999"),
                                       ("foo:bar", "not a connection URL")])
def test_a_connection_url_that_cannot_be_opened_is_one_line(circuit, url, says):
    code, _, err = run_cli(["upload-optimized-mission", str(circuit), "--connect", url, "--timeout", "1"])
    assert_one_line_error(code, err, f"cannot open {url}: {says}")


def test_upload_needs_connect_or_dry_run(circuit, tmp_path):
    code, _, err = run_cli(["upload-optimized-mission", str(circuit)])
    assert_one_line_error(code, err, "--connect URL is required")
    code, _, err = run_cli(["upload-optimized-mission", "--connect", "udpin:127.0.0.1:1"])
    assert_one_line_error(code, err, "--from-vehicle")


@each_circuit
def test_dry_run_plans_and_saves_without_a_vehicle(circuit, tmp_path):
    out = tmp_path / "t.waypoints"
    code, stdout, err = run_cli(["upload-optimized-mission", str(circuit), "--dry-run", "--save-timed", str(out)])
    assert code == 0, err
    saved = read_mission(out).items
    assert f"dry run: {len(saved)} items planned, nothing uploaded" in stdout
    assert len(saved) > len(read_mission(circuit).items)


def test_no_vehicle_is_a_link_error(circuit):
    port = free_port()
    code, _, err = run_cli(["upload-optimized-mission", str(circuit), "--connect", f"udpin:127.0.0.1:{port}",
                            "--timeout", "0.5"])
    assert_one_line_error(code, err, "no vehicle heartbeat")


@pytest.fixture
def vehicle(circuit):
    """The simulated vehicle at the circuit's home, sending to a free loopback port; yields the GCS URL."""
    from mavlink_mission.geodesy import EnuOrigin
    from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

    home = read_mission(circuit).home
    port = free_port()
    config = VehicleConfig(home=EnuOrigin(home.x / 1e7, home.y / 1e7, home.z), endpoints=(f"udpout:127.0.0.1:{port}",),
                           speedup=50.0)
    with SimulatedVehicle(config) as sim:
        yield f"udpin:127.0.0.1:{port}", sim


def _vehicle_items(url):
    with connect(url, timeout_s=5.0) as link:
        return link.download_mission()


@pytest.mark.timeout(60)
@each_circuit
def test_upload_to_the_simulated_vehicle_holds_the_timed_mission(circuit, vehicle, tmp_path):
    url, _ = vehicle
    saved = tmp_path / "timed.plan"
    code, stdout, err = run_cli(["upload-optimized-mission", str(circuit), "--connect", url,
                                 "--save-timed", str(saved), "--timeout", "5"])
    assert code == 0, err
    assert "verified them by read-back" in stdout
    held = _vehicle_items(url)
    expected = read_mission(saved).items  # the .plan drops only 'current' flags, which a vehicle sets itself
    assert_same_on_wire(held, expected)
    assert len(held) > len(read_mission(circuit).items)  # the inserted waypoints went up too


@pytest.mark.timeout(60)
def test_dry_run_with_a_vehicle_uploads_nothing(circuit, vehicle):
    url, _ = vehicle
    code, stdout, err = run_cli(["upload-optimized-mission", str(circuit), "--connect", url, "--dry-run"])
    assert code == 0, err
    assert "nothing uploaded" in stdout
    assert _vehicle_items(url) == []


@pytest.mark.timeout(60)
@each_circuit
def test_from_vehicle_downloads_and_plans_from_its_position(circuit, vehicle, tmp_path):
    url, _ = vehicle
    original = read_mission(circuit)
    with connect(url, timeout_s=5.0) as link:
        link.upload_and_verify(original.items)
    saved = tmp_path / "from-vehicle.waypoints"
    code, stdout, err = run_cli(["upload-optimized-mission", "--from-vehicle", "--connect", url,
                                 "--save-timed", str(saved), "--timeout", "5"])
    assert code == 0, err
    assert f"downloaded {len(original.items)} items" in stdout
    # on the ground, nose east: the takeoff climbs out east from the vehicle's position
    assert "course 90.0 deg true" in stdout and "climb-out" in stdout  # east, as a pilot reads it
    held = _vehicle_items(url)
    assert_same_on_wire(held, read_mission(saved).items)
    originals = [i for i in held if i.command == m2.MAV_CMD_NAV_WAYPOINT and any(
        (i.x, i.y, i.z) == (o.x, o.y, o.z) for o in original.items)]
    assert len(originals) == 5


@pytest.mark.timeout(60)
@over_shape("do_jump", "source")
def test_upload_with_do_jump_to_an_ardupilot_vehicle_with_signing(source, tmp_path):
    """ArduPilot-type vehicle (home at seq 0, DO_JUMP shifted on the wire) that accepts only signed messages."""
    from gcs_planner.link import first_difference
    from mavlink_mission.geodesy import EnuOrigin
    from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

    key_file = tmp_path / "key.txt"
    key_file.write_text("wayfinder test passphrase\n")
    from mavlink_mission.signing import load_signing_key

    key = load_signing_key(key_file)
    home = read_mission(source).home
    port = free_port()
    config = VehicleConfig(home=EnuOrigin(home.x / 1e7, home.y / 1e7, home.z), endpoints=(f"udpout:127.0.0.1:{port}",),
                           speedup=50.0, autopilot=ARDUPLANE, signing_key=key)
    saved = tmp_path / "timed.waypoints"
    url = f"udpin:127.0.0.1:{port}"
    with SimulatedVehicle(config):
        code, stdout, err = run_cli(["upload-optimized-mission", str(source), "--connect", url, "--save-timed",
                                     str(saved), "--signing-key-file", str(key_file), "--timeout", "5"])
        assert code == 0, err
        assert "MAV_AUTOPILOT_ARDUPILOTMEGA" in stdout and "on the wire" in stdout
        with connect(url, timeout_s=5.0, signing_key=key) as link:
            held = link.download_mission()
    timed = read_mission(saved).items
    assert first_difference(timed, held) is None
    # the saved timed file is what the vehicle holds: a download equals it field for field (float32 fields as the
    # float32 they travel as: the file writes 81.43 for the vehicle's 81.43000030517578)
    assert_same_on_wire(held, timed)
    jump = next(i for i in held if i.command == m2.MAV_CMD_DO_JUMP)
    assert held[int(jump.param1)].x == read_mission(source).items[1].x  # still jumps to original item 1


def test_empty_signing_key_file_is_one_line(circuit, tmp_path):
    key_file = tmp_path / "empty.key"
    key_file.write_text("")
    code, _, err = run_cli(["upload-optimized-mission", str(circuit), "--connect", "udpin:127.0.0.1:1",
                            "--signing-key-file", str(key_file)])
    assert_one_line_error(code, err, "signing key file is empty")


@each_circuit
def test_climb_rate_sets_the_takeoff_climb_out(circuit, tmp_path, capsys):
    # Circuit's TAKEOFF climbs to 80 m: at 2 m/s that is 40 s, 1200 m of flight at 30 m/s before the first leg
    code, stdout, err = run_cli(["plan", str(circuit), "-o", str(tmp_path / "t.plan"), "--climb-rate", "2"])
    assert code == 0, err
    assert "climb-out, 1200 m on" in stdout
    code, _, _ = run_cli(["plan", str(circuit), "-o", str(tmp_path / "t.plan"), "--climb-rate", "0"])
    assert code == 2 and "--climb-rate must be positive" in capsys.readouterr().err  # argparse's own stderr


@over_shape("speeds", "speeds")
def test_airspeed_range_decides_what_a_speed_request_plans_at(speeds, tmp_path, capsys):
    asked = own_or_real(speeds, own=11, real=10)  # the first DO_CHANGE_SPEED (item 1), below 15 m/s
    code, stdout, err = run_cli(["plan", str(speeds), "-o", str(tmp_path / "t.plan")])
    assert code == 0, err
    assert f"asks {asked} m/s, raised to the vehicle's minimum airspeed" in stdout  # 15-45 m/s by default
    code, stdout, err = run_cli(["plan", str(speeds), "-o", str(tmp_path / "t.plan"), "--airspeed-range", "8,40"])
    assert code == 0, err
    # the request is named as the file numbers it: its seq column, the home row being 0
    assert "raised" not in stdout and f" {asked} m/s (DO_CHANGE_SPEED item 2)" in stdout
    assert run_cli(["plan", str(speeds), "-o", "x.plan", "--airspeed-range", "40,8"])[0] == 2
    assert "0 < MIN <= MAX" in capsys.readouterr().err


@pytest.mark.timeout(60)
@pytest.mark.parametrize("kind", ["plan-without-items", "wpl-with-only-home"])
def test_a_mission_with_nothing_to_fly_is_refused_and_the_vehicle_keeps_its_own(kind, circuit, vehicle, tmp_path):
    url, _ = vehicle
    original = read_mission(circuit)
    with connect(url, timeout_s=5.0) as link:
        link.upload_and_verify(original.items)
    empty = Mission(items=[], home=original.home)
    path = tmp_path / ("zero.plan" if kind == "plan-without-items" else "zero.waypoints")
    write_mission(empty, path)
    code, stdout, err = run_cli(["upload-optimized-mission", str(path), "--connect", url, "--timeout", "5"])
    assert_one_line_error(code, err, path.name, "nothing to fly", "nothing was sent", "--clear")
    assert "kept as it is" not in stdout
    held = _vehicle_items(url)
    kept = ARDUPLANE.stored_mission(original.items)  # what the (ArduPlane) vehicle held before: untouched
    assert [replace(i, current=0) for i in held] == [replace(i, current=0) for i in kept]
    code, _, err = run_cli(["plan", str(path), "-o", str(tmp_path / "out.plan")])
    assert_one_line_error(code, err, "nothing to fly")
    assert not (tmp_path / "out.plan").exists()


@pytest.mark.timeout(60)
def test_clear_is_explicit_and_read_back(circuit, vehicle):
    url, _ = vehicle
    with connect(url, timeout_s=5.0) as link:
        link.upload_and_verify(read_mission(circuit).items)
    code, _, err = run_cli(["upload-optimized-mission", str(circuit), "--connect", url, "--clear"])
    assert_one_line_error(code, err, "--clear uploads nothing")
    assert len(_vehicle_items(url)) == len(read_mission(circuit).items)
    code, stdout, err = run_cli(["upload-optimized-mission", "--connect", url, "--clear", "--timeout", "5"])
    assert code == 0, err
    assert "cleared the mission" in stdout and "0 items" in stdout
    assert _vehicle_items(url) == []


@pytest.mark.timeout(60)
def test_upload_plans_for_the_wind_the_vehicle_reports(circuit, tmp_path):
    """--wind vehicle: the plan is made for the vehicle's own estimate (WIND / WIND_COV), and says so in the
    saved plan; --wind vehicle without --connect, or a vehicle that reports no wind, is one clear line."""
    from sitl_bridge.flight_model import FlightParams
    from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

    home = read_mission(circuit).home
    east, north = Wind(9.0, 300.0).east_north_m_s
    port = free_port()
    config = VehicleConfig(home=EnuOrigin(home.x / 1e7, home.y / 1e7, home.z), endpoints=(f"udpout:127.0.0.1:{port}",),
                           speedup=20.0, flight=FlightParams(wind_east=east, wind_north=north), seed=5)
    saved = tmp_path / "timed.plan"
    with SimulatedVehicle(config):
        code, stdout, err = run_cli(["upload-optimized-mission", str(circuit), "--connect", f"udpin:127.0.0.1:{port}",
                                     "--wind", "vehicle", "--save-timed", str(saved), "--timeout", "5"])
    assert code == 0, err
    line = next(line for line in stdout.splitlines() if line.startswith("planning for the vehicle's wind estimate"))
    planned = read_mission(saved).plan_info.planned_wind_m_s
    reported = Wind.from_east_north(*planned)
    assert reported.describe() in line
    assert math.dist(planned, (east, north)) < 3.0 and planned != pytest.approx((east, north))  # an estimate
    assert "planned for wind" in stdout
    code, _, err = run_cli(["upload-optimized-mission", str(circuit), "--wind", "vehicle", "--dry-run"])
    assert_one_line_error(code, err, "--wind vehicle needs --connect URL")


@pytest.mark.timeout(30)
def test_a_vehicle_that_reports_no_wind_is_said_so(circuit, monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).parent / "link"))  # the link tests' fake vehicle
    from test_link_fakes import Behaviour, FakeVehicle

    with FakeVehicle(Behaviour(autopilot=m2.MAV_AUTOPILOT_ARDUPILOTMEGA)) as vehicle:
        code, _, err = run_cli(["upload-optimized-mission", str(circuit), "--connect", vehicle.url, "--wind",
                                "vehicle", "--timeout", "1"])
    assert_one_line_error(code, err, "the vehicle reported no wind (WIND or WIND_COV) within 1 s")


# --------------------------------------------------------------------------------------------- fence


def _zone_rows(stdout):
    """{zone description: (planned, timed, unfenced)} from the plan table's fence lines."""
    rows = {}
    for line in stdout.splitlines():
        found = re.match(r"\s+(fence zone \d+ \(.*\))\s+(-?[\d.]+)\s+(-?[\d.]+)\s+(-?[\d.]+|-)$", line)
        if found:
            rows[found.group(1)] = tuple(float(v) if v != "-" else None for v in found.groups()[1:])
    return rows


def test_plan_table_shows_each_zone_clearance_and_the_fence_cost(tmp_path):
    code, stdout, err = run_cli(["plan", str(MISSIONS / "fenced_survey.plan"), "-o", str(tmp_path / "t.plan")])
    assert code == 0, err
    assert "fence: 1 zone, margin 5 m" in stdout
    ((zone, (planned, timed, unfenced)),) = _zone_rows(stdout).items()
    assert zone == "fence zone 1 (inclusion polygon of 6 vertices, fence items 0-5)"
    assert planned >= 4.95 and timed >= 4.95 and unfenced < 0  # without the fence the plan leaves it
    assert re.search(r"fence cost: time [+-][\d.]+ s \([+-][\d.]+ %\), energy [+-][\d.]+ m\^2/s\^3", stdout)
    assert read_mission(tmp_path / "t.plan").fence == read_mission(MISSIONS / "fenced_survey.plan").fence


def test_fence_margin_option_sets_the_margin(tmp_path):
    code, stdout, err = run_cli(["plan", str(MISSIONS / "fenced_circuit.plan"), "-o", str(tmp_path / "t.plan"),
                                 "--fence-margin", "12"])
    assert code == 0, err
    assert "margin 12 m" in stdout
    rows = _zone_rows(stdout)
    assert all(planned >= 11.5 for planned, _, _ in rows.values())


def test_fence_file_fences_a_wpl_mission_and_a_waypoint_outside_is_one_line(circuit, tmp_path):
    # the fenced circuit's field ends 650 m west of home; the circuit's third waypoint (item 4 after its takeoff,
    # numbered from the home row's 0) is 860 m west
    code, _, err = run_cli(["plan", str(circuit), "-o", str(tmp_path / "t.plan"), "--fence",
                            str(MISSIONS / "fenced_circuit.plan")])
    assert_one_line_error(code, err, "item 4 lies outside fence zone 1 (inclusion polygon of 4 vertices, fence items "
                                     "0-3) by 210.0 m")


def test_fence_file_without_a_fence_is_one_line(circuit, tmp_path):
    code, _, err = run_cli(["plan", str(circuit), "-o", str(tmp_path / "t.plan"), "--fence",
                            str(MISSIONS / "paper_scenario2.plan")])
    assert_one_line_error(code, err, "paper_scenario2.plan", "has no geoFence polygon or circle")


def _vehicle_plans(url):
    with connect(url, timeout_s=5.0) as link:
        return (link.download_mission(), link.download_mission(m2.MAV_MISSION_TYPE_FENCE),
                link.download_mission(m2.MAV_MISSION_TYPE_RALLY))


@pytest.mark.timeout(60)
def test_upload_sends_the_fence_and_rally_points_each_verified(vehicle):
    url, _ = vehicle
    source = read_mission(MISSIONS / "fenced_survey.plan")
    code, stdout, err = run_cli(["upload-optimized-mission", str(MISSIONS / "fenced_survey.plan"), "--connect", url,
                                 "--timeout", "5"])
    assert code == 0, err
    assert f"uploaded the fence ({len(source.fence)} items) and verified them by read-back" in stdout
    assert f"uploaded the rally points ({len(source.rally)} items) and verified them by read-back" in stdout
    items, fence, rally = _vehicle_plans(url)
    assert len(items) > len(source.items)
    assert fence == source.fence and rally == source.rally


@pytest.mark.timeout(60)
def test_no_fence_uploads_the_mission_only(vehicle):
    url, _ = vehicle
    code, stdout, err = run_cli(["upload-optimized-mission", str(MISSIONS / "fenced_survey.plan"), "--connect", url,
                                 "--timeout", "5", "--no-fence"])
    assert code == 0, err
    assert "--no-fence: the vehicle's fence and rally points were left as they are" in stdout
    items, fence, rally = _vehicle_plans(url)
    assert items and fence == [] and rally == []


@pytest.mark.timeout(60)
def test_from_vehicle_plans_inside_the_fence_the_vehicle_holds(vehicle):
    url, _ = vehicle
    source = read_mission(MISSIONS / "fenced_circuit.plan")
    with connect(url, timeout_s=5.0) as link:
        link.upload_and_verify(source.items)
        link.upload_and_verify(source.fence, mission_type=m2.MAV_MISSION_TYPE_FENCE)
    code, stdout, err = run_cli(["upload-optimized-mission", "--from-vehicle", "--connect", url, "--timeout", "5"])
    assert code == 0, err
    assert f"downloaded the vehicle's fence ({len(source.fence)} items)" in stdout
    rows = _zone_rows(stdout)
    assert len(rows) == 3 and all(planned >= 4.8 for planned, _, _ in rows.values())
    assert "uploaded the fence" not in stdout  # it is the vehicle's own
    _, fence, _ = _vehicle_plans(url)
    assert fence == source.fence


def test_fence_file_fences_a_wpl_mission(circuit, tmp_path):
    from fenced_missions import polygon

    fence_file = tmp_path / "field.plan"
    field = [(-1200.0, -900.0), (900.0, -900.0), (900.0, 1200.0), (-1200.0, 1200.0)]
    home = read_mission(circuit).home
    write_mission(Mission(items=[], home=home, fence=[replace(f, seq=i) for i, f in enumerate(polygon(field))]),
                  fence_file)
    out = tmp_path / "timed.plan"
    code, stdout, err = run_cli(["plan", str(circuit), "-o", str(out), "--fence", str(fence_file)])
    assert code == 0, err
    (planned, timed, _), = _zone_rows(stdout).values()
    assert planned > 5.0 and timed > 5.0
    assert read_mission(out).fence == read_mission(fence_file).fence  # the timed mission carries its fence
# ------------------------------------------------------------------------------------------- campaign

SCENARIO2 = MISSIONS / "paper_scenario2.plan"


@pytest.mark.parametrize("argv, message", [
    (["--runs", "0"], "--runs must be at least 1, got 0"),
    (["--runs", "many"], "--runs must be an integer"),
    ([], "the following arguments are required: --runs"),
    (["--runs", "4", "--workers", "0"], "--workers must be at least 1"),
    (["--runs", "4", "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], "not allowed with argument"),
    (["--runs", "4", "--wind-max", "-3"], "--wind-max must be non-negative"),
    (["--runs", "4", "--gust-rms", "nan"], "--gust-rms must be non-negative"),
    (["--runs", "4", "--seed", "-1"], "--seed must be at least 0"),
])
def test_campaign_bad_command_lines_exit_2_in_one_line(argv, message, capsys):
    assert main(["campaign", str(SCENARIO2), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err


def test_campaign_requests_that_cannot_be_flown_are_one_line_errors(tmp_path):
    code, _, err = run_cli(["campaign", str(SCENARIO2), "--runs", "4", "--wind-max", "40"])
    assert_one_line_error(code, err, "--wind-max 40", "cannot hold its track")
    a_file = tmp_path / "runs"
    a_file.write_text("")
    code, _, err = run_cli(["campaign", str(SCENARIO2), "--runs", "4", "--out", str(a_file)])
    assert_one_line_error(code, err, f"--out {a_file}: not a directory")
    code, _, err = run_cli(["campaign", str(tmp_path / "missing.plan"), "--runs", "4"])
    assert_one_line_error(code, err, "missing.plan")
    address = f"tcp://127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    code, _, err = run_cli(["campaign", str(SCENARIO2), "--runs", "4", "--scheduler", address, "--timeout", "1"])
    assert_one_line_error(code, err, f"--scheduler {address}: cannot reach the Dask scheduler")


def test_campaign_command_line_end_to_end(tmp_path):
    """4 runs on a local cluster of 2 workers: the table on stdout, the files in --out, and the worst run flown
    again into a rerun recording with the same measures as its row."""
    out = tmp_path / "campaign"
    worst = tmp_path / "worst.rrd"
    code, stdout, err = run_cli(["campaign", str(SCENARIO2), "--runs", "4", "--workers", "2", "--wind-max", "8",
                                 "--gust-rms", "1", "--seed", "5", "--out", str(out), "--rerun", "save", str(worst)])
    assert code == 0, err
    assert "4 runs of paper_scenario2.plan" in stdout and "a local Dask cluster of 2 worker processes" in stdout
    assert re.search(r"max miss m\s+\|(\s+\d+\.\d\d){4}", stdout), stdout
    assert "4 of 4 complete" in stdout and "runs/min per core" in stdout
    with open(out / "runs.csv", newline="", encoding="utf-8") as f:
        table = list(csv.DictReader(f))
    assert [row["run"] for row in table] == ["0", "1", "2", "3"] and {row["completed"] for row in table} == {"true"}
    assert all(0.0 <= float(row["wind_speed_m_s"]) <= 8.0 for row in table)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 4 and summary["optimized"]["completed"] == 4
    assert set(summary["optimized"]["miss_m"]) == {"p50", "p90", "p99", "max", "count"}
    assert (out / "summary.png").stat().st_size > 20_000
    assert worst.stat().st_size > 0
    assert f"worst run {summary['worst_run']} flown again for the recording: the same measures as its row" in stdout
    # a row is enough to fly its run again with fly, at another speedup
    row = table[2]
    report = tmp_path / "again.json"
    code, _, err = run_cli(["fly", str(SCENARIO2), "--speedup", "40", "--wind",
                            f"{row['wind_speed_m_s']},{row['wind_from_deg']}", "--gust-rms", row["gust_rms_m_s"],
                            "--seed", row["seed"], "--plan-wind", "vehicle", "--report", str(report)])
    assert code in (0, 4), err
    again = json.loads(report.read_text())["optimized"]
    assert f"{again['max_miss_m']:.4f}" == row["max_miss_m"]
    assert f"{again['max_arrival_error_s']:.4f}" == row["max_arrival_error_s"]
    assert f"{again['cross_track_rms_m']:.4f}" == row["xtrack_rms_m"]
@pytest.mark.parametrize("column, value, field", [(8, "95.0", "x"), (8, "214.7483647", "x"), (10, "nan", "z")])
def test_an_invalid_item_is_refused_naming_file_line_and_field_before_anything_is_sent(column, value, field,
                                                                                        circuit, vehicle, tmp_path):
    """Latitude 95 deg, INT32_MAX degE7, a NaN altitude: refused from the one table the vehicle checks too."""
    url, _ = vehicle
    original = read_mission(circuit)
    with connect(url, timeout_s=5.0) as link:
        link.upload_and_verify(original.items)
    lines = circuit.read_text().splitlines()
    row = lines[3].split("\t")
    row[column] = value  # 214.7483647 deg is INT32_MAX degE7
    lines[3] = "\t".join(row)
    bad = tmp_path / "bad.waypoints"
    bad.write_text("\n".join(lines) + "\n")
    code, _, err = run_cli(["upload-optimized-mission", str(bad), "--connect", url, "--timeout", "5"])
    assert_one_line_error(code, err, "bad.waypoints:4:", f"field '{field}'")
    kept = ARDUPLANE.stored_mission(original.items)
    assert [replace(i, current=0) for i in _vehicle_items(url)] == [replace(i, current=0) for i in kept]


@pytest.mark.timeout(90)
def test_an_upload_that_fails_after_its_count_says_what_the_vehicle_holds_with_its_exit_code(circuit):
    """A vehicle too small for the timed mission refuses it (MAV_MISSION_NO_SPACE) after MISSION_COUNT: the error
    says the vehicle still holds its previous mission, and the exit code is 5, not 1."""
    from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

    home = read_mission(circuit).home
    port = free_port()
    config = VehicleConfig(home=EnuOrigin(home.x / 1e7, home.y / 1e7, home.z),
                           endpoints=(f"udpout:127.0.0.1:{port}",), speedup=50.0, mission_capacity=8)
    with SimulatedVehicle(config):
        url = f"udpin:127.0.0.1:{port}"
        with connect(url, timeout_s=5.0) as link:
            link.upload_and_verify(read_mission(circuit).items[:3])
        code, _, err = run_cli(["upload-optimized-mission", str(circuit), "--connect", url, "--timeout", "5"])
    assert code == 5, err
    assert "MAV_MISSION_NO_SPACE" in err and "vehicle still holds its previous mission" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.timeout(90)
def test_max_items_fits_a_small_vehicle_and_says_how_far_the_tolerance_was_loosened(tmp_path, capsys):
    """A vehicle of 40 items: the survey at 2 m needs more; --max-items 40 plans into them and the upload verifies."""
    from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

    survey = MISSIONS / "survey_lawnmower.plan"
    home = read_mission(survey).home
    port = free_port()
    config = VehicleConfig(home=EnuOrigin(home.x / 1e7, home.y / 1e7, home.z),
                           endpoints=(f"udpout:127.0.0.1:{port}",), speedup=50.0, mission_capacity=40)
    saved = tmp_path / "timed.plan"
    with SimulatedVehicle(config):
        code, stdout, err = run_cli(["upload-optimized-mission", str(survey), "--connect", f"udpin:127.0.0.1:{port}",
                                     "--max-items", "40", "--save-timed", str(saved), "--timeout", "5"])
    assert code == 0, err
    assert re.search(r"fits the 40-item budget at [\d.]+ m tolerance \(asked 2 m: \d+ items\)", stdout), stdout
    assert len(read_mission(saved).items) + 1 <= 40  # and ArduPlane's home row
    capsys.readouterr()
    code, _, _ = run_cli(["plan", str(survey), "-o", str(tmp_path / "t.plan"), "--max-items", "1"])
    assert code == 2 and "--max-items must be at least 2" in capsys.readouterr().err


@pytest.mark.timeout(120)
def test_fly_below_the_ground_reports_a_crash(circuit, tmp_path, monkeypatch):
    """A vehicle that hits the ground ends the flight as a crash (exit code 9), saying what the vehicle said. The
    planner refuses waypoints below the ground, so its check is bypassed here to make the vehicle crash."""
    import gcs_planner.planning.runs as runs

    monkeypatch.setattr(runs, "_check_above_ground", lambda mission, index: None)
    mission = read_mission(circuit)
    low = replace(mission, items=[replace(i, z=-40.0) if i.command == m2.MAV_CMD_NAV_WAYPOINT else i
                                  for i in mission.items])
    path = tmp_path / "low.waypoints"
    write_mission(low, path)
    code, stdout, err = run_cli(["fly", str(path), "--speedup", "50"])
    assert code == cli.EXIT_CRASHED, err
    assert "crashed" in stdout and "Impact" in stdout


@each_circuit
def test_planning_a_timed_mission_again_gives_the_same_timed_mission(circuit, tmp_path):
    """The schedule beside a timed file names what was inserted: planned again, the same items and schedule
    come out (no second speed item, no waypoints planned through the previous plan's)."""
    first, second = tmp_path / "first.plan", tmp_path / "second.plan"
    assert run_cli(["plan", str(circuit), "-o", str(first)])[0] == 0
    code, stdout, err = run_cli(["plan", str(first), "-o", str(second)])
    assert code == 0, err
    assert "note: first.plan is a timed mission (its schedule first.plan.schedule.csv names" in stdout
    assert read_mission(second).items == read_mission(first).items
    csv_of = lambda path: Path(str(path) + ".schedule.csv").read_text().splitlines()  # noqa: E731
    assert csv_of(second) == csv_of(first)
    # a schedule that no longer describes the file (an item moved since) is not trusted: planned as it is
    moved = read_mission(first)
    moved.items[5] = replace(moved.items[5], x=moved.items[5].x + 100)
    write_mission(moved, first)
    code, stdout, _ = run_cli(["plan", str(first), "-o", str(second)])
    assert code == 0 and "note:" not in stdout


def test_a_bare_command_prints_its_usage():
    code, out, err = run_cli([])
    assert code == 2 and out == ""
    assert err.startswith("usage: gcs-planner") and "gcs-planner --help lists them" in err


def test_a_reader_that_goes_away_ends_the_command_quietly(circuit, tmp_path):
    """``gcs-planner plan ... | head -1``: the pipe closes under the table; no traceback, no error line."""
    class ClosedPipe(io.StringIO):
        def write(self, text):
            if self.tell() > 0:
                raise BrokenPipeError(32, "Broken pipe")
            return super().write(text)

    err = io.StringIO()
    code = main(["plan", str(circuit), "-o", str(tmp_path / "t.plan")], out=ClosedPipe(), err=err)
    assert code == 141 and err.getvalue() == ""
    assert (tmp_path / "t.plan").is_file()  # the work was done before the output was cut


def test_two_waypoints_closer_than_a_metre_are_named_with_enough_digits(tmp_path):
    lines = ["QGC WPL 110", "0\t1\t0\t16\t0\t0\t0\t0\t-35.3632610\t149.1652300\t584.0\t1",
             "1\t0\t3\t16\t0\t0\t0\t0\t-35.3622610\t149.1652300\t50.0\t1",
             "2\t0\t3\t16\t0\t0\t0\t0\t-35.3622610\t149.1652410\t50.0\t1"]  # 0.0000110 deg of longitude: ~0.998 m
    path = tmp_path / "close.waypoints"
    path.write_text("\n".join(lines) + "\n")
    code, _, err = run_cli(["plan", str(path), "-o", str(tmp_path / "t.plan")])
    assert_one_line_error(code, err, "item 1 and item 2 are 0.99", "m apart (less than 1 m)")
    assert "1.00 m apart" not in err


def test_pymavlink_retry_chatter_stays_off_stdout(circuit, capfd):
    """A refused TCP connection: pymavlink prints '... sleeping' while it retries; stdout is for results."""
    code = main(["upload-optimized-mission", str(circuit), "--connect", f"tcp:127.0.0.1:{free_port(socket.SOCK_STREAM)}",
                 "--timeout", "1"])
    captured = capfd.readouterr()
    assert code == 1 and captured.out == ""
    assert "cannot open tcp:127.0.0.1:" in captured.err


def test_plan_refuses_to_overwrite_its_own_mission_unless_forced(circuit, tmp_path):
    mission = tmp_path / "mine.plan"
    mission.write_text((MISSIONS / "paper_scenario2.plan").read_text())
    before = mission.read_text()
    code, _, err = run_cli(["plan", str(mission), "-o", str(tmp_path / "." / "mine.plan")])
    assert_one_line_error(code, err, "is the mission file itself", "--force")
    assert mission.read_text() == before
    code, _, err = run_cli(["plan", str(mission), "-o", str(mission), "--force"])
    assert code == 0, err
    assert mission.read_text() != before
