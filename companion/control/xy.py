"""Horizontal position controller: position and velocity NED -> desired horizontal
acceleration (DLQR with integral action on the models 23.3, 23.4) -> roll and pitch
set-points (3.10, 3.11 inverted at the current yaw), within the 30 degree tilt limit.

Per axis (north, east), states (position error, velocity error, integral of the position
error) and input the horizontal acceleration a:

    a = a_ref + (c / m) v_ref - K_p (x - x_ref) - K_I z          (18.6 on 23.3/23.4)

where a_ref and v_ref are the reference's acceleration and velocity (the drag term
(c / m) v_ref is what holding that speed costs, 23.3). The integral removes steady
forces the model does not know, wind above all. The commanded acceleration is limited to
g tan(30 deg) in magnitude (3.2.2); while it is limited the integral does not grow in
the direction that is limited (anti-windup).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.control.attitude import TILT_LIMIT_RAD
from companion.control.design import augment_integral, bryson, dlqr
from companion.model import G_MPS2, VehicleModel, horizontal_channel


@dataclass(frozen=True, kw_only=True)
class XyWeights:
    """Bryson's-rule table (7.2) of the horizontal loop, the same for north and east:

    | state / input                 | largest acceptable |
    |-------------------------------|--------------------|
    | position error                | 0.5 m              |
    | velocity error                | 1.0 m/s            |
    | integral of position error    | 1.5 m s            |
    | horizontal acceleration (in)  | 1.5 m/s^2          |

    The loop comes out near 1 rad/s, several times slower than the attitude loop
    (about 10 rad/s), so that the attitude loop can be treated as instantaneous.
    """

    position_max_m: float = 0.5
    velocity_max_mps: float = 1.0
    integral_max_m_s: float = 1.5
    accel_max_mps2: float = 1.5
    tilt_limit_rad: float = TILT_LIMIT_RAD

    def __post_init__(self) -> None:
        for name in ("position_max_m", "velocity_max_mps", "integral_max_m_s", "accel_max_mps2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v}")
        if not 0 < self.tilt_limit_rad <= TILT_LIMIT_RAD:
            raise ValueError(f"tilt_limit_rad must be in (0, 30 deg], got {self.tilt_limit_rad}")


def tilt_from_accel(
    accel_north_mps2: float, accel_east_mps2: float, yaw_rad: float
) -> tuple[float, float]:
    """Roll and pitch (rad) that give the horizontal acceleration (a_N, a_E) at yaw psi
    while holding altitude: (3.10), (3.11) inverted.

    In NED with FRD and thrust T along -z_body, (3.10), (3.11) read
    a_N = -(T/m)(c_phi s_theta c_psi + s_phi s_psi), a_E = -(T/m)(c_phi s_theta s_psi -
    s_phi c_psi); rotated into the heading frame, a_fwd = -(T/m) c_phi s_theta and
    a_right = (T/m) s_phi, and holding altitude, (T/m) c_phi c_theta = g (3.9), gives
    theta = atan(-a_fwd / g), phi = atan(a_right cos(theta) / g)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    a_fwd = c * accel_north_mps2 + s * accel_east_mps2
    a_right = -s * accel_north_mps2 + c * accel_east_mps2
    pitch = math.atan2(-a_fwd, G_MPS2)
    roll = math.atan2(a_right * math.cos(pitch), G_MPS2)
    return roll, pitch


class XyController:
    """`update` once per controller period; `reset` before a new flight."""

    def __init__(
        self,
        *,
        model: VehicleModel | None = None,
        ts_s: float = 0.02,
        weights: XyWeights | None = None,
    ) -> None:
        self.model = model = model or VehicleModel()
        self.weights = w = weights or XyWeights()
        self.ts_s = ts_s
        q = bryson([w.position_max_m, w.velocity_max_mps, w.integral_max_m_s])
        r = bryson([w.accel_max_mps2])
        gains = []
        for axis in (0, 1):
            ch = horizontal_channel(model, axis, ts_s)
            phi_aug, gamma_aug = augment_integral(ch.phi, ch.gamma, 0, ts_s)
            k = dlqr(phi_aug, gamma_aug, q, r)
            gains.append(tuple(float(v) for v in k[0]))
        self.gains = tuple(gains)  # (K_p position, K_p velocity, K_I) per axis
        self._drag_per_kg = tuple(c / model.mass_kg for c in model.linear_drag_nspm[:2])
        self.accel_limit_mps2 = G_MPS2 * math.tan(w.tilt_limit_rad)  # (3.2.2)
        self.limited = False
        self.integral = [0.0, 0.0]

    def reset(self) -> None:
        self.integral = [0.0, 0.0]
        self.limited = False

    def update(
        self,
        pos_ne_m: tuple[float, float],
        vel_ne_mps: tuple[float, float],
        ref_pos_ne_m: tuple[float, float],
        ref_vel_ne_mps: tuple[float, float] = (0.0, 0.0),
        ref_accel_ne_mps2: tuple[float, float] = (0.0, 0.0),
        *,
        integrate: bool = True,
    ) -> tuple[float, float]:
        """Desired horizontal acceleration (north, east) in m/s^2, magnitude limited.
        integrate=False holds the integrals (on the ground)."""
        accel = []
        errors = []
        for i in (0, 1):
            k_pos, k_vel, k_int = self.gains[i]
            e_pos = pos_ne_m[i] - ref_pos_ne_m[i]
            e_vel = vel_ne_mps[i] - ref_vel_ne_mps[i]
            a_ff = ref_accel_ne_mps2[i] + self._drag_per_kg[i] * ref_vel_ne_mps[i]  # (23.3)
            accel.append(a_ff - k_pos * e_pos - k_vel * e_vel - k_int * self.integral[i])
            errors.append(e_pos)
        norm = math.hypot(accel[0], accel[1])
        limit = self.accel_limit_mps2
        self.limited = norm > limit
        scale = limit / norm if self.limited else 1.0
        for i in (0, 1) if integrate else ():
            k_int = self.gains[i][2]
            step = self.ts_s * errors[i]  # (18.3)
            # Anti-windup: while limited, do not integrate towards more of the same.
            if self.limited and (-k_int * step) * accel[i] > 0:
                continue
            z_max = limit / k_int
            self.integral[i] = min(max(self.integral[i] + step, -z_max), z_max)
        return accel[0] * scale, accel[1] * scale
