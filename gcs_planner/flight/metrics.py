"""How well a flown track matches its plan: miss distances, arrival times, cross-track error, time, energy.

Everything is in the local ENU frame of the mission's home (metres) and in seconds since the launch instant
(the plan's t = 0). Distances are horizontal (east/north): the planner plans in the plane.

- Miss distance of a waypoint: the closest approach of the flown track, the track taken as straight between
  telemetry samples (at 30 m/s and 10 Hz, 3 m apart; on a 30 m turn radius the chord is within 4 cm of the
  arc). The flown arrival time is the time of that closest approach, interpolated the same way. Waypoints
  are taken in order: each one is searched for after the previous one's closest approach and, when the
  vehicle reported reaching its item, within ``REACHED_LOOKBACK_S`` before and ``REACHED_WINDOW_S`` after that
  report (so an earlier fly-over or a later pass of a DO_JUMP loop does not count); without a report (lost on the link), no later than
  twice its planned interval from the previous waypoint plus ``SEARCH_SLACK_S``.
- Run windows: a planned run is flown from the moment the vehicle reports (MISSION_CURRENT) that it is on the
  run's first uploaded item (not before the launch, nor before the previous run's window ends; without such
  a report: the launch for the first run, the flown closest approach to the run's start for a later one) to
  the flown arrival at the run's last waypoint. What lies between runs (takeoff climbs, loiters) is outside.
- Cross-track error: distance of each flown sample in a run window to that run's planned polyline (the dense
  planned path); RMS over those samples and the maximum.
- Total time: flown arrival at the last checked waypoint.
- Lateral-acceleration energy 1/2 * integral(a^2 dt) (m^2/s^3) over the run windows, comparable to
  ``solver.Solution.control_energy`` of the runs. Two estimates: from ATTITUDE roll,
  a = g tan(roll) (a coordinated turn: the acceleration the vehicle flew relative to the air, what the
  solver's control is; the headline number), and from the track, a = V_ground * d(course)/dt (ground
  referenced; equal to the first without wind). Integrated with the trapezoidal rule over the samples.
- Fence (when the plan has one): over the whole flight from the launch, each telemetry sample's clearance from
  each zone (``mavlink_mission.fence.clearance``: on the allowed side, negative across it) and whether it is
  outside the fence as the vehicle's autopilot reads several inclusion zones; the samples outside, the time
  they span (each 0.1 s sample counts for its interval), how many times the track left the fence, and the
  breaches the vehicle itself reported: the rise of FENCE_STATUS.breach_count over the flight, or, from a
  vehicle that sends no FENCE_STATUS (PX4), its breach STATUSTEXTs (``BREACH_TEXTS``).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from gcs_planner.flight.errors import FlightError
from gcs_planner.flight.recording import FlightEvent, FlightLog
from mavlink_mission.autopilots import AUTOPILOTS
from mavlink_mission.fence import FenceZone, breached, clearance

GRAVITY_M_S2 = 9.80665
REACHED_WINDOW_S = 3.0
"""Seconds after an item's MISSION_ITEM_REACHED within which its closest approach is searched."""
REACHED_LOOKBACK_S = 10.0
"""...and no earlier than this many seconds before that report."""
SEARCH_SLACK_S = 10.0
"""Without a MISSION_ITEM_REACHED, the closest approach is searched up to twice the planned interval plus this."""
BREACH_TEXTS = frozenset(autopilot.fence_rules.breach_text for autopilot in AUTOPILOTS.values())
"""The STATUSTEXTs with which the autopilots announce a new fence breach."""
ENERGY_FROM_ATTITUDE = "attitude roll: a = g tan(roll)"
ENERGY_FROM_TRACK = "track: a = V_ground d(course)/dt"


@dataclass(frozen=True)
class PlannedPath:
    """One planned stretch of path: the dense planned polyline and which of the plan's waypoints it serves.

    Attributes:
        path_enu_m: (M, 2) planned positions, east/north metres.
        path_time_s: (M,) planned time of each position, seconds since launch.
        waypoint_indices: indices into ``PlannedFlight.waypoints`` of the waypoints on this run, in order.
        first_item_seq: seq (in the uploaded mission) of the run's first item; None if not known.
    """

    path_enu_m: np.ndarray
    path_time_s: np.ndarray
    waypoint_indices: tuple[int, ...]
    first_item_seq: int | None = None


