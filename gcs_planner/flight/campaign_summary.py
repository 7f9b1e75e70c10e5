"""What a campaign says: percentiles of miss, arrival error and cross-track, and how often runs went beyond
the thresholds the operator states.

Percentiles (50/90/99, and the maximum) are over the completed flights, linear interpolation between order
statistics (numpy's default). The fractions beyond a threshold are over every run: a flight that failed or did
not complete counts as beyond (it did not show that it stays within), and the summary says how many failed and
why. ``beyond_either`` is the fraction off plan in the sense of ``gcs_planner.flight.verdict``: incomplete, or
a waypoint beyond either threshold.
"""
from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from gcs_planner.flight.campaign import Campaign, CampaignRun, FlightOutcome, RunResult
from gcs_planner.flight.metrics import json_clean

PERCENTILES = (50, 90, 99)
MOST_COMMON_FAILURES = 5
"""At most this many failure reasons are listed (with their counts)."""


@dataclass(frozen=True)
class Percentiles:
    """A measure over the completed flights: its 50th, 90th and 99th percentiles (to 1e-6) and maximum (NaN with
    none)."""

    p50: float
    p90: float
    p99: float
    max: float
    count: int

    @classmethod
    def of(cls, values: Sequence[float]) -> "Percentiles":
        finite = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
        if finite.size == 0:
            return cls(math.nan, math.nan, math.nan, math.nan, 0)
        p50, p90, p99 = (round(float(v), 6) for v in np.percentile(finite, PERCENTILES))
        return cls(p50, p90, p99, float(finite.max()), int(finite.size))


@dataclass(frozen=True)
class FlightStatistics:
    """One flight of every run (optimized, or as drawn), summarized.

    Attributes:
        label: "optimized" or "as drawn".
        runs / completed / failed: counts.
        miss_m: the runs' largest miss distance (m).
        arrival_error_s: the runs' largest |arrival error| (s).
        xtrack_rms_m: the runs' cross-track RMS (m).
        beyond_miss / beyond_arrival / beyond_either: fractions of all runs beyond the miss threshold, the arrival
            threshold, either (a failed run counts as beyond).
        failures: the most common failure reasons and their counts.
    """

    label: str
    runs: int
    completed: int
    failed: int
    miss_m: Percentiles
    arrival_error_s: Percentiles
    xtrack_rms_m: Percentiles
    beyond_miss: float
    beyond_arrival: float
    beyond_either: float
    failures: tuple[tuple[str, int], ...]


def flight_statistics(label: str, outcomes: Sequence[FlightOutcome], miss_threshold_m: float,
                      arrival_threshold_s: float) -> FlightStatistics:
    """The statistics of ``outcomes`` (one per run) against the thresholds (m, s)."""
    done = [o for o in outcomes if o.completed]
    runs = len(outcomes)
    miss = [not (o.completed and o.max_miss_m <= miss_threshold_m) for o in outcomes]
    late = [not (o.completed and o.max_arrival_error_s <= arrival_threshold_s) for o in outcomes]
    fraction = (lambda flags: sum(flags) / runs) if runs else (lambda _flags: math.nan)
    reasons = Counter(o.failure for o in outcomes if not o.completed)
    return FlightStatistics(
        label=label, runs=runs, completed=len(done), failed=runs - len(done),
        miss_m=Percentiles.of([o.max_miss_m for o in done]),
        arrival_error_s=Percentiles.of([o.max_arrival_error_s for o in done]),
        xtrack_rms_m=Percentiles.of([o.xtrack_rms_m for o in done]),
        beyond_miss=fraction(miss), beyond_arrival=fraction(late),
        beyond_either=fraction([a or b for a, b in zip(miss, late)]),
        failures=tuple(reasons.most_common(MOST_COMMON_FAILURES)),
    )


def worst_run(results: Sequence[RunResult], miss_threshold_m: float, arrival_threshold_s: float) -> int | None:
    """The completed optimized run farthest beyond its thresholds: the largest of miss / miss threshold and
    arrival error / arrival threshold (the lowest run index among equals); None if none completed."""
    best, worst = -math.inf, None
    for result in results:
        o = result.optimized
        if not o.completed:
            continue
        score = max(o.max_miss_m / miss_threshold_m, o.max_arrival_error_s / arrival_threshold_s)
        if score > best:
            best, worst = score, result.draw.run
    return worst


@dataclass(frozen=True)
class CampaignSummary:
    """A campaign's inputs, how it ran, and its statistics (summary.json). SI units.

    Attributes:
        mission: the mission file's name.
        runs / seed / wind_max_m_s / gust_rms_m_s: the draws.
        planning_wind: the wind the planner was told, in words.
        autopilot: the firmware planned for and simulated.
        speedup: the vehicles' speedup (0: as fast as they could).
        miss_threshold_m / arrival_threshold_s: the thresholds stated.
        engine / cores / startup_s / flying_s / runs_per_minute / runs_per_minute_per_core / workers_lost: how it
            ran (wall seconds).
        optimized / as_drawn: the statistics of each flight (as drawn: None unless compared).
        worst_run: the run farthest beyond the thresholds (``worst_run``).
    """

    mission: str
    runs: int
    seed: int
    wind_max_m_s: float
    gust_rms_m_s: float
    planning_wind: str
    autopilot: str
    speedup: float
    miss_threshold_m: float
    arrival_threshold_s: float
    engine: str
    cores: int
    startup_s: float
    flying_s: float
    runs_per_minute: float
    runs_per_minute_per_core: float
    workers_lost: int
    optimized: FlightStatistics
    as_drawn: FlightStatistics | None
    worst_run: int | None

    def to_dict(self) -> dict:
        """JSON-ready (NaN as null)."""
        return json_clean(asdict(self))


