"""gcs_planner.viewer: recordings read back with rerun's own reader (rerun.chunk.RrdReader), all headless.

What is checked: entity paths, row counts and values. The plan's points are the solver's points (exact float32),
the solver timeline has one row per iteration (exact float64), the flown track has one point per telemetry
sample (synthetic samples, and a real flight of the simulated vehicle through the telemetry hook), the off
viewer writes nothing (and does not import rerun), serve mode serves the web viewer on loopback without a
display (in a bounded subprocess), and the CLI hooks (plan --rerun save, view).
"""
from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import time
import types
import urllib.request
from argparse import Namespace

import numpy as np
import pytest

from gcs_planner import viewer as vw
from gcs_planner.viewer import entities, geometry, recordings
from mavlink_mission.geodesy import enu_to_geodetic, EnuOrigin, geodetic_to_enu
from locations import MISSIONS
from loopback import free_port
from rrd_reading import Recording
from gcs_planner.planning import VehicleStart

CMAC = EnuOrigin(-35.363261, 149.165230, 584.0)
SCENARIO2 = MISSIONS / "paper_scenario2.plan"


# --------------------------------------------------------------------------------------------- reading back


@pytest.fixture(scope="module")
def solution():
    from solver import solve
    from solver.scenarios import scenario2

    return solve(scenario2(), method="cpddp")


def _plan_inputs(solution):
    from solver.scenarios import SCENARIO2_WAYPOINTS

    waypoints = np.asarray(SCENARIO2_WAYPOINTS, dtype=float)
    timed = solution.states[::27, :2]
    drawn = np.vstack([[0.0, 0.0], waypoints, [450.0, 450.0]])
    return waypoints, timed, drawn


# --------------------------------------------------------------------------------------------- plan


@pytest.fixture(scope="module")
def plan_recording(tmp_path_factory, solution):
    path = tmp_path_factory.mktemp("plan") / "plan.rrd"
    waypoints, timed, drawn = _plan_inputs(solution)
    with vw.open_viewer("save", path) as viewer:
        viewer.log_plan(CMAC, waypoints, solution.states, timed, drawn, labels=["WP A", "WP B"], path_up_m=50.0)
        viewer.log_solver_history(solution.history, run_index=0)
    return Recording(path)


def test_plan_entities_and_blueprint(plan_recording):
    assert len(plan_recording.recordings) == 1 and plan_recording.recordings[0].application_id == "wayfinder"
    assert len(plan_recording.blueprints) == 1
    for entity in (entities.PLAN_PATH, entities.PLAN_WAYPOINTS, entities.PLAN_TIMED_ITEMS, entities.PLAN_AS_DRAWN, entities.MAP_PLAN_PATH,
                   entities.MAP_PLAN_WAYPOINTS, entities.MAP_PLAN_TIMED_ITEMS, entities.MAP_PLAN_AS_DRAWN, entities.WORLD, entities.VEHICLE_BODY):
        assert "/" + entity in plan_recording.entities, entity
    _, (xyz,) = plan_recording.rows("/world", "ViewCoordinates:xyz")
    import rerun as rr

    expected = [d.value for d in rr.components.ViewCoordinates.RIGHT_HAND_Z_UP.coordinates]  # right, forward, up
    assert xyz == [expected]


def test_plan_path_is_the_solution_exactly(plan_recording, solution):
    _, (strips,) = plan_recording.rows("/" + entities.PLAN_PATH, "LineStrips3D:strips")
    assert len(strips) == 1
    got = np.asarray(strips[0], dtype=np.float32)
    assert got.shape == (solution.states.shape[0], 3)
    np.testing.assert_array_equal(got[:, :2], solution.states[:, :2].astype(np.float32))
    np.testing.assert_array_equal(got[:, 2], np.float32(50.0))


def test_plan_points_labels_and_as_drawn(plan_recording, solution):
    waypoints, timed, drawn = _plan_inputs(solution)
    _, (positions,) = plan_recording.rows("/" + entities.PLAN_WAYPOINTS, "Points3D:positions")
    _, (labels,) = plan_recording.rows("/" + entities.PLAN_WAYPOINTS, "Points3D:labels")
    np.testing.assert_array_equal(np.asarray(positions, dtype=np.float32)[:, :2], waypoints.astype(np.float32))
    assert labels == ["WP A", "WP B"]
    _, (items,) = plan_recording.rows("/" + entities.PLAN_TIMED_ITEMS, "Points3D:positions")
    np.testing.assert_array_equal(np.asarray(items, dtype=np.float32)[:, :2], timed.astype(np.float32))
    _, (drawn_strips,) = plan_recording.rows("/" + entities.PLAN_AS_DRAWN, "LineStrips3D:strips")
    np.testing.assert_array_equal(np.asarray(drawn_strips[0], dtype=np.float32)[:, :2], drawn.astype(np.float32))


