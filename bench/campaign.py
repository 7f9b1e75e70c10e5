"""Campaigns: how fast closed-loop runs go on Dask, and the 1000-run survey campaign (issue 11).

    python bench/campaign.py scaling [--runs 80]    # the same runs on 1 worker, then on 2: the speed ratio, runs/min
    python bench/campaign.py survey [--runs 1000] [--workers 2] [--out DIR]   # wall time, runs/min, percentiles
    python bench/campaign.py                         # both

scaling flies paper scenario 2 (winds up to 8 m/s, gusts 1 m/s RMS) on a LocalCluster of one worker process and
then of two, and prints the ratio of their flying times (start-up excluded: the cluster and the solver's kernels
load once per campaign) and the runs per minute per core of each; it also checks that both gave the same rows.
survey flies the survey mission (a lawnmower of 90 waypoints, about 4.5 min of flight) the same way and prints the
campaign's summary table. The machine is shared: its load average is printed before and after each campaign.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from gcs_planner.flight.campaign import Campaign, MissionText
from gcs_planner.flight.campaign_engine import Engine, run_campaign
from gcs_planner.flight.campaign_outputs import PlanOutline, run_row, write_outputs
from gcs_planner.flight.campaign_summary import format_summary, summarize
from gcs_planner.flight.verdict import DEFAULT_ARRIVAL_THRESHOLD_S, DEFAULT_MISS_THRESHOLD_M
from gcs_planner.planning import PlanningOptions

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
WIND_MAX_M_S = 8.0
GUST_RMS_M_S = 1.0


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min)"


def campaign_of(mission: str, runs: int, seed: int = 0) -> Campaign:
    return Campaign(mission=MissionText.read(MISSIONS / mission), options=PlanningOptions(), runs=runs, seed=seed,
                    wind_max_m_s=WIND_MAX_M_S, gust_rms_m_s=GUST_RMS_M_S)


def timed(campaign: Campaign, engine: Engine):
    print(f"  {engine.local_workers if engine.scheduler is None else engine.scheduler} worker(s): {load()}",
          flush=True)
    started = time.monotonic()
    run = run_campaign(campaign.specs(), engine)
    wall = time.monotonic() - started
    done = sum(r.optimized.completed for r in run.results)
    print(f"    {len(run.results)} runs ({done} complete) flown in {run.flying_s:.2f} s after a {run.startup_s:.2f} s "
          f"start-up ({wall:.2f} s in all): {run.runs_per_minute:.1f} runs/min, "
          f"{run.runs_per_minute_per_core:.1f} runs/min per core; {load()}", flush=True)
    return run, wall


def scaling(runs: int) -> None:
    campaign = campaign_of("paper_scenario2.plan", runs)
    print(f"scaling: {runs} runs of paper scenario 2, winds up to {WIND_MAX_M_S:g} m/s, gusts {GUST_RMS_M_S:g} m/s RMS")
    one, _ = timed(campaign, Engine(workers=1))
    two, _ = timed(campaign, Engine(workers=2))
    rows_one = [run_row(r, r.optimized) for r in one.results]
    rows_two = [run_row(r, r.optimized) for r in two.results]
    same = rows_one == rows_two
    print(f"  2 workers vs 1: {one.flying_s / two.flying_s:.2f}x faster; one core: {one.runs_per_minute:.1f} runs/min;"
          f" rows identical: {'yes' if same else 'NO'}")
    for a, b in zip(rows_one, rows_two):
        if a != b:  # what differs, to find out why
            print(f"    1 worker:  {a}\n    2 workers: {b}")


def survey(runs: int, workers: int | None, out: str | None) -> None:
    campaign = campaign_of("survey_lawnmower.plan", runs)
    print(f"survey: {runs} runs of the survey mission, winds up to {WIND_MAX_M_S:g} m/s, gusts {GUST_RMS_M_S:g} m/s RMS")
    run, wall = timed(campaign, Engine(workers=workers))
    summary = summarize(campaign, run, DEFAULT_MISS_THRESHOLD_M, DEFAULT_ARRIVAL_THRESHOLD_S)
    print(f"  wall time {wall:.1f} s ({wall / 60:.1f} min)")
    print(format_summary(summary))
    if out is not None:
        from gcs_planner.flight.closed_loop import plan_flight

        flight = plan_flight(campaign.mission.parse(), campaign.options)
        print("wrote", ", ".join(str(p) for p in write_outputs(out, summary, run.results, PlanOutline.of(flight))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", nargs="?", choices=("scaling", "survey", "both"), default="both")
    parser.add_argument("--runs", type=int, default=None, help="runs (default: 80 for scaling, 1000 for survey)")
    parser.add_argument("--workers", type=int, default=None, help="survey: worker processes (default: the cores)")
    parser.add_argument("--out", default=None, help="survey: write runs.csv, summary.json and summary.png here")
    args = parser.parse_args()
    if args.what in ("scaling", "both"):
        scaling(args.runs or 80)
    if args.what in ("survey", "both"):
        survey(args.runs or 1000, args.workers, args.out)


if __name__ == "__main__":
    main()
