"""The fence geometry both ends share, against truths computed here another way: a winding-number
point-in-polygon, boundary distances from a dense sampling of the edges, and the px4_fixed_wing.plan fence."""
import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_mission.fence import (
    CIRCLE_EXCLUSION,
    CIRCLE_INCLUSION,
    POLYGON_EXCLUSION,
    POLYGON_INCLUSION,
    RETURN_POINT,
    FenceError,
    breached,
    clearance,
    densify,
    parse_fence,
    polygon_contains,
    polyline_clearance,
    segment_clearance,
    signed_distance,
)
from mavlink_mission.geodesy import EnuOrigin
from mavlink_mission.item import MissionItem
from fence_truth import edge_distances, winding_inside

HOME = EnuOrigin(-35.363261, 149.165230, 584.0)
L_SHAPE = np.array([(0, 0), (300, 0), (300, 100), (100, 100), (100, 300), (0, 300)], dtype=float)


def _item(command, east, north, param1=0.0, frame=mavlink2.MAV_FRAME_GLOBAL):
    lat, lon, _ = HOME.point_to_geodetic(east, north, 0.0)
    return MissionItem(seq=0, frame=frame, command=command, param1=param1, x=int(round(lat * 1e7)),
                       y=int(round(lon * 1e7)), mission_type=mavlink2.MAV_MISSION_TYPE_FENCE)


def l_fence_items():
    items = [_item(POLYGON_INCLUSION, x, y, 6.0) for x, y in L_SHAPE]
    items.append(_item(CIRCLE_EXCLUSION, 50.0, 200.0, 20.0))
    items.append(_item(RETURN_POINT, 50.0, 50.0, frame=mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT))
    return items


def test_items_group_into_zones_as_the_firmwares_read_them():
    fence = parse_fence(l_fence_items())
    assert fence.zones == ((POLYGON_INCLUSION, (0, 1, 2, 3, 4, 5)), (CIRCLE_EXCLUSION, (6,)))
    assert fence.return_point == 7
    polygon, circle = fence.local_zones(HOME)
    assert polygon.inclusion and not circle.inclusion
    np.testing.assert_allclose(polygon.vertices_m, L_SHAPE, atol=0.02)  # degE7 rounding: ~1 cm
    assert circle.radius_m == 20.0 and np.allclose(circle.center_m, (50, 200), atol=0.02)
    assert circle.describe() == "fence zone 2 (exclusion circle, 20 m radius, fence item 6)"
    assert polygon.describe() == "fence zone 1 (inclusion polygon of 6 vertices, fence items 0-5)"


@pytest.mark.parametrize("mutate, item, words", [
    (lambda items: items[:4], 0, "only 4 fence items follow"),
    (lambda items: [items[0], items[1], _item(POLYGON_EXCLUSION, 9, 9, 6.0)] + items[3:], 2, "vertex 3"),
    (lambda items: [_item(POLYGON_INCLUSION, 0, 0, 2.0), _item(POLYGON_INCLUSION, 1, 0, 2.0)], 0, "at least 3"),
    (lambda items: [_item(CIRCLE_INCLUSION, 0, 0, 0.0)], 0, "radius"),
    (lambda items: [_item(mavlink2.MAV_CMD_NAV_WAYPOINT, 0, 0)], 0, "not a fence command"),
    (lambda items: [_item(CIRCLE_INCLUSION, 0, 0, 5.0, frame=mavlink2.MAV_FRAME_LOCAL_NED)], 0, "latitude"),
    (lambda items: items[6:] + items[7:], 2, "second FENCE_RETURN_POINT"),
])
def test_malformed_fences_are_refused_naming_the_item(mutate, item, words):
    with pytest.raises(FenceError) as info:
        parse_fence(mutate(l_fence_items()))
    assert info.value.item == item and words in str(info.value)