def test_plan_on_the_map_is_the_geodetic_path(plan_recording, solution):
    _, (lines,) = plan_recording.rows("/" + entities.MAP_PLAN_PATH, "GeoLineStrings:line_strings")
    lat_lon = np.asarray(lines[0])
    lat, lon, _ = enu_to_geodetic(solution.states[:, 0], solution.states[:, 1], 50.0, CMAC)
    np.testing.assert_array_equal(lat_lon, np.column_stack([lat, lon]))  # float64 kept
    # and back on the ground: the map's waypoints are the waypoints (to a micrometre)
    _, (geo,) = plan_recording.rows("/" + entities.MAP_PLAN_WAYPOINTS, "GeoPoints:positions")
    geo = np.asarray(geo)
    e, n, _ = geodetic_to_enu(geo[:, 0], geo[:, 1], CMAC.alt_m, CMAC)
    np.testing.assert_allclose(np.column_stack([e, n]), _plan_inputs(solution)[0], atol=1e-6)
    assert -35.37 < geo[:, 0].min() and geo[:, 0].max() < -35.35 and 149.16 < geo[:, 1].min()


def test_solver_timeline_has_one_row_per_iteration(plan_recording, solution):
    history = solution.history
    n = len(history)
    assert n == solution.iterations > 0
    expected = {"cost": history.cost, "constraint_violation_m": history.constraint_violation_m,
                "step_size": history.step_size, "penalty": history.penalty}
    for j in range(history.segment_times_s.shape[1]):
        expected[f"segment_time_s/{j}"] = history.segment_times_s[:, j]
    assert history.segment_times_s.shape[1] == 3
    for name, values in expected.items():
        iterations, cells = plan_recording.rows(f"/{entities.SOLVER}/run_0/{name}", "Scalars:scalars", entities.ITERATION)
        np.testing.assert_array_equal(iterations, np.arange(n))
        np.testing.assert_array_equal(np.asarray(cells).ravel(), np.asarray(values, dtype=float))
        _, names = plan_recording.rows(f"/{entities.SOLVER}/run_0/{name}", "SeriesLines:names")
        assert names == [[f"run 0 {name}"]]


# --------------------------------------------------------------------------------------------- flight (synthetic)


