"""Fence zones: signed distances and their derivatives (finite differences), validation, the kernel's PHR terms
against a dense reference, optima against IPOPT, and the plans they shape."""
import dataclasses
import math

import numpy as np
import pytest

from solver import WaypointProblem, solve
from solver import zone_kernels as zk
from solver.scenarios import random_fenced_problem, scenario2, segment_time_window
from solver.warm_start import geometric_warm_start
from solver.model import rollout
from solver.zones import CircleZone, PolygonZone, constraint_value, pack_zones

SQUARE = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]])
TRIANGLE = np.array([[0.0, 0.0], [120.0, 10.0], [40.0, 90.0]])
L_SHAPE = np.array([[0.0, 0.0], [200.0, 0.0], [200.0, 60.0], [60.0, 60.0], [60.0, 200.0], [0.0, 200.0]])
STAR = np.array([[50.0 * (2 - i % 2) * math.cos(i * math.pi / 5), 50.0 * (2 - i % 2) * math.sin(i * math.pi / 5)]
                 for i in range(10)])
POLYGONS = {"square": SQUARE, "triangle": TRIANGLE, "L": L_SHAPE, "star": STAR, "L clockwise": L_SHAPE[::-1]}


def _kernel(zone, p):
    params, offsets, vertices = pack_zones([zone])
    return np.array(zk.zone_constraint(params, offsets, vertices, 0, float(p[0]), float(p[1])))


def _features(vertices, p):
    """(nearest, second-nearest distinct boundary point distances) from p: a kink lies where they are equal."""
    a, b = vertices, np.roll(vertices, -1, axis=0)
    e = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, e) / np.einsum("ij,ij->i", e, e), 0.0, 1.0)
    q = a + t[:, None] * e
    d = np.hypot(*(p - q).T)
    best = int(np.argmin(d))
    others = [d[i] for i in range(len(d)) if np.hypot(*(q[i] - q[best])) > 1e-6]
    return d[best], min(others)


def _sample_points(vertices, rng, count):
    lo, hi = vertices.min(axis=0) - 60.0, vertices.max(axis=0) + 60.0
    points = []
    while len(points) < count:
        p = rng.uniform(lo, hi)
        nearest, second = _features(vertices, p)
        if nearest > 0.5 and second - nearest > 0.5:  # away from the boundary and the kinks
            points.append(p)
    return points


@pytest.mark.parametrize("name", list(POLYGONS))
@pytest.mark.parametrize("inclusion", [True, False])
def test_polygon_constraint_value_and_derivatives_match_finite_differences(name, inclusion):
    zone = PolygonZone(POLYGONS[name], inclusion=inclusion, margin_m=7.0)
    rng = np.random.default_rng(len(name))
    inside = outside = vertex_regions = 0
    for p in _sample_points(zone.vertices, rng, 40):
        g, gx, gy, gxx, gxy, gyy = _kernel(zone, p)
        # The value is the independent numpy reference's (crossing number + point-to-segment distances).
        assert g == pytest.approx(constraint_value(zone, p), abs=1e-9)
        inside += zone.contains(p)
        outside += not zone.contains(p)
        eps = 1e-5
        fd_grad = np.array([(_kernel(zone, p + e)[0] - _kernel(zone, p - e)[0]) / (2 * eps)
                            for e in np.eye(2) * eps])
        np.testing.assert_allclose([gx, gy], fd_grad, atol=1e-6)
        assert math.hypot(gx, gy) == pytest.approx(1.0)
        h = 1e-4
        fd_hess = np.array([(_kernel(zone, p + e)[1:3] - _kernel(zone, p - e)[1:3]) / (2 * h) for e in np.eye(2) * h])
        np.testing.assert_allclose([[gxx, gxy], [gxy, gyy]], fd_hess, atol=1e-6)
        vertex_regions += abs(gxx) + abs(gyy) > 0
    assert inside and outside and vertex_regions  # every kind of region was exercised


