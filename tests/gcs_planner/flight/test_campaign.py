"""Campaigns: seeded draws, the run task, and the runs on Dask (a LocalCluster, and a real ``dask scheduler`` with
``dask worker`` processes started here), identical rows however the runs are placed, a worker SIGKILLed mid-
campaign.

Floors (issue 11): 16 runs of paper scenario 2 with winds up to 8 m/s on --workers 2 and on a separately started
scheduler with two worker processes: identical rows, all complete; a worker killed mid-campaign: exactly N rows,
none duplicated. Everything is on loopback; every process started here is killed in a finally, and every wait is
bounded.
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from gcs_planner.flight.campaign import (TRACK_POINTS, Campaign, CampaignError, MissionText, RunResult, RunSpec,
                                         draw_run, fly_run)
from gcs_planner.planning import PlanningOptions
from locations import MISSIONS

SCENARIO2 = MISSIONS / "paper_scenario2.plan"
RUNS = 16
WIND_MAX = 8.0
GUSTS = 1.0
START_TIMEOUT_S = 90.0


def scenario2_campaign(runs: int = RUNS, **changes) -> Campaign:
    fields = dict(mission=MissionText.read(SCENARIO2), options=PlanningOptions(), runs=runs, seed=2024,
                  wind_max_m_s=WIND_MAX, gust_rms_m_s=GUSTS)
    fields.update(changes)
    return Campaign(**fields)


def rows(results) -> list[dict[str, str]]:
    from gcs_planner.flight.campaign_outputs import run_row

    return [run_row(r, r.optimized) for r in results]


# ------------------------------------------------------------------------------------------- draws


def test_a_runs_draw_depends_on_the_seed_and_its_index_only():
    first = draw_run(7, 3, WIND_MAX, GUSTS)
    assert draw_run(7, 3, WIND_MAX, GUSTS) == first
    assert draw_run(7, 4, WIND_MAX, GUSTS) != first and draw_run(8, 3, WIND_MAX, GUSTS) != first
    # run i is the same run in a campaign of 10 or of 1000, and whichever runs are asked for
    assert scenario2_campaign(runs=10).spec(3) == scenario2_campaign(runs=1000).spec(3)
    assert scenario2_campaign(runs=10).specs()[3].draw == scenario2_campaign(runs=4).spec(3).draw


def test_winds_are_uniform_in_speed_and_direction():
    draws = [draw_run(1, i, WIND_MAX, GUSTS) for i in range(2000)]
    speeds = np.array([d.wind.speed_m_s for d in draws])
    directions = np.array([d.wind.from_deg for d in draws])
    assert speeds.min() >= 0.0 and speeds.max() <= WIND_MAX
    assert directions.min() >= 0.0 and directions.max() < 360.0
    assert abs(speeds.mean() - WIND_MAX / 2) < 0.2  # uniform: mean 4, standard error 0.05
    counts, _ = np.histogram(directions, bins=4, range=(0.0, 360.0))
    assert counts.min() > 400  # 500 expected per quadrant
    assert len({d.seed for d in draws}) == len(draws)  # every vehicle its own gusts
    assert all(d.gust_rms_m_s == GUSTS for d in draws)
    assert {draw_run(1, i, 0.0, 0.0).wind.speed_m_s for i in range(20)} == {0.0}


@pytest.mark.parametrize("changes, message", [
    ({"runs": 0}, "--runs"), ({"seed": -1}, "--seed"), ({"wind_max_m_s": -1.0}, "wind max"),
    ({"gust_rms_m_s": math.nan}, "gust RMS"),
])
def test_impossible_campaigns_are_refused_in_one_line(changes, message):
    with pytest.raises(CampaignError, match=message):
        scenario2_campaign(**changes)


# ------------------------------------------------------------------------------------------- one run


def test_a_run_is_one_whole_closed_loop_and_flies_the_same_twice():
    spec = scenario2_campaign(runs=4).spec(2)
    first, second = fly_run(spec), fly_run(spec)
    o = first.optimized
    assert o.completed and o.failure == ""
    assert 0.0 < o.max_miss_m < 5.0 and 0.0 < o.xtrack_rms_m < 5.0 and 15.0 < o.flight_time_s < 35.0
    assert o.energy_flown > 0.0 and math.isfinite(o.max_arrival_error_s)
    assert 10 < len(o.track_enu_m) <= TRACK_POINTS
    assert np.hypot(*(o.track_enu_m[-1] - np.array([450.0, 450.0]))) < 150.0  # it flew to the target, and on
    assert first.optimized.same_measures(second.optimized) and rows([first]) == rows([second])
    assert first.as_drawn is None


def test_a_run_that_fails_is_recorded_with_its_reason():
    campaign = scenario2_campaign(runs=2)
    broken = RunSpec(mission=MissionText("{ not json", "broken.plan"), options=campaign.options,
                     draw=campaign.spec(0).draw)
    result = fly_run(broken)
    assert isinstance(result, RunResult) and not result.optimized.completed
    assert "broken.plan" in result.optimized.failure and math.isnan(result.optimized.max_miss_m)
    hurried = RunSpec(mission=campaign.mission, options=campaign.options, draw=campaign.spec(1).draw,
                      compare_as_drawn=True, timeout_s=0.001)
    late = fly_run(hurried)
    for outcome in (late.optimized, late.as_drawn):
        assert not outcome.completed and outcome.failure.startswith("incomplete: timed out")


# ------------------------------------------------------------------------------------------- on Dask


def _stop(process: subprocess.Popen) -> None:
    """SIGTERM the process group, then SIGKILL what is left after 10 s."""
    if process.poll() is not None:
        return
    try:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=10)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        process.wait(timeout=10)


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A real cluster on loopback: ``dask scheduler`` and ``dask worker --nworkers 2 --nthreads 1`` as
    subprocesses (each its own process group); yields the scheduler's address."""
    folder = tmp_path_factory.mktemp("dask")
    scheduler_file = folder / "scheduler.json"
    common = ["--no-dashboard", "--host", "127.0.0.1"]
    processes = []
    try:
        processes.append(subprocess.Popen(
            [sys.executable, "-m", "dask", "scheduler", "--port", "0", "--scheduler-file", str(scheduler_file),
             *common], stdout=subprocess.DEVNULL, stderr=open(folder / "scheduler.log", "w"), start_new_session=True))
        deadline = time.monotonic() + START_TIMEOUT_S
        while not scheduler_file.exists() and time.monotonic() < deadline:
            assert processes[0].poll() is None, (folder / "scheduler.log").read_text()
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        processes.append(subprocess.Popen(
            [sys.executable, "-m", "dask", "worker", address, "--nworkers", "2", "--nthreads", "1",
             "--memory-limit", "0", "--death-timeout", "60", *common],
            stdout=subprocess.DEVNULL, stderr=open(folder / "worker.log", "w"), start_new_session=True))
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        yield address
    finally:
        for process in reversed(processes):
            _stop(process)


