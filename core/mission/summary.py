"""The flight a mission describes: each waypoint's offset from home, each leg, the totals.

The walk starts on the ground at the reference point (the home, when there is one) or at
the first item that has a position (when there is no home). NAV items at latitude and
longitude 0 stay where the vehicle is; NAV_LAND ends on the ground (altitude above home
0, whatever its altitude field says); NAV_RETURN_TO_LAUNCH flies back to the reference
and lands; DO_CHANGE_SPEED (param2 > 0) sets the speed of the legs after it, -2 goes
back to the planned speed. A leg's time is the longer of its horizontal length at the
speed in force and its climb at `climb_m_s` (descent at `descent_m_s`), the companion's
vertical limits, which act apart from the horizontal speed (a 30 m take-off is 15 s at
2 m/s, not 6 s at a 5 m/s cruise), plus the hold (NAV_WAYPOINT param1) or loiter time
(NAV_LOITER_TIME param1) at its end. Horizontal distances and bearings are geodesics on WGS-84
(`core.geodesy.distance_bearing`); offsets are local NED about the reference
(`core.geodesy.geodetic2ned`); each waypoint's UTM position is in its own zone
(`core.utm.geodetic2utm`; None beyond UTM's -80..84 degrees). Altitudes above mean sea
level are used as if they were heights above the ellipsoid: the geoid offset is common
to every point of a mission and cancels in the offsets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from core.errors import MissionFileError
from core.geodesy import distance_bearing, geodetic2ned
from core.mission.model import (
    ABSOLUTE_ALT_FRAMES,
    DO_CHANGE_SPEED,
    NAV_LAND,
    NAV_LOITER_TIME,
    NAV_RETURN_TO_LAUNCH,
    NAV_WAYPOINT,
    Home,
    Mission,
    MissionItem,
)
from core.utm import UTM_MAX_LAT_DEG, UTM_MIN_LAT_DEG, geodetic2utm


@dataclass(frozen=True, kw_only=True)
class Reference:
    """The point offsets are measured from; `source` is "home" or "first item"."""

    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    source: str


@dataclass(frozen=True, kw_only=True)
class WaypointRow:
    seq: int
    command: str
    lat_deg: float
    lon_deg: float
    alt_m: float
    alt_above_home_m: float
    north_m: float
    east_m: float
    down_m: float
    utm_zone: int | None  # 1..60; the UTM fields are None beyond UTM's latitudes
    utm_northern: bool | None  # the hemisphere (south: 10 000 km false northing)
    utm_easting_m: float | None
    utm_northing_m: float | None


@dataclass(frozen=True, kw_only=True)
class Leg:
    from_seq: int
    to_seq: int
    distance_m: float
    bearing_deg: float
    climb_m: float
    speed_m_s: float
    duration_s: float


@dataclass(frozen=True, kw_only=True)
class MissionSummary:
    reference: Reference
    waypoints: tuple[WaypointRow, ...]
    legs: tuple[Leg, ...]
    speed_m_s: float
    total_distance_m: float
    total_duration_s: float


def reference_of(mission: Mission, home: Home | None = None) -> Reference:
    """The given home, else the mission's home, else its first item with a position."""
    chosen = home if home is not None else mission.home
    if chosen is not None:
        return Reference(
            lat_deg=chosen.lat_deg,
            lon_deg=chosen.lon_deg,
            alt_msl_m=chosen.alt_m,
            source="home",
        )
    for item in mission.items:
        if item.has_position and not item.at_current_position:
            alt_msl_m = item.alt_m if item.frame in ABSOLUTE_ALT_FRAMES else 0.0
            return Reference(
                lat_deg=item.lat_deg,
                lon_deg=item.lon_deg,
                alt_msl_m=alt_msl_m,
                source="first item",
            )
    raise MissionFileError(
        "the mission has no home and no item with a position to measure from",
        path=mission.path,
        field="home",
    )


def alt_above_home_m(item: MissionItem, reference: Reference) -> float:
    """The item's altitude above the reference, whatever its frame."""
    if item.frame in ABSOLUTE_ALT_FRAMES:
        return item.alt_m - reference.alt_msl_m
    return item.alt_m


CLIMB_M_S = 2.0  # the companion's climb limit (WPNAV_SPEED_UP, VerticalLimits.climb_mps)
DESCENT_M_S = 1.0  # and its descent limit (VerticalLimits.descent_mps)


