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
    PARAMS,
    UNSUPPORTED,
)
from companion.interfaces import CommandResult, refuse_non_finite

M = mavlink
# The parameters (0-based) each handled command reads. A NaN or infinite one is refused
# by name (DENIED); the others may be anything (MAVSDK sends NaN for "no change").
USED_PARAMS: dict[int, tuple[int, ...]] = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: (0, 1),  # arm (0/1), force code
    M.MAV_CMD_NAV_TAKEOFF: (6,),  # altitude above home
    M.MAV_CMD_NAV_LAND: (),
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: (),
    M.MAV_CMD_MISSION_START: (0,),  # first item
    M.MAV_CMD_DO_SET_MODE: (1,),  # custom mode
    M.MAV_CMD_DO_REPOSITION: (4, 5, 6),  # lat, lon, alt
    M.MAV_CMD_DO_CHANGE_SPEED: (1,),  # speed
    M.MAV_CMD_DO_SET_MISSION_CURRENT: (0,),  # item
    M.MAV_CMD_NAV_LOITER_UNLIM: (),
    M.MAV_CMD_NAV_LOITER_TIME: (),
}
_NAMES = {c: M.enums["MAV_CMD"][c].name.removeprefix("MAV_CMD_") for c in USED_PARAMS}


class Commands:
    """The command half of `FlightAutopilot` (a mixin: it uses the autopilot's state)."""

    def command(
        self, command: int, params: tuple[float, ...], *, frame: int = mavlink.MAV_FRAME_GLOBAL
    ) -> CommandResult:
        p = tuple(params) + (0.0,) * (7 - len(params))
        if command not in USED_PARAMS:
            return CommandResult(UNSUPPORTED, f"command {command} not supported")
        name = _NAMES[command]
        refused = refuse_non_finite(name, p, USED_PARAMS[command])
        if refused is not None:
            return refused
        if command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            force = p[1] == FORCE_MAGIC
            if p[0] == 1:
                return self._cmd_arm(force)
            if p[0] == 0:
                return self._cmd_disarm(force)
            return CommandResult(DENIED, f"{name} refused: param1 must be 0 or 1, got {p[0]:g}")
        if command == M.MAV_CMD_NAV_TAKEOFF:
            return self._cmd_takeoff(p[6])
        if command == M.MAV_CMD_NAV_LAND:
            return self._cmd_land()
        if command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._cmd_return()
        if command == M.MAV_CMD_MISSION_START:
            if p[0] != int(p[0]) or not 0 <= p[0] < max(1, len(self.items)):
                return CommandResult(DENIED, f"{name} refused: no item {p[0]:g}")
            return self._cmd_mission_start(int(p[0]) if p[0] > 0 else None)
        if command == M.MAV_CMD_DO_SET_MODE:
            if p[1] != int(p[1]):
                return CommandResult(DENIED, f"{name} refused: mode {p[1]:g} is not a mode number")
            return self.set_mode(int(p[1]))
        if command == M.MAV_CMD_DO_REPOSITION:  # p5 lat, p6 lon, p7 alt
            return self._cmd_goto(p[4], p[5], p[6], frame)
        if command == M.MAV_CMD_DO_CHANGE_SPEED:
            if not 0.2 <= p[1] <= 15.0:
                return CommandResult(DENIED, f"speed {p[1]} m/s outside 0.2..15")
            self.s.speed_mps = p[1]
            return CommandResult(ACCEPTED)
        if command == M.MAV_CMD_DO_SET_MISSION_CURRENT:
            ok = p[0] == int(p[0]) and self.set_current(int(p[0]))
            return CommandResult(ACCEPTED if ok else DENIED, "" if ok else "no such item")
        return self._cmd_hold()  # NAV_LOITER_UNLIM / NAV_LOITER_TIME as a command

    # -- commands ----------------------------------------------------------------------
    def ready_to_fly(self) -> str:
        """The one readiness check: "" when arming would be accepted, else why not. The
        ARM command and the ground-station health (`companion.health`: the SYS_STATUS
        pre-arm and GPS bits that MAVSDK's health reads) both ask here, so that what the
        health says and what arming does cannot differ."""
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
        if self.battery.remaining_pct <= self.p["Q_BATT_CRIT_PCT"]:
            return "battery critical"
        breach = self.fence_breach(n.pos_ned_m)  # ArduCopter's fence pre-arm check
        if breach:
            return f"geofence: {breach}"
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
        floor_m = PARAMS["Q_TKOFF_ALT"].min
        if alt_m != 0 and alt_m < floor_m:
            return CommandResult(DENIED, f"take-off altitude {alt_m:g} m is below {floor_m:g} m")
        alt = alt_m if alt_m > 0 else self.p["Q_TKOFF_ALT"]  # 0: the default altitude
        if alt > self.p["FENCE_ALT_MAX"]:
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
        if self.home is None:
            return CommandResult(DENIED, "go-to refused: home not set")
        relative = frame in (3, 6)
        alt_msl = alt + self.home[2] if relative else alt
        n, e, d = (float(v) for v in geodetic2ned(lat, lon, alt_msl, *self.home))
        if math.hypot(n, e) > self.p["FENCE_RADIUS"] or -d > self.p["FENCE_ALT_MAX"]:
            return CommandResult(DENIED, "go-to refused: outside the geofence")
        breach = self.fence_breach((n, e, d))  # the uploaded zones (fence.py), as ArduCopter
        if breach:
            return CommandResult(DENIED, f"go-to refused: the point is {breach}")
        self.s.goto_point = (n, e, min(d, -1.0))
        self.s.guided_vel_mps = None
        self._set_mode("guided", f"go to {n:.1f} N {e:.1f} E {-d:.1f} m")
        return CommandResult(ACCEPTED)
