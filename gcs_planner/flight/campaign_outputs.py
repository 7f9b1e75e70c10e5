"""A campaign's files: ``runs.csv`` (one row per run), ``summary.json`` and ``summary.png``.

runs.csv columns, in this order (``RUNS_COLUMNS``): run, seed (the vehicle's, for its gusts), wind_speed_m_s,
wind_from_deg (compass, where it blows from), gust_rms_m_s, completed (true/false), max_miss_m,
max_arrival_error_s (largest |flown - planned| over the checked waypoints), xtrack_rms_m, energy_flown
(1/2 integral a^2 dt, m^2/s^3), flight_time_s (launch to the last checked waypoint), failure (why not
completed; empty when completed). A measure that does not exist (a failed run) is empty. With
``--compare-as-drawn`` the mission as drawn has the same columns in ``runs_as_drawn.csv``.

summary.png: histograms of the runs' largest arrival error and largest miss with the thresholds marked (as
drawn beside the optimized mission when compared), and a map of every flown track over the plan.
"""
from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs_planner.flight.campaign import DECIMALS, FlightOutcome, RunResult
from gcs_planner.flight.campaign_summary import CampaignSummary

RUNS_COLUMNS = ("run", "seed", "wind_speed_m_s", "wind_from_deg", "gust_rms_m_s", "completed", "max_miss_m",
                "max_arrival_error_s", "xtrack_rms_m", "energy_flown", "flight_time_s", "failure")
RUNS_CSV = "runs.csv"
RUNS_AS_DRAWN_CSV = "runs_as_drawn.csv"
SUMMARY_JSON = "summary.json"
SUMMARY_PNG = "summary.png"


@dataclass(frozen=True)
class PlanOutline:
    """What the map draws under the flown tracks (ENU metres of home).

    Attributes:
        paths: the optimized plan's dense paths, one (M, 2) array per run of waypoints.
        waypoints_enu_m: (W, 2) the checked waypoints.
        drawn: (K, 2) the mission as drawn (straight legs), or None.
    """

    paths: tuple[np.ndarray, ...]
    waypoints_enu_m: np.ndarray
    drawn: np.ndarray | None = None

    @classmethod
    def of(cls, flight) -> "PlanOutline":
        """The outline of a ``gcs_planner.flight.FlightPlan``."""
        drawn = None
        if flight.as_drawn is not None and flight.as_drawn.runs:
            drawn = np.vstack([run.path_enu_m for run in flight.as_drawn.runs])
        return cls(paths=tuple(np.asarray(run.path_enu_m) for run in flight.optimized.runs),
                   waypoints_enu_m=np.asarray(flight.optimized.waypoints_enu_m), drawn=drawn)


def _number(value: float, decimals: int) -> str:
    return f"{value:.{decimals}f}" if math.isfinite(value) else ""


def run_row(result: RunResult, outcome: FlightOutcome) -> dict[str, str]:
    """One runs.csv row: ``result``'s draw and one of its flights."""
    draw = result.draw
    row = {"run": str(draw.run), "seed": str(draw.seed), "wind_speed_m_s": f"{draw.wind.speed_m_s:.3f}",
           "wind_from_deg": f"{draw.wind.from_deg:.2f}", "gust_rms_m_s": f"{draw.gust_rms_m_s:g}",
           "completed": "true" if outcome.completed else "false", "failure": outcome.failure}
    for name, decimals in DECIMALS.items():
        row[name] = _number(getattr(outcome, name), decimals)
    return {column: row[column] for column in RUNS_COLUMNS}


def write_runs_csv(path: str | Path, results: Sequence[RunResult], as_drawn: bool = False) -> Path:
    """Write one row per run (the optimized flights, or the as-drawn ones) in run order; returns the path."""
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as out:
        writer = csv.DictWriter(out, fieldnames=RUNS_COLUMNS, lineterminator="\n")
        writer.writeheader()
        for result in sorted(results, key=lambda r: r.draw.run):
            outcome = result.as_drawn if as_drawn else result.optimized
            writer.writerow(run_row(result, outcome or FlightOutcome.failed("not flown")))
    return path