@dataclass(frozen=True)
class PlannedFlight:
    """What a flight is measured against.

    Attributes:
        label: e.g. "optimized" or "as drawn".
        waypoint_seqs: each checked waypoint's number in the mission file (W,): ``Mission.number``.
        item_seqs: seq of each checked waypoint in the mission actually uploaded (W,), to match
            MISSION_ITEM_REACHED reports.
        waypoints_enu_m: (W, 2) waypoint positions, east/north metres.
        planned_arrival_s: (W,) planned arrival times, seconds since launch (NaN where unknown).
        runs: the planned paths.
        planned_energy: planned lateral-acceleration energy (m^2/s^3), NaN if the plan has none (straight
            legs with corners).
        visits: which pass of each checked waypoint it is (W,): 1, then 2, ... for a DO_JUMP loop.
        end_seq / end_visit: the uploaded item whose ``end_visit``-th MISSION_ITEM_REACHED ends the flight
            (None: the last item).
        fence: the fence's zones (ENU m, the plan's origin), () without a fence.
        fence_inclusion_union: several inclusion zones allow their union (PX4) rather than their intersection.
    """

    label: str
    waypoint_seqs: tuple[int, ...]
    item_seqs: tuple[int, ...]
    waypoints_enu_m: np.ndarray
    planned_arrival_s: np.ndarray
    runs: tuple[PlannedPath, ...]
    planned_energy: float = math.nan
    visits: tuple[int, ...] = ()
    end_seq: int | None = None
    end_visit: int = 1
    fence: tuple[FenceZone, ...] = ()
    fence_inclusion_union: bool = False

    @property
    def planned_total_time_s(self) -> float:
        """Planned arrival at the last waypoint (s since launch), NaN without waypoints."""
        return float(self.planned_arrival_s[-1]) if self.planned_arrival_s.size else math.nan


@dataclass(frozen=True)
class WaypointResult:
    """One checked waypoint: its number in the mission file and which pass, miss distance (m), arrival times
    (s since launch), the error flown - planned."""

    seq: int
    east_m: float
    north_m: float
    miss_m: float
    planned_arrival_s: float
    flown_arrival_s: float
    visit: int = 1

    @property
    def arrival_error_s(self) -> float:
        return self.flown_arrival_s - self.planned_arrival_s


@dataclass(frozen=True)
class FenceFlight:
    """The flown track against the fence (see the module docstring; metres, seconds).

    Attributes:
        clearances_m: per zone, its description and the track's smallest clearance from it.
        samples_outside: telemetry samples outside the fence.
        time_outside_s: the time those samples span.
        excursions: how many times the track left the fence.
        vehicle_breaches: breaches the vehicle reported, None if it reported nothing of a fence (no FENCE_STATUS
            and no breach STATUSTEXT: PX4 with no breach says nothing).
        vehicle_source: what that count was read from ("FENCE_STATUS", "STATUSTEXT", "").
    """

    clearances_m: tuple[tuple[str, float], ...]
    samples_outside: int
    time_outside_s: float
    excursions: int
    vehicle_breaches: int | None
    vehicle_source: str = ""

    @property
    def min_clearance_m(self) -> float:
        """The smallest clearance from any zone (m), NaN without zones."""
        return min((c for _, c in self.clearances_m), default=math.nan)

    @property
    def breached(self) -> bool:
        """True if the track left the fence or the vehicle reported a breach."""
        return self.samples_outside > 0 or bool(self.vehicle_breaches)


@dataclass(frozen=True)
class FlightReport:
    """The measured flight against its plan (see the module docstring for definitions; SI units)."""

    label: str
    waypoints: tuple[WaypointResult, ...]
    cross_track_rms_m: float
    cross_track_max_m: float
    planned_total_time_s: float
    flown_total_time_s: float
    planned_energy: float
    flown_energy: float
    energy_source: str
    flown_energy_from_track: float
    mission_complete: bool
    end_reason: str
    samples: int
    wall_time_s: float
    extra: dict = field(default_factory=dict)
    fence: FenceFlight | None = None

    @property
    def max_miss_m(self) -> float:
        return max((w.miss_m for w in self.waypoints), default=math.nan)

    @property
    def max_arrival_error_s(self) -> float:
        errors = [abs(w.arrival_error_s) for w in self.waypoints if math.isfinite(w.arrival_error_s)]
        return max(errors, default=math.nan)

    def to_dict(self) -> dict:
        """JSON-ready dict (NaN -> None)."""
        data = asdict(self)
        for row, wp in zip(data["waypoints"], self.waypoints):
            row["arrival_error_s"] = wp.arrival_error_s
        data["max_miss_m"] = self.max_miss_m
        data["max_arrival_error_s"] = self.max_arrival_error_s
        return json_clean(data)