def _synthetic_flight(solution, n: int):
    """n telemetry samples along the solved path at 10 Hz, 50 m up, with roll, cross-track and seqs."""
    k = np.linspace(0, solution.states.shape[0] - 1, n).astype(int)
    t = 12.5 + 0.1 * np.arange(n)
    pos = np.column_stack([solution.states[k, 0], solution.states[k, 1], np.full(n, 50.0)])
    course = solution.states[k, 2]
    roll = 0.3 * np.sin(0.05 * np.arange(n))
    seq = np.minimum(np.arange(n) // 60, 3)
    xtrack = 0.01 * np.arange(n)
    accel = 9.80665 * np.tan(roll)
    lat, lon, _ = enu_to_geodetic(pos[:, 0], pos[:, 1], pos[:, 2], CMAC)
    return t, pos, course, roll, seq, xtrack, accel, lat, lon


N_SAMPLES = 203  # three full track blocks and a partial one, several flushes of odd sizes


@pytest.fixture(scope="module")
def flight_recording(tmp_path_factory, solution):
    path = tmp_path_factory.mktemp("flight") / "flight.rrd"
    waypoints, timed, drawn = _plan_inputs(solution)
    t, pos, course, roll, seq, xtrack, accel, lat, lon = _synthetic_flight(solution, N_SAMPLES)
    with vw.open_viewer("save", path, flush_interval_s=1e9) as viewer:  # flushed by hand, in odd batches
        viewer.log_plan(CMAC, waypoints, solution.states, timed, drawn, timed_item_seqs=range(len(timed)))
        for i in range(N_SAMPLES):
            viewer.log_flight_sample(float(t[i]), pos[i], float(course[i]), float(roll[i]), int(seq[i]),
                                     float(xtrack[i]), float(accel[i]), float(lat[i]), float(lon[i]))
            if i % 37 == 36:
                viewer.flush()
            if i in (70, 150):
                viewer.log_waypoint_pass(float(t[i]), 1 if i == 70 else 2, pos[i], 0.25 if i == 70 else 1.5)
    return Recording(path)


def test_flight_pose_one_row_per_sample(flight_recording, solution):
    t, pos, course, roll, *_ = _synthetic_flight(solution, N_SAMPLES)
    times, translations = flight_recording.rows("/" + entities.VEHICLE, "Transform3D:translation", entities.SIM_TIME)
    assert len(translations) == N_SAMPLES
    np.testing.assert_allclose(times, t, atol=1e-9)
    np.testing.assert_array_equal(np.asarray(translations, dtype=np.float32)[:, 0], pos.astype(np.float32))
    _, quats = flight_recording.rows("/" + entities.VEHICLE, "Transform3D:quaternion", entities.SIM_TIME)
    np.testing.assert_array_equal(np.asarray(quats, dtype=np.float32)[:, 0],
                                  geometry.body_quaternions_xyzw(course, roll).astype(np.float32))
    _, geo = flight_recording.rows("/" + entities.MAP_VEHICLE, "GeoPoints:positions", entities.SIM_TIME)
    lat, lon = _synthetic_flight(solution, N_SAMPLES)[-2:]
    np.testing.assert_array_equal(np.asarray(geo)[:, 0], np.column_stack([lat, lon]))


def test_flight_track_has_one_point_per_sample(flight_recording, solution):
    t, pos = _synthetic_flight(solution, N_SAMPLES)[:2]
    blocks = sorted(e for e in flight_recording.entities if e.startswith(f"/{entities.TRACK}/"))
    assert blocks == [f"/{entities.TRACK}/{b:04d}" for b in range(math.ceil(N_SAMPLES / entities.TRACK_BLOCK))]
    track, rows = [], 0
    for b, entity in enumerate(blocks):
        times, strips = flight_recording.rows(entity, "LineStrips3D:strips", entities.SIM_TIME)
        rows += len(strips)
        start = max(b * entities.TRACK_BLOCK - 1, 0)
        for k, (time_s, cell) in enumerate(zip(times, strips)):  # the strip grows by the sample of its row
            sample = b * entities.TRACK_BLOCK + k
            assert time_s == pytest.approx(t[sample], abs=1e-9)
            np.testing.assert_array_equal(np.asarray(cell[0], dtype=np.float32),
                                          pos[start:sample + 1].astype(np.float32))
        last = np.asarray(strips[-1][0], dtype=np.float32)
        track.append(last if b == 0 else last[1:])
    assert rows == N_SAMPLES
    track = np.concatenate(track)
    assert track.shape == (N_SAMPLES, 3)
    np.testing.assert_array_equal(track, pos.astype(np.float32))
    map_blocks = sorted(e for e in flight_recording.entities if e.startswith(f"/{entities.MAP_TRACK}/"))
    assert len(map_blocks) == len(blocks)
    _, last_geo = flight_recording.rows(map_blocks[-1], "GeoLineStrings:line_strings", entities.SIM_TIME)
    lat, lon = _synthetic_flight(solution, N_SAMPLES)[-2:]
    start = (len(blocks) - 1) * entities.TRACK_BLOCK - 1
    np.testing.assert_array_equal(np.asarray(last_geo[-1][0]), np.column_stack([lat, lon])[start:])


def test_flight_scalars_items_and_passes(flight_recording, solution):
    t, pos, course, roll, seq, xtrack, accel, *_ = _synthetic_flight(solution, N_SAMPLES)
    for entity, expected in ((entities.CROSS_TRACK, xtrack), (entities.LATERAL_ACCEL, accel)):
        times, cells = flight_recording.rows("/" + entity, "Scalars:scalars", entities.SIM_TIME)
        assert len(cells) == N_SAMPLES
        np.testing.assert_array_equal(np.asarray(cells).ravel(), expected)
    _, texts = flight_recording.rows("/" + entities.EVENTS, "TextLog:text", entities.SIM_TIME)
    texts = [c[0] for c in texts]
    assert [x for x in texts if x.startswith("current")] == [f"current mission item: seq {s}" for s in range(4)]
    assert [x for x in texts if x.startswith("passed")] == ["passed seq 1: miss 0.25 m", "passed seq 2: miss 1.50 m"]
    times, targets = flight_recording.rows("/" + entities.TARGET, "Points3D:positions", entities.SIM_TIME)
    timed = _plan_inputs(solution)[1]
    assert len(targets) == 4
    np.testing.assert_array_equal(np.asarray(targets, dtype=np.float32)[:, 0, :2], timed[:4].astype(np.float32))
    times, passes = flight_recording.rows("/" + entities.PASSES, "Points3D:positions", entities.SIM_TIME)
    _, labels = flight_recording.rows("/" + entities.PASSES, "Points3D:labels", entities.SIM_TIME)
    np.testing.assert_allclose(times, [t[70], t[150]], atol=1e-9)
    assert [len(p) for p in passes] == [1, 2]  # cumulative: every pass so far stays drawn
    assert labels[-1] == ["seq 1: miss 0.25 m", "seq 2: miss 1.50 m"]
    np.testing.assert_array_equal(np.asarray(passes[-1], dtype=np.float32), pos[[70, 150]].astype(np.float32))


def test_body_quaternions_rotate_forward_to_the_course_and_roll_right_wing_down():
    from scipy.spatial.transform import Rotation

    course = np.array([0.0, 0.7, -2.0, math.pi])
    roll = np.array([0.0, 0.4, -0.3, 0.2])
    rotation = Rotation.from_quat(geometry.body_quaternions_xyzw(course, roll))  # scipy: (x, y, z, w)
    forward = rotation.apply([1.0, 0.0, 0.0])
    np.testing.assert_allclose(forward, np.column_stack([np.cos(course), np.sin(course), np.zeros(4)]), atol=1e-12)
    right_wing = rotation.apply([0.0, -1.0, 0.0])
    np.testing.assert_allclose(right_wing[:, 2], -np.sin(roll), atol=1e-12)  # positive roll: right wing down


def test_growing_strip_indices_cover_every_sample_once():
    parts = geometry.growing_strip_indices(60, 10, block=64)
    assert [b for b, _, _ in parts] == [0, 1]
    assert list(parts[0][1]) == [60, 61, 62, 63] and list(parts[1][1]) == [64, 65, 66, 67, 68, 69]
    assert list(parts[1][2][:3]) == [63, 64, 63]  # row 64: [63, 64]; row 65: [63, 64, 65]


# --------------------------------------------------------------------------------------------- real flight


def test_telemetry_hook_on_a_real_flight_of_the_simulated_vehicle(tmp_path):
    """Paper scenario 2 planned, uploaded, flown by the embedded simulated vehicle; the hook logs every
    GLOBAL_POSITION_INT the flight recorder records (same messages, same conversion)."""
    from gcs_planner.flight.recording import record_flight
    from gcs_planner.link import connect
    from gcs_planner.missions import read_mission
    from gcs_planner.planning import plan_mission
    from mavlink_mission.geodesy import EnuOrigin
    from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig

    mission = read_mission(SCENARIO2)
    plan = plan_mission(mission, start=VehicleStart(course_rad=0.0))
    origin = plan.runs[0].origin
    port = free_port()
    path = tmp_path / "fly.rrd"
    from gcs_planner.flight.vehicles import PACING_LEAD_S

    # paced by the ground station's TIMESYNC echoes, as the embedded vehicle of ``fly`` is: on a loaded machine
    # an unpaced 200x vehicle can run ahead of its reader
    config = VehicleConfig(home=EnuOrigin(origin.lat_deg, origin.lon_deg, origin.alt_m),
                           endpoints=(f"udpout:127.0.0.1:{port}",), speedup=200.0, launch_heading=0.0,
                           consumer_lead_s=PACING_LEAD_S)
    with vw.open_viewer("save", path) as viewer, SimulatedVehicle(config), \
            connect(f"udpin:127.0.0.1:{port}") as link:
        viewer.log_mission_plan(plan)
        hook = vw.TelemetryLogger.for_plan(viewer, plan, seq_offset=1 if link.info.home_at_seq0 else 0,
                                           system_id=link.info.system_id, component_id=link.info.component_id)
        link.upload_and_verify(list(plan.timed.mission.items), home=mission.home)
        link.connection.message_hooks.append(hook)
        try:
            log = record_flight(link, timeout_s=60.0, origin=origin)
        finally:
            link.connection.message_hooks.remove(hook)
    assert log.complete
    n = log.position_time_s.size
    # the recorder keeps one sample per vehicle timestamp (the launch can share the tube's last millisecond);
    # the viewer logs every message
    assert n > 200 and n <= hook.samples <= n + 1
    rec = Recording(path)
    times, translations = rec.rows("/" + entities.VEHICLE, "Transform3D:translation", entities.SIM_TIME)
    assert len(translations) == hook.samples  # every message logged
    # as the recorder does, keep the last row of each vehicle timestamp
    last_of_time = np.append(np.diff(np.asarray(times, dtype=float)) > 0, True)
    assert int(last_of_time.sum()) == n
    np.testing.assert_allclose(np.asarray(times)[last_of_time], log.position_time_s, atol=1e-9)
    np.testing.assert_allclose(np.asarray(translations)[:, 0][last_of_time], log.position_enu_m, atol=1e-3)
    blocks = sorted(e for e in rec.entities if e.startswith(f"/{entities.TRACK}/"))
    assert len(blocks) == math.ceil(hook.samples / entities.TRACK_BLOCK)
    assert sum(len(rec.rows(b, "LineStrips3D:strips", entities.SIM_TIME)[1]) for b in blocks) == hook.samples
    # every waypoint reached is marked; the hook's miss (at the report) is a few metres at most
    _, labels = rec.rows("/" + entities.PASSES, "Points3D:labels", entities.SIM_TIME)
    positioned = set(vw.plan_geometry(plan).timed_item_seqs)
    reached = {ev.seq for ev in log.reached}
    assert labels and len(labels[-1]) == len(reached & positioned) >= len(plan.runs[0].waypoint_items)
    _, texts = rec.rows("/" + entities.EVENTS, "TextLog:text", entities.SIM_TIME)
    for seq in sorted(reached - positioned):  # e.g. the DO_CHANGE_SPEED at seq 0: an event, no marker
        assert [f"reached seq {seq}"] in texts
    # each pass is marked where the vehicle was at its report: within the item's acceptance radius (param2, or
    # the vehicle's default for 0) plus the distance flown between two position samples (30 m/s at 10 Hz: 3 m)
    from gcs_planner.flight.metrics import closest_approach
    from sitl_bridge.guidance import GuidanceParams

    misses = {int(label.split(":")[0].split()[1]): float(label.split("miss ")[1].split(" m")[0]) for label in labels[-1]}
    items = plan.timed.mission.items
    for seq, miss in misses.items():
        radius = items[seq].param2 or GuidanceParams().default_acceptance_radius
        assert miss <= radius + 3.5, (seq, miss, radius)
    originals = {plan.timed.new_seq[i]: i for i in plan.runs[0].waypoint_items}
    assert set(originals) <= set(misses)  # every original waypoint's pass is marked
    # and flown, every original waypoint is passed within the closed-loop floor of scenario 2, 3 m
    for index, point in zip(plan.runs[0].waypoint_items, plan.runs[0].problem.waypoints):
        miss, _, _ = closest_approach(log.position_enu_m[:, :2], log.position_time_s, np.asarray(point))
        assert miss <= 3.0, (index, miss)
    _, xtrack = rec.rows("/" + entities.CROSS_TRACK, "Scalars:scalars", entities.SIM_TIME)
    assert len(xtrack) == hook.samples  # one a logged sample
    _, solver_cost = rec.rows(f"/{entities.SOLVER}/run_0/cost", "Scalars:scalars", entities.ITERATION)
    assert len(solver_cost) == plan.solutions[0].iterations


# --------------------------------------------------------------------------------------------- modes


def test_off_viewer_is_a_no_op_and_does_not_import_rerun(tmp_path):
    code = (
        "import sys, numpy as np\n"
        "from gcs_planner.viewer import open_viewer, TelemetryLogger\n"
        "from mavlink_mission.geodesy import EnuOrigin\n"
        "v = open_viewer('off')\n"
        "o = EnuOrigin(-35.363261, 149.165230, 584.0)\n"
        "v.log_plan(o, np.zeros((2, 2)), np.zeros((5, 3)), np.zeros((3, 2)), np.zeros((4, 2)))\n"
        "v.log_flight_sample(0.0, (1.0, 2.0, 3.0), 0.0, 0.0, 0, 0.0, 0.0, -35.0, 149.0)\n"
        "v.log_waypoint_pass(1.0, 1, (1.0, 2.0, 3.0), 0.5)\n"
        "v.log_event(1.0, 'x'); v.flush(); v.close(); v.wait()\n"
        "TelemetryLogger(v, o, np.zeros((2, 2)))(None, None)\n"
        "print(v.enabled, v.mode, 'rerun' in sys.modules)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["False", "off", "False"]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("mode, path, message", [
    ("bogus", None, "one of spawn, serve, save, off"),
    ("save", None, "save needs a PATH"),
    ("save", "run.txt", "must end in .rrd"),
    ("save", "/no/such/dir/run.rrd", "not a directory"),
    ("serve", "run.rrd", "takes no PATH"),
])
def test_bad_modes_are_clear_viewer_errors(mode, path, message):
    with pytest.raises(vw.ViewerError, match=message):
        vw.open_viewer(mode, path)


