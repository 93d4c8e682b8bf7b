"""The vehicle's acceleration in NED from the GPS velocity, for the attitude's gravity
reference (GPS-aided tilt; docs/COMPANION.md says why this design).

The accelerometer measures the specific force f = R^T (a - g e_down): in a sustained
coordinated turn it reads "level" whatever the bank, and every attitude filter that
takes gravity from it drifts toward level. The GPS velocity tells a: its difference
quotient over the last ``span_s`` of fixes,

    a = (v[k] - v[j]) / (t[k] - t[j]),   valid at t_mid = (t[k] + t[j]) / 2,

with t the measurement times (the receiver's delay already taken off by the GPS/INS
filter, which feeds only the velocities its gate accepted). That estimate is late by
(now - t_mid), a few tenths of a second; in a turn the acceleration turns with the
vehicle, so it is carried to the present in the heading frame: turned by the change of
the estimated yaw since t_mid, a ~= Rz(yaw_now - yaw_mid) a_mid, exact in a steady
coordinated turn and a no-op in straight flight. A constant difference quotient does
not follow a change of acceleration faster than span_s; what is left is white-ish and
integrates to the GPS velocity's own noise, which the attitude filters' long time
constants average out. No fix for ``max_age_s``: no estimate (None), and the estimators
fall back to the accelerometer alone.

This is the ArduPilot DCM idea (the GPS velocity's change against the accelerometer's)
in a cascade: the attitude estimate feeds the GPS/INS filter, whose accepted velocities
feed the attitude's gravity reference back.
"""

from __future__ import annotations

import math
from collections import deque


class GpsAcceleration:
    def __init__(self, *, span_s: float = 0.4, max_age_s: float = 1.0) -> None:
        if not (span_s > 0 and max_age_s > 0 and math.isfinite(span_s + max_age_s)):
            raise ValueError(f"span_s and max_age_s must be positive, got {span_s}, {max_age_s}")
        self.span_us = round(span_s * 1e6)
        self.max_age_us = round(max_age_s * 1e6)
        self.reset()

    def reset(self) -> None:
        self._fixes: deque[tuple[int, tuple[float, float, float]]] = deque()
        self._yaws: deque[tuple[int, float]] = deque()  # (time_us, yaw_rad), recent
        self._accel_heading: tuple[float, float, float] | None = None  # in the yaw_mid frame
        self._mid_us = 0
        self._mid_yaw = 0.0

    def record_yaw(self, time_us: int, yaw_rad: float) -> None:
        """The yaw estimate at time_us (call at the filter rate), to look yaw up later."""
        yaws = self._yaws
        yaws.append((int(time_us), float(yaw_rad)))
        while yaws and yaws[0][0] < time_us - 2 * self.max_age_us - self.span_us:
            yaws.popleft()

    def _yaw_at(self, time_us: int) -> float | None:
        best = None
        for t, y in self._yaws:  # a few dozen entries: linear search is fine
            if t <= time_us:
                best = y
            else:
                return y if best is None else best
        return best

    def add_velocity(self, time_us: int, vel_ned_mps: tuple[float, float, float]) -> None:
        """One GPS velocity (m/s, NED) measured at time_us (its delay removed)."""
        fixes = self._fixes
        if fixes and time_us <= fixes[-1][0]:
            return
        fixes.append((int(time_us), tuple(float(v) for v in vel_ned_mps)))
        if len(fixes) >= 2 and fixes[-1][0] - fixes[-2][0] > self.max_age_us:
            while len(fixes) > 1:  # a gap: start again from this fix
                fixes.popleft()
        while len(fixes) > 2 and fixes[-1][0] - fixes[1][0] >= self.span_us:
            fixes.popleft()
        if len(fixes) < 2:
            return
        (t0, v0), (t1, v1) = fixes[0], fixes[-1]
        dt_s = (t1 - t0) * 1e-6
        a = tuple((b - c) / dt_s for b, c in zip(v1, v0, strict=True))
        mid = (t0 + t1) // 2
        yaw = self._yaw_at(mid)
        if yaw is None:
            yaw = 0.0
        c, s = math.cos(yaw), math.sin(yaw)
        self._accel_heading = (c * a[0] + s * a[1], -s * a[0] + c * a[1], a[2])  # Rz(-yaw) a
        self._mid_us, self._mid_yaw = mid, yaw

    def accel_ned(self, time_us: int, yaw_rad: float) -> tuple[float, float, float] | None:
        """The acceleration (m/s^2, NED) at time_us with the yaw estimate then, or None."""
        ah = self._accel_heading
        if ah is None or time_us - self._fixes[-1][0] > self.max_age_us:
            return None
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)  # Rz(yaw_now) a_heading
        return (c * ah[0] - s * ah[1], s * ah[0] + c * ah[1], ah[2])