def test_containment_and_signed_distance_match_independent_truth():
    zone = parse_fence(l_fence_items()).local_zones(HOME)[0]
    rng = np.random.default_rng(3)
    points = rng.uniform(-50, 350, size=(400, 2))
    inside = polygon_contains(zone.vertices_m, points)
    d = signed_distance(zone, points)
    truth = edge_distances(zone.vertices_m, points)
    for p, got_in, got_d, true_d in zip(points, inside, d, truth):
        assert got_in == winding_inside(zone.vertices_m, p)
        assert abs(abs(got_d) - true_d) < 1e-9
        assert (got_d < 0) == got_in
    assert np.all(clearance(zone, points) == -d)  # inclusion: allowed inside


def test_circle_distance_and_breach_semantics_of_each_firmware():
    a = parse_fence([_item(CIRCLE_INCLUSION, 0, 0, 100.0), _item(CIRCLE_INCLUSION, 150, 0, 100.0),
                     _item(CIRCLE_EXCLUSION, 75, 60, 10.0)]).local_zones(HOME)
    assert signed_distance(a[0], [(30, 40)])[0] == pytest.approx(-50.0, abs=0.02)
    points = [(75, 0), (-50, 0), (75, 60), (400, 0)]
    # ArduPilot: the intersection of the inclusion circles; PX4: their union. Inside the exclusion: both breach.
    assert breached(a, points).tolist() == [False, True, True, True]
    assert breached(a, points, inclusion_union=True).tolist() == [False, False, True, True]


def test_segment_clearance_is_the_gap_to_the_boundary_or_the_depth_across_it():
    polygon, circle = parse_fence(l_fence_items()).local_zones(HOME)
    # a segment along the L's inner corner at 10 m: its closest point is the reflex vertex (100, 100)
    a, b = np.array([110.0, 50.0]), np.array([50.0, 110.0])
    got = segment_clearance(polygon, a, b)
    dense = densify([a, b], 0.001)
    assert got == pytest.approx(float(np.min(clearance(polygon, dense))), abs=1e-3)
    # cutting the reflex corner: the segment leaves the L; its depth is the deepest sampled point
    c, d = np.array([200.0, 50.0]), np.array([50.0, 200.0])
    depth = segment_clearance(polygon, c, d)
    assert depth < 0 and depth == pytest.approx(float(np.min(clearance(polygon, densify([c, d], 0.001)))), abs=0.2)
    # the circle: exact both ways
    assert segment_clearance(circle, (0, 200), (100, 200)) == pytest.approx(-20.0, abs=0.02)
    assert segment_clearance(circle, (0, 230), (100, 230)) == pytest.approx(10.0, abs=0.02)
    assert polyline_clearance(circle, [(0, 230), (100, 230), (100, 210)]) == pytest.approx(
        float(np.min(clearance(circle, densify([(0, 230), (100, 230), (100, 210)], 0.01)))), abs=1e-3)


def test_densify_keeps_the_ends_and_the_spacing():
    out = densify([(0, 0), (10, 0), (10, 2.5)], 1.0)
    assert np.array_equal(out[0], [0, 0]) and np.array_equal(out[-1], [10, 2.5])
    assert np.max(np.hypot(*np.diff(out, axis=0).T)) <= 1.0 + 1e-12
    assert len(out) == 1 + 10 + 3


def test_the_px4_example_mission_fence():
    from gcs_planner.missions import read_mission
    from tests.locations import MISSIONS

    mission = read_mission(MISSIONS / "px4_fixed_wing.plan")
    polygon, circle = parse_fence(mission.fence).local_zones(HOME)
    np.testing.assert_allclose(polygon.vertices_m, [(-400, -250), (1000, -250), (1000, 1100), (-400, 1100)], atol=0.02)
    assert circle.radius_m == 60.0 and not circle.inclusion
    assert not breached((polygon, circle), [(0.0, 0.0)])[0]
    assert breached((polygon, circle), [(420.0, 430.0)])[0]
