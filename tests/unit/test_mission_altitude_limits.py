"""Take-off and mission items against the floor and the ceiling with their real
altitude, and item 0 against the vehicle's home (issue 17). Each refusal carries the
MAV_MISSION_* code of the field at fault and keeps the old mission."""

from __future__ import annotations

import pytest
from autopilot_states import HOME, ready
from pymavlink.dialects.v20 import common as mavlink

from core.geodesy import ned2geodetic
from core.mission.plan import MissionItem

MISSION_ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
MISSION_INVALID_PARAM5_X = mavlink.MAV_MISSION_INVALID_PARAM5_X
MISSION_INVALID_PARAM7 = mavlink.MAV_MISSION_INVALID_PARAM7

GLOBAL, RELATIVE = 0, 3
TAKEOFF, WAYPOINT, LAND = 22, 16, 21


def at(north_m, east_m):
    lat, lon, _ = ned2geodetic(north_m, east_m, 0.0, *HOME)
    return float(lat), float(lon)


def item(seq, command, frame, alt, north_m=None, east_m=0.0):
    lat, lon = (0.0, 0.0) if north_m is None else at(north_m, east_m)
    return MissionItem(seq=seq, frame=frame, command=command, lat_deg=lat, lon_deg=lon,
                       alt_m=alt)  # fmt: skip


GOOD = [item(0, TAKEOFF, RELATIVE, 10.0), item(1, WAYPOINT, RELATIVE, 20.0, 50.0),
        item(2, LAND, RELATIVE, 0.0, 50.0)]  # fmt: skip


@pytest.mark.parametrize(
    ("bad", "code", "words"),
    [
        # a take-off to 5000 m "here" (lat/lon 0) is over the ceiling all the same
        (item(1, TAKEOFF, RELATIVE, 5000.0), MISSION_INVALID_PARAM7, "ceiling"),
        (item(1, TAKEOFF, GLOBAL, HOME[2] + 5000.0), MISSION_INVALID_PARAM7, "ceiling"),
        # a waypoint at -1000 m absolute (1488 m under home) is under the floor
        (item(1, WAYPOINT, GLOBAL, -1000.0, 30.0), MISSION_INVALID_PARAM7, "floor"),
        (item(1, WAYPOINT, RELATIVE, -5.0, 30.0), MISSION_INVALID_PARAM7, "floor"),
        (item(1, TAKEOFF, RELATIVE, -50.0), MISSION_INVALID_PARAM7, "floor"),
    ],
)
def test_an_item_outside_the_floor_or_ceiling_is_refused_and_the_old_mission_kept(bad, code, words):
    ap = ready()
    assert ap.replace_mission(GOOD) == (MISSION_ACCEPTED, "")
    items = [item(0, TAKEOFF, RELATIVE, 10.0), bad]
    result, reason = ap.replace_mission(items)
    assert result == code and words in reason and "item 1" in reason
    assert ap.mission_items() == GOOD


def test_item_0_home_on_another_continent_is_refused():
    ap = ready()
    canberra_home = MissionItem(seq=0, frame=GLOBAL, command=WAYPOINT, lat_deg=-35.363261,
                                lon_deg=149.165230, alt_m=584.0)  # fmt: skip
    items = [canberra_home, item(1, TAKEOFF, RELATIVE, 10.0)]
    result, reason = ap.replace_mission(items)
    assert result == MISSION_INVALID_PARAM5_X and "item 0 (home)" in reason
    here_home = MissionItem(seq=0, frame=GLOBAL, command=WAYPOINT, lat_deg=HOME[0],
                            lon_deg=HOME[1], alt_m=HOME[2])  # fmt: skip
    assert ap.replace_mission([here_home, items[1]])[0] == MISSION_ACCEPTED


def test_a_land_item_keeps_its_altitude_0_in_an_absolute_frame():
    # NAV_LAND descends to the ground: its altitude is not flown, so no floor
    ap = ready()
    items = [item(0, TAKEOFF, RELATIVE, 10.0), item(1, LAND, GLOBAL, 0.0, 20.0)]
    assert ap.replace_mission(items)[0] == MISSION_ACCEPTED
