"""The terminal table of a flight: per original waypoint, miss and arrival times, optimized beside as drawn."""
from __future__ import annotations

import math

from gcs_planner.flight.closed_loop import FlightPlan, FlyResult
from gcs_planner.flight.verdict import DEFAULT_ARRIVAL_THRESHOLD_S, DEFAULT_MISS_THRESHOLD_M
from mavlink_mission.geodesy import EnuOrigin, psi_to_heading_deg


def _f(value: float, fmt: str) -> str:
    """``value`` in ``fmt``, or a dash as wide as ``fmt``'s width where there is no value (NaN, None)."""
    if value is not None and math.isfinite(value):
        return format(value, fmt)
    width = "".join(ch for ch in fmt.split(".")[0] if ch.isdigit())
    return "-".rjust(int(width)) if width else "-"


def format_plan_header(mission_path: str, home: EnuOrigin, vehicle: str, p) -> str:
    """The lines printed before the flight: mission, home, vehicle and how it was planned (a PlanSummary)."""
    launch = "" if p.launch_heading_rad is None else \
        f", launching on {psi_to_heading_deg(p.launch_heading_rad):.0f} deg true"
    lines = [
        f"mission  {mission_path}",
        f"home     {home.lat_deg:.6f}, {home.lon_deg:.6f}, {home.alt_m:g} m",
        f"vehicle  {vehicle}{launch}",
        f"plan     {p.runs} run(s), {p.planned_time_s:.2f} s, energy {p.planned_energy:.1f} m^2/s^3, planned in "
        f"{p.solve_time_s * 1e3:.1f} ms; timed mission {p.timed_items} items ({p.inserted_waypoints} inserted, "
        f"tolerance {p.tolerance_m:g} m, turn anticipation up to {p.anticipation_radius_m:g} m)",
    ]
    if p.fence_zones:
        cost = "unknown" if p.fence_time_cost_s is None else \
            f"{p.fence_time_cost_s:+.2f} s, energy {p.fence_energy_cost:+.1f} m^2/s^3"
        lines.append(f"fence    {p.fence_zones} zone{'s' if p.fence_zones > 1 else ''}, margin {p.fence_margin_m:g} m, "
                     f"timed mission's closest approach {p.fence_clearance_m:.2f} m; costs {cost} against the plan "
                     "without it")
    return "\n".join(lines)


def format_flight_header(flight: FlightPlan) -> str:
    """``format_plan_header`` of a FlightPlan: what ``gcs-planner fly`` prints as soon as the plan is made."""
    return format_plan_header(flight.mission_path, flight.home, flight.vehicle, flight.summary)