@pytest.mark.parametrize("inclusion", [True, False])
def test_circle_constraint_value_and_derivatives_match_finite_differences(inclusion):
    zone = CircleZone((30.0, -20.0), 45.0, inclusion=inclusion, margin_m=5.0)
    rng = np.random.default_rng(2)
    for p in rng.uniform(-80, 120, (30, 2)):
        if abs(np.hypot(*(p - zone.center)) - 45.0) < 0.5:
            continue
        g, gx, gy, gxx, gxy, gyy = _kernel(zone, p)
        assert g == pytest.approx(constraint_value(zone, p), abs=1e-9)
        eps = 1e-5
        fd = np.array([(_kernel(zone, p + e)[0] - _kernel(zone, p - e)[0]) / (2 * eps) for e in np.eye(2) * eps])
        np.testing.assert_allclose([gx, gy], fd, atol=1e-6)
        h = 1e-4
        fd_hess = np.array([(_kernel(zone, p + e)[1:3] - _kernel(zone, p - e)[1:3]) / (2 * h) for e in np.eye(2) * h])
        np.testing.assert_allclose([[gxx, gxy], [gxy, gyy]], fd_hess, atol=1e-6)


def test_the_kinks_and_the_boundary_give_finite_unit_gradients():
    zone = PolygonZone(L_SHAPE, inclusion=True)
    # On the medial axis of the inner corner, on an edge, on a vertex, and at a circle's centre.
    for p in [(30.0, 30.0), (100.0, 0.0), (60.0, 60.0), (200.0, 60.0)]:
        g, gx, gy, *hess = _kernel(zone, p)
        assert np.all(np.isfinite([g, gx, gy, *hess])) and math.hypot(gx, gy) == pytest.approx(1.0)
    g, gx, gy, *hess = _kernel(CircleZone((0.0, 0.0), 10.0, inclusion=False), (0.0, 0.0))
    assert g == pytest.approx(10.0) and np.all(np.isfinite([gx, gy, *hess]))
    # On an edge the gradient is the outward normal (inclusion: +, so the constraint grows outward).
    np.testing.assert_allclose(_kernel(zone, (100.0, 0.0))[1:3], [0.0, -1.0], atol=1e-12)


def test_orientation_does_not_matter():
    rng = np.random.default_rng(8)
    ccw, cw = PolygonZone(L_SHAPE, True, 3.0), PolygonZone(L_SHAPE[::-1], True, 3.0)
    for p in rng.uniform(-50, 250, (50, 2)):
        np.testing.assert_allclose(_kernel(ccw, p), _kernel(cw, p), atol=1e-12)


@pytest.mark.parametrize("vertices, words", [
    ([[0, 0], [1, 1]], "at least 3 vertices"),
    ([[0, 0], [10, 0], [20, 0]], "zero area"),
    ([[0, 0], [10, 0], [10, 0], [0, 10]], "zero-length edge"),
    ([[0, 0], [10, 10], [10, 0], [0, 10]], "self-intersecting"),
    ([[0, 0], [10, 0], [float("nan"), 5]], "finite"),
])
def test_bad_polygons_are_refused(vertices, words):
    with pytest.raises(ValueError, match=words):
        PolygonZone(np.array(vertices, dtype=float), inclusion=True)


def test_bad_circles_and_margins_are_refused():
    with pytest.raises(ValueError, match="radius_m"):
        CircleZone((0.0, 0.0), 0.0, inclusion=False)
    with pytest.raises(ValueError, match="margin_m"):
        CircleZone((0.0, 0.0), 5.0, inclusion=False, margin_m=-1.0)
    with pytest.raises(ValueError, match="margin_m"):
        PolygonZone(SQUARE, inclusion=True, margin_m=float("inf"))


BASE = dict(start=(0.0, 0.0, 0.0), target=(800.0, 0.0, 0.0), segment_time_guess_s=30.0,
            segment_time_bounds_s=(26.7, 60.0), nodes_per_segment=150)


def test_points_that_break_a_zone_are_refused_naming_point_and_zone():
    fence = PolygonZone([[-100, -200], [1000, -200], [1000, 200], [-100, 200]], inclusion=True, margin_m=10.0)
    with pytest.raises(ValueError) as info:
        WaypointProblem(**{**BASE, "segment_time_bounds_s": (5.0, 60.0)}, waypoints=[(400.0, 0.0)],
                        zones=(fence, CircleZone((400.0, 5.0), 30.0, inclusion=False)))
    assert "waypoints[0]" in str(info.value) and "zones[1]" in str(info.value)
    with pytest.raises(ValueError, match=r"target .* outside zones\[0\]"):
        WaypointProblem(**{**BASE, "target": (995.0, 0.0, 0.0)}, zones=(fence,))
    with pytest.raises(ValueError, match=r"start .* zones\[0\]"):
        WaypointProblem(**{**BASE, "start": (-95.0, 0.0, 0.0)}, zones=(fence,))
    with pytest.raises(ValueError, match="zones"):
        WaypointProblem(**BASE, zones=("not a zone",))
    # A margin that a point keeps is fine, and so is a narrow fence that only forces a tight turn.
    WaypointProblem(**BASE, zones=(fence,))


