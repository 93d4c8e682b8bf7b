"""Reference generators: where the vehicle should be now, and how fast it should go.

- `PathReference`: along the straight line between waypoints (report 7.1, 9). A point
  runs along the leg at a speed that ramps up to the leg's limit, slows so that it stops
  exactly at the waypoint, and never runs more than a leash ahead of the vehicle; the
  xy controller tracks it, so that the cross-track error (off the line) and the
  along-track error (behind the point) are both fed back. The next leg starts when the
  vehicle is within the waypoint's acceptance radius; after the last it holds there.
- `AltitudeReference`: the altitude set-point moves towards its target at a limited
  climb or descent rate (slower near the ground) and acceleration, and no further than
  a leash from the measured altitude (so that nothing winds up while on the ground).
  A target at or below 0 m is a landing: the set-point goes on down until it is a leash
  below the vehicle on the ground, which then sits with its motors slowed down.
- `YawReference`: the heading moves towards its target at a limited rate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from companion.control.setpoints import Waypoint


def _check_positive(obj: object) -> None:
    for name, value in vars(obj).items():
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be positive and finite, got {value!r}")


def _clip(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)


@dataclass(frozen=True, kw_only=True)
class PathLimits:
    accel_mps2: float = 1.0  # speeding up along a leg
    decel_mps2: float = 1.0  # slowing for arrival
    leash_m: float = 4.0  # how far the reference may run ahead of the vehicle

    def __post_init__(self) -> None:
        _check_positive(self)


@dataclass(frozen=True, slots=True)
class PathPoint:
    pos_ne_m: tuple[float, float]
    vel_ne_mps: tuple[float, float]
    accel_ne_mps2: tuple[float, float]
    alt_m: float  # altitude of the waypoint being flown to
    index: int  # that waypoint's index
    done: bool  # holding at the last waypoint
    course_rad: float  # direction of the leg (north = 0, east = pi/2)
    cross_track_m: float  # vehicle's distance right (+) of the line
    along_track_m: float  # vehicle's distance along the line from its start


class PathReference:
    def __init__(
        self,
        *,
        waypoints: Sequence[Waypoint],
        start_ne_m: tuple[float, float],
        ts_s: float,
        limits: PathLimits | None = None,
    ) -> None:
        if not waypoints:
            raise ValueError("need at least one waypoint")
        self.waypoints = tuple(waypoints)
        self.limits = limits or PathLimits()
        self.ts_s = ts_s
        self.index = 0
        self.done = False
        self._start_leg((float(start_ne_m[0]), float(start_ne_m[1])))

    def _start_leg(self, start: tuple[float, float]) -> None:
        wp = self.waypoints[self.index]
        self._a = start
        dn, de = wp.north_m - start[0], wp.east_m - start[1]
        self._length = math.hypot(dn, de)
        if self._length > 1e-9:
            self._dir = (dn / self._length, de / self._length)
        else:
            self._dir = (1.0, 0.0)
        self._course = math.atan2(self._dir[1], self._dir[0])
        self._s = 0.0  # reference's distance along the leg
        self._v = 0.0  # reference's speed along the leg

    def update(self, pos_ne_m: tuple[float, float], alt_m: float) -> PathPoint:
        """One period: advance the reference point; switch legs when a waypoint is reached."""
        lim = self.limits
        wp = self.waypoints[self.index]
        a, t = self._a, self._dir
        rel = (pos_ne_m[0] - a[0], pos_ne_m[1] - a[1])
        along = rel[0] * t[0] + rel[1] * t[1]
        cross = t[0] * rel[1] - t[1] * rel[0]
        accel = 0.0
        if not self.done:
            lead = self._s - along
            to_go = max(self._length - self._s, 0.0)
            # speed profile: the leg's limit, and slow enough to stop at the waypoint
            v_target = min(wp.speed_mps, math.sqrt(2.0 * lim.decel_mps2 * to_go))
            dv = _clip(
                v_target - self._v, -2.0 * lim.decel_mps2 * self.ts_s, lim.accel_mps2 * self.ts_s
            )
            # the leash acts at once: no further ahead of the vehicle than leash_m
            v_leash = wp.speed_mps * _clip((lim.leash_m - lead) / (0.5 * lim.leash_m), 0.0, 1.0)
            dv = min(dv, v_leash - self._v)
            self._v += dv
            # feedforward acceleration (a leash stop is a step, not fed forward in full)
            accel = max(dv / self.ts_s, -2.0 * lim.decel_mps2)
            self._s += self._v * self.ts_s
            if self._s >= self._length:
                self._s, self._v, accel = self._length, 0.0, 0.0
                dist = math.hypot(pos_ne_m[0] - wp.north_m, pos_ne_m[1] - wp.east_m)
                if dist <= wp.acceptance_m and abs(alt_m - wp.alt_m) <= max(wp.acceptance_m, 1.0):
                    if self.index + 1 < len(self.waypoints):
                        self.index += 1
                        self._start_leg((wp.north_m, wp.east_m))
                        return self.update(pos_ne_m, alt_m)
                    self.done = True
        s, v = self._s, self._v
        return PathPoint(
            pos_ne_m=(a[0] + s * t[0], a[1] + s * t[1]),
            vel_ne_mps=(v * t[0], v * t[1]),
            accel_ne_mps2=(accel * t[0], accel * t[1]),
            alt_m=wp.alt_m,
            index=self.index,
            done=self.done,
            course_rad=self._course,
            cross_track_m=cross,
            along_track_m=along,
        )


@dataclass(frozen=True, kw_only=True)
class VerticalLimits:
    climb_mps: float = 2.0
    descent_mps: float = 1.0
    slow_descent_mps: float = 0.4  # below slow_below_m, for a soft touch-down
    slow_below_m: float = 2.0
    accel_mps2: float = 1.5
    leash_m: float = 1.0  # the reference stays within this of the measured altitude

    def __post_init__(self) -> None:
        _check_positive(self)


class AltitudeReference:
    def __init__(self, *, ts_s: float, limits: VerticalLimits | None = None) -> None:
        self.limits = limits or VerticalLimits()
        self.ts_s = ts_s
        self.alt_ref_m: float | None = None
        self.climb_ref_mps = 0.0

    def reset(self) -> None:
        self.alt_ref_m = None
        self.climb_ref_mps = 0.0

    def update(self, target_alt_m: float, alt_m: float) -> tuple[float, float]:
        """(altitude reference m, climb-rate reference m/s), both up."""
        lim = self.limits
        if self.alt_ref_m is None:
            self.alt_ref_m = alt_m if math.isfinite(alt_m) else target_alt_m
        h = self.alt_ref_m
        if target_alt_m <= 0.0:
            # Landing: aim below the ground, so that once down the reference sits a
            # leash below the vehicle and the thrust falls away (no hovering on the grass).
            target_alt_m = -2.0 * lim.leash_m
        gap = target_alt_m - h
        # speed that stops at the target with the given deceleration
        v_stop = math.copysign(math.sqrt(2.0 * lim.accel_mps2 * abs(gap)), gap)
        descent = lim.slow_descent_mps if h < lim.slow_below_m else lim.descent_mps
        v_target = _clip(v_stop, -descent, lim.climb_mps)
        if math.isfinite(alt_m):  # leash: do not run away from a vehicle that lags
            lead = h - alt_m
            if lead > lim.leash_m:
                v_target = min(v_target, 0.0)
                self.climb_ref_mps = min(self.climb_ref_mps, 0.0)  # stop at once
            elif lead < -lim.leash_m:
                v_target = max(v_target, 0.0)
                self.climb_ref_mps = max(self.climb_ref_mps, 0.0)
        dv_max = lim.accel_mps2 * self.ts_s
        v = self.climb_ref_mps + _clip(v_target - self.climb_ref_mps, -dv_max, dv_max)
        h_next = h + v * self.ts_s
        if (h_next - target_alt_m) * (h - target_alt_m) <= 0.0:
            h_next, v = target_alt_m, 0.0  # arrived (or reached it on the way)
        self.alt_ref_m, self.climb_ref_mps = h_next, v
        return h_next, v


class YawReference:
    """Heading set-point moving towards its target with limited rate and acceleration
    (a trapezoidal profile), so that the yaw loop, whose torque is small (3.8), can follow
    without overshoot."""

    def __init__(
        self,
        *,
        ts_s: float,
        rate_max_rad_s: float = math.radians(60.0),
        accel_max_rad_s2: float = math.radians(60.0),
    ) -> None:
        for name, v in (("rate_max_rad_s", rate_max_rad_s), ("accel_max_rad_s2", accel_max_rad_s2)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive, got {v}")
        self.ts_s = ts_s
        self.rate_max_rad_s = rate_max_rad_s
        self.accel_max_rad_s2 = accel_max_rad_s2
        self.yaw_ref_rad: float | None = None
        self.rate_ref_rad_s = 0.0

    def reset(self) -> None:
        self.yaw_ref_rad = None
        self.rate_ref_rad_s = 0.0

    def update(self, target_yaw_rad: float, yaw_rad: float) -> tuple[float, float]:
        """(yaw reference in [-pi, pi), yaw-rate reference rad/s)."""
        if self.yaw_ref_rad is None:
            self.yaw_ref_rad = yaw_rad
        ref = self.yaw_ref_rad
        gap = _wrap(target_yaw_rad - ref)
        v_stop = math.copysign(math.sqrt(2.0 * self.accel_max_rad_s2 * abs(gap)), gap)
        v_target = _clip(v_stop, -self.rate_max_rad_s, self.rate_max_rad_s)
        dv_max = self.accel_max_rad_s2 * self.ts_s
        rate = self.rate_ref_rad_s + _clip(v_target - self.rate_ref_rad_s, -dv_max, dv_max)
        ref_next = _wrap(ref + rate * self.ts_s)
        if _wrap(target_yaw_rad - ref_next) * gap <= 0.0:
            ref_next, rate = _wrap(target_yaw_rad), 0.0  # arrived
        self.yaw_ref_rad, self.rate_ref_rad_s = ref_next, rate
        return ref_next, rate


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