def summarize(
    mission: Mission,
    *,
    speed_m_s: float,
    home: Home | None = None,
    climb_m_s: float = CLIMB_M_S,
    descent_m_s: float = DESCENT_M_S,
) -> MissionSummary:
    for name, value in (("speed_m_s", speed_m_s), ("climb_m_s", climb_m_s),
                        ("descent_m_s", descent_m_s)):  # fmt: skip
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number, got {value!r}")
    rates = (climb_m_s, descent_m_s)
    reference = reference_of(mission, home)
    rows: list[WaypointRow] = []
    legs: list[Leg] = []
    # Where the vehicle is: (lat, lon, alt above reference, seq of the item that put it there).
    position: tuple[float, float, float, int] | None = None
    if reference.source == "home":
        position = (reference.lat_deg, reference.lon_deg, 0.0, 0)
    speed = speed_m_s
    for item in mission.items:
        if item.command == DO_CHANGE_SPEED:
            if item.param2 > 0:
                speed = item.param2
            elif item.param2 == -2:
                speed = speed_m_s
            continue
        if item.command == NAV_RETURN_TO_LAUNCH:
            target = (reference.lat_deg, reference.lon_deg, 0.0)
            hold_s = 0.0
        elif item.has_position:
            if item.at_current_position:
                base = position if position is not None else (reference.lat_deg, reference.lon_deg)
                lat_deg, lon_deg = base[0], base[1]
            else:
                lat_deg, lon_deg = item.lat_deg, item.lon_deg
            alt_m = 0.0 if item.command == NAV_LAND else alt_above_home_m(item, reference)
            target = (lat_deg, lon_deg, alt_m)
            hold_s = item.param1 if item.command in (NAV_WAYPOINT, NAV_LOITER_TIME) else 0.0
        else:
            continue
        north_m, east_m, down_m = geodetic2ned(
            target[0],
            target[1],
            reference.alt_msl_m + target[2],
            reference.lat_deg,
            reference.lon_deg,
            reference.alt_msl_m,
        )
        rows.append(
            WaypointRow(
                seq=item.seq,
                command=item.command_name,
                lat_deg=target[0],
                lon_deg=target[1],
                alt_m=item.alt_m,
                alt_above_home_m=target[2],
                north_m=north_m,
                east_m=east_m,
                down_m=down_m,
                **_utm(target[0], target[1]),
            )
        )
        if position is not None:
            legs.append(_leg(position, target, item.seq, speed, hold_s, rates))
        position = (target[0], target[1], target[2], item.seq)
    total_distance_m = math.fsum(leg.distance_m for leg in legs)
    total_duration_s = math.fsum(leg.duration_s for leg in legs)
    return MissionSummary(
        reference=reference,
        waypoints=tuple(rows),
        legs=tuple(legs),
        speed_m_s=speed_m_s,
        total_distance_m=total_distance_m,
        total_duration_s=total_duration_s,
    )


def _utm(lat_deg: float, lon_deg: float) -> dict:
    """The UTM fields of a waypoint row (None beyond UTM's latitudes)."""
    if not UTM_MIN_LAT_DEG <= lat_deg <= UTM_MAX_LAT_DEG:
        return dict.fromkeys(("utm_zone", "utm_northern", "utm_easting_m", "utm_northing_m"))
    point = geodetic2utm(lat_deg, lon_deg)
    return {
        "utm_zone": int(point.zone),
        "utm_northern": bool(point.northern),
        "utm_easting_m": float(point.easting_m),
        "utm_northing_m": float(point.northing_m),
    }


def _leg(start, target, to_seq: int, speed_m_s: float, hold_s: float, rates) -> Leg:
    try:
        distance_m, bearing_deg = distance_bearing(start[0], start[1], target[0], target[1])
    except ValueError:
        # Vincenty does not converge for nearly antipodal points: half the Earth away.
        distance_m, bearing_deg = math.pi * 6371008.8, math.nan
    climb_m = target[2] - start[2]
    climb_m_s, descent_m_s = rates
    vertical_s = climb_m / climb_m_s if climb_m > 0 else -climb_m / descent_m_s
    duration_s = max(distance_m / speed_m_s, vertical_s) + hold_s
    return Leg(
        from_seq=start[3],
        to_seq=to_seq,
        distance_m=distance_m,
        bearing_deg=bearing_deg,
        climb_m=climb_m,
        speed_m_s=speed_m_s,
        duration_s=duration_s,
    )
