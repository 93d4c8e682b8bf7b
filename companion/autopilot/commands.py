"""Commands from the ground station: the COMMAND_LONG/COMMAND_INT dispatch, arming,
take-off and go-to. Mode changes are in `modes.py`, mission start in `mission_exec.py`."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from companion.autopilot.state import (
    ACCEPTED,
    DENIED,
    FORCE_MAGIC,
    LANDED_ON_GROUND,
    NOTICE,
    UNSUPPORTED,
)
from companion.interfaces import CommandResult


class Commands:
    """The command half of `FlightAutopilot` (a mixin: it uses the autopilot's state)."""

    def command(
        self, command: int, params: tuple[float, ...], *, frame: int = mavlink.MAV_FRAME_GLOBAL
    ) -> CommandResult:
        p = tuple(params) + (0.0,) * (7 - len(params))
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            force = round(p[1]) == FORCE_MAGIC
            return self._cmd_arm(force) if p[0] >= 0.5 else self._cmd_disarm(force)
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            return self._cmd_takeoff(p[6])
        if command == mavlink.MAV_CMD_NAV_LAND:
            return self._cmd_land()
        if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._cmd_return()
        if command == mavlink.MAV_CMD_MISSION_START:
            return self._cmd_mission_start(int(p[0]) if p[0] > 0 else None)
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            return self.set_mode(round(p[1]))
        if command == mavlink.MAV_CMD_DO_REPOSITION:  # p5 lat, p6 lon, p7 alt
            return self._cmd_goto(p[4], p[5], p[6], frame)
        if command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            if not 0.2 <= p[1] <= 15.0:
                return CommandResult(DENIED, f"speed {p[1]} m/s outside 0.2..15")
            self.s.speed_mps = p[1]
            return CommandResult(ACCEPTED)
        if command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            ok = self.set_current(int(p[0]))
            return CommandResult(ACCEPTED if ok else DENIED, "" if ok else "no such item")
        if command in (mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TIME):
            return self._cmd_hold()
        return CommandResult(UNSUPPORTED, f"command {command} not supported")

    # -- commands ----------------------------------------------------------------------
    def ready_to_fly(self) -> str:
        """ "" when the vehicle may arm, else why not (the reason a refusal gives)."""
        n = self.nav
        if n is None:
            return "no sensor data yet"
        if not n.estimator_ok:
            return "attitude estimator not converged"
        if not n.gps_ok:
            return "no GPS fix"
        if self.home is None:
            return "home not set"
        if not n.position_valid:
            return "position estimate not valid"
        if self.battery.remaining_pct <= self.p["BATT_CRIT_PCT"]:
            return "battery critical"
        return ""

    def _cmd_arm(self, force: bool) -> CommandResult:
        if self.s.armed:
            return CommandResult(ACCEPTED)
        why = self.ready_to_fly()
        if why and not force:
            return CommandResult(DENIED, f"arming refused: {why}")
        self.s.armed = True
        self.s.landed_since_s = self.nav.time_s if self.nav else 0.0
        self.say("armed", NOTICE)
        if self.s.mode == "mission":  # AUTO set before arming (MAVProxy's order)
            self._begin_mission(None)
        return CommandResult(ACCEPTED)

    def _cmd_disarm(self, force: bool) -> CommandResult:
        if not self.s.armed:
            return CommandResult(ACCEPTED)
        if self.s.landed_state != LANDED_ON_GROUND and not force:
            return CommandResult(DENIED, "disarm refused: not landed (force to override)")
        self._disarm("by the ground station" + (" (forced)" if force else ""))
        return CommandResult(ACCEPTED)

    def _disarm(self, why: str) -> None:
        self.s.armed = False
        self.say(f"disarmed {why}", NOTICE)
        self._set_mode("standby")

    def _cmd_takeoff(self, alt_m: float) -> CommandResult:
        if not self.s.armed:
            return CommandResult(DENIED, "take-off refused: not armed")
        if self.s.landed_state != LANDED_ON_GROUND:
            return CommandResult(DENIED, "take-off refused: already flying")
        alt = alt_m if math.isfinite(alt_m) and alt_m > 0 else self.p["TKOFF_ALT_M"]
        if alt > self.p["GF_ALT_MAX_M"]:
            return CommandResult(DENIED, f"take-off altitude {alt} m above the ceiling")
        self.s.takeoff_alt_m = alt
        self._set_mode("takeoff", f"to {alt:.1f} m")
        return CommandResult(ACCEPTED)

    def _cmd_goto(self, lat: float, lon: float, alt: float, frame: int) -> CommandResult:
        from core.geodesy import geodetic2ned

        if not self.s.armed or self.s.landed_state == LANDED_ON_GROUND:
            return CommandResult(DENIED, "go-to refused: not flying")
        if not (math.isfinite(lat) and math.isfinite(lon)) or abs(lat) > 90 or abs(lon) > 180:
            return CommandResult(DENIED, f"go-to refused: bad position {lat}, {lon}")
        relative = frame in (3, 6)
        alt_msl = alt + self.home[2] if relative else alt
        if not math.isfinite(alt):
            alt_msl = self.home[2] - self.nav.pos_ned_m[2]
        n, e, d = (float(v) for v in geodetic2ned(lat, lon, alt_msl, *self.home))
        if math.hypot(n, e) > self.p["GF_RADIUS_M"] or -d > self.p["GF_ALT_MAX_M"]:
            return CommandResult(DENIED, "go-to refused: outside the geofence")
        self.s.goto_point = (n, e, min(d, -1.0))
        self._set_mode("guided", f"go to {n:.1f} N {e:.1f} E {-d:.1f} m")
        return CommandResult(ACCEPTED)