def json_clean(value):
    """``value`` (dicts, lists, tuples, floats, numpy scalars) ready for JSON: NaN and infinities become None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_clean(v) for v in value]
    if isinstance(value, np.generic):
        return json_clean(value.item())
    return value


# ------------------------------------------------------------------------------------------- geometry


def closest_approach(track_m: np.ndarray, times_s: np.ndarray, point_m: np.ndarray) -> tuple[float, float, int]:
    """Closest approach of a polyline track to a point.

    ``track_m`` (N, 2) positions (m), ``times_s`` (N,) their times, ``point_m`` (2,). The track is straight
    between samples. Returns (distance m, interpolated time s, index i of the segment i -> i+1, or of the only
    sample). Raises ValueError on an empty track.
    """
    track_m = np.asarray(track_m, dtype=float).reshape(-1, 2)
    if len(track_m) == 0:
        raise ValueError("closest_approach of an empty track")
    point_m = np.asarray(point_m, dtype=float)
    if len(track_m) == 1:
        return float(np.hypot(*(track_m[0] - point_m))), float(times_s[0]), 0
    a, b = track_m[:-1], track_m[1:]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    u = np.where(length2 > 0.0, np.einsum("ij,ij->i", point_m - a, ab) / np.where(length2 > 0, length2, 1.0), 0.0)
    u = np.clip(u, 0.0, 1.0)
    nearest = a + u[:, None] * ab
    dist = np.hypot(nearest[:, 0] - point_m[0], nearest[:, 1] - point_m[1])
    i = int(np.argmin(dist))
    t = float(times_s[i] + u[i] * (times_s[i + 1] - times_s[i]))
    return float(dist[i]), t, i


PIECE_M = 10.0
"""Polyline segments are split into pieces no longer than this (m) for the nearest-segment search."""
ALL_PAIRS_LIMIT = 2_000_000
"""Up to this many point-segment pairs the distances are computed all at once (a scenario's flight: a few
hundred samples against a few hundred nodes, no import); beyond, through the k-d tree (scipy.spatial, whose
import costs about 0.3 s)."""


def _segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) of each of ``points`` (N, 2) to the segment a[k]-b[k] (each (N, 2)); shape (N,)."""
    ab = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    u = np.clip(np.einsum("ij,ij->i", points - a, ab) / length2, 0.0, 1.0)
    d = points - (a + u[:, None] * ab)
    return np.hypot(d[:, 0], d[:, 1])


def distances_to_polyline(points_m: np.ndarray, polyline_m: np.ndarray) -> np.ndarray:
    """Distance (m) of each of ``points_m`` (N, 2) to the polyline ``polyline_m`` (M, 2); shape (N,).

    Small inputs (N M <= ALL_PAIRS_LIMIT) all pairs at once; larger ones exactly in O((N + M) log M): the segments, split into pieces of at most PIECE_M, are indexed by their
    midpoints in a k-d tree (scipy's ``cKDTree``). A piece of half-length h whose midpoint is at distance m
    from a point is at least m - h away, so only the pieces whose midpoints lie within (the distance to the
    nearest midpoint's piece) + the largest h can be nearer; those are measured exactly.
    """
    points_m = np.asarray(points_m, dtype=float).reshape(-1, 2)
    polyline_m = np.asarray(polyline_m, dtype=float).reshape(-1, 2)
    if len(points_m) == 0:
        return np.zeros(0)
    if len(polyline_m) == 1:
        return np.hypot(*(points_m - polyline_m[0]).T)
    if len(points_m) * (len(polyline_m) - 1) <= ALL_PAIRS_LIMIT:
        return _all_pairs(points_m, polyline_m[:-1], polyline_m[1:])
    a, b = _pieces(polyline_m[:-1], polyline_m[1:])
    from scipy.spatial import cKDTree

    mid = 0.5 * (a + b)
    half = 0.5 * np.hypot(*(b - a).T)
    tree = cKDTree(mid)
    _, nearest = tree.query(points_m)
    best = _segment_distances(points_m, a[nearest], b[nearest])
    candidates = tree.query_ball_point(points_m, best + float(half.max()) + 1e-9)
    counts = np.fromiter((len(c) for c in candidates), dtype=int, count=len(candidates))
    flat = np.fromiter((k for c in candidates for k in c), dtype=int, count=int(counts.sum()))
    owner = np.repeat(np.arange(len(points_m)), counts)
    distances = _segment_distances(points_m[owner], a[flat], b[flat])
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return np.minimum(best, np.minimum.reduceat(distances, starts))