def test_spawn_without_a_display_says_what_to_use_instead(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    with pytest.raises(vw.ViewerError, match="no display.*--rerun serve.*--rerun save"):
        vw.open_viewer("spawn")


def test_has_display():
    assert not geometry.has_display({}, "linux")
    assert geometry.has_display({"DISPLAY": ":0"}, "linux")
    assert geometry.has_display({"WAYLAND_DISPLAY": "wayland-0"}, "linux")
    assert geometry.has_display({}, "darwin") and geometry.has_display({}, "win32")


def test_serve_on_a_port_in_use_is_a_clear_error():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as busy:
        busy.bind(("0.0.0.0", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(vw.ViewerError, match=f"port {port}.*in use"):
            vw.open_viewer("serve", grpc_port=port, web_port=free_port(socket.SOCK_STREAM))


def test_serve_hosts_the_web_viewer_and_grpc_headless():
    """In a subprocess without a display: serve, log a plan, print the URL, wait at most 60 s; the test loads the
    web viewer's page over HTTP on loopback, checks the gRPC port accepts connections, and stops the process."""
    grpc_port, web_port = free_port(socket.SOCK_STREAM), free_port(socket.SOCK_STREAM)
    code = (
        "import numpy as np\n"
        "from gcs_planner.viewer import open_viewer\n"
        "from mavlink_mission.geodesy import EnuOrigin\n"
        f"v = open_viewer('serve', grpc_port={grpc_port}, web_port={web_port})\n"
        "v.log_plan(EnuOrigin(-35.363261, 149.165230, 584.0), np.ones((2, 2)), np.zeros((5, 3)), np.zeros((3, 2)),"
        " np.zeros((4, 2)))\n"
        "print(v.url, flush=True)\n"
        "v.wait(timeout_s=60)\n"
        "print('done', flush=True)\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith(f"http://localhost:{web_port}/?url=rerun%2Bhttp%3A%2F%2F"), (url, proc.stderr.read())
        assert f"%3A{grpc_port}%2Fproxy" in url
        deadline = time.monotonic() + 20.0
        while True:
            try:
                page = urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=5).read().decode()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        assert "<html" in page.lower() and "rerun" in page.lower()
        with socket.create_connection(("127.0.0.1", grpc_port), timeout=5):
            pass
    finally:
        proc.terminate()
        proc.wait(timeout=20)


# --------------------------------------------------------------------------------------------- view / CLI hooks


def test_view_recording_errors_are_one_line(tmp_path):
    import io

    out = io.StringIO()
    assert vw.view_recording(tmp_path / "missing.rrd", out=out) == 1
    assert "no such file" in out.getvalue() and out.getvalue().count("\n") == 1
    (tmp_path / "notes.txt").write_text("x")
    out = io.StringIO()
    assert vw.view_recording(tmp_path / "notes.txt", out=out) == 1
    assert "expected a .rrd file" in out.getvalue()
    (tmp_path / "garbage.rrd").write_bytes(b"not a recording at all")
    out = io.StringIO()
    assert vw.view_recording(tmp_path / "garbage.rrd", out=out) == 1
    assert "not a readable rerun recording" in out.getvalue() and out.getvalue().count("\n") == 1


def test_view_recording_spawns_the_viewer_or_says_how_to_serve(tmp_path):
    import io

    path = tmp_path / "run.rrd"
    with vw.open_viewer("save", path) as viewer:
        viewer.log_event(0.0, "hello")
    out = io.StringIO()
    assert vw.view_recording(path, out=out, environ={}) in (1,) or sys.platform.startswith(("darwin", "win"))
    if not sys.platform.startswith(("darwin", "win")):
        assert f"--serve-web {path}" in out.getvalue()
    calls = []
    assert vw.view_recording(path, out=io.StringIO(), environ={"DISPLAY": ":0"},
                             popen=lambda argv, **kw: calls.append(argv)) == 0
    assert calls == [[recordings.rerun_executable(), str(path)]]


def test_cli_plan_with_rerun_save_records_the_plan(tmp_path, capsys):
    from gcs_planner.cli import main
    from gcs_planner.missions import read_mission
    from gcs_planner.planning import plan_mission

    rrd = tmp_path / "plan.rrd"
    assert main(["plan", str(SCENARIO2), "-o", str(tmp_path / "timed.plan"), "--rerun", "save", str(rrd)]) == 0
    rec = Recording(rrd)
    plan = plan_mission(read_mission(SCENARIO2))
    _, (strips,) = rec.rows("/" + entities.PLAN_PATH, "LineStrips3D:strips")
    assert len(strips) == len(plan.solutions)
    for strip, solution in zip(strips, plan.solutions):
        np.testing.assert_array_equal(np.asarray(strip, dtype=np.float32)[:, :2],
                                      solution.states[:, :2].astype(np.float32))
    _, (items,) = rec.rows("/" + entities.PLAN_TIMED_ITEMS, "Points3D:positions")
    geometry = vw.plan_geometry(plan)
    assert len(items) == len(geometry.timed_items_enu) > len(plan.mission.items)
    _, (labels,) = rec.rows("/" + entities.PLAN_WAYPOINTS, "Points3D:labels")
    assert labels == [f"WP {plan.mission.number(i)}" for run in plan.runs for i in run.waypoint_items] == [
        "WP 1", "WP 2", "WP 3"]  # as QGroundControl numbers the .plan
    # waypoints drawn at their mission altitude above home (relative frame)
    _, (wps,) = rec.rows("/" + entities.PLAN_WAYPOINTS, "Points3D:positions")
    assert np.asarray(wps)[:, 2] == pytest.approx([plan.runs[0].waypoint_alts_m[j] for j in range(len(wps))])
    assert f"/{entities.SOLVER}/run_0/cost" in rec.entities
    assert "gcs-planner view" in capsys.readouterr().err
    assert "/" + entities.PLAN_WIND not in rec.entities  # still air: no wind arrow


def test_a_plan_in_the_wind_shows_the_wind_as_an_arrow(tmp_path):
    from gcs_planner.cli import main

    rrd = tmp_path / "plan.rrd"
    assert main(["plan", str(SCENARIO2), "-o", str(tmp_path / "timed.plan"), "--wind", "10,90", "--rerun", "save",
                 str(rrd)]) == 0
    rec = Recording(rrd)
    _, (vectors,) = rec.rows("/" + entities.PLAN_WIND, "Arrows3D:vectors")
    # from the east at 10 m/s: the air moves west, 10 m/s for WIND_ARROW_S seconds
    np.testing.assert_allclose(np.asarray(vectors[0], dtype=float), [-10.0 * entities.WIND_ARROW_S, 0.0, 0.0],
                               atol=1e-4)
    _, (labels,) = rec.rows("/" + entities.PLAN_WIND, "Arrows3D:labels")
    assert labels == ["wind 10 m/s from 90 deg"]


def test_run_view_is_the_cli_view_handler(tmp_path, monkeypatch):
    monkeypatch.setattr(recordings, "view_recording", lambda path: 7 if path == "x.rrd" else 0)
    assert vw.run_view(Namespace(recording="x.rrd")) == 7


def test_fly_with_a_viewer_records_the_plan_and_every_telemetry_sample_of_the_flight(tmp_path):
    from gcs_planner.flight import fly_mission

    rrd = tmp_path / "fly.rrd"
    viewer = vw.open_viewer("save", str(rrd))
    result = fly_mission(SCENARIO2, speedup=100.0, viewer=viewer)
    vw.finish(viewer)
    assert result.optimized.report.mission_complete
    rec = Recording(rrd)
    assert "/" + entities.PLAN_PATH in rec.entities and f"/{entities.SOLVER}/run_0/cost" in rec.entities
    blocks = sorted(e for e in rec.entities if e.startswith(f"/{entities.TRACK}/"))
    rows = sum(len(rec.rows(entity, "LineStrips3D:strips", entities.SIM_TIME)[1]) for entity in blocks)
    # every position message is logged; the recorder keeps one sample per vehicle timestamp (the launch can share
    # the tube's last millisecond)
    samples = len(result.optimized.log.position_time_s)
    assert samples <= rows <= samples + 1


# ------------------------------------------------------------------ fence


def test_zone_outline_of_a_circle_and_a_polygon():
    from mavlink_mission.fence import FenceZone

    circle = FenceZone(1, False, (0,), center_m=(10.0, -5.0), radius_m=70.0)
    outline = geometry.zone_outline(circle)
    assert outline.shape == (geometry.CIRCLE_SEGMENTS + 1, 2) and np.allclose(outline[0], outline[-1])
    np.testing.assert_allclose(np.hypot(outline[:, 0] - 10.0, outline[:, 1] + 5.0), 70.0)
    square = FenceZone(2, True, (0, 1, 2, 3), vertices_m=np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float))
    np.testing.assert_array_equal(geometry.zone_outline(square), [(0, 0), (1, 0), (1, 1), (0, 1), (0, 0)])


@pytest.fixture(scope="module")
def fenced_plan():
    from gcs_planner.missions import read_mission
    from gcs_planner.planning import plan_mission

    return plan_mission(read_mission(MISSIONS / "fenced_circuit.plan"))


def test_fence_is_drawn_in_the_local_frame_and_on_the_map_with_its_clearance(fenced_plan, tmp_path):
    from fence_truth import circle_clearances, polygon_clearances
    from gcs_planner.planning import fence_summary

    path = tmp_path / "fence.rrd"
    with vw.open_viewer("save", path) as viewer:
        viewer.log_mission_plan(fenced_plan)
    recording = Recording(path)
    zones = fenced_plan.route.fence.zones
    _, (strips,) = recording.rows("/" + entities.PLAN_FENCE, "LineStrips3D:strips")
    _, (labels,) = recording.rows("/" + entities.PLAN_FENCE, "LineStrips3D:labels")
    assert len(strips) == len(zones) == 3
    np.testing.assert_allclose(np.asarray(strips[0])[:-1, :2], zones[0].vertices_m, atol=1e-3)  # float32
    summary = fence_summary(fenced_plan)
    for label, zone, clear in zip(labels, zones, summary.zones):
        assert label.startswith(zone.describe()) and "closest" in label
        shown = float(label.rsplit("closest ", 1)[1].split()[0])
        assert shown == pytest.approx(clear.timed_m, abs=0.6)  # the 1 m-densified polyline against the exact one
    _, (marks,) = recording.rows("/" + entities.PLAN_FENCE_CLOSEST, "Points3D:positions")
    circle = zones[2]
    mark = np.asarray(marks[2])[:2]
    assert circle_clearances(circle.center_m, circle.radius_m, False, [mark])[0] == pytest.approx(
        summary.zones[2].timed_m, abs=0.6)
    _, (geo,) = recording.rows("/" + entities.MAP_PLAN_FENCE, "GeoLineStrings:line_strings")
    lat_lon = np.asarray(geo[1])
    e, n, _ = geodetic_to_enu(lat_lon[:, 0], lat_lon[:, 1], fenced_plan.runs[0].origin.alt_m,
                              fenced_plan.runs[0].origin)
    assert np.allclose(polygon_clearances(zones[1].vertices_m, False, np.column_stack([e, n])), 0.0, atol=1e-3)


def test_the_vehicle_s_statustext_goes_to_the_event_log_at_its_severity():
    from pymavlink.dialects.v20 import ardupilotmega as m2

    from gcs_planner.viewer.telemetry import TelemetryLogger

    class Events(vw.Viewer):
        enabled = True

        def __init__(self):
            self.events = []

        def log_event(self, t_s, text, level="INFO"):
            self.events.append((t_s, text, level))

    viewer = Events()
    hook = TelemetryLogger(viewer, CMAC, np.zeros((2, 2)), system_id=1, component_id=1)
    position = m2.MAVLink_global_position_int_message(12_500, 0, 0, 0, 0, 0, 0, 0, 0)
    for msg in (position, m2.MAVLink_statustext_message(m2.MAV_SEVERITY_NOTICE, b"Polygon fence breached"),
                m2.MAVLink_statustext_message(m2.MAV_SEVERITY_CRITICAL, b"Geofence violation")):
        msg._header = types.SimpleNamespace(srcSystem=1, srcComponent=1)
        hook(None, msg)
    assert viewer.events == [(12.5, "vehicle: Polygon fence breached", "INFO"),
                             (12.5, "vehicle: Geofence violation", "CRITICAL")]


def test_a_position_no_later_than_the_last_one_is_not_logged_again():
    """The vehicle answers MAV_CMD_REQUEST_MESSAGE with a GLOBAL_POSITION_INT of the instant its periodic one
    has (fly_and_record's recording had two samples at one time in 2 of 6 runs), and UDP may repeat or reorder
    a datagram: the time series keeps one sample an instant, in order."""
    from pymavlink.dialects.v20 import ardupilotmega as m2

    from gcs_planner.viewer.telemetry import TelemetryLogger

    class Enabled(vw.Viewer):
        enabled = True

        def add_feeder(self, feeder):
            pass

    hook = TelemetryLogger(Enabled(), CMAC, np.zeros((2, 2)), system_id=1, component_id=1)
    for time_boot_ms in (1000, 1000, 1100, 900, 1200):
        msg = m2.MAVLink_global_position_int_message(time_boot_ms, 0, 0, 0, 0, 0, 0, 0, 0)
        msg._header = types.SimpleNamespace(srcSystem=1, srcComponent=1)
        hook(None, msg)
    assert hook.samples == 3
    assert [row[0] for row in hook._raw] == [1.0, 1.1, 1.2]