@pytest.fixture(scope="module")
def local_cluster_run():
    """The 16 runs on a LocalCluster of 2 worker processes (``--workers 2``)."""
    from gcs_planner.flight.campaign_engine import Engine, run_campaign

    return run_campaign(scenario2_campaign().specs(), Engine(workers=2))


def test_16_runs_on_a_local_cluster_all_complete_in_winds_up_to_8_m_s(local_cluster_run):
    run = local_cluster_run
    assert [r.draw.run for r in run.results] == list(range(RUNS))
    assert all(r.optimized.completed for r in run.results), [r.optimized.failure for r in run.results]
    assert max(r.draw.wind.speed_m_s for r in run.results) > WIND_MAX / 2
    assert run.engine == "LocalCluster of 2 worker processes" and run.cores == 2
    assert len({r.where for r in run.results}) == 2  # both workers flew
    assert run.runs_per_minute > 0 and run.workers_lost == 0


def test_the_same_runs_on_a_dask_scheduler_and_workers_give_identical_rows(local_cluster_run, dask_cluster):
    from gcs_planner.flight.campaign_engine import Engine, run_campaign

    remote = run_campaign(scenario2_campaign().specs(), Engine(scheduler=dask_cluster))
    assert remote.engine.startswith(f"Dask scheduler {dask_cluster}: 2 workers")
    assert rows(remote.results) == rows(local_cluster_run.results)
    assert {r.where for r in remote.results}.isdisjoint({r.where for r in local_cluster_run.results})


def test_a_worker_killed_mid_campaign_has_its_runs_flown_again_exactly_once(local_cluster_run, dask_cluster):
    """As the first result arrives, SIGKILL a worker process the scheduler says is flying a run: the scheduler
    re-executes that run on what is left (or on the worker its nanny restarts), and the campaign ends with exactly
    one row per run, the same rows as undisturbed."""
    from distributed import Client

    from gcs_planner.flight.campaign_engine import Engine, run_campaign

    runs = 10
    killed: dict[str, object] = {}
    with Client(dask_cluster, timeout="30s") as client:
        pids = client.run(os.getpid)

        def kill_a_busy_worker(result, done, total):
            if killed:
                return
            busy = {worker: keys for worker, keys in client.processing().items() if keys}
            worker, keys = next(iter(busy.items()))
            os.kill(pids[worker], signal.SIGKILL)
            killed.update(pid=pids[worker], runs={int(str(key).split("-")[2]) for key in keys})

        run = run_campaign(scenario2_campaign(runs=runs).specs(), Engine(scheduler=dask_cluster),
                           on_result=kill_a_busy_worker)
        client.wait_for_workers(2, timeout=START_TIMEOUT_S)  # the nanny restarted it, for whatever comes next
    assert killed and killed["runs"]
    assert [r.draw.run for r in run.results] == list(range(runs))  # N rows, each run once, in order
    assert rows(run.results) == rows(local_cluster_run.results[:runs])
    assert all(r.optimized.completed for r in run.results)
    assert run.workers_lost >= 1
    for i in killed["runs"]:  # flown again, by another worker process
        assert not run.results[i].where.endswith(f":{killed['pid']}"), (i, killed)