def _all_pairs(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest of the segments a[i]-b[i], all pairs at once (small inputs)."""
    ab = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    p = points[:, None, :]
    u = np.clip(np.einsum("nmj,mj->nm", p - a[None], ab) / length2, 0.0, 1.0)
    d = p - (a[None] + u[..., None] * ab[None])
    return np.sqrt(np.min(np.einsum("nmj,nmj->nm", d, d), axis=1))


def _pieces(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The segments a[i]-b[i] split into equal pieces no longer than PIECE_M: (starts, ends)."""
    n = np.maximum(np.ceil(np.hypot(*(b - a).T) / PIECE_M).astype(int), 1)
    seg = np.repeat(np.arange(len(a)), n)
    k = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    f0, f1 = k / n[seg], (k + 1) / n[seg]
    ab = b - a
    return a[seg] + f0[:, None] * ab[seg], a[seg] + f1[:, None] * ab[seg]


def trapezoid_energy(times_s: np.ndarray, accel_m_s2: np.ndarray, t0: float, t1: float) -> float:
    """1/2 * integral over [t0, t1] of a(t)^2 dt (m^2/s^3), a sampled at ``times_s`` (N,), linear in between."""
    times_s = np.asarray(times_s, dtype=float)
    a2 = np.asarray(accel_m_s2, dtype=float) ** 2
    if times_s.size < 2 or not (math.isfinite(t0) and math.isfinite(t1)) or t1 <= t0:
        return math.nan
    inside = (times_s > t0) & (times_s < t1)
    t = np.concatenate([[t0], times_s[inside], [t1]])
    y = np.concatenate([[np.interp(t0, times_s, a2)], a2[inside], [np.interp(t1, times_s, a2)]])
    return float(0.5 * np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def accel_from_roll(roll_rad: np.ndarray) -> np.ndarray:
    """Lateral acceleration (m/s^2) of a coordinated level turn at bank ``roll_rad``: g tan(roll); shape kept."""
    return GRAVITY_M_S2 * np.tan(np.asarray(roll_rad, dtype=float))


def accel_from_track(times_s: np.ndarray, velocity_m_s: np.ndarray) -> np.ndarray:
    """Lateral acceleration (m/s^2) V * d(course)/dt from ground velocities (N, 2) at ``times_s`` (N,)."""
    times_s = np.asarray(times_s, dtype=float)
    v = np.asarray(velocity_m_s, dtype=float).reshape(-1, 2)
    if len(times_s) < 3:
        return np.zeros(len(times_s))
    course = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
    rate = np.gradient(course, times_s)
    return np.hypot(v[:, 0], v[:, 1]) * rate


# ------------------------------------------------------------------------------------------- metrics


def _reach_time(flown: FlightLog, item_seq: int, after_s: float) -> float:
    """Vehicle time of the first MISSION_ITEM_REACHED of ``item_seq`` at or after ``after_s``, NaN if none."""
    for event in flown.reached:
        if event.seq == item_seq and event.time_s >= after_s - 0.5:
            return event.time_s
    return math.nan


def _waypoint_results(plan: PlannedFlight, flown: FlightLog, t_launch: float
                      ) -> tuple[list[WaypointResult], list[int]]:
    times = flown.position_time_s
    track = flown.position_enu_m[:, :2]
    start = int(np.searchsorted(times, t_launch, side="right")) - 1
    start = max(start, 0)
    results, indices = [], []
    previous_planned = 0.0
    for j, seq in enumerate(plan.waypoint_seqs):
        end = len(times)
        planned = float(plan.planned_arrival_s[j])
        reached = _reach_time(flown, plan.item_seqs[j], float(times[start]))
        if math.isfinite(reached):
            end = max(int(np.searchsorted(times, reached + REACHED_WINDOW_S, side="right")), start + 2)
            # an earlier fly-over of the same point (a climb-out over it, an earlier lap) is not its arrival
            start = max(start, min(int(np.searchsorted(times, reached - REACHED_LOOKBACK_S)), end - 2))
        elif math.isfinite(planned):
            # no report of it (lost on the link): search no further than its planned interval from the previous
            # waypoint, twice over and SEARCH_SLACK_S more, so that a later pass of a loop is not taken for it
            horizon = float(times[start]) + 2.0 * max(planned - previous_planned, 0.0) + SEARCH_SLACK_S
            end = max(int(np.searchsorted(times, horizon, side="right")), start + 2)
        previous_planned = planned if math.isfinite(planned) else previous_planned
        window = slice(start, min(end, len(times)))
        miss, t, i = closest_approach(track[window], times[window], plan.waypoints_enu_m[j])
        start = start + i
        indices.append(start)
        results.append(WaypointResult(
            seq=int(seq), east_m=float(plan.waypoints_enu_m[j, 0]), north_m=float(plan.waypoints_enu_m[j, 1]),
            miss_m=miss, planned_arrival_s=planned, flown_arrival_s=t - t_launch,
            visit=plan.visits[j] if j < len(plan.visits) else 1,
        ))
    return results, indices


@dataclass(frozen=True)
class _Window:
    """Where run ``run`` was flown: vehicle times [t0, t1] (s) and position samples [begin, end)."""

    run: int
    t0: float
    t1: float
    begin: int
    end: int


def _first_time_on(current: tuple[FlightEvent, ...], seq: int, after_s: float) -> float | None:
    """First vehicle time at or after ``after_s`` at which the current item was ``seq`` or later, None if never.

    ``current`` is the MISSION_CURRENT step function (changes in order); the item in effect at ``after_s``
    counts from ``after_s``.
    """
    in_effect = None
    for event in current:
        if event.time_s <= after_s:
            in_effect = event
            continue
        if in_effect is not None and in_effect.seq >= seq:
            return after_s
        if event.seq >= seq:
            return event.time_s
        in_effect = event
    if in_effect is not None and in_effect.seq >= seq:
        return after_s
    return None


def _run_windows(plan: PlannedFlight, flown: FlightLog, t_launch: float, results: list[WaypointResult]
                 ) -> list[_Window]:
    """The flown window of every run (see the module docstring)."""
    times = flown.position_time_s
    track = flown.position_enu_m[:, :2]
    t_prev = t_launch
    windows = []
    for r, run in enumerate(plan.runs):
        if not run.waypoint_indices:
            continue
        t1 = t_launch + results[run.waypoint_indices[-1]].flown_arrival_s
        t0 = None
        if run.first_item_seq is not None:
            t0 = _first_time_on(flown.current, run.first_item_seq, t_prev)
        if t0 is None:
            if r == 0:
                t0 = t_launch
            else:
                search = slice(int(np.searchsorted(times, t_prev)), int(np.searchsorted(times, t1, side="right")))
                _, t0, _ = closest_approach(track[search], times[search], run.path_enu_m[0])
        begin = int(np.searchsorted(times, t0, side="left"))
        end = int(np.searchsorted(times, t1, side="right"))
        if t1 > t0:
            windows.append(_Window(r, t0, t1, begin, end))
        t_prev = max(t1, t_prev)
    return windows


def _cross_track(plan: PlannedFlight, flown: FlightLog, windows: list[_Window]) -> np.ndarray:
    """Cross-track distances (m) of the flown samples in every run window to that run's planned path."""
    track = flown.position_enu_m[:, :2]
    out = [distances_to_polyline(track[w.begin:w.end], plan.runs[w.run].path_enu_m) for w in windows]
    return np.concatenate(out) if out else np.zeros(0)


def _window_energy(times_s: np.ndarray, accel: np.ndarray, windows: list[_Window], t_launch: float,
                   t_end: float) -> float:
    """Sum over run windows of 1/2 integral a^2 dt (m^2/s^3); launch to ``t_end`` when there are no windows."""
    if not windows:
        return trapezoid_energy(times_s, accel, t_launch, t_end)
    return float(sum(trapezoid_energy(times_s, accel, w.t0, w.t1) for w in windows))


def vehicle_breaches(flown: FlightLog, t_launch: float) -> tuple[int | None, str]:
    """Breaches the vehicle reported during the flight, and from what: the rise of FENCE_STATUS.breach_count from
    the last report before the launch (else the first) to the last report, or the breach STATUSTEXTs after the
    launch when it sent no FENCE_STATUS; (None, "") when it sent neither."""
    reports = flown.fence_reports
    if reports:
        before = [r for r in reports if r.time_s <= t_launch]
        base = (before[-1] if before else reports[0]).breach_count
        return max(r.breach_count for r in reports) - base, "FENCE_STATUS"
    texts = [t for t in flown.status_texts if t.text in BREACH_TEXTS and not t.time_s < t_launch]
    return (len(texts), "STATUSTEXT") if texts else (None, "")


def fence_flight(plan: PlannedFlight, flown: FlightLog, t_launch: float) -> FenceFlight | None:
    """The flown track from the launch against ``plan.fence`` (None without one)."""
    if not plan.fence:
        return None
    after = flown.position_time_s >= t_launch
    track = flown.position_enu_m[after, :2]
    times = flown.position_time_s[after]
    clearances = tuple((zone.describe(), float(np.min(clearance(zone, track))) if len(track) else math.nan)
                       for zone in plan.fence)
    outside = breached(plan.fence, track, inclusion_union=plan.fence_inclusion_union)
    steps = np.diff(times, append=times[-1]) if len(times) else np.zeros(0)
    excursions = int(np.count_nonzero(outside[1:] & ~outside[:-1]) + (1 if outside.size and outside[0] else 0))
    count, source = vehicle_breaches(flown, t_launch)
    return FenceFlight(clearances_m=clearances, samples_outside=int(np.count_nonzero(outside)),
                       time_outside_s=float(np.sum(steps[outside])), excursions=excursions,
                       vehicle_breaches=count, vehicle_source=source)


def flight_metrics(plan: PlannedFlight, flown: FlightLog) -> FlightReport:
    """Measure ``flown`` against ``plan`` (definitions in the module docstring).

    Raises FlightError when the log has no position samples or the vehicle never launched.
    """
    if flown.position_time_s.size < 2:
        raise FlightError("the flight log has no track (fewer than 2 position samples)")
    t_launch = flown.launch_time_s
    if not math.isfinite(t_launch):
        raise FlightError("the vehicle never moved: no launch in the flight log")
    results, _ = _waypoint_results(plan, flown, t_launch)
    windows = _run_windows(plan, flown, t_launch, results)
    xtrack = _cross_track(plan, flown, windows)
    total = results[-1].flown_arrival_s if results else math.nan
    t_end = t_launch + total
    energy_roll = _window_energy(flown.attitude_time_s, accel_from_roll(flown.roll_rad), windows,
                                 t_launch, t_end)
    energy_track = _window_energy(flown.position_time_s,
                                  accel_from_track(flown.position_time_s, flown.ground_velocity_m_s),
                                  windows, t_launch, t_end)
    use_roll = flown.attitude_time_s.size >= 2
    return FlightReport(
        label=plan.label, waypoints=tuple(results),
        cross_track_rms_m=float(np.sqrt(np.mean(xtrack**2))) if xtrack.size else math.nan,
        cross_track_max_m=float(xtrack.max()) if xtrack.size else math.nan,
        planned_total_time_s=plan.planned_total_time_s, flown_total_time_s=total,
        planned_energy=plan.planned_energy,
        flown_energy=energy_roll if use_roll else energy_track,
        energy_source=ENERGY_FROM_ATTITUDE if use_roll else ENERGY_FROM_TRACK,
        flown_energy_from_track=energy_track,
        mission_complete=flown.complete, end_reason=flown.end_reason,
        samples=int(flown.position_time_s.size), wall_time_s=flown.wall_time_s,
        fence=fence_flight(plan, flown, t_launch),
    )