def write_summary_json(path: str | Path, summary: CampaignSummary) -> Path:
    path = Path(path)
    path.write_text(json.dumps(summary.to_dict(), indent=2) + "\n", encoding="utf-8")
    return path


def write_summary_png(path: str | Path, summary: CampaignSummary, results: Sequence[RunResult],
                      outline: PlanOutline) -> Path:
    """Histograms of the largest arrival error and miss per run, and the map of every flown track over the
    plan. Drawn with matplotlib's Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib import pyplot as plt
    from matplotlib.collections import LineCollection

    flights = [("optimized", "tab:blue", [r.optimized for r in results])]
    if summary.as_drawn is not None:
        flights.append(("as drawn", "tab:orange", [r.as_drawn for r in results if r.as_drawn is not None]))
    fig, (ax_arrival, ax_miss, ax_map) = plt.subplots(1, 3, figsize=(17, 5.5),
                                                      gridspec_kw={"width_ratios": [1, 1, 1.3]})
    for ax, measure, threshold, unit, what in (
            (ax_arrival, "max_arrival_error_s", summary.arrival_threshold_s, "s", "largest |arrival error|"),
            (ax_miss, "max_miss_m", summary.miss_threshold_m, "m", "largest miss distance")):
        values = [[getattr(o, measure) for o in outcomes if o.completed] for _, _, outcomes in flights]
        finite = [v for vs in values for v in vs if math.isfinite(v)]
        top = max(finite + [threshold]) * 1.05 if finite else threshold * 1.05
        bins = np.linspace(0.0, top, 30)
        for (label, color, _), vs in zip(flights, values):
            ax.hist(vs, bins=bins, color=color, alpha=0.55, label=f"{label} ({len(vs)} complete)")
        ax.axvline(threshold, color="black", linestyle="--", linewidth=1, label=f"threshold {threshold:g} {unit}")
        ax.set_xlabel(f"{what} of a run ({unit})")
        ax.set_ylabel("runs")
        ax.set_title(f"{what} per run")
        ax.legend(fontsize=8)
    for label, color, outcomes in flights:
        tracks = [o.track_enu_m for o in outcomes if len(o.track_enu_m) > 1]
        if tracks:
            ax_map.add_collection(LineCollection(tracks, colors=color, linewidths=0.5,
                                                 alpha=max(0.05, min(0.6, 20.0 / len(tracks))),
                                                 label=f"{label}: {len(tracks)} flown tracks"))
    for k, planned in enumerate(outline.paths):
        ax_map.plot(planned[:, 0], planned[:, 1], color="black", linewidth=1.2,
                    label="optimized plan" if k == 0 else None)
    if outline.drawn is not None:
        ax_map.plot(outline.drawn[:, 0], outline.drawn[:, 1], color="grey", linewidth=1, linestyle=":",
                    label="as drawn")
    ax_map.scatter(outline.waypoints_enu_m[:, 0], outline.waypoints_enu_m[:, 1], marker="x", color="red", s=30,
                   zorder=3, label="waypoints")
    ax_map.autoscale()
    ax_map.set_aspect("equal", adjustable="datalim")
    ax_map.set_xlabel("east of home (m)")
    ax_map.set_ylabel("north of home (m)")
    ax_map.set_title("every flown track over the plan")
    ax_map.legend(fontsize=8, loc="best")
    fig.suptitle(f"{summary.mission}: {summary.runs} runs, wind 0-{summary.wind_max_m_s:g} m/s, gusts "
                 f"{summary.gust_rms_m_s:g} m/s RMS, seed {summary.seed}; planner told {summary.planning_wind}")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_outputs(folder: str | Path, summary: CampaignSummary, results: Sequence[RunResult],
                  outline: PlanOutline) -> list[Path]:
    """runs.csv (and runs_as_drawn.csv when compared), summary.json and summary.png in ``folder`` (made if
    missing); returns the paths written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = [write_runs_csv(folder / RUNS_CSV, results)]
    if summary.as_drawn is not None:
        written.append(write_runs_csv(folder / RUNS_AS_DRAWN_CSV, results, as_drawn=True))
    written.append(write_summary_json(folder / SUMMARY_JSON, summary))
    written.append(write_summary_png(folder / SUMMARY_PNG, summary, results, outline))
    return written