def summarize(campaign: Campaign, run: CampaignRun, miss_threshold_m: float, arrival_threshold_s: float
              ) -> CampaignSummary:
    """The summary of ``run`` (the engine's record of ``campaign``)."""
    results = run.results
    drawn = None
    if campaign.compare_as_drawn:
        drawn = flight_statistics("as drawn", [r.as_drawn or FlightOutcome.failed("not flown") for r in results],
                                  miss_threshold_m, arrival_threshold_s)
    return CampaignSummary(
        mission=campaign.mission.name, runs=campaign.runs, seed=campaign.seed, wind_max_m_s=campaign.wind_max_m_s,
        gust_rms_m_s=campaign.gust_rms_m_s, planning_wind=_planning_wind_words(campaign),
        autopilot=campaign.options.autopilot_model.name, speedup=campaign.speedup,
        miss_threshold_m=miss_threshold_m, arrival_threshold_s=arrival_threshold_s,
        engine=run.engine, cores=run.cores, startup_s=run.startup_s, flying_s=run.flying_s,
        runs_per_minute=run.runs_per_minute, runs_per_minute_per_core=run.runs_per_minute_per_core,
        workers_lost=run.workers_lost,
        optimized=flight_statistics("optimized", [r.optimized for r in results], miss_threshold_m,
                                    arrival_threshold_s),
        as_drawn=drawn, worst_run=worst_run(results, miss_threshold_m, arrival_threshold_s),
    )


def _planning_wind_words(campaign: Campaign) -> str:
    from gcs_planner.flight.vehicles import VEHICLE_WIND

    wind = campaign.planning_wind
    if wind == VEHICLE_WIND:
        return "each vehicle's wind estimate"
    return "still air" if wind.speed_m_s == 0.0 else wind.describe()


# ------------------------------------------------------------------------------------------- the table


def _cell(value: float, decimals: int = 2) -> str:
    return "-" if not math.isfinite(value) else f"{value:.{decimals}f}"


def _rows(stats: FlightStatistics) -> list[tuple[str, Percentiles]]:
    return [("max miss m", stats.miss_m), ("max arrival error s", stats.arrival_error_s),
            ("cross-track RMS m", stats.xtrack_rms_m)]


def _percent(fraction: float) -> str:
    return "-" if not math.isfinite(fraction) else f"{100.0 * fraction:.1f} %"


def format_summary(summary: CampaignSummary) -> str:
    """The terminal report of a campaign: how it ran, the percentile table (as drawn beside when compared), the
    fractions beyond the thresholds and the failures."""
    s = summary
    flights = [s.optimized] + ([s.as_drawn] if s.as_drawn is not None else [])
    speed = "as fast as it can" if not s.speedup else f"{s.speedup:g}x"
    lines = [
        f"campaign  {s.mission}: {s.runs} runs, seed {s.seed}; wind 0-{s.wind_max_m_s:g} m/s from any direction, "
        f"gusts {s.gust_rms_m_s:g} m/s RMS; planner told {s.planning_wind}; {s.autopilot}, vehicle {speed}",
        f"engine    {s.engine}: {s.runs} runs in {s.flying_s:.1f} s (start-up {s.startup_s:.1f} s), "
        f"{s.runs_per_minute:.1f} runs/min, {s.runs_per_minute_per_core:.1f} runs/min per core"
        + (f"; {s.workers_lost} worker(s) lost, their runs flown again" if s.workers_lost else ""),
    ]
    width = 36
    header = f"{'':<20}" + "".join(f"| {f.label:^{width - 2}} " for f in flights)
    sub = f"{'':<20}" + "".join("| " + "".join(f"{p:>8}" for p in ("p50", "p90", "p99", "max")) + f"{'':>{width - 34}} "
                                for _ in flights)
    lines += ["", header, sub, "-" * len(sub)]
    for i, (name, _) in enumerate(_rows(s.optimized)):
        cells = ""
        for f in flights:
            p = _rows(f)[i][1]
            cells += "| " + "".join(f"{_cell(v):>8}" for v in (p.p50, p.p90, p.p99, p.max)) + f"{'':>{width - 34}} "
        lines.append(f"{name:<20}{cells}")
    lines.append("-" * len(sub))
    for f in flights:
        lines.append(f"{f.label:<10} {f.completed} of {f.runs} complete; beyond {s.miss_threshold_m:g} m or "
                     f"{s.arrival_threshold_s:g} s: {_percent(f.beyond_either)} of runs (miss {_percent(f.beyond_miss)}, "
                     f"arrival {_percent(f.beyond_arrival)}; a failed run counts as beyond)")
        for reason, count in f.failures:
            lines.append(f"{'':<10} {count} failed: {reason}")
    if s.worst_run is not None:
        lines.append(f"worst run {s.worst_run} (farthest beyond the thresholds)")
    return "\n".join(lines)
