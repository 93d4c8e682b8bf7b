"""Guided set-points: SET_POSITION_TARGET_LOCAL_NED and _GLOBAL_INT, as ArduCopter's
GUIDED mode takes them (and so MAVSDK's Offboard, which with an ArduPilot autopilot asks
for GUIDED and streams these).

Taken in guided flight only (GUIDED, or a take-off, which it ends), as ArduCopter does;
refused otherwise, and refused for what this vehicle cannot do, with the reason
(the server says it as a STATUSTEXT):
- position set-points, alone or with a velocity (the velocity is then not used as a
  feed-forward): LOCAL_NED (from home, the vehicle's NED origin), LOCAL_OFFSET_NED (from
  where the vehicle is), BODY_NED / BODY_OFFSET_NED (an offset turned by the heading),
  GLOBAL_INT / GLOBAL (altitude above mean sea level), GLOBAL_RELATIVE_ALT(_INT) (above
  home); checked against the geofence (and its uploaded zones) and kept at least 1 m above
  home, as go-to is;
- velocity set-points: north, east, down (LOCAL_NED, LOCAL_OFFSET_NED) or forward, right,
  down (BODY_NED, BODY_OFFSET_NED), flown for 3 s after the last one and then held where
  the vehicle is (ArduCopter's GUIDED velocity timeout);
- yaw (rad) is taken; a yaw rate only if 0 (hold the heading); accelerations, terrain
  frames and ENU/FLU frames are refused.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from companion.autopilot.state import LANDED_ON_GROUND, Target
from core.mavlink import PositionTarget

M = mavlink
VELOCITY_TIMEOUT_S = 3.0  # ArduCopter's GUIDED: no new velocity for 3 s -> stop
VELOCITY_HORIZON_S = 20.0  # the velocity set-point is flown towards a point this far ahead
MIN_ALT_M = 1.0  # as go-to: nothing guided lower than 1 m above home
LOCAL = {M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_LOCAL_OFFSET_NED}
BODY = {M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED}
GLOBAL_AMSL = {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT}
GLOBAL_RELATIVE = {M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}


class Guided:
    """The guided-set-point half of `FlightAutopilot` (a mixin over its state)."""

    def position_target(self, t: PositionTarget) -> str:
        """Take a set-point; '' when taken, else why not."""
        s, nav = self.s, self.nav
        if not s.armed or s.landed_state == LANDED_ON_GROUND or nav is None:
            return "guided set-point refused: not flying (take off first)"
        if s.mode not in ("guided", "takeoff"):
            return f"guided set-point refused: mode {s.mode}, not GUIDED"
        if t.accel_mps2 is not None:
            return "guided set-point refused: acceleration set-points not supported"
        if t.yaw_rate_rad_s is not None and t.yaw_rate_rad_s != 0.0:
            return "guided set-point refused: yaw rate not supported (only 0)"
        if t.position is None and t.velocity_mps is None:
            return "guided set-point refused: neither position nor velocity"
        global_frame = t.frame in GLOBAL_AMSL | GLOBAL_RELATIVE
        if t.is_global != global_frame or (not global_frame and t.frame not in LOCAL | BODY):
            return f"guided set-point refused: frame {t.frame} not supported"
        if not all(math.isfinite(v) for part in (t.position, t.velocity_mps) if part for v in part):
            return "guided set-point refused: not finite"
        if t.yaw_rad is not None and not math.isfinite(t.yaw_rad):
            return "guided set-point refused: yaw not finite"
        yaw = self.s.yaw_hold_rad
        if t.position is not None:
            point = self._target_ned(t, nav.pos_ned_m, yaw)
            if isinstance(point, str):
                return point
            s.guided_vel_mps = None
            s.goto_point = point
        else:
            v = t.velocity_mps
            if t.frame in BODY:
                v = (*_turn(v[0], v[1], yaw), v[2])
            far = math.dist(nav.pos_ned_m, s.goto_point) > 0.5 * VELOCITY_HORIZON_S * math.hypot(*v)
            if v != s.guided_vel_mps or not far:  # a set-point resent: the same carrot,
                s.goto_point = self._velocity_carrot(nav.pos_ned_m, v)  # no new path
            s.guided_vel_mps = v
            s.guided_vel_s = nav.time_s
        if t.yaw_rad is not None:
            s.yaw_hold_rad = t.yaw_rad
        if s.mode != "guided":
            self._set_mode("guided", "guided set-point")
        return ""

    def _target_ned(self, t: PositionTarget, here, yaw: float):
        """The NED point of a position set-point (m from home), or why it is refused."""
        from core.geodesy import geodetic2ned

        if t.is_global:
            lat, lon, alt = t.position
            if self.home is None:
                return "guided set-point refused: home not set"
            if abs(lat) > 90 or abs(lon) > 180:
                return f"guided set-point refused: bad position {lat}, {lon}"
            alt_msl = alt + self.home[2] if t.frame in GLOBAL_RELATIVE else alt
            n, e, d = (float(v) for v in geodetic2ned(lat, lon, alt_msl, *self.home))
        else:
            n, e, d = t.position
            if t.frame in BODY:
                n, e = _turn(n, e, yaw)
            if t.frame != M.MAV_FRAME_LOCAL_NED:  # offsets from where the vehicle is
                n, e, d = n + here[0], e + here[1], d + here[2]
        if math.hypot(n, e) > self.p["FENCE_RADIUS"] or -d > self.p["FENCE_ALT_MAX"]:
            return "guided set-point refused: outside the geofence"
        breach = self.fence_breach((n, e, d))  # the uploaded zones too (fence.py), as go-to
        if breach:
            return f"guided set-point refused: the point is {breach}"
        return (n, e, min(d, -MIN_ALT_M))

    def _velocity_carrot(self, here, v) -> tuple[float, float, float]:
        """The point a velocity set-point flies towards: far enough ahead that the
        vehicle never reaches it while the set-point stands; the speed limits do the rest."""
        n, e, d = (here[i] + v[i] * VELOCITY_HORIZON_S for i in range(3))
        return (n, e, min(d, -MIN_ALT_M))

    def _guided_target(self, nav) -> Target:
        s = self.s
        v = s.guided_vel_mps
        if v is None:
            return self._fly_target(None, s.goto_point)
        if nav.time_s - s.guided_vel_s > VELOCITY_TIMEOUT_S:
            s.guided_vel_mps = None
            s.goto_point = nav.pos_ned_m
            self.say("guided velocity timed out: holding")
            return self._fly_target(None, s.goto_point)
        horizontal = math.hypot(v[0], v[1])
        return Target(motors="fly", pos_ned_m=s.goto_point,
                      speed_mps=max(0.2, horizontal), climb_mps=max(0.2, -v[2]),
                      descend_mps=max(0.2, v[2]), yaw_rad=self._yaw())  # fmt: skip


def _turn(forward: float, right: float, yaw_rad: float) -> tuple[float, float]:
    """A body-frame (forward, right) vector as (north, east), for heading `yaw_rad`."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return (c * forward - s * right, s * forward + c * right)
