"""Failsafes: ground-station link loss, GPS and position loss, estimator divergence,
geofence and battery, each recorded once and said as a CRITICAL STATUSTEXT."""

from __future__ import annotations

from companion.autopilot.state import (
    CRITICAL,
    LANDED_ON_GROUND,
    NOTICE,
    NavState,
)


class Failsafes:
    """The failsafe half of `FlightAutopilot` (a mixin: it uses the autopilot's state)."""

    def gcs_heartbeat(self, wall_time_s: float) -> None:
        self.last_gcs_heartbeat_wall_s = wall_time_s
        if "gcs" in self.s.failsafes:
            self.s.failsafes.remove("gcs")
            self.say("ground-station link regained", NOTICE)

    def _failsafe(self, name: str, text: str) -> bool:
        """Record a failsafe once; True the first time."""
        if name in self.s.failsafes:
            return False
        self.s.failsafes.append(name)
        self.say(f"FAILSAFE {name}: {text}", CRITICAL)
        return True

    def _failsafes(self, nav: NavState, wall_time_s: float) -> None:
        s, p = self.s, self.p
        if s.landed_state == LANDED_ON_GROUND:
            return
        flying = s.mode not in ("land",)
        if p["Q_FS_EST_ENABLE"] >= 0.5 and not nav.estimator_ok and flying:
            if self._failsafe("estimator", "attitude estimate diverged: landing"):
                self._set_mode("land", "estimator failsafe")
                s.hold_point = nav.pos_ned_m
        if p["Q_FS_GPS_ENABLE"] >= 0.5:
            if not nav.position_valid and s.mode != "land":
                if self._failsafe("position", "position no longer valid: landing"):
                    self._set_mode("land", "position failsafe")
                    s.hold_point = nav.pos_ned_m
            elif not nav.gps_ok and not s.gps_hold and s.mode in ("mission", "guided", "return"):
                self._failsafe("gps", "GPS lost: holding on dead reckoning")
                s.gps_hold = True
                s.resume_mode = s.mode
                self._set_mode("hold", "GPS lost")
            elif nav.gps_ok and s.gps_hold:
                s.gps_hold = False
                if "gps" in s.failsafes:
                    s.failsafes.remove("gps")
                resume = s.resume_mode
                self.say(f"GPS regained: resuming {resume}", NOTICE)
                if resume == "mission":
                    self._set_mode("mission", "GPS regained")
                elif resume == "return":
                    self._start_return("GPS regained")
                else:
                    self._set_mode(resume, "GPS regained")
        if p["FS_GCS_ENABLE"] >= 0.5 and self.last_gcs_heartbeat_wall_s is not None:
            silent = wall_time_s - self.last_gcs_heartbeat_wall_s
            if silent > p["FS_GCS_TIMEOUT"] and self._failsafe(
                "gcs", f"no ground-station heartbeat for {silent:.1f} s"
            ):
                self._act(int(p["FS_GCS_ENABLE"]), "GCS failsafe", nav)
        self._geofence(nav)  # companion/autopilot/fence.py: FENCE_TYPE, FENCE_ACTION
        pct = self.battery.remaining_pct
        if pct <= p["Q_BATT_CRIT_PCT"] and s.mode != "land":
            if self._failsafe("battery-critical", f"battery {pct} %: landing"):
                self._set_mode("land", "battery critical")
                s.hold_point = nav.pos_ned_m
        elif pct <= p["Q_BATT_LOW_PCT"] and s.mode not in ("return", "land"):
            if self._failsafe("battery-low", f"battery {pct} %: returning"):
                self._start_return("battery low")

    def _act(self, action: int, why: str, nav: NavState) -> None:
        """FS_GCS_ENABLE's ArduCopter values; without SmartRTL or DO_LAND_START, 3 and 6
        are RTL and 4 is land, as ArduCopter falls back; 7 (brake) holds."""
        if action in (1, 2, 3, 6):
            self._start_return(why)
        elif action == 7:
            self._set_mode("hold", why)
        elif action in (4, 5):
            self._set_mode("land", why)
            self.s.hold_point = nav.pos_ned_m
