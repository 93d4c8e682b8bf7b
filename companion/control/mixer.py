"""Mixer: total thrust and three body torques -> four rotor speeds -> pulse widths.

Geometry of docs/ARCHITECTURE.md: "+" frame, motor 1 front (+x), 2 left (-y), 3 back
(-x), 4 right (+y); motors 1 and 3 counter-clockwise seen from above. With s_i = w_i^2:

    T     = k_T (s1 + s2 + s3 + s4)          (3.9)
    tau_x = l k_T (s2 - s4)                  (3.4)
    tau_y = l k_T (s1 - s3)                  (3.3)
    tau_z = d (s1 - s2 + s3 - s4)            (3.8, steady part)

whose inverse is exact in s_i (no linearisation); then w_i = sqrt(s_i) and the pulse
D_i = w_i / K_w (3.1 at steady state).

Priority when the motors saturate (keep attitude over climb):
1. roll and pitch torques: if their spread does not fit between the slowest and the
   fastest rotor speed, both are scaled down together (the torque direction is kept);
2. yaw torque: scaled down to fit in what roll and pitch leave, and so that the rotors
   can still give `keep_thrust_n` (the thrust that holds the vehicle up; the caller
   passes weight / tilt): yaw may take the climb margin, never the hover thrust;
3. thrust: the collective is shifted (up or down) until every rotor is inside its range,
   i.e. climb (or descent) is given up before attitude.
The result says what was achieved, so that the controllers can stop integrating and the
observer can predict with what the motors were actually told.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.model import VehicleModel


@dataclass(frozen=True, slots=True)
class MixResult:
    pulse_ms: tuple[float, float, float, float]
    thrust_n: float  # achieved (steady-state) thrust
    torque_nm: tuple[float, float, float]  # achieved (steady-state) torques
    saturated: bool  # something was scaled or shifted


class Mixer:
    def __init__(self, *, model: VehicleModel) -> None:
        self.model = model
        k_w = model.motor_gain_rad_s_per_ms
        self._k_t = model.thrust_coeff_n_per_rad2s2
        self._lk = model.arm_m * self._k_t
        self._d = model.yaw_drag_nm_per_rad2s2
        self._s_min = (k_w * model.pulse_min_ms) ** 2
        self._s_max = (k_w * model.pulse_max_ms) ** 2
        self._k_w = k_w

    def mix(
        self,
        thrust_n: float,
        torque_nm: tuple[float, float, float],
        *,
        keep_thrust_n: float = 0.0,
    ) -> MixResult:
        """Pulse widths (ms, motors 1-4) for a thrust (N, along body -z) and torques
        (N m, body FRD), within the pulse range, with the priority of the module doc."""
        tx, ty, tz = torque_nm
        if not all(math.isfinite(v) for v in (thrust_n, tx, ty, tz)):
            raise ValueError(f"thrust and torques must be finite: {thrust_n}, {torque_nm}")
        span = self._s_max - self._s_min
        saturated = False
        # Roll/pitch parts of s_i: (tau_x, tau_y) / (2 l k_T) on motors (2, 4) and (1, 3).
        rx = tx / (2.0 * self._lk)
        ry = ty / (2.0 * self._lk)
        spread_rp = 2.0 * max(abs(rx), abs(ry))
        if spread_rp > span:
            scale = span / spread_rp
            rx, ry, saturated = rx * scale, ry * scale, True
        # Yaw part: +tau_z / (4 d) on motors 1, 3 and - on 2, 4.
        rz = tz / (4.0 * self._d)
        # The spread (max - min) of the four parts (ry + z, rx - z, -ry + z, -rx - z) is
        # 2 max(|rx|, |ry|) for small |z| and 2 |z| + |rx| + |ry| beyond, so the largest
        # yaw part that fits is |z| = (span - |rx| - |ry|) / 2.
        rz_max = 0.5 * (span - abs(rx) - abs(ry))
        # Headroom above the collective that must be kept: the fastest rotor, with
        # max(|ry| + z, |rx| - z), must stay below s_max.
        base_keep = min(thrust_n, keep_thrust_n) / (4.0 * self._k_t)
        headroom = self._s_max - base_keep
        rz_max = min(rz_max, headroom - (abs(ry) if rz > 0 else abs(rx)))
        rz_max = max(rz_max, 0.0)
        if abs(rz) > rz_max:
            rz, saturated = math.copysign(rz_max, rz), True
        diff = (ry + rz, rx - rz, -ry + rz, -rx - rz)
        base = thrust_n / (4.0 * self._k_t)  # (3.9): collective s per motor
        base_lo = self._s_min - min(diff)
        base_hi = self._s_max - max(diff)
        if base < base_lo or base > base_hi:
            base = min(max(base, base_lo), base_hi)
            saturated = True
        s = [min(max(base + v, self._s_min), self._s_max) for v in diff]
        pulse = tuple(math.sqrt(v) / self._k_w for v in s)
        return MixResult(
            pulse_ms=pulse,  # type: ignore[arg-type]
            thrust_n=self._k_t * (s[0] + s[1] + s[2] + s[3]),
            torque_nm=(
                self._lk * (s[1] - s[3]),
                self._lk * (s[0] - s[2]),
                self._d * (s[0] - s[1] + s[2] - s[3]),
            ),
            saturated=saturated,
        )
