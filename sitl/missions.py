"""Missions for the simulator, written as north/east metres from home.

``default_mission()`` is the survey ``quad-sitl run`` flies without ``--mission``: near
the simulator's default home (University College Cork, 51.8935 N, 8.4920 W, 20 m above
sea level), take off to 20 m, fly two 100 m passes 40 m apart (331 m of legs in all,
counting the last one home), return and land.

For a fleet (``quad-sitl run --vehicles N``) vehicle k (0, 1, ...) takes off ``k x
spacing`` metres east of the first and flies the mission moved by the same offset
(``shift_home``, ``shift_mission``); ``fleet_spacing_m`` is the mission's east-west
extent plus ``FLEET_CLEARANCE_M``, so that no two vehicles' planned paths come closer
than that.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from core.geodesy import geodetic2ned, ned2geodetic
from core.mission.model import (
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    NAV_RETURN_TO_LAUNCH,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    Home,
    Mission,
    MissionItem,
)

HOME_UCC = Home(lat_deg=51.8935, lon_deg=-8.4920, alt_m=20.0)  # as quad-sim's default
DEFAULT_ALT_M = 20.0
DEFAULT_RADIUS_M = 2.0  # ArduCopter's default WP_RADIUS
DEFAULT_SURVEY_NE_M = ((20.0, 20.0), (20.0, 120.0), (60.0, 120.0), (60.0, 20.0))
FLEET_CLEARANCE_M = 30.0  # east gap between neighbouring vehicles' planned paths


def mission_from_ne(
    points_ne_m: Sequence[tuple[float, float]],
    *,
    alt_m: float,
    radius_m: float,
    home: Home = HOME_UCC,
) -> Mission:
    """Take off to ``alt_m``, fly to each (north, east) point at ``alt_m``, return, land."""
    if not points_ne_m:
        raise ValueError("a mission needs at least one point")
    if not alt_m > 0:
        raise ValueError(f"alt_m must be > 0, got {alt_m!r}")
    if not radius_m > 0:
        raise ValueError(f"radius_m must be > 0, got {radius_m!r}")
    items = [MissionItem(seq=1, frame=FRAME_GLOBAL_RELATIVE_ALT, command=NAV_TAKEOFF, alt_m=alt_m)]
    for north_m, east_m in points_ne_m:
        lat, lon, _ = ned2geodetic(north_m, east_m, 0.0, home.lat_deg, home.lon_deg, home.alt_m)
        items.append(
            MissionItem(
                seq=len(items) + 1,
                frame=FRAME_GLOBAL_RELATIVE_ALT,
                command=NAV_WAYPOINT,
                param2=radius_m,
                lat_deg=round(float(lat), 7),
                lon_deg=round(float(lon), 7),
                alt_m=alt_m,
            )
        )
    items.append(MissionItem(seq=len(items) + 1, frame=FRAME_MISSION, command=NAV_RETURN_TO_LAUNCH))
    return Mission(items=tuple(items), home=home)


def default_mission() -> Mission:
    return mission_from_ne(DEFAULT_SURVEY_NE_M, alt_m=DEFAULT_ALT_M, radius_m=DEFAULT_RADIUS_M)


def _moved(lat_deg: float, lon_deg: float, north_m: float, east_m: float) -> tuple[float, float]:
    lat, lon, _ = ned2geodetic(north_m, east_m, 0.0, lat_deg, lon_deg, 0.0)
    return round(float(lat), 7), round(float(lon), 7)


def shift_home(home: Home, *, north_m: float = 0.0, east_m: float) -> Home:
    """``home`` moved ``north_m``, ``east_m`` metres (same altitude)."""
    lat, lon = _moved(home.lat_deg, home.lon_deg, north_m, east_m)
    return Home(lat_deg=lat, lon_deg=lon, alt_m=home.alt_m)


def shift_mission(mission: Mission, *, north_m: float = 0.0, east_m: float) -> Mission:
    """``mission`` moved ``north_m``, ``east_m`` metres: every item that flies to a
    position (not those at the current position) and the home; altitudes unchanged."""
    items = []
    for item in mission.items:
        if item.has_position and not item.at_current_position:
            lat, lon = _moved(item.lat_deg, item.lon_deg, north_m, east_m)
            item = dataclasses.replace(item, lat_deg=lat, lon_deg=lon)
        items.append(item)
    home = None if mission.home is None else shift_home(mission.home, north_m=north_m,
                                                          east_m=east_m)  # fmt: skip
    return dataclasses.replace(mission, items=tuple(items), home=home)


def fleet_spacing_m(
    mission: Mission, *, take_off: Home = HOME_UCC, clearance_m: float = FLEET_CLEARANCE_M
) -> float:
    """How far east each vehicle of a fleet starts from the last: the east-west extent of
    the take-off point and the mission's positions, plus ``clearance_m``."""
    east = [0.0]
    for item in mission.items:
        if item.has_position and not item.at_current_position:
            _, east_m, _ = geodetic2ned(item.lat_deg, item.lon_deg, 0.0, take_off.lat_deg,
                                        take_off.lon_deg, 0.0)  # fmt: skip
            east.append(float(east_m))
    return round(max(east) - min(east) + clearance_m, 1)
