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
2. thrust: the collective is shifted (up or down) until roll and pitch fit, i.e. climb
   (or descent) is given up before roll and pitch;
3. yaw torque, the weakest of the four (3.8): scaled down to what is left around that
   collective. Yaw never takes thrust: a heading error never stops a take-off or costs
   altitude.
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

    def mix(self, thrust_n: float, torque_nm: tuple[float, float, float]) -> MixResult:
        """Pulse widths (ms, motors 1-4) for a thrust (N, along body -z) and torques
        (N m, body FRD), within the pulse range, with the priority of the module doc."""
        tx, ty, tz = torque_nm
        if not all(math.isfinite(v) for v in (thrust_n, tx, ty, tz)):
            raise ValueError(f"thrust and torques must be finite: {thrust_n}, {torque_nm}")
        s_min, s_max = self._s_min, self._s_max
        saturated = False
        # 1. Roll/pitch parts of s_i: +-tau_x / (2 l k_T) on motors 2, 4 (3.4) and
        # +-tau_y / (2 l k_T) on motors 1, 3 (3.3).
        rx = tx / (2.0 * self._lk)
        ry = ty / (2.0 * self._lk)
        half = max(abs(rx), abs(ry))
        if 2.0 * half > s_max - s_min:
            scale = (s_max - s_min) / (2.0 * half)
            rx, ry, half, saturated = rx * scale, ry * scale, half * scale, True
        # 2. Collective s per motor (3.9), shifted so that roll and pitch fit.
        base = thrust_n / (4.0 * self._k_t)
        if not s_min + half <= base <= s_max - half:
            base = min(max(base, s_min + half), s_max - half)
            saturated = True
        # 3. Yaw part +rz on motors 1, 3 and -rz on 2, 4 (3.8), within what is left.
        rz = tz / (4.0 * self._d)
        if rz >= 0.0:
            rz_max = min(s_max - base - abs(ry), base - abs(rx) - s_min)
        else:
            rz_max = min(s_max - base - abs(rx), base - abs(ry) - s_min)
        rz_max = max(rz_max, 0.0)
        if abs(rz) > rz_max:
            rz, saturated = math.copysign(rz_max, rz), True
        s = (base + ry + rz, base + rx - rz, base - ry + rz, base - rx - rz)
        s = tuple(min(max(v, s_min), s_max) for v in s)  # rounding only
        return MixResult(
            pulse_ms=tuple(math.sqrt(v) / self._k_w for v in s),  # type: ignore[arg-type]
            thrust_n=self._k_t * (s[0] + s[1] + s[2] + s[3]),
            torque_nm=(
                self._lk * (s[1] - s[3]),
                self._lk * (s[0] - s[2]),
                self._d * (s[0] - s[1] + s[2] - s[3]),
            ),
            saturated=saturated,
        )