def test_a_drawn_leg_through_a_no_fly_circle_goes_around_it_with_the_margin():
    circle = CircleZone((400.0, 10.0), 100.0, inclusion=False, margin_m=20.0)
    p = WaypointProblem(**BASE, zones=(circle,))
    warm = geometric_warm_start(p)
    flown = rollout(p.start_array, warm.controls, warm.segment_times, p.nodes_per_segment, p.speed_m_s)
    assert np.min(np.hypot(*(flown[:, :2] - circle.center).T)) > 120.0  # the guess already detours
    sol = solve(p)
    assert sol.converged, sol.status
    assert sol.zone_violation_m <= 1e-3
    distance = np.hypot(*(sol.states[:, :2] - circle.center).T)
    assert distance.min() >= 120.0 - 1e-3
    assert distance.min() < 121.0  # the margin is active: it hugs it, no wider
    assert np.all(sol.states[:, 1] <= 1e-9)  # around the shorter (south) side: the centre is north of the leg
    assert sol.history[-1].zone_violation_m == pytest.approx(sol.zone_violation_m, abs=1e-9)
    assert sol.history[0].zone_violation_m >= 0.0
    # The other side is a fence-respecting local optimum too, and costs more.
    other = geometric_warm_start(p, flip=True)
    from solver.api import CpddpOptions, _cpddp_attempt
    north = _cpddp_attempt(p, other.controls, other.segment_times, CpddpOptions(), None)
    assert north.converged and np.max(north.states[:, 1]) > 100.0 and north.cost > sol.cost


def test_the_paper_methods_refuse_zones():
    p = WaypointProblem(**BASE, zones=(CircleZone((400.0, 10.0), 50.0, inclusion=False),))
    with pytest.raises(ValueError, match="zones"):
        solve(p, method="cpddp-paper")
    with pytest.raises(ValueError, match="zones"):
        solve(p, method="cddp")


def test_an_infeasible_fence_ends_unconverged_saying_so():
    """Heading east at the centre of a 35 m (40 m less a 5 m margin) inclusion circle with a 30 m turn radius:
    every path leaves it, but no point is outside, so nothing refuses it up front."""
    p = WaypointProblem(start=(0.0, 0.0, 0.0), target=(0.0, 10.0, math.pi), segment_time_guess_s=12.0,
                        segment_time_bounds_s=(10.0, 14.0), nodes_per_segment=60,
                        zones=(CircleZone((0.0, 0.0), 40.0, inclusion=True, margin_m=5.0),))
    sol = solve(p)
    assert not sol.converged
    assert "zone" in sol.status
    assert sol.zone_violation_m > 1.0
    assert np.all(np.isfinite(sol.states))


def test_phr_term_derivatives_match_finite_differences_of_the_merit():
    """evaluate_zones' PHR sum at one node, against the gradient/Hessian the backward pass adds."""
    zones = [PolygonZone(L_SHAPE, inclusion=True, margin_m=10.0), CircleZone((120.0, 30.0), 15.0, False, 5.0)]
    params, offsets, vertices = pack_zones(zones)
    rng = np.random.default_rng(1)
    mu = 7.0
    for p in [(20.0, 120.0), (105.0, 31.0), (190.0, 40.0), (8.0, 15.0)]:
        lam = np.zeros((2, 2))
        lam[1] = rng.uniform(0.0, 3.0, 2)

        def merit(q):
            states = np.array([[0.0, 0.0, 0.0], [q[0], q[1], 0.0]])
            ref = np.zeros((2, 2, 3))
            ref[:, :, 2] = np.inf
            return zk.evaluate_zones(states, params, offsets, vertices, lam, mu, ref, np.zeros((2, 2)))[0]

        grad, hess = np.zeros(2), np.zeros((2, 2))
        for z in range(2):
            g, gx, gy, gxx, gxy, gyy = zk.zone_constraint(params, offsets, vertices, z, *p)
            shifted = lam[1, z] + mu * g
            if shifted > 0:
                grad += shifted * np.array([gx, gy])
                hess += mu * np.outer([gx, gy], [gx, gy]) + shifted * np.array([[gxx, gxy], [gxy, gyy]])
        eps = 1e-5
        p = np.array(p)
        fd = np.array([(merit(p + e) - merit(p - e)) / (2 * eps) for e in np.eye(2) * eps])
        np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-6)
        h = 1e-3
        fd_h = np.array([[(merit(p + a + b) - merit(p + a - b) - merit(p - a + b) + merit(p - a - b)) / (4 * h * h)
                          for b in np.eye(2) * h] for a in np.eye(2) * h])
        np.testing.assert_allclose(hess, fd_h, rtol=1e-4, atol=1e-4)


