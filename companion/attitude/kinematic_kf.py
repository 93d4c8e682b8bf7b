"""Kinematic Kalman filter (5.2.3, 5.13-5.15, 6.2, 20.1, E.2.2).

State x: the NED down axis seen in the body, Rot e3 (the third column of 3.13), a unit
vector; no vehicle model is needed (5.2.3). Transition (5.13)-(5.15):
x[k] = Phi[k] x[k-1], Phi[k] = expm(S(w) Ts) with S(w) of (5.13). Phi is computed in
closed form (rotations.expm_s, the exact exponential); ``expm_terms`` > 0 uses the
report's truncated series (6.2) instead, to show its error.

Measurement: the accelerometer direction, z = -a / |a| (specific force points up at
rest, ARCHITECTURE.md; the report's code E.2.2 feeds the raw reading with the opposite
sign convention), y = x (5.14). Accelerations of the vehicle are noise to this filter
(5.2.3): R grows with the mismatch between |a| and g (adaptive R), and the update is
skipped past the gate (CommonParams.accel_gate_mps2) or in free fall.

Q: the gyro noise carried through the transition, Ts^2 [x]x Sigma_gyro [x]x^T (the
report sets Q to the gyro covariance, 6.3), plus a random walk tilt_noise_var_per_s * Ts
for everything the gyro model leaves out (residual bias, vibration).

Roll and pitch come from x as in E.2.2: roll = atan2(x_y, x_z),
pitch = atan2(-x_x, sqrt(x_y^2 + x_z^2)). Yaw: a complementary filter (axis.py) on the
tilt-compensated magnetic heading, as for the other tilt-only filters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.attitude.axis import ComplementaryAxis
from companion.attitude.base import (
    AttitudeEstimate,
    AttitudeEstimator,
    CommonParams,
    non_negative,
    positive,
)
from companion.attitude.rotations import (
    down_in_body,
    euler_rates,
    expm_s,
    expm_s_series,
    initial_euler,
    magnetic_heading,
    quat_from_euler,
    wrap_pi,
)

GYRO_VAR_19_5 = (1.264e-6, 2.221e-6, 0.757e-6)  # (rad/s)^2, (19.5)
# (19.4) tilt-angle variances: 2.710e-4 (roll, seen on body y) and 1.980e-4 rad^2
# (pitch, body x); the unit gravity vector's components carry these variances; z is
# taken as their mean (the report has NaN).
ACCEL_DIR_VAR_19_4 = (1.980e-4, 2.710e-4, 2.345e-4)


@dataclass(frozen=True, kw_only=True)
class KinematicKfParams(CommonParams):
    """accel_var: variance of the measured unit gravity vector per axis (19.4).
    gyro_var_rad2_s2: per-sample gyro variance (19.5).
    tilt_noise_var_per_s: random walk added to the state per second (chosen: the
        report tuned Q by a binary search, 6.4; tuning.tune_kalman repeats that).
    accel_norm_sigma_mps2: adaptive R, R * (1 + ((|a| - g) / sigma)^2).
    expm_terms: 0 = exact Phi; n > 0 = the first n terms of the series (6.2).
    initial_var: initial variance of each state component.
    yaw_kp, yaw_ki: the heading complementary filter (as cf2)."""

    accel_var: tuple[float, float, float] = ACCEL_DIR_VAR_19_4
    gyro_var_rad2_s2: tuple[float, float, float] = GYRO_VAR_19_5
    tilt_noise_var_per_s: float = 2e-4
    accel_norm_sigma_mps2: float = 1.0
    expm_terms: int = 0
    initial_var: float = 0.1
    yaw_kp: float = 0.5
    yaw_ki: float = 0.05

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("accel_var", "gyro_var_rad2_s2"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(x) and x >= 0 for x in v):
                raise ValueError(f"{name} must be 3 finite values >= 0, got {v!r}")
        if min(self.accel_var) <= 0:
            raise ValueError(f"accel_var must be positive, got {self.accel_var!r}")
        non_negative("tilt_noise_var_per_s", self.tilt_noise_var_per_s)
        positive("accel_norm_sigma_mps2", self.accel_norm_sigma_mps2)
        positive("initial_var", self.initial_var)
        non_negative("yaw_kp", self.yaw_kp)
        non_negative("yaw_ki", self.yaw_ki)
        if not (isinstance(self.expm_terms, int) and self.expm_terms >= 0):
            raise ValueError(f"expm_terms must be an integer >= 0, got {self.expm_terms!r}")


class KinematicKalmanFilter(AttitudeEstimator):
    Params = KinematicKfParams
    name = "kinematic_kf"
    params: KinematicKfParams

    def _reset_state(self) -> None:
        p = self.params
        self._x: np.ndarray | None = None
        self._p = np.eye(3) * p.initial_var
        self._r = np.diag(p.accel_var)
        self._sigma_g = np.diag(p.gyro_var_rad2_s2)
        self._yaw = ComplementaryAxis(p.yaw_kp, p.yaw_ki)

    def _update(self, gyro, accel, accel_norm, mag, dt, motor_input) -> AttitudeEstimate:
        p = self.params
        if self._x is None:
            roll0, pitch0, yaw0 = initial_euler(
                p.initial_quat_wxyz, accel, accel_norm, mag, p.declination_rad
            )
            self._x = np.array(down_in_body(quat_from_euler(roll0, pitch0, yaw0)))
            self._yaw.start(yaw0, euler_rates(roll0, pitch0, *gyro)[2])
            first = True  # the first sample sets the state: no prediction
        else:
            first = False
        if first:
            x, cov = self._x, self._p
        else:
            # predict (5.15): x = Phi x, P = Phi P Phi^T + Q
            phi = expm_s_series(*gyro, dt, p.expm_terms) if p.expm_terms else expm_s(*gyro, dt)
            x = phi @ self._x
            xx, xy, xz = x
            cross = np.array([[0.0, -xz, xy], [xz, 0.0, -xx], [-xy, xx, 0.0]])  # [x]x
            q = (dt * dt) * (cross @ self._sigma_g @ cross.T)
            q[0, 0] += p.tilt_noise_var_per_s * dt
            q[1, 1] += p.tilt_noise_var_per_s * dt
            q[2, 2] += p.tilt_noise_var_per_s * dt
            cov = phi @ self._p @ phi.T + q
        if accel_norm > 0.0:
            # correct (5.10), (5.11) with C = I: K = P (P + R)^-1
            z = np.array(accel) * (-1.0 / accel_norm)
            mismatch = (accel_norm - p.g_mps2) / p.accel_norm_sigma_mps2
            s = cov + self._r * (1.0 + mismatch * mismatch)
            k = np.linalg.solve(s, cov).T  # cov and s symmetric: (S^-1 P)^T = P S^-1
            x = x + k @ (z - x)
            cov = cov - k @ cov
            cov = 0.5 * (cov + cov.T)
        n = math.sqrt(float(x @ x))
        if n > 1e-9:
            x = x / n  # a direction: keep it unit (the report's filter lets it drift)
        self._x = x
        self._p = cov
        xx, xy, xz = float(x[0]), float(x[1]), float(x[2])
        roll = math.atan2(xy, xz)  # E.2.2
        pitch = math.atan2(-xx, math.sqrt(xy * xy + xz * xz))
        heading = None
        if mag is not None:
            heading = wrap_pi(magnetic_heading(*mag, roll, pitch) + p.declination_rad)
        if first:
            yaw = self._yaw.theta
        else:
            yaw = self._yaw.step(euler_rates(roll, pitch, *gyro)[2], heading, dt)
        return AttitudeEstimate(
            quat_from_euler(roll, pitch, yaw), roll, pitch, yaw, gyro, None, cov.copy()
        )