def format_report(result: FlyResult, *, header: bool = True, miss_threshold_m: float = DEFAULT_MISS_THRESHOLD_M,
                  arrival_threshold_s: float = DEFAULT_ARRIVAL_THRESHOLD_S) -> str:
    """The terminal table: per original waypoint (numbered as the mission file numbers it; each pass of a DO_JUMP
    loop) miss and arrival times, then totals, optimized beside as drawn (its first pass).

    ``header``: start with ``format_plan_header`` (False when it was printed before the flight)."""
    opt = result.optimized.report
    drawn = result.as_drawn.report if result.as_drawn is not None else None
    lines = [format_plan_header(result.mission_path, result.home, result.vehicle, result.planning)] if header else []
    lines.append("")
    cols = "   miss m  planned s  flown s  error s"
    loops = any(w.visit > 1 for w in opt.waypoints)
    pass_column = "     " if loops else ""
    head = f"{'':>4} {'':>4}{pass_column} |{'optimized':^38}|"
    sub = f"{'wp':>4} {'item':>4}{' pass' if loops else ''} |{cols} |"
    if drawn is not None:
        head += f"{'as drawn':^38}|"
        sub += f"{cols} |"
    lines += [head, sub, "-" * len(sub)]

    def cells(w) -> str:
        return (f" {_f(w.miss_m, '8.2f')} {_f(w.planned_arrival_s, '10.2f')} {_f(w.flown_arrival_s, '8.2f')} "
                f"{_f(w.arrival_error_s, '+8.2f')} |")

    drawn_of = {(w.seq, w.visit): w for w in drawn.waypoints} if drawn is not None else {}
    for k, w in enumerate(opt.waypoints):
        line = f"{k + 1:>4} {w.seq:>4}{f' {w.visit:>4}' if loops else ''} |{cells(w)}"
        if (w.seq, w.visit) in drawn_of:
            line += cells(drawn_of[(w.seq, w.visit)])
        lines.append(line)
    lines.append("-" * len(sub))

    def total_rows(label: str, get) -> None:
        line = f"{label:<10}|{get(opt):>38} |"
        if drawn is not None:
            line += f"{get(drawn):>38} |"
        lines.append(line)

    total_rows("total s", lambda r: f"planned {_f(r.planned_total_time_s, '.2f')}  flown {_f(r.flown_total_time_s, '.2f')}")
    total_rows("max miss", lambda r: f"{_f(r.max_miss_m, '.2f')} m, arrival {_f(r.max_arrival_error_s, '.2f')} s")
    total_rows("xtrack m", lambda r: f"RMS {_f(r.cross_track_rms_m, '.2f')}  max {_f(r.cross_track_max_m, '.2f')}")
    total_rows("energy", lambda r: f"planned {_f(r.planned_energy, '.0f')}  flown {_f(r.flown_energy, '.0f')}")
    total_rows("complete", lambda r: f"{_completion(r)}, {r.samples} samples, {r.wall_time_s:.2f} s wall")
    if opt.fence is not None:
        total_rows("breaches", lambda r: _breaches(r.fence))
        total_rows("fence m", lambda r: f"closest {_f(r.fence.min_clearance_m, '.2f')}" if r.fence else "-")
    lines.append(f"energy = 1/2 integral a^2 dt in m^2/s^3 from {opt.energy_source}, over the planned runs")
    if drawn is not None:
        faster = opt.flown_total_time_s < drawn.flown_total_time_s
        lower = opt.flown_energy < drawn.flown_energy
        lines.append(f"optimized vs as drawn: time {opt.flown_total_time_s - drawn.flown_total_time_s:+.2f} s "
                     f"({'faster' if faster else 'slower'}), energy {opt.flown_energy - drawn.flown_energy:+.0f} "
                     f"({'lower' if lower else 'higher'})")
    if opt.fence is not None:
        closest = "; ".join(f"{zone} {gap:.2f} m" for zone, gap in opt.fence.clearances_m)
        source = opt.fence.vehicle_source or "nothing: no FENCE_STATUS, no breach STATUSTEXT"
        lines.append(f"fence: closest approach flown (optimized, telemetry samples; negative: across): {closest}; "
                     f"breaches counted by the vehicle from {source}, by the ground station from the track")
    hold = result.optimized.hold
    if hold is not None:
        stopped = f"; stopped: {hold.stopped}" if hold.stopped else ""
        lines.append(f"schedule hold: {hold.commands} airspeed commands (largest change {hold.largest_change_m_s:+.1f} "
                     f"m/s), {hold.refused} refused{stopped}")
    lines += list(result.notes)
    lines.append(f"wall time {result.wall_time_s:.2f} s")
    lines.append(f"verdict: {result.verdict(miss_threshold_m, arrival_threshold_s).text}")
    return "\n".join(lines)


def _breaches(fence) -> str:
    """'vehicle N, track M (T s out)': the breaches the vehicle reported ('-': it reported nothing of a fence) and
    the track's excursions out of the fence."""
    if fence is None:
        return "-"
    vehicle = "-" if fence.vehicle_breaches is None else str(fence.vehicle_breaches)
    return f"vehicle {vehicle}, track {fence.excursions} ({fence.time_outside_s:.1f} s out)"


def _completion(report) -> str:
    """'yes', 'first pass' (a mission that never ends, flown as scheduled) or 'NO: why'."""
    if not report.mission_complete:
        return f"NO: {report.end_reason}"
    return "first pass (never ends)" if "never ends" in report.end_reason else "yes"
