"""Geofence and rally points: their mission items, and the fence's geometry in NED.

On the wire (mavlink.io, services/mission, "Geofence" and "Rally points") a fence is a
list of items of mission type FENCE, a rally list items of type RALLY:

| command | name                               | param1         | x, y      |
|---------|------------------------------------|----------------|-----------|
| 5000    | NAV_FENCE_RETURN_POINT             |                | lat, lon  |
| 5001    | NAV_FENCE_POLYGON_VERTEX_INCLUSION | vertex count   | a vertex  |
| 5002    | NAV_FENCE_POLYGON_VERTEX_EXCLUSION | vertex count   | a vertex  |
| 5003    | NAV_FENCE_CIRCLE_INCLUSION         | radius, m      | centre    |
| 5004    | NAV_FENCE_CIRCLE_EXCLUSION         | radius, m      | centre    |
| 5100    | NAV_RALLY_POINT                    |                | lat, lon, alt above home |

A polygon is its vertices in order, each item carrying the polygon's vertex count (so
`n` consecutive items of the same command with param1 `n`), as QGroundControl and
ArduPilot write them. `GeoItem` is one such item (the fields of `MissionItem`, so that
`core.mavlink` encodes both alike); `zones_from_items` / `fence_items` and
`rally_from_items` / `rally_items` convert to and from the file model's `FenceZone` and
`RallyPoint`.

`FenceGeometry` holds the zones in NED metres about home (`core.geodesy.geodetic2ned`,
the vehicle's own frame) and answers where a horizontal position breaks them. As in
ArduCopter (AC_PolyFence_loader::breached), the vehicle must be inside every inclusion
zone and outside every exclusion zone; the union of inclusion zones (FENCE_OPTIONS bit 1)
is ArduPlane's only and is not offered. A point on an edge counts as inside. The
projection is the local tangent plane at home: a point d from home lies R sin(d / R) from
it in the plane, d^3 / (6 R^2) short, under a millimetre at 2 km (the horizon drop,
d^2 / 2R, 0.3 m at 2 km, is along "down", which a horizontal fence does not use).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from core.geodesy import geodetic2ned
from core.mission.model import FenceZone, RallyPoint

FENCE_RETURN_POINT = mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT  # 5000
POLYGON_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION  # 5001
POLYGON_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION  # 5002
CIRCLE_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION  # 5003
CIRCLE_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION  # 5004
RALLY_POINT = mavlink.MAV_CMD_NAV_RALLY_POINT  # 5100

FENCE_TYPE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY_TYPE = mavlink.MAV_MISSION_TYPE_RALLY
COMMANDS = {
    FENCE_TYPE: frozenset(
        {FENCE_RETURN_POINT, POLYGON_INCLUSION, POLYGON_EXCLUSION, CIRCLE_INCLUSION,
         CIRCLE_EXCLUSION}
    ),
    RALLY_TYPE: frozenset({RALLY_POINT}),
}  # fmt: skip
GLOBAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    }
)
_POLYGONS = {POLYGON_INCLUSION: True, POLYGON_EXCLUSION: False}
_CIRCLES = {CIRCLE_INCLUSION: True, CIRCLE_EXCLUSION: False}


@dataclass(frozen=True, kw_only=True)
class GeoItem:
    """One fence or rally item as received: degrees, metres (the fields of MissionItem).

    ValueError names the field when the item cannot be part of a fence or rally list."""

    seq: int
    frame: int
    command: int
    mission_type: int = FENCE_TYPE
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_m: float = 0.0
    autocontinue: bool = True
    current: bool = False

    def __post_init__(self) -> None:
        kind = "fence" if self.mission_type == FENCE_TYPE else "rally"
        allowed = COMMANDS.get(self.mission_type)
        if allowed is None:
            raise ValueError(f"mission type {self.mission_type} is neither fence nor rally")
        if self.command not in allowed:
            raise ValueError(
                f"command {self.command} is not a {kind} item "
                f"(accepted: {', '.join(str(c) for c in sorted(allowed))})"
            )
        if self.frame not in GLOBAL_FRAMES:
            raise ValueError(f"frame {self.frame} is not a global frame")
        if not (math.isfinite(self.lat_deg) and -90.0 <= self.lat_deg <= 90.0):
            raise ValueError(f"latitude {self.lat_deg!r} is not in +-90")
        if not (math.isfinite(self.lon_deg) and -180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"longitude {self.lon_deg!r} is not in +-180")
        if self.command in _POLYGONS and not (self.param1 >= 3 and self.param1 == int(self.param1)):
            raise ValueError(
                f"a polygon's vertex count (param1) must be a whole number "
                f">= 3, got {self.param1!r}"
            )
        if self.command in _CIRCLES and not (math.isfinite(self.param1) and self.param1 > 0):
            raise ValueError(f"a circle's radius (param1) must be > 0 m, got {self.param1!r}")
        if self.command == RALLY_POINT and not math.isfinite(self.alt_m):
            raise ValueError(f"altitude {self.alt_m!r} must be finite")


def zones_from_items(items: list[GeoItem]) -> tuple[FenceZone, ...]:
    """The zones of a fence list (ValueError naming the item if a polygon is broken).
    A return point (5000) is kept in the list but is no zone."""
    zones: list[FenceZone] = []
    k = 0
    while k < len(items):
        item = items[k]
        if item.command in _CIRCLES:
            zones.append(FenceZone(inclusion=_CIRCLES[item.command],
                                   center=(item.lat_deg, item.lon_deg),
                                   radius_m=float(item.param1)))  # fmt: skip
            k += 1
        elif item.command in _POLYGONS:
            count = int(item.param1)
            run = items[k : k + count]
            if len(run) < count or any(
                v.command != item.command or v.param1 != item.param1 for v in run
            ):
                raise ValueError(
                    f"item {item.seq}: a polygon of {count} vertices needs {count} items of "
                    f"command {item.command} with param1 {count} in a row"
                )
            vertices = tuple((v.lat_deg, v.lon_deg) for v in run)
            zones.append(FenceZone(inclusion=_POLYGONS[item.command], vertices=vertices))
            k += count
        else:
            k += 1
    return tuple(zones)


def fence_items(zones: tuple[FenceZone, ...] | list[FenceZone]) -> list[GeoItem]:
    """The fence list for `zones`, numbered 0..n-1 (polygons vertex by vertex)."""
    out: list[GeoItem] = []
    for zone in zones:
        if zone.kind == "circle":
            command = CIRCLE_INCLUSION if zone.inclusion else CIRCLE_EXCLUSION
            out.append(GeoItem(seq=len(out), frame=mavlink.MAV_FRAME_GLOBAL, command=command,
                               param1=float(zone.radius_m), lat_deg=zone.center[0],
                               lon_deg=zone.center[1]))  # fmt: skip
            continue
        command = POLYGON_INCLUSION if zone.inclusion else POLYGON_EXCLUSION
        for lat_deg, lon_deg in zone.vertices:
            out.append(GeoItem(seq=len(out), frame=mavlink.MAV_FRAME_GLOBAL, command=command,
                               param1=float(len(zone.vertices)), lat_deg=lat_deg,
                               lon_deg=lon_deg))  # fmt: skip
    return out


def rally_items(points: tuple[RallyPoint, ...] | list[RallyPoint]) -> list[GeoItem]:
    """The rally list for `points` (altitude above home: GLOBAL_RELATIVE_ALT)."""
    return [
        GeoItem(seq=k, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=RALLY_POINT,
                mission_type=RALLY_TYPE, lat_deg=p.lat_deg, lon_deg=p.lon_deg, alt_m=p.alt_m)
        for k, p in enumerate(points)
    ]  # fmt: skip


def rally_from_items(items: list[GeoItem]) -> tuple[RallyPoint, ...]:
    return tuple(RallyPoint(lat_deg=i.lat_deg, lon_deg=i.lon_deg, alt_m=i.alt_m) for i in items)


# -- geometry ------------------------------------------------------------------------
def inside_polygon(north_m: float, east_m: float, vertices_ne_m) -> bool:
    """Even-odd ray casting (a ray towards +east); a point on an edge is inside."""
    inside = False
    n = len(vertices_ne_m)
    for k in range(n):
        (n1, e1), (n2, e2) = vertices_ne_m[k], vertices_ne_m[(k + 1) % n]
        if _on_segment(north_m, east_m, n1, e1, n2, e2):
            return True
        if (n1 > north_m) != (n2 > north_m):
            e_cross = e1 + (north_m - n1) * (e2 - e1) / (n2 - n1)
            if e_cross > east_m:
                inside = not inside
    return inside


def _on_segment(pn, pe, n1, e1, n2, e2, tol_m: float = 1e-6) -> bool:
    cross = (n2 - n1) * (pe - e1) - (e2 - e1) * (pn - n1)
    length = math.hypot(n2 - n1, e2 - e1)
    if length == 0 or abs(cross) / length > tol_m:
        return False
    return min(n1, n2) - tol_m <= pn <= max(n1, n2) + tol_m and (
        min(e1, e2) - tol_m <= pe <= max(e1, e2) + tol_m
    )


@dataclass(frozen=True)
class _ZoneNed:
    zone: FenceZone
    number: int  # 1-based, in upload order
    vertices_ne_m: tuple[tuple[float, float], ...] = ()
    center_ne_m: tuple[float, float] = (0.0, 0.0)

    def contains(self, north_m: float, east_m: float) -> bool:
        if self.zone.kind == "circle":
            dn, de = north_m - self.center_ne_m[0], east_m - self.center_ne_m[1]
            return math.hypot(dn, de) <= self.zone.radius_m
        return inside_polygon(north_m, east_m, self.vertices_ne_m)

    @property
    def name(self) -> str:
        side = "inclusion" if self.zone.inclusion else "exclusion"
        return f"{side} {self.zone.kind} {self.number}"


class FenceGeometry:
    """The zones in NED metres about `home` (lat_deg, lon_deg, alt_msl_m)."""

    def __init__(self, zones, home: tuple[float, float, float]) -> None:
        self.home = home
        self.zones: list[_ZoneNed] = []
        for number, zone in enumerate(zones, start=1):
            if zone.kind == "circle":
                self.zones.append(_ZoneNed(zone, number, center_ne_m=self._ne(zone.center)))
            else:
                ne = tuple(self._ne(v) for v in zone.vertices)
                self.zones.append(_ZoneNed(zone, number, vertices_ne_m=ne))

    def _ne(self, lat_lon: tuple[float, float]) -> tuple[float, float]:
        n, e, _ = geodetic2ned(lat_lon[0], lat_lon[1], self.home[2], *self.home)
        return float(n), float(e)

    def breach(self, north_m: float, east_m: float) -> str:
        """The first zone the point breaks ("outside inclusion circle 1"), or ""."""
        for z in self.zones:
            inside = z.contains(north_m, east_m)
            if z.zone.inclusion and not inside:
                return f"outside {z.name}"
            if not z.zone.inclusion and inside:
                return f"inside {z.name}"
        return ""


def make_geo_item(mission_type: int, **fields) -> tuple[GeoItem | None, int, str]:
    """One fence or rally item from wire fields: (item, MAV_MISSION_RESULT, reason)."""
    try:
        return GeoItem(mission_type=mission_type, **fields), mavlink.MAV_MISSION_ACCEPTED, ""
    except (TypeError, ValueError) as exc:
        text = str(exc)
        if "frame" in text:
            return None, mavlink.MAV_MISSION_UNSUPPORTED_FRAME, text
        if "command" in text:
            return None, mavlink.MAV_MISSION_UNSUPPORTED, text
        if "param1" in text:
            return None, mavlink.MAV_MISSION_INVALID_PARAM1, text
        if "latitude" in text:
            return None, mavlink.MAV_MISSION_INVALID_PARAM5_X, text
        if "longitude" in text:
            return None, mavlink.MAV_MISSION_INVALID_PARAM6_Y, text
        return None, mavlink.MAV_MISSION_ERROR, text
