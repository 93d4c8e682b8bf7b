"""Modes: the mode changes the ground station asks for, the control step that runs the
mode, the landing detector and the targets each mode hands the controllers."""

from __future__ import annotations

import math

from companion.autopilot.state import (
    ACCEPTED,
    DENIED,
    LANDED_IN_AIR,
    LANDED_LANDING,
    LANDED_ON_GROUND,
    LANDED_TAKEOFF,
    NOTICE,
    NavState,
    Target,
)
from companion.interfaces import CUSTOM_MODES, CommandResult


class Modes:
    """The mode half of `FlightAutopilot` (a mixin: it uses the autopilot's state)."""

    def _set_mode(self, mode: str, why: str = "") -> None:
        if mode != self.s.mode:
            old = self.s.mode
            self.s.mode = mode
            self.s.guided_vel_mps = None  # a velocity set-point is for the guided mode it came in
            self.say(f"mode {old} -> {mode}" + (f" ({why})" if why else ""), NOTICE)
        if mode == "hold" and self.nav is not None:
            self.s.hold_point = self.nav.pos_ned_m

    def set_mode(self, custom_mode: int) -> CommandResult:
        name = {v: k for k, v in CUSTOM_MODES.items()}.get(custom_mode)
        if name is None:
            return CommandResult(DENIED, f"unknown mode number {custom_mode}")
        if name in ("LOITER", "BRAKE"):
            return self._cmd_hold()
        if name == "RTL":
            return self._cmd_return()
        if name == "LAND":
            return self._cmd_land()
        if name == "AUTO":
            return self._cmd_auto()
        if name == "GUIDED":
            if self.s.mode in ("mission", "return", "land", "hold") and self.s.armed:
                self._set_mode("guided", "set by the ground station")
                self.s.goto_point = self.nav.pos_ned_m if self.nav else (0.0, 0.0, 0.0)
            elif self.s.mode == "standby":
                self.s.mode = "standby"  # GUIDED on the ground: ready for take-off
            return CommandResult(ACCEPTED)
        if name == "STABILIZE":
            if self.s.armed and self.s.landed_state != LANDED_ON_GROUND:
                return CommandResult(DENIED, "STABILIZE needs a pilot: not in flight")
            self._set_mode("standby")
            return CommandResult(ACCEPTED)
        return CommandResult(DENIED, f"mode {name} not supported")

    def _cmd_hold(self) -> CommandResult:
        if not self.s.armed or self.s.landed_state == LANDED_ON_GROUND:
            return CommandResult(DENIED, "hold refused: not flying")
        self._set_mode("hold", "set by the ground station")
        return CommandResult(ACCEPTED)

    def _cmd_return(self) -> CommandResult:
        if not self.s.armed or self.s.landed_state == LANDED_ON_GROUND:
            return CommandResult(DENIED, "return refused: not flying")
        self._start_return("set by the ground station")
        return CommandResult(ACCEPTED)

    def _cmd_land(self) -> CommandResult:
        if not self.s.armed or self.s.landed_state == LANDED_ON_GROUND:
            return CommandResult(DENIED, "land refused: not flying")
        self._set_mode("land", "set by the ground station")
        self.s.hold_point = self.nav.pos_ned_m
        return CommandResult(ACCEPTED)

    def _start_return(self, why: str) -> None:
        self._set_mode("return", why)
        self.s.rtl_phase = "climb"
        n = self.nav.pos_ned_m
        # home or the nearest rally point (fence.py), at RTL_ALT or the rally altitude
        self.s.return_ne_m, alt_m, self.s.return_name = self._return_point(n)
        self.s.hold_point = (n[0], n[1], min(n[2], -max(self.si.rtl_alt_m, alt_m)))

    # -- targets -----------------------------------------------------------------------
    def _yaw(self, yaw_deg: float | None = None) -> float | None:
        if yaw_deg is not None:
            return math.radians(yaw_deg)
        behaviour = self.p["WP_YAW_BEHAVIOR"]  # 1 and 3: the direction of travel
        face_travel = behaviour in (1, 3) or (behaviour == 2 and self.s.mode != "return")
        return None if face_travel else self.s.yaw_hold_rad

    def _fly_target(self, start, point, *, yaw_deg: float | None = None) -> Target:
        return Target(motors="fly", pos_ned_m=point, line_start_ned_m=start,
                      speed_mps=self.s.speed_mps, climb_mps=self.si.climb_mps,
                      descend_mps=1.5, yaw_rad=self._yaw(yaw_deg))  # fmt: skip

    def _takeoff_target(self, nav: NavState, alt_m: float) -> Target:
        base = self.s.hold_point
        return Target(motors="fly", pos_ned_m=(base[0], base[1], -alt_m),
                      climb_mps=self.si.climb_mps, yaw_rad=self.s.yaw_hold_rad)  # fmt: skip

    def _land_target(self, nav: NavState) -> Target:
        hp = self.s.hold_point
        agl = -nav.pos_ned_m[2]
        rate = self.si.land_speed_mps if agl < 5.0 else 1.5
        return Target(motors="fly", pos_ned_m=(hp[0], hp[1], 0.0), descend_mps=rate,
                      yaw_rad=self.s.yaw_hold_rad, landing=True)  # fmt: skip

    def _return_target(self, nav: NavState) -> Target:
        s = self.s
        rtl_alt = self.si.rtl_alt_m
        if s.rtl_phase == "climb":
            if -nav.pos_ned_m[2] >= min(rtl_alt, -s.hold_point[2]) - 0.5:
                s.rtl_phase = "home"
                s.hold_point = (nav.pos_ned_m[0], nav.pos_ned_m[1], s.hold_point[2])
            else:
                return self._fly_target(None, s.hold_point)
        if s.rtl_phase == "home":
            (north_m, east_m), pos = s.return_ne_m, nav.pos_ned_m
            home_pt = (north_m, east_m, s.hold_point[2])
            if math.hypot(pos[0] - north_m, pos[1] - east_m) <= self.si.wp_radius_m:
                s.rtl_phase = "land"
                s.hold_point = (north_m, east_m, pos[2])
                self.say(f"{s.return_name} reached: landing")
            else:
                return self._fly_target(s.hold_point, home_pt)
        return self._land_target(nav)

    # -- the control step ----------------------------------------------------------------
    def step(self, nav: NavState, *, wall_time_s: float, yaw_rad: float) -> Target:
        """One control step: failsafes, mode logic, and the target for the controllers."""
        self.nav = nav
        s = self.s
        if not s.armed:
            s.yaw_hold_rad = yaw_rad
            s.hold_point = nav.pos_ned_m
            s.landed_state = LANDED_ON_GROUND
            return Target(motors="off")
        self._landing_detector(nav)
        if not s.armed:
            return Target(motors="off")
        self._failsafes(nav, wall_time_s)
        if s.landed_state == LANDED_ON_GROUND and s.mode in ("standby", "guided", "hold"):
            s.hold_point = nav.pos_ned_m
            s.yaw_hold_rad = yaw_rad
            return Target(motors="idle")
        if s.mode == "takeoff":
            if -nav.pos_ned_m[2] >= s.takeoff_alt_m - 0.3:
                self.s.goto_point = (s.hold_point[0], s.hold_point[1], -s.takeoff_alt_m)
                self._set_mode("guided", "take-off altitude reached")
            else:
                return self._takeoff_target(nav, s.takeoff_alt_m)
        if s.mode == "guided":
            return self._guided_target(nav)
        if s.mode == "mission":
            return self._mission_target(nav)
        if s.mode == "hold":
            return self._fly_target(None, s.hold_point)
        if s.mode == "return":
            return self._return_target(nav)
        if s.mode == "land":
            return self._land_target(nav)
        return Target(motors="idle")

    def _landing_detector(self, nav: NavState) -> None:
        s = self.s
        if nav.landed:
            if s.landed_state != LANDED_ON_GROUND:
                if s.mode in ("land", "return") or s.landed_state == LANDED_LANDING:
                    s.landed_state = LANDED_ON_GROUND
                    self.say("landed")
                    self._disarm("after landing")
                    return
                if s.mode not in ("takeoff", "mission", "guided"):
                    s.landed_state = LANDED_ON_GROUND
            if s.landed_since_s is None:
                s.landed_since_s = nav.time_s
            idle = s.mode in ("standby", "guided", "hold") and s.landed_state == LANDED_ON_GROUND
            if idle and nav.time_s - s.landed_since_s > self.p["DISARM_DELAY"] > 0:
                self._disarm("after idling on the ground")
        else:
            s.landed_since_s = None
            if -nav.pos_ned_m[2] > 0.5:
                s.landed_state = LANDED_LANDING if s.mode == "land" else LANDED_IN_AIR
            elif s.mode in ("takeoff", "mission", "guided"):
                s.landed_state = LANDED_TAKEOFF
