"""The geofence geometry (core/mission/fence.py) against independent oracles: pyproj's
azimuthal equidistant projection about home with a winding-number test for polygons,
pyproj's geodesic distance for circles; fence and rally items both ways; the vehicle's
checks of DO_JUMP and camera items (core/mission/plan.py); FENCE_ACTION's choices."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pyproj import Geod, Transformer

from companion.autopilot.state import PARAMS
from companion.params import ParamError
from core.geodesy import ned2geodetic
from core.mission.fence import (
    FenceGeometry,
    GeoItem,
    fence_items,
    inside_polygon,
    rally_from_items,
    rally_items,
    zones_from_items,
)
from core.mission.model import FenceZone, MissionItem, RallyPoint
from core.mission.plan import MissionLimits, build_plan, check_items, make_item

HOME = (51.8935, -8.492, 20.0)  # UCC, as tests/data/missions/qgc4_survey.plan
GEOD = Geod(ellps="WGS84")
AEQD = Transformer.from_crs(
    "EPSG:4326", f"+proj=aeqd +lat_0={HOME[0]} +lon_0={HOME[1]} +ellps=WGS84", always_xy=True
)


def _latlon(north_m, east_m):
    lat, lon, _ = ned2geodetic(north_m, east_m, 0.0, *HOME)
    return float(lat), float(lon)


def _winding(x, y, poly) -> int:
    """Winding number of (x, y) about the polygon (Sunday's algorithm): not ray casting."""
    wn = 0
    for (x1, y1), (x2, y2) in zip(poly, poly[1:] + poly[:1], strict=True):
        side = (x2 - x1) * (y - y1) - (x - x1) * (y2 - y1)
        if y1 <= y < y2 and side > 0:
            wn += 1
        elif y2 <= y < y1 and side < 0:
            wn -= 1
    return wn


def _edge_distance(x, y, poly) -> float:
    best = math.inf
    for (x1, y1), (x2, y2) in zip(poly, poly[1:] + poly[:1], strict=True):
        dx, dy = x2 - x1, y2 - y1
        t = max(0.0, min(1.0, ((x - x1) * dx + (y - y1) * dy) / (dx * dx + dy * dy)))
        best = min(best, math.hypot(x - x1 - t * dx, y - y1 - t * dy))
    return best


# A concave "C" of 400 m, drawn in NED metres then made latitudes and longitudes.
C_SHAPE_NE_M = [(-200, -200), (200, -200), (200, 200), (100, 200), (100, -100), (-100, -100),
                (-100, 200), (-200, 200)]  # fmt: skip


def test_points_in_a_concave_polygon_agree_with_a_winding_number_in_pyproj_aeqd():
    vertices = tuple(_latlon(n, e) for n, e in C_SHAPE_NE_M)
    geometry = FenceGeometry([FenceZone(inclusion=True, vertices=vertices)], HOME)
    aeqd = [AEQD.transform(lon, lat) for lat, lon in vertices]  # (east, north)
    rng = np.random.default_rng(19)
    compared = 0
    for north_m, east_m in rng.uniform(-300, 300, size=(3000, 2)):
        lat, lon = _latlon(north_m, east_m)
        x, y = AEQD.transform(lon, lat)
        if _edge_distance(x, y, aeqd) < 0.05:
            continue  # the two projections differ by millimetres: no verdict on the edge
        expected_inside = _winding(x, y, aeqd) != 0
        assert (geometry.breach(north_m, east_m) == "") == expected_inside, (north_m, east_m)
        compared += 1
    assert compared > 2900


def test_circles_agree_with_the_geodesic_distance_of_pyproj():
    center = _latlon(120.0, -80.0)
    geometry = FenceGeometry([FenceZone(inclusion=True, center=center, radius_m=150.0)], HOME)
    rng = np.random.default_rng(7)
    for north_m, east_m in rng.uniform(-200, 400, size=(2000, 2)):
        lat, lon = _latlon(north_m, east_m)
        _, _, dist_m = GEOD.inv(center[1], center[0], lon, lat)
        if abs(dist_m - 150.0) < 0.05:
            continue
        assert (geometry.breach(north_m, east_m) == "") == (dist_m <= 150.0)


def test_hand_computed_cases_inclusion_is_an_intersection_exclusion_a_hole():
    square = tuple(_latlon(n, e) for n, e in ((-50, -50), (50, -50), (50, 50), (-50, 50)))
    zones = [
        FenceZone(inclusion=True, vertices=square),
        FenceZone(inclusion=True, center=_latlon(0.0, 40.0), radius_m=30.0),  # 10..70 m east
        FenceZone(inclusion=False, center=_latlon(0.0, 25.0), radius_m=5.0),
    ]
    geometry = FenceGeometry(zones, HOME)
    assert geometry.breach(0.0, 15.0) == ""  # in the square and the circle
    assert geometry.breach(0.0, 0.0) == "outside inclusion circle 2"  # the square only
    assert geometry.breach(0.0, 60.0) == "outside inclusion polygon 1"  # the circle only
    assert geometry.breach(0.0, 25.0) == "inside exclusion circle 3"
    assert inside_polygon(0.0, 50.0, [(-50, -50), (50, -50), (50, 50), (-50, 50)])  # an edge


def test_fence_and_rally_items_go_both_ways_and_a_broken_polygon_is_refused():
    zones = (
        FenceZone(inclusion=True, vertices=(_latlon(0, 0), _latlon(10, 0), _latlon(0, 10))),
        FenceZone(inclusion=False, center=_latlon(5, 5), radius_m=2.5),
        FenceZone(
            inclusion=False, vertices=(_latlon(1, 1), _latlon(2, 1), _latlon(2, 2), _latlon(1, 2))
        ),  # fmt: skip
    )
    items = fence_items(zones)
    assert [i.command for i in items] == [5001] * 3 + [5004] + [5002] * 4
    assert [i.seq for i in items] == list(range(8)) and items[4].param1 == 4.0
    assert zones_from_items(items) == zones
    with pytest.raises(ValueError, match="polygon of 3 vertices"):
        zones_from_items(items[:2] + items[3:])
    points = (RallyPoint(lat_deg=HOME[0], lon_deg=HOME[1], alt_m=25.0),)
    assert rally_from_items(rally_items(points)) == points
    with pytest.raises(ValueError, match="vertex count"):
        GeoItem(seq=0, frame=0, command=5001, param1=2.0)


def test_fence_action_takes_only_the_arducopter_actions_this_vehicle_honours():
    spec = PARAMS["FENCE_ACTION"]
    for value in (0, 1, 2, 4):
        assert spec.checked(value) == value
    for value in (3, 5):  # SmartRTL
        with pytest.raises(ParamError, match=r"accepted: 0, 1, 2, 4"):
            spec.checked(value)


def _wp(seq, north_m, east_m):
    lat, lon = _latlon(north_m, east_m)
    return MissionItem(seq=seq, frame=3, command=16, lat_deg=lat, lon_deg=lon, alt_m=10.0)


def test_do_jump_and_camera_items_are_accepted_and_planned():
    limits = MissionLimits()
    jump = make_item(seq=3, frame=2, command=177, param1=1, param2=2)
    camera = make_item(seq=4, frame=2, command=206, param1=15.0)
    assert jump[1] == 0 and camera[1] == 0
    items = [_wp(0, 0, 0), _wp(1, 20, 0), _wp(2, 20, 20), jump[0], camera[0]]
    items[0] = MissionItem(seq=0, frame=0, command=16, lat_deg=HOME[0], lon_deg=HOME[1],
                           alt_m=HOME[2])  # fmt: skip
    assert check_items(items, limits, HOME) == (0, "")
    steps = build_plan(items, HOME)
    assert [(s.kind, s.jump_seq, s.repeat) for s in steps[2:3]] == [("jump", 1, 2)]
    assert steps[3].kind == "camera" and "trigger every 15 m" in steps[3].note
    beyond = items[:3] + [MissionItem(seq=3, frame=2, command=177, param1=5, param2=1)]
    result, reason = check_items(beyond, limits, HOME)
    assert result == 6 and "not another item" in reason  # MAV_MISSION_INVALID_PARAM1
    loop = MissionItem(seq=4, frame=2, command=177, param1=3, param2=-1)
    no_nav = items[:3] + [MissionItem(seq=3, frame=2, command=206, param1=1.0), loop]
    result, reason = check_items(no_nav, limits, HOME)
    assert result == 6 and "passes no NAV item" in reason
