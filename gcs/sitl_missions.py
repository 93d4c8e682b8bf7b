"""Missions for the simulator, written as north/east metres from home.

``default_mission()`` is the survey ``quad-sitl run`` flies without ``--mission``: near
the simulator's default home (University College Cork, 51.8935 N, 8.4920 W, 20 m above
sea level), take off to 20 m, fly two 100 m passes 40 m apart (331 m of legs in all,
counting the last one home), return and land.
"""

from __future__ import annotations

from collections.abc import Sequence

from companion.geodesy import ned2geodetic
from gcs.mission_model import (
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
