"""From solved runs back to a mission the autopilot flies: the timed mission.

The timed mission is the original mission with, per optimized run:

* a DO_CHANGE_SPEED (airspeed = the planned speed) at the start of the run, after the original items that
  precede its first leg, unless the mission's own item right there already sets that airspeed (speed items
  never stack, so a timed mission planned again gets no second one);
* each leg's dense optimized path decimated into inserted NAV_WAYPOINT items, curvature-adaptively:
  Douglas-Peucker on the leg's dense nodes (each kept chord's farthest dense point, measured to the chord
  *segment*, must lie within the tolerance, else the chord is split there). Every dense point is then within
  the tolerance of the polyline, curved parts get many items and straight parts none. The tolerance applied
  is ``tolerance_m - DEGE7_ROUNDING_M`` so that the degE7 rounding of the inserted positions cannot break it.
  With a fence, every chord must also keep each zone's margin, or the clearance of the dense points it
  replaces where that is less (``keep_fence``): a chord that cuts a corner the fence holds the path around is
  split at its dense point farthest from it, so decimation keeps points where the fence needs them. Two
  neighbouring nodes are the solver's own straight step and are never split;
* the original waypoint ending each leg, at its own position;
* for PX4, after a run that ends before a loiter, land, RTL or the mission's end, a run-out waypoint at the
  run's soft terminal target (``PlannedRun.run_out``), so that the vehicle flies through the last waypoint.

Every item is emitted as the options' autopilot stores it (``Autopilot.storable_mission``): the saved file is
then exactly what the vehicle holds and a download returns. For ArduPlane that means frames read back as
GLOBAL / GLOBAL_RELATIVE_ALT, no hold time or yaw on a waypoint (0, not NaN), integer radii and altitudes on a
centimetre; for PX4, the ``_INT`` frames and yaws in [0, 360). An item the autopilot refuses is a
PlanningError naming it; so is a DO_JUMP that repeats forever on PX4 (it stores the count unsigned: -1 would
read back 0 and the loop would not run).

Inserted waypoints: the frame of the waypoint they lead to, altitude interpolated by path length between the
leg's original altitudes (held at the leg end's altitude when the start's altitude is not known in that frame),
hold 0, pass-by 0, no yaw request. Acceptance (ArduPlane only; ``acceptance``): with ``anticipate_turns`` (the
default) each inserted waypoint gets a turn radius of look-ahead, short of the waypoint after the next, the
run's own waypoints whose param2 is 0 (the autopilot's default: up to 90 m early) a turn radius short of the
next waypoint, its first and last a few metres; a waypoint's own radius is kept. PX4's fixed wing ignores
param2; it is 0 there.

Every other item is kept, in order; DO_JUMP targets (param1) are renumbered to the new sequence numbers of the
items they pointed at (a jump to a run's waypoint lands on that waypoint, not on the items inserted before it,
which belong to the approach from the run's start). The schedule is ``gcs_planner.planning.schedule``'s walk.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_planner.missions import Mission, MissionFileError, MissionItem, PlanInfo, first_number_in_file, write_mission
from gcs_planner.planning.acceptance import acceptance_radii_m
from gcs_planner.planning.decimation import douglas_peucker_thresholds, keep_fence
from gcs_planner.planning.errors import PlanningError
from gcs_planner.planning.geodesy import items_xy, xy_to_geodetic
from gcs_planner.planning.options import DEFAULT_TOLERANCE_M
from gcs_planner.planning.runs import DO_JUMP, MissionRoute, PlannedRun, is_navigation
from gcs_planner.planning.schedule import ItemTiming, ScheduleRow, walk_schedule, write_schedule_csv
from mavlink_mission.autopilots import Autopilot, ItemRefused

if TYPE_CHECKING:
    from solver import Solution

DEGE7_ROUNDING_M = 0.01
"""Bound on the horizontal shift (m) from rounding a position to degE7 (half a unit is <= 5.6 mm)."""

__all__ = ["ScheduleRow", "TimedMission", "build_timed_mission", "schedule_path", "write_timed_mission"]
@dataclass
class TimedMission:
    """The timed mission, its schedule and how it was made.

    ``schedule``: one row per item (same order), its first visit; ``visits``: every visit in flight order
    (DO_JUMP loops unrolled); ``notes``: what the schedule could not cover (a loop forever). ``new_seq``:
    original item index -> seq in the timed mission. ``tolerance_m``: the decimation tolerance;
    ``autopilot``: the autopilot it was made for; ``endless``: why the mission never ends (a LOITER_UNLIM, a
    DO_JUMP forever: it is then flown and scheduled for its first pass), None if it ends; ``wind_m_s``: the
    steady wind (east, north m/s) it was planned for: the schedule is ground time in that wind. ``run_paths``:
    per run, the polyline the timed mission tells the vehicle to fly (ENU m, from the items' degE7 positions):
    the run's start, then each of its waypoints, inserted and own, and its run-out waypoint if any.
    """

    mission: Mission
    schedule: list[ScheduleRow]
    new_seq: dict[int, int] = field(default_factory=dict)
    tolerance_m: float = DEFAULT_TOLERANCE_M
    visits: list[ScheduleRow] = field(default_factory=list)
    notes: tuple[str, ...] = ()
    autopilot: str = "ardupilot"
    endless: str | None = None
    wind_m_s: tuple[float, float] = (0.0, 0.0)
    run_paths: tuple[np.ndarray, ...] = ()
    item_budget: int | None = None
    requested_tolerance_m: float | None = None

    @property
    def wire_items(self) -> int:
        """Items the vehicle stores for this mission: its items, and ArduPilot's home at seq 0."""
        from mavlink_mission.autopilots import autopilot_named

        return len(self.mission.items) + (1 if autopilot_named(self.autopilot).home_at_seq0 else 0)

    @property
    def tolerance_loosened(self) -> bool:
        """The tolerance was loosened to fit the item budget (``requested_tolerance_m`` was asked for)."""
        return self.requested_tolerance_m is not None and self.tolerance_m > self.requested_tolerance_m

    @property
    def inserted_waypoints(self) -> int:
        """Number of NAV_WAYPOINT items inserted from the optimized path."""
        return sum(1 for row, item in zip(self.schedule, self.mission.items)
                   if row.original_seq is None and item.command == mavlink2.MAV_CMD_NAV_WAYPOINT)

    @property
    def inserted_speed_items(self) -> int:
        """Number of DO_CHANGE_SPEED items inserted (one per optimized run that the mission did not already start
        with its own)."""
        return sum(1 for row, item in zip(self.schedule, self.mission.items)
                   if row.original_seq is None and item.command == mavlink2.MAV_CMD_DO_CHANGE_SPEED)

    @property
    def planned_end_s(self) -> float | None:
        """The latest planned time of any visit (s), None if no item has one."""
        times = [row.planned_time_s for row in self.visits if row.planned_time_s is not None]
        return max(times) if times else None

    def write_schedule_csv(self, path: str | Path, first_number: int | None = None,
                           original_first_number: int = 0) -> None:
        """Write every visit as CSV (``schedule.SCHEDULE_COLUMNS``): ``seq`` numbered from ``first_number``
        (default: the timed mission's own numbering), ``original_seq`` from ``original_first_number``."""
        first = self.mission.first_number if first_number is None else first_number
        write_schedule_csv(self.visits, path, first_number=first, original_first_number=original_first_number,
                           wind_m_s=self.wind_m_s)


def schedule_path(output: str | Path) -> Path:
    """Where the schedule of a timed mission written to ``output`` goes: ``<output>.schedule.csv``."""
    output = Path(output)
    return output.with_name(output.name + ".schedule.csv")


# --------------------------------------------------------------------------------------------- items


def speed_item(speed_m_s: float) -> MissionItem:
    """DO_CHANGE_SPEED to airspeed ``speed_m_s`` (throttle unchanged), seq 0 (renumbered later)."""
    return MissionItem(seq=0, frame=mavlink2.MAV_FRAME_MISSION, command=mavlink2.MAV_CMD_DO_CHANGE_SPEED,
                       param1=0.0, param2=float(speed_m_s), param3=-1.0, param4=0.0)


def wire_altitude(alt_m: float) -> float:
    """``alt_m`` rounded to the centimetre: what ArduPilot stores (``Location.alt`` is in cm, AP_Mission
    ``mavlink_int_to_mission_cmd``), and what a file shows as written (42.23, not float32's 42.22999954223633).

    On the wire z is float32; the read-back compares each autopilot's stored form of both sides
    (``mavlink_mission.autopilots``), in which 42.23 and its float32 are the same altitude.
    """
    return round(float(alt_m), 2)


def wire_altitudes(alt_m: np.ndarray) -> list[float]:
    """``wire_altitude`` of each of ``alt_m`` (K,), as floats: the centimetre ``rint(100 z) / 100``, which is
    Python's ``round(z, 2)`` wherever ``100 z`` lies clear of a half centimetre (both are then the double nearest
    the same whole number of centimetres); ``round`` itself for the rest, and for what is not finite or too
    large to hold its centimetres exactly. 70 altitudes: 8 us against 30 us."""
    scaled = np.asarray(alt_m, dtype=float) * 100.0
    out = (np.rint(scaled) / 100.0).tolist()
    with np.errstate(invalid="ignore"):
        clear = (np.abs(scaled - np.floor(scaled) - 0.5) > 1e-6) & (np.abs(scaled) < 2.0**52)
    for k in np.flatnonzero(~clear).tolist():
        out[k] = wire_altitude(float(alt_m[k]))
    return out


def inserted_waypoint(x_e7: int, y_e7: int, alt_m: float, frame: int) -> MissionItem:
    """A pass-through NAV_WAYPOINT (hold 0, fly through, yaw NaN: no request) at latitude/longitude ``x_e7``,
    ``y_e7`` (degE7), its altitude on the centimetre; param2 0 (the autopilot's default: ``acceptance`` sets it
    for ArduPlane)."""
    return MissionItem(seq=0, frame=frame, command=mavlink2.MAV_CMD_NAV_WAYPOINT, param1=0.0, param2=0.0,
                       param3=0.0, param4=math.nan, x=int(x_e7), y=int(y_e7), z=wire_altitude(alt_m))


@dataclass(frozen=True)
class _Leg:
    """The waypoints a leg inserts before its end waypoint, as lists of K: positions (east, north) m, degE7
    latitudes and longitudes, wire altitudes m, node times from the run start s; and the end waypoint's time.
    ``points_m``: the positions as an array (K, 2); ``stored_z_m``: the altitudes as the autopilot stores them
    (``Autopilot.storable_positions``), None where it has no array form or refuses one of the mission's."""

    xy: list[tuple[float, float]]
    points_m: np.ndarray
    x_e7: list[int]
    y_e7: list[int]
    z_m: list[float]
    times_s: list[float]
    end_time_s: float
    stored_z_m: list[float] | None = None


@dataclass(frozen=True)
class _StackedLegs:
    """Every leg of a route's runs, stacked: leg k, (run, leg) ``keys[k]``, is rows ``starts[k]``..``ends[k]``.

    ``points`` (M, 2) ENU m: the dense optimized path, each leg's ends exactly on its start and waypoint;
    ``times_s`` (M,): node times from the run's start; ``fraction`` (M,): arc length along the leg / its length;
    ``z_start_m``/``z_end_m`` (L,): the leg's altitudes at its ends (NaN: unknown in the waypoint's frame).
    """

    keys: list[tuple[int, int]]
    points: np.ndarray
    times_s: np.ndarray
    fraction: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    z_start_m: np.ndarray
    z_end_m: np.ndarray


def _stacked_legs(route: MissionRoute, solutions: Sequence[Solution]) -> _StackedLegs:
    """The legs of ``route``'s runs (their solutions ``solutions``), stacked (see _StackedLegs).

    A run's legs (its items' legs 0..L-1, in order) are its solution's nodes j n..(j + 1) n (n nodes a segment),
    taken at once as an (L, n + 1) block, with each leg's ends then set on its start and waypoint."""
    keys = [(routed.run, routed.leg) for routed in route.items if routed.run is not None]
    dense, times, sizes, z_start, z_end = [], [], [], [], []
    for r, group in itertools.groupby(keys, key=lambda key: key[0]):
        run, solution, legs = route.runs[r], solutions[r], [j for _, j in group]
        count = len(legs)
        if legs != list(range(count)):
            raise ValueError(f"run {r}'s items are its legs {legs}, not 0..{count - 1} in order")
        n = run.problem.nodes_per_segment
        nodes, node_times = solution.states[:count * n + 1, :2], solution.times[:count * n + 1]
        path = np.empty((count, n + 1, 2))
        path[:, 1:n] = nodes[:-1].reshape(count, n, 2)[:, 1:]
        path[0, 0] = run.problem.start_array[:2]
        path[1:, 0] = path[:-1, n] = run.problem.waypoint_array[:count - 1]
        path[-1, n] = run.problem.waypoint_array[count - 1]
        leg_times = np.empty((count, n + 1))
        leg_times[:, :n] = node_times[:-1].reshape(count, n)
        leg_times[:, n] = node_times[n::n]
        dense.append(path.reshape(-1, 2))
        times.append(leg_times.ravel())
        sizes += [n + 1] * count
        for j in range(count):
            start_alt = run.leg_start_alts_m[j]
            z_start.append(math.nan if start_alt is None else start_alt)
            z_end.append(float(route.mission.items[run.waypoint_items[j]].z))
    sizes = np.array(sizes, dtype=np.int64)
    ends = np.cumsum(sizes) - 1
    starts = ends - (sizes - 1)
    points = np.vstack(dense) if dense else np.zeros((0, 2))
    steps = np.hypot(*np.diff(points, axis=0).T) if len(points) > 1 else np.zeros(0)
    steps[ends[:-1]] = 0.0  # no step from one leg's end to the next leg's start
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    leg_of = np.repeat(np.arange(len(keys)), ends - starts + 1)
    along = arc - arc[starts][leg_of]
    length = (arc[ends] - arc[starts])[leg_of]
    fraction = np.divide(along, length, out=np.zeros_like(along), where=length > 0.0)
    return _StackedLegs(keys=keys, points=points, times_s=np.concatenate(times) if times else np.zeros(0),
                        fraction=fraction, starts=starts, ends=ends, z_start_m=np.array(z_start, dtype=float),
                        z_end_m=np.array(z_end, dtype=float))


@dataclass(frozen=True)
class Decimation:
    """A route's legs decimated once for every tolerance from ``base_tolerance_m`` up.

    ``survives`` (M,): for each stacked dense point (``legs``), the largest tolerance (the degE7 margin
    excluded, as Douglas-Peucker is given it) up to which it is kept, inf at each leg's ends, -inf where it is
    not kept even at the base (``douglas_peucker_thresholds``). The item budget counts items from it and builds
    missions at other tolerances without decimating again.
    """

    legs: _StackedLegs
    survives: np.ndarray
    base_tolerance_m: float

    def kept(self, tolerance_m: float) -> np.ndarray:
        """Mask (M,) of the dense points kept at ``tolerance_m`` (>= ``base_tolerance_m``), leg ends included."""
        if tolerance_m < self.base_tolerance_m:
            raise ValueError(f"decimated from {self.base_tolerance_m} m, not {tolerance_m} m")
        return self.survives > tolerance_m - DEGE7_ROUNDING_M

    def inserted_thresholds(self) -> np.ndarray:
        """For each waypoint inserted at the base tolerance, the largest tolerance (as ``tolerance_m`` is given)
        that still inserts it; shape (K,), any order. At a tolerance T the inserted waypoints are those above T
        (fence splits aside)."""
        inner = self.survives.copy()
        inner[self.legs.starts] = inner[self.legs.ends] = -np.inf
        return inner[np.isfinite(inner)] + DEGE7_ROUNDING_M


def decimate(route: MissionRoute, solutions: Sequence[Solution], tolerance_m: float) -> Decimation:
    """The Decimation of ``route``'s legs (``solutions`` its runs' solutions) from ``tolerance_m`` up."""
    legs = _stacked_legs(route, solutions)
    survives = douglas_peucker_thresholds(legs.points, legs.starts, legs.ends, tolerance_m - DEGE7_ROUNDING_M)
    return Decimation(legs=legs, survives=survives, base_tolerance_m=float(tolerance_m))


def _leg_paths(route: MissionRoute, decimation: Decimation, tolerance_m: float
               ) -> tuple[dict[tuple[int, int], _Leg], dict[int, tuple[int, int]]]:
    """Per (run, leg) of ``route``, the inserted waypoints at ``tolerance_m`` (times from the run's start), chords
    keeping the fence; and per run with a run-out, its target's degE7 (lat, lon). All converted in one call."""
    legs = decimation.legs
    if not legs.keys:
        return {}, {}
    keep = decimation.kept(tolerance_m)
    if route.fence:
        for (r, _), start, end in zip(legs.keys, legs.starts, legs.ends):
            margins = [zone.margin_m for zone in route.runs[r].problem.zones]
            kept = keep_fence(legs.points[start:end + 1], np.flatnonzero(keep[start:end + 1]), route.fence, margins)
            keep[start + kept] = True
    keep[legs.starts] = keep[legs.ends] = False
    rows = np.flatnonzero(keep)
    leg_of = np.searchsorted(legs.starts, rows, side="right") - 1
    z_start, z_end = legs.z_start_m[leg_of], legs.z_end_m[leg_of]
    alts = np.where(np.isfinite(z_start) & np.isfinite(z_end), z_start + (z_end - z_start) * legs.fraction[rows],
                    z_end)
    run_outs = [r for r, run in enumerate(route.runs) if run.run_out]
    targets = np.array([route.runs[r].problem.target[:2] for r in run_outs], dtype=float).reshape(-1, 2)
    east = np.concatenate([legs.points[rows, 0], targets[:, 0]])
    north = np.concatenate([legs.points[rows, 1], targets[:, 1]])
    lats, lons = xy_to_geodetic(east, north, route.origin)  # the run-out targets too: one conversion in all
    x_array, y_array = np.rint(lats * 1e7).astype(np.int64), np.rint(lons * 1e7).astype(np.int64)
    x_e7, y_e7 = x_array.tolist(), y_array.tolist()  # degE7 and wire altitudes, all at once
    run_out_e7 = dict(zip(run_outs, zip(x_e7[len(rows):], y_e7[len(rows):])))
    xy = [tuple(p) for p in legs.points[rows].tolist()]
    z_m = wire_altitudes(alts)
    stored_z = route.options.autopilot_model.storable_positions(x_array[:len(rows)], y_array[:len(rows)],
                                                                np.array(z_m, dtype=float))
    stored_z_m = stored_z.tolist() if stored_z is not None else None
    times = legs.times_s[rows].tolist()
    bounds = np.searchsorted(leg_of, np.arange(len(legs.keys) + 1)).tolist()
    points = legs.points[rows]
    paths = {key: _Leg(xy=xy[a:b], points_m=points[a:b], x_e7=x_e7[a:b], y_e7=y_e7[a:b], z_m=z_m[a:b],
                       times_s=times[a:b], end_time_s=float(legs.times_s[end]),
                       stored_z_m=None if stored_z_m is None else stored_z_m[a:b])
             for key, a, b, end in zip(legs.keys, bounds[:-1], bounds[1:], legs.ends)}
    return paths, run_out_e7


def _leg_items(leg: _Leg, template: MissionItem, first_seq: int, radii_m: Sequence[float] | None,
               autopilot: Autopilot, shapes: dict[tuple[int, float], MissionItem | None]
               ) -> tuple[list[MissionItem], bool]:
    """The inserted waypoints of ``leg``: ``template`` (an ``inserted_waypoint``) at each one's position,
    numbered from ``first_seq``, with acceptance radius ``radii_m`` (param2; None: the template's); and whether
    they are already in the form ``autopilot`` stores them.

    They are, where it keeps their positions apart and refuses none of the mission's inserted positions
    (``_Leg.stored_z_m``): each is its shape's stored form (``_stored_shape``: kept in ``shapes`` for the
    mission) at its position. Else they are as built, and ``Autopilot.storable_mission`` stores them with the
    rest, naming the first item refused."""
    seqs = range(first_seq, first_seq + len(leg.z_m))
    radii = [template.param2] * len(leg.z_m) if radii_m is None else radii_m
    if leg.stored_z_m is not None:
        stored = {radius: _stored_shape(template, radius, autopilot, shapes) for radius in set(radii)}
        if None not in stored.values():
            return [stored[radius].with_fields(seq=seq, x=x, y=y, z=z)
                    for seq, x, y, z, radius in zip(seqs, leg.x_e7, leg.y_e7, leg.stored_z_m, radii)], True
    return [template.with_fields(seq=seq, x=x, y=y, z=z, param2=radius)
            for seq, x, y, z, radius in zip(seqs, leg.x_e7, leg.y_e7, leg.z_m, radii)], False


def _stored_shape(template: MissionItem, radius_m: float, autopilot: Autopilot,
                  shapes: dict[tuple[int, float], MissionItem | None]) -> MissionItem | None:
    """The stored form of ``template`` at acceptance radius ``radius_m`` (``Autopilot.stored_shape``), None where
    ``autopilot`` does not keep its position apart or refuses it; remembered in ``shapes`` by frame and radius."""
    key = (template.frame, radius_m)
    if key not in shapes:
        item = template.with_fields(param2=radius_m)
        try:
            shapes[key] = autopilot.stored_shape(item) if autopilot.keeps_position(item) else None
        except ItemRefused:
            shapes[key] = None
    return shapes[key]


def _run_out_item(target_e7: tuple[int, int], last: MissionItem) -> MissionItem:
    """The run-out waypoint after a run's last waypoint ``last``: at the soft terminal target (degE7), its
    altitude."""
    return inserted_waypoint(target_e7[0], target_e7[1], float(last.z), last.frame)


def _speed_item_to_reuse(items: list[MissionItem], timings: list[ItemTiming], route: MissionRoute,
                         run: PlannedRun) -> int | None:
    """The seq of the mission's own DO_CHANGE_SPEED that already sets ``run``'s airspeed just before it (nothing
    but DO items since), to stand for the run's speed item; None if there is none."""
    autopilot = route.options.autopilot_model
    for seq in range(len(items) - 1, -1, -1):
        item = items[seq]
        if item.command == mavlink2.MAV_CMD_DO_CHANGE_SPEED and timings[seq].run is None:
            request = autopilot.speed_request(item)
            same = request is not None and request.airspeed_m_s is not None and \
                abs(request.airspeed_m_s - run.speed_m_s) < 1e-3
            return seq if same else None
        if is_navigation(item) or item.command == DO_JUMP:
            return None
    return None


def _check_inputs(route: MissionRoute, solutions: Sequence[Solution]) -> None:
    runs = route.runs
    if len(runs) != len(solutions):
        raise ValueError(f"{len(runs)} runs but {len(solutions)} solutions")
    for run, solution in zip(runs, solutions):
        expected = (run.problem.num_steps + 1, 3)
        if solution.states.shape != expected:
            raise ValueError(f"solution for items {run.waypoint_items} has states {solution.states.shape}, "
                             f"expected {expected}")


def _next_position_after(route: MissionRoute, index: int) -> tuple[float, float] | None:
    """Where the vehicle flies after original item ``index``: the next item's position, if it has one."""
    for routed in route.items[index + 1:]:
        if routed.navigation:
            return routed.position_xy
    return None


def _run_acceptance(run: PlannedRun, r: int, route: MissionRoute, legs: dict[tuple[int, int], _Leg]
                    ) -> list[tuple[list[float], float]]:
    """Per leg of run ``r``: the acceptance radii (m, whole) of its inserted waypoints and of its own waypoint
    (``acceptance.acceptance_radii_m``; the own one is used where its param2 is 0)."""
    pieces, own, times = [np.asarray(run.problem.start[:2], dtype=float)[None, :]], [], [0.0]
    for j, index in enumerate(run.waypoint_items):
        leg = legs[(r, j)]
        pieces += [leg.points_m, np.asarray(route.items[index].position_xy, dtype=float)[None, :]]
        own += [False] * len(leg.z_m) + [True]
        times += leg.times_s + [leg.end_time_s]
    points = np.concatenate(pieces)
    turn_radius = run.turn_radius_m
    if any(run.problem.wind_m_s):  # the ground track turns at g^2 / a: wider downwind, tighter upwind
        ground = _ground_speeds(points, np.asarray(times))
        turn_radius = ground[1:] ** 2 / run.problem.accel_limit_m_s2
    radii = acceptance_radii_m(points, np.asarray(own), turn_radius,
                               _next_position_after(route, run.target_item)).astype(float).tolist()
    out, k = [], 0
    for j in range(len(run.waypoint_items)):
        n = len(legs[(r, j)].z_m)
        out.append((radii[k:k + n], radii[k + n]))
        k += n + 1
    return out


def _ground_speeds(points: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """Planned ground speed (m/s) at each of ``points`` (P, 2) flown at ``times_s`` (P,): the chord between its
    neighbours over their time difference (one-sided at the ends)."""
    before = np.concatenate([[0], np.arange(len(points) - 1)])
    after = np.concatenate([np.arange(1, len(points)), [len(points) - 1]])
    span = np.hypot(*(points[after] - points[before]).T)
    return span / np.maximum(times_s[after] - times_s[before], 1e-9)


def _refused(exc: ItemRefused, originals: Sequence[int | None], route: MissionRoute, timed_first: int) -> PlanningError:
    seq = exc.seq if exc.seq is not None else 0
    autopilot = route.options.autopilot_model
    original = originals[seq] if seq < len(originals) else None
    what = (f"item {route.mission.number(original)}" if original is not None
            else f"inserted item {seq + timed_first} of the timed mission")
    return PlanningError(f"{what}: {autopilot.label} would refuse it ({exc})",
                         [original] if original is not None else [])


@dataclass
class _Emitted:
    """The timed mission's items in order before renumbering and storage, what the schedule walk needs of each,
    original item index -> seq, per run the seqs of its waypoints (-1 - r: its run-out), and whether each item
    is already in its stored form (``_leg_items``)."""

    items: list[MissionItem] = field(default_factory=list)
    timings: list[ItemTiming] = field(default_factory=list)
    new_seq: dict[int, int] = field(default_factory=dict)
    run_waypoints: dict[int, list[int]] = field(default_factory=dict)
    stored: list[bool] = field(default_factory=list)

    def emit(self, item: MissionItem, timing: ItemTiming, stored: bool = False) -> None:
        if timing.original is not None:
            self.new_seq[timing.original] = len(self.items)
        self.items.append(item)
        self.timings.append(timing)
        self.stored.append(stored)

    def emit_inserted(self, run: int, waypoints: list[MissionItem], leg: _Leg, stored: bool) -> None:
        """A leg's inserted ``waypoints`` (``_leg_items``) of run ``run``, at once."""
        self.run_waypoints.setdefault(run, []).extend(range(len(self.items), len(self.items) + len(waypoints)))
        self.items += waypoints
        self.timings += [ItemTiming(None, run, time_s, xy) for time_s, xy in zip(leg.times_s, leg.xy)]
        self.stored += [stored] * len(waypoints)


def _emit_items(route: MissionRoute, solutions: Sequence[Solution], legs: dict[tuple[int, int], _Leg],
                run_out_e7: dict[int, tuple[int, int]], anticipate: bool) -> _Emitted:
    """Every item of the timed mission, in order (see the module docstring), the runs' waypoints given
    acceptance radii when ``anticipate``."""
    mission, runs = route.mission, route.runs
    autopilot = route.options.autopilot_model
    out = _Emitted()
    items, timings, emit = out.items, out.timings, out.emit
    templates: dict[int, MissionItem] = {}
    shapes: dict[tuple[int, float], MissionItem | None] = {}
    radii = {r: _run_acceptance(run, r, route, legs) for r, run in enumerate(runs)} if anticipate else {}

    for routed, item in zip(route.items, route.stored):
        index = routed.index
        if routed.run is None:
            if item.command == DO_JUMP and autopilot.name == "px4" and mission.items[index].param2 < 0:
                raise PlanningError(f"item {mission.number(index)}: DO_JUMP repeats forever (-1), which PX4 "
                                    "cannot hold (it stores the count unsigned: it would read back 0 and never "
                                    "jump); give a repeat count", [index])
            emit(item, ItemTiming(original=index))
            continue
        r, j = routed.run, routed.leg
        run, solution = runs[r], solutions[r]
        if j == 0:
            reused = _speed_item_to_reuse(items, timings, route, run)
            if reused is None:
                emit(speed_item(run.speed_m_s), ItemTiming(original=None, run=r, run_time_s=0.0))
            else:  # the mission already sets this airspeed right before the run: never stack a second one
                timings[reused] = replace(timings[reused], run=r, run_time_s=0.0)
        leg = legs[(r, j)]
        frame = mission.items[index].frame
        if frame not in templates:
            templates[frame] = inserted_waypoint(0, 0, 0.0, frame)
        inserted_radii, own_radius = radii[r][j] if anticipate else (None, None)
        waypoints, stored = _leg_items(leg, templates[frame], len(items), inserted_radii, autopilot, shapes)
        out.emit_inserted(r, waypoints, leg, stored)
        last = j == run.num_legs - 1
        out.run_waypoints.setdefault(r, []).append(len(items))
        if anticipate and item.param2 == 0.0:  # an own waypoint with its own radius keeps it
            item = item.with_fields(param2=own_radius)
        emit(item, ItemTiming(original=index, run=r, run_time_s=leg.end_time_s, xy=tuple(routed.position_xy),
                              leave_course_rad=run.final_course_rad if last else None))
        if last and run.run_out:
            out.run_waypoints.setdefault(-1 - r, []).append(len(items))  # the run-out: flown, no acceptance
            emit(_run_out_item(run_out_e7[r], mission.items[index]),
                 ItemTiming(original=None, run=r, run_time_s=float(solution.times[-1]),
                            xy=(float(run.problem.target[0]), float(run.problem.target[1])),
                            leave_course_rad=run.final_course_rad))

    return out


def timed_item_count(route: MissionRoute, solutions: Sequence[Solution], tolerance_m: float,
                     decimation: Decimation) -> int:
    """The wire items (``TimedMission.wire_items``) of the timed mission at ``tolerance_m`` without building it:
    the items are laid out, not stored, checked or scheduled (the item budget's count of the fewest items)."""
    legs, run_out_e7 = _leg_paths(route, decimation, tolerance_m)
    count = len(_emit_items(route, solutions, legs, run_out_e7, anticipate=False).items)
    return count + (1 if route.options.autopilot_model.home_at_seq0 else 0)


def build_timed_mission(route: MissionRoute, solutions: Sequence[Solution],
                        tolerance_m: float | None = None, decimation: Decimation | None = None) -> TimedMission:
    """The timed mission of ``route.mission`` given the solutions of its runs (see the module docstring).

    Reads only its inputs: the route says what every item is (as the autopilot stores it), where the vehicle
    flies for it, at what speed and how; the solutions give the runs' paths and times; ``route.options`` the
    tolerance (unless ``tolerance_m`` is given: ``fit_item_budget``), the autopilot and whether waypoints
    anticipate turns. ``decimation``: the legs already decimated from a tolerance at most ``tolerance_m``
    (``decimate``), to build at several tolerances without decimating each time.
    """
    _check_inputs(route, solutions)
    mission, runs, options = route.mission, route.runs, route.options
    autopilot = options.autopilot_model
    tolerance_m = options.tolerance_m if tolerance_m is None else float(tolerance_m)
    if decimation is None:
        decimation = decimate(route, solutions, tolerance_m)
    legs, run_out_e7 = _leg_paths(route, decimation, tolerance_m)
    emitted = _emit_items(route, solutions, legs, run_out_e7,
                          anticipate=options.anticipate_turns and autopilot.uses_item_acceptance)
    items, timings, new_seq, run_waypoints = emitted.items, emitted.timings, emitted.new_seq, emitted.run_waypoints

    originals = [timing.original for timing in timings]
    renumbered = []
    for seq, item in enumerate(items):
        if item.seq != seq:
            item = item.with_fields(seq=seq)
        if item.command == DO_JUMP and originals[seq] is not None:
            target = int(item.param1)
            if target not in new_seq:
                raise PlanningError(f"item {mission.number(originals[seq])}: DO_JUMP target "
                                    f"{mission.number(target)} is not an item", [originals[seq]])
            item = replace(item, param1=float(new_seq[target]))
        renumbered.append(item)
    try:
        stored = autopilot.storable_mission(renumbered, storable=emitted.stored)
    except ItemRefused as exc:
        raise _refused(exc, originals, route, mission.first_number) from None
    info = mission.plan_info or PlanInfo(ground_station="wayfinder", vehicle_type=mavlink2.MAV_TYPE_FIXED_WING)
    wind = (float(options.wind_m_s[0]), float(options.wind_m_s[1]))
    timed = replace(mission, items=stored, plan_info=replace(
        info, planned_wind_m_s=wind,
        firmware_type=autopilot.mav_autopilot if info.firmware_type is None else info.firmware_type))
    timed.source = None
    timed.validate()
    schedule = walk_schedule(stored, timings, route)
    paths = tuple(_run_path(run, [stored[seq] for seq in run_waypoints.get(r, []) + run_waypoints.get(-1 - r, [])])
                  for r, run in enumerate(runs))
    return TimedMission(mission=timed, schedule=schedule.rows, new_seq=new_seq, tolerance_m=tolerance_m,
                        visits=schedule.visits, notes=route.notes + schedule.notes, autopilot=autopilot.name,
                        endless=schedule.endless, wind_m_s=wind, run_paths=paths)


def _run_path(run: PlannedRun, items: Sequence[MissionItem]) -> np.ndarray:
    """The polyline (P, 2) the timed mission flies for ``run``: its start, then ``items``' degE7 positions (m)."""
    return np.vstack([np.asarray(run.problem.start[:2], dtype=float)[None, :], items_xy(items, run.origin)])


def write_timed_mission(timed: TimedMission, path: str | Path, original_first_number: int | None = None) -> Path:
    """Write the timed mission to ``path`` (format by extension) and its schedule beside it; returns the CSV path.

    The schedule numbers ``seq`` as the written file does and ``original_seq`` as the original file did
    (``original_first_number``, default the timed mission's own ``first_number``, which it inherits).
    """
    write_mission(timed.mission, path)
    csv_path = schedule_path(path)
    original = timed.mission.first_number if original_first_number is None else original_first_number
    try:
        timed.write_schedule_csv(csv_path, first_number=first_number_in_file(timed.mission, path),
                                 original_first_number=original)
    except OSError as exc:
        raise MissionFileError(str(csv_path), f"cannot write: {exc.strerror or exc}") from None
    return csv_path
