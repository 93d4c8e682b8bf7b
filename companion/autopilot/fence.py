"""The geofence and the rally points: stored as uploaded, enforced in flight.

Fence (ArduCopter's AC_Fence): FENCE_TYPE bit 1 the ceiling (FENCE_ALT_MAX above home),
bit 2 the circle about home (FENCE_RADIUS), bit 4 the uploaded zones (polygons and
circles, inclusion and exclusion, `core.mission.fence`), all switched by FENCE_ENABLE. A
breach does what FENCE_ACTION says, with ArduCopter's numbers: 0 report only, 1 RTL (or
land when the position is not valid), 2 land, 4 brake (our hold) or land; 3 and 5
(SmartRTL) are refused when set, this vehicle has no SmartRTL. A breach while returning
or landing changes nothing (the vehicle is already coming back or down); the failsafe is
cleared, and may fire again, once the vehicle is back inside. Arming is refused outside
the fence (ArduCopter's fence pre-arm check, `Commands.ready_to_fly`), and so is a go-to
to a point outside it.

Rally points: the return (RTL, a failsafe's or a mission's) goes to the nearest of home
and the rally points, like ArduCopter with RALLY_INCL_HOME 1, climbs to RTL_ALT or
the rally point's altitude if that is higher, and lands there.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from companion.autopilot.state import NOTICE, NavState
from core.geodesy import geodetic2ned
from core.mission.fence import (
    FENCE_TYPE,
    RALLY_TYPE,
    FenceGeometry,
    GeoItem,
    zones_from_items,
)

# FENCE_ACTION values this vehicle honours (ArduCopter's numbers) and what each says
FENCE_ACTIONS = {0: "reported only", 1: "returning", 2: "landing", 4: "braking"}
TYPE_ALT_MAX, TYPE_CIRCLE, TYPE_POLYGON = 1, 2, 4  # FENCE_TYPE bits (AC_Fence.h)


class Geofence:
    """The fence and rally half of `FlightAutopilot` (a mixin over its state)."""

    def geo_items(self, mission_type: int) -> list[GeoItem]:
        return list(self.fence_items if mission_type == FENCE_TYPE else self.rally_items)

    def replace_geo(self, mission_type: int, items: list[GeoItem]) -> tuple[int, str]:
        """Install a fence or rally list (MAV_MISSION_RESULT, reason); on error keep the old."""
        if mission_type == FENCE_TYPE:
            try:
                zones = zones_from_items(items)
            except ValueError as exc:
                self.say(f"fence refused: {exc}", mavlink.MAV_SEVERITY_WARNING)
                return mavlink.MAV_MISSION_INVALID, str(exc)
            self.fence_items, self.fence_zones = list(items), zones
            self._fence_geometry = None
            inc = sum(z.inclusion for z in zones)
            self.say(f"fence of {len(zones)} zones accepted ({inc} inclusion, "
                     f"{len(zones) - inc} exclusion)")  # fmt: skip
        elif mission_type == RALLY_TYPE:
            self.rally_items = list(items)
            self.say(f"{len(items)} rally points accepted")
        else:
            return mavlink.MAV_MISSION_UNSUPPORTED, f"mission type {mission_type}"
        return mavlink.MAV_MISSION_ACCEPTED, ""

    # -- the fence -----------------------------------------------------------------------
    def fence_breach(self, pos_ned_m: tuple[float, float, float]) -> str:
        """Why `pos_ned_m` is outside the fence ("" when inside or the fence is off)."""
        p = self.p
        if p["FENCE_ENABLE"] < 0.5:
            return ""
        kinds = int(p["FENCE_TYPE"])
        north_m, east_m, down_m = pos_ned_m
        if kinds & TYPE_ALT_MAX and -down_m > p["FENCE_ALT_MAX"]:
            return f"above the {p['FENCE_ALT_MAX']:g} m ceiling"
        if kinds & TYPE_CIRCLE and math.hypot(north_m, east_m) > p["FENCE_RADIUS"]:
            return f"beyond {p['FENCE_RADIUS']:g} m from home"
        geometry = self._zones_ned()
        if kinds & TYPE_POLYGON and geometry is not None:
            return geometry.breach(north_m, east_m)
        return ""

    def _zones_ned(self) -> FenceGeometry | None:
        if not self.fence_zones or self.home is None:
            return None
        if self._fence_geometry is None or self._fence_geometry.home != self.home:
            self._fence_geometry = FenceGeometry(self.fence_zones, self.home)
        return self._fence_geometry

    def _geofence(self, nav: NavState) -> None:
        """The fence check of one control step (from `Failsafes._failsafes`)."""
        s = self.s
        why = self.fence_breach(nav.pos_ned_m)
        if why and s.mode not in ("return", "land"):
            action = int(self.p["FENCE_ACTION"])
            if action == 1 and not nav.position_valid:
                action = 2  # "RTL or land": no position to return with
            if self._failsafe("geofence", f"{why}: {FENCE_ACTIONS[action]}"):
                self._fence_action(action, nav)
        elif not why and "geofence" in s.failsafes:
            s.failsafes.remove("geofence")  # back inside: the next breach fires again
            self.say("inside the geofence again", NOTICE)

    def _fence_action(self, action: int, nav: NavState) -> None:
        if action == 1:
            self._start_return("geofence")
        elif action == 2:
            self._set_mode("land", "geofence")
            self.s.hold_point = nav.pos_ned_m
        elif action == 4:
            self._set_mode("hold", "geofence")
        # 0: report only; the FAILSAFE text has said it

    # -- rally points --------------------------------------------------------------------
    def _return_point(self, pos_ned_m) -> tuple[tuple[float, float], float, str]:
        """The nearest of home and the rally points: (north, east), altitude above home, name."""
        best = ((0.0, 0.0), 0.0, "home")
        best_m = math.hypot(pos_ned_m[0], pos_ned_m[1])
        if self.home is None:
            return best
        for k, item in enumerate(self.rally_items, start=1):
            alt_msl = item.alt_m + self.home[2] if item.frame in (3, 6) else item.alt_m
            n, e, d = (float(v) for v in geodetic2ned(item.lat_deg, item.lon_deg, alt_msl,
                                                      *self.home))  # fmt: skip
            dist_m = math.hypot(pos_ned_m[0] - n, pos_ned_m[1] - e)
            if dist_m < best_m:
                best, best_m = ((n, e), -d, f"rally point {k}"), dist_m
        return best
