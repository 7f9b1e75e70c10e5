"""A campaign's statistics, worst run and table, and its files, on results made up here (no flight, no Dask)."""
from __future__ import annotations

import csv
import json
import math

import numpy as np

from gcs_planner.flight.campaign import Campaign, CampaignRun, FlightOutcome, MissionText, RunDraw, RunResult
from gcs_planner.flight.campaign_outputs import RUNS_COLUMNS, PlanOutline, write_outputs
from gcs_planner.flight.campaign_summary import Percentiles, flight_statistics, format_summary, summarize, worst_run
from gcs_planner.planning import PlanningOptions
from mavlink_mission.wind import Wind

MISS_M, ARRIVAL_S = 5.0, 2.0


def outcome(miss, arrival, xtrack=1.0):
    return FlightOutcome(completed=True, max_miss_m=miss, max_arrival_error_s=arrival, xtrack_rms_m=xtrack,
                         energy_flown=300.0, flight_time_s=24.0,
                         track_enu_m=np.array([[0.0, 0.0], [100.0, 50.0], [200.0, 200.0]], dtype=np.float32))


FAILED = FlightOutcome.failed("incomplete: timed out after 9.0 s (wall), at item 2")


def results(as_drawn: bool = False) -> list[RunResult]:
    flights = [outcome(1.0, 0.5), outcome(6.0, 0.5), outcome(2.0, 3.0), FAILED]
    return [RunResult(draw=RunDraw(run=i, seed=100 + i, wind=Wind(1.5 * i, 90.0 * i), gust_rms_m_s=1.0),
                      optimized=flight, as_drawn=outcome(20.0, 1.0) if as_drawn else None)
            for i, flight in enumerate(flights)]


def test_percentiles_interpolate_between_order_statistics_and_skip_what_is_not_a_number():
    p = Percentiles.of(list(range(1, 101)) + [math.nan])
    assert (p.p50, p.p90, p.p99, p.max, p.count) == (50.5, 90.1, 99.01, 100.0, 100)
    empty = Percentiles.of([math.nan])
    assert empty.count == 0 and math.isnan(empty.p50) and math.isnan(empty.max)


def test_fractions_beyond_the_thresholds_count_a_failed_run_as_beyond():
    stats = flight_statistics("optimized", [r.optimized for r in results()], MISS_M, ARRIVAL_S)
    assert (stats.runs, stats.completed, stats.failed) == (4, 3, 1)
    assert stats.beyond_miss == 0.5  # run 1 missed by 6 m, run 3 failed
    assert stats.beyond_arrival == 0.5  # run 2 was 3 s off, run 3 failed
    assert stats.beyond_either == 0.75
    assert stats.miss_m.max == 6.0 and stats.miss_m.count == 3
    assert stats.failures == ((FAILED.failure, 1),)


def test_the_worst_run_is_the_completed_one_farthest_beyond_a_threshold():
    assert worst_run(results(), MISS_M, ARRIVAL_S) == 2  # 3 s / 2 s beats 6 m / 5 m; the failed run is not a flight
    assert worst_run(results(), 1.0, ARRIVAL_S) == 1  # with a 1 m threshold the 6 m miss is worst
    assert worst_run(results()[3:], MISS_M, ARRIVAL_S) is None


def _summary(as_drawn: bool = False):
    campaign = Campaign(mission=MissionText("unused", "made_up.plan"), options=PlanningOptions(), runs=4, seed=3,
                        wind_max_m_s=6.0, gust_rms_m_s=1.0, compare_as_drawn=as_drawn)
    run = CampaignRun(results=tuple(results(as_drawn)), engine="LocalCluster of 2 worker processes", cores=2,
                      startup_s=2.0, flying_s=6.0)
    return summarize(campaign, run, MISS_M, ARRIVAL_S), run


def test_the_summary_table_and_json_say_how_it_ran_and_what_it_found():
    summary, run = _summary(as_drawn=True)
    assert run.runs_per_minute == 40.0 and run.runs_per_minute_per_core == 20.0
    text = format_summary(summary)
    assert "made_up.plan: 4 runs, seed 3; wind 0-6 m/s" in text and "planner told each vehicle's wind estimate" in text
    assert "40.0 runs/min, 20.0 runs/min per core" in text
    assert "optimized" in text and "as drawn" in text
    assert "beyond 5 m or 2 s: 75.0 % of runs (miss 50.0 %, arrival 50.0 %" in text
    assert "1 failed: incomplete: timed out" in text and "worst run 2" in text
    data = json.loads(json.dumps(summary.to_dict()))  # NaN-free, serializable
    assert data["optimized"]["miss_m"]["max"] == 6.0 and data["as_drawn"]["miss_m"]["p50"] == 20.0
    assert data["worst_run"] == 2 and data["planning_wind"] == "each vehicle's wind estimate"


def test_the_files_one_row_per_run_in_the_stated_columns(tmp_path):
    summary, run = _summary(as_drawn=True)
    outline = PlanOutline(paths=(np.array([[0.0, 0.0], [200.0, 200.0]]),), waypoints_enu_m=np.array([[100.0, 60.0]]),
                          drawn=np.array([[0.0, 0.0], [100.0, 60.0], [200.0, 200.0]]))
    written = write_outputs(tmp_path / "made" / "here", summary, run.results, outline)
    assert [p.name for p in written] == ["runs.csv", "runs_as_drawn.csv", "summary.json", "summary.png"]
    with open(written[0], newline="", encoding="utf-8") as f:
        table = list(csv.reader(f))
    assert tuple(table[0]) == RUNS_COLUMNS == (
        "run", "seed", "wind_speed_m_s", "wind_from_deg", "gust_rms_m_s", "completed", "max_miss_m",
        "max_arrival_error_s", "xtrack_rms_m", "energy_flown", "flight_time_s", "failure")
    assert len(table) == 5
    assert table[2] == ["1", "101", "1.500", "90.00", "1", "true", "6.0000", "0.5000", "1.0000", "300.00", "24.000", ""]
    assert table[4][5:] == ["false", "", "", "", "", "", FAILED.failure]  # its comma survives: the field is quoted
    drawn = list(csv.reader(open(written[1], newline="", encoding="utf-8")))
    assert [row[6] for row in drawn[1:]] == ["20.0000"] * 4
    assert json.loads(written[2].read_text())["runs"] == 4
    png = written[3].read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