def test_the_lipschitz_skip_changes_nothing():
    """evaluate_zones skips nodes that cannot be active; its sum and violation equal a full evaluation."""
    p = random_fenced_problem(np.random.default_rng(12))
    params, offsets, vertices = p.zone_arrays
    warm = geometric_warm_start(p)
    states = rollout(p.start_array, warm.controls, warm.segment_times, p.nodes_per_segment, p.speed_m_s)
    rng = np.random.default_rng(0)
    lam = np.where(rng.uniform(size=(len(states), p.num_zones)) < 0.1, rng.uniform(0, 5, (len(states), p.num_zones)), 0.0)
    ref = np.zeros((len(states), p.num_zones, 3))
    ref[:, :, 2] = np.inf
    g = np.zeros((len(states), p.num_zones))
    zk.evaluate_zones(states, params, offsets, vertices, lam, 10.0, ref, g)  # fills the references
    moved = states.copy()
    moved[:, :2] += rng.normal(0.0, 3.0, (len(states), 2))
    skipped = zk.evaluate_zones(moved, params, offsets, vertices, lam, 10.0, ref, g)
    exact = np.array([[zk.zone_constraint(params, offsets, vertices, z, x, y)[0] for z in range(p.num_zones)]
                      for x, y in moved[:, :2]])
    shifted = np.maximum(0.0, lam[1:] + 10.0 * exact[1:])
    assert skipped[0] == pytest.approx(np.sum((shifted**2 - lam[1:] ** 2) / 20.0), rel=1e-12, abs=1e-12)
    assert skipped[1] == pytest.approx(max(0.0, exact[1:].max()), abs=1e-12)
    assert np.all(g[1:] >= exact[1:] - 1e-9)  # bounds where skipped, exact values elsewhere


def test_backward_pass_with_zones_matches_the_dense_reference():
    from tests.solver.test_cpddp import _check_backward_pass_against_dense  # noqa: PLC0415

    fence = [(-40.0, -40.0), (200.0, -40.0), (200.0, 150.0), (480.0, 150.0), (480.0, 500.0), (-40.0, 500.0)]
    p = dataclasses.replace(scenario2(), zones=(CircleZone((225.0, 215.0), 20.0, inclusion=False, margin_m=5.0),
                                                PolygonZone(fence, inclusion=True, margin_m=5.0)))
    rng = np.random.default_rng(3)
    zone_lam = np.where(rng.uniform(size=(p.num_steps + 1, 2)) < 0.3, rng.uniform(0.0, 4.0, (p.num_steps + 1, 2)), 0.0)
    zone_mu = 0.05  # small, so that many node-zone terms are active with these multipliers
    states = _check_backward_pass_against_dense(p, zone_lam, zone_mu)
    # The zone terms were really exercised: many node-zone terms are active, for both zones.
    params, offsets, vertices = p.zone_arrays
    g = np.array([[zk.zone_constraint(params, offsets, vertices, z, x, y)[0] for z in range(2)] for x, y in states[:, :2]])
    active = zone_lam[1:] + zone_mu * g[1:] > 0
    assert np.all(active.sum(axis=0) > 5)


SURVEY = [(0.0, 0.0), (300.0, 0.0), (300.0, 40.0), (0.0, 40.0), (0.0, 80.0), (150.0, 80.0), (150.0, 120.0),
          (0.0, 120.0), (0.0, 160.0), (150.0, 160.0)]
L_FENCE = [[-35.0, -35.0], [335.0, -35.0], [335.0, 75.0], [185.0, 75.0], [185.0, 195.0], [-35.0, 195.0]]


def survey_problem(margin_m=10.0):
    """A lawnmower survey in an L: two 300 m lines, then three 150 m lines in the upper arm, 40 m apart (less
    than the 60 m turn diameter, so every hairpin is a bulb turn), the fence 35 m beyond the line ends."""
    bounds, guesses = [], []
    for a, b in zip(SURVEY[:-1], SURVEY[1:]):
        lo, hi = segment_time_window(a, b, 30.0, 30.0, None, 6.0)
        bounds.append((lo, hi))
        guesses.append(min(1.1 * lo + 3.0, hi))
    return WaypointProblem(start=(*SURVEY[0], 0.0), target=(*SURVEY[-1], 0.0), waypoints=SURVEY[1:-1],
                           segment_time_guess_s=guesses, segment_time_bounds_s=bounds, nodes_per_segment=60,
                           time_weight=20.0, zones=(PolygonZone(L_FENCE, inclusion=True, margin_m=margin_m),))


