"""Did a flight fly its plan? A verdict against thresholds the operator chooses, said in one line.

A flight is **on plan** when it reached the end of its schedule (the last item, every loop pass flown; for a
mission that never ends, its scheduled first pass), every checked waypoint visit was within
``miss_threshold_m`` of its waypoint and ``arrival_threshold_s`` of its planned time, and, with a fence, the
track never left it and the vehicle reported no breach. Anything else is said plainly: a fence breach first,
then which items missed and by how much, or that the flight did not get to the end.
"""
from __future__ import annotations

from dataclasses import dataclass

from gcs_planner.flight.metrics import FlightReport

DEFAULT_MISS_THRESHOLD_M = 5.0
"""Default largest miss distance of a waypoint on plan (m)."""
DEFAULT_ARRIVAL_THRESHOLD_S = 2.0
"""Default largest arrival error of a waypoint on plan (s)."""
LISTED = 3
"""At most this many offending items are named in the line."""


@dataclass(frozen=True)
class Verdict:
    """``on_plan``: complete and within both thresholds; ``text``: the one-line verdict; ``offenders``: the
    numbers of the items outside the thresholds (each visit once, in flight order)."""

    on_plan: bool
    complete: bool
    text: str
    offenders: tuple[int, ...]
    miss_threshold_m: float
    arrival_threshold_s: float


def judge(report: FlightReport, miss_threshold_m: float = DEFAULT_MISS_THRESHOLD_M,
          arrival_threshold_s: float = DEFAULT_ARRIVAL_THRESHOLD_S) -> Verdict:
    """The verdict of ``report`` against the thresholds (metres, seconds)."""
    thresholds = f"thresholds {miss_threshold_m:g} m, {arrival_threshold_s:g} s"
    problems, offenders = [], []
    fence = report.fence
    if fence is not None and fence.breached:
        said = [] if not fence.vehicle_breaches else [f"the vehicle reported {fence.vehicle_breaches} breach"
                                                     f"{'es' if fence.vehicle_breaches > 1 else ''}"]
        if fence.samples_outside:
            zone, gap = min(fence.clearances_m, key=lambda c: c[1])
            said.append(f"the track left it {fence.excursions} time{'s' if fence.excursions > 1 else ''}, "
                        f"{fence.time_outside_s:.1f} s outside, {-gap:.1f} m across {zone}")
        problems.append(f"FENCE BREACHED: {'; '.join(said)}")
    for w in report.waypoints:
        late = abs(w.arrival_error_s)
        wrong = []
        if not w.miss_m <= miss_threshold_m:  # NaN (never flown near) is a miss too
            wrong.append(f"missed by {w.miss_m:.1f} m")
        if not late <= arrival_threshold_s:
            wrong.append(f"{late:.1f} s {'late' if w.arrival_error_s > 0 else 'early'}")
        if wrong:
            offenders.append(w.seq)
            name = f"item {w.seq}" + (f" (pass {w.visit})" if w.visit > 1 else "")
            problems.append(f"{name} {' and '.join(wrong)}")
    if not report.mission_complete:
        text = f"INCOMPLETE: {report.end_reason}"
        if problems:
            text += f"; {'; '.join(problems[:LISTED])}"
        return Verdict(False, False, text, tuple(offenders), miss_threshold_m, arrival_threshold_s)
    if problems:
        more = f"; and {len(problems) - LISTED} more" if len(problems) > LISTED else ""
        text = f"OFF PLAN: {'; '.join(problems[:LISTED])}{more} ({thresholds})"
        return Verdict(False, True, text, tuple(offenders), miss_threshold_m, arrival_threshold_s)
    what = "every waypoint" if report.waypoints else "no waypoint to check"
    text = (f"on plan: {what} within {miss_threshold_m:g} m and {arrival_threshold_s:g} s of its schedule"
            if report.waypoints else f"on plan: {what}")
    if fence is not None:
        text += f", inside the fence throughout (closest {fence.min_clearance_m:.1f} m)"
    return Verdict(True, True, text, (), miss_threshold_m, arrival_threshold_s)