def test_a_hairpin_survey_in_a_tight_l_shaped_fence_stays_inside():
    """Every node keeps the 10 m margin, and so does the path between nodes (densified to 1 m) up to the
    chord error of a step (the ground station decimates the path afterwards)."""
    p = survey_problem()
    fence = p.zones[0]
    sol = solve(p)
    assert sol.converged, sol.status
    assert sol.max_waypoint_error_m < 0.01
    g_nodes = np.array([constraint_value(fence, q) for q in sol.states[1:, :2]])
    assert g_nodes.max() <= 1e-3  # every node at least 10 m (less 1 mm) inside
    assert g_nodes.max() > -1.0  # the fence is what shaped the bulb turns
    dense = []
    for a, b in zip(sol.states[:-1, :2], sol.states[1:, :2]):
        count = max(1, int(np.ceil(np.hypot(*(b - a)))))
        dense.extend(a + (b - a) * t for t in np.arange(count) / count)
    g_dense = np.array([constraint_value(fence, q) for q in dense])
    assert g_dense.max() <= 0.1  # straight chords between nodes: no more than 0.1 m into the margin
    # Without the fence the same survey swings wider than the fence allows.
    free = solve(dataclasses.replace(p, zones=()))
    assert max(constraint_value(fence, q) for q in free.states[1:, :2]) > 1.0


casadi = pytest.importorskip("casadi")
from solver.ipopt_reference import IpoptReference  # noqa: E402


@pytest.mark.parametrize("seed", range(6))
def test_random_fenced_problems_reach_the_ipopt_optimum(seed):
    p = random_fenced_problem(np.random.default_rng(500 + seed), max_waypoints=3, nodes_per_segment=30)
    assert p is not None
    sol = solve(p)
    assert sol.converged, sol.status
    assert sol.zone_violation_m <= 1e-3 and sol.max_waypoint_error_m < 0.01
    warm = geometric_warm_start(p)
    ref = IpoptReference(p).solve(warm.controls, warm.segment_times)
    assert ref.converged and ref.zone_violation_m < 1e-6
    assert abs(sol.cost - ref.cost) <= 1e-4 * ref.cost
    np.testing.assert_allclose(sol.segment_times, ref.segment_times, atol=0.02)


def test_the_guess_path_keeps_inside_the_fence_and_clear_of_exclusions():
    """The spline bulges at the survey's hairpins; its samples are pushed back to the clearance inside."""
    from solver.warm_start import DEFAULT_CLEARANCE_M, guess_path, spline_path

    p = survey_problem()
    fence = p.zones[0]
    raw = spline_path(p)
    assert max(constraint_value(fence, q) for q in raw) > 0.0  # the plain spline leaves the 10 m margin
    path, ends = guess_path(p)
    assert max(constraint_value(fence, q) for q in path) <= -DEFAULT_CLEARANCE_M + 0.5
    np.testing.assert_allclose(path[ends], p.segment_endpoints[1:], atol=1e-9)  # knots stay where they are


@pytest.mark.parametrize("flip", [False, True])
def test_the_warm_start_detours_around_a_no_fly_polygon_on_either_side(flip):
    square = PolygonZone([[350.0, -60.0], [450.0, -60.0], [450.0, 40.0], [350.0, 40.0]], inclusion=False,
                         margin_m=10.0)
    p = WaypointProblem(**BASE, zones=(square,))
    from solver.warm_start import detour_knots

    knots, ends = detour_knots(p, flip=flip)
    assert len(knots) > 2 and ends.tolist() == [len(knots) - 1]
    inner = knots[1:-1]
    # Shorter side first: the square reaches 40 m north but 60 m south of the leg, so north it goes.
    assert np.all(inner[:, 1] > 40.0) if not flip else np.all(inner[:, 1] < -60.0)
    warm = geometric_warm_start(p, flip=flip)
    flown = rollout(p.start_array, warm.controls, warm.segment_times, p.nodes_per_segment, p.speed_m_s)
    assert max(constraint_value(square, q) for q in flown[:, :2]) < 0.0  # the guess respects the zone
    sol = solve(p)
    assert sol.converged and sol.zone_violation_m <= 1e-3
