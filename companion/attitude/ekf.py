"""Extended Kalman filter on the full attitude with gyro-bias states (5.2.4, 20.2).

Nominal state: the quaternion q (body -> NED) and the gyro bias b. The filter's error
state is dx = [dtheta, db] (6), with the true attitude q (x) Exp(dtheta) (a rotation
vector in the body frame): the multiplicative form of the EKF, which keeps q a unit
quaternion instead of carrying its four components with a singular covariance.

Process (5.16), (5.18): q[k] = q[k-1] (x) Exp((w - b) Ts), b[k] = b[k-1].
Measurements (5.17), (5.19):
- accelerometer direction z = a / |a| = -(Rot e3) at rest (specific force), with
  adaptive R (R grows with | |a| - g |) and a gate (CommonParams.accel_gate_mps2);
- magnetic heading: the tilt-compensated heading of the magnetometer (rotations.
  magnetic_heading, with the filter's own roll and pitch), compared with the yaw of q.
  Only the direction of north matters, so neither the field's strength nor its
  inclination is needed, and a disturbed field cannot tilt the estimate. Samples whose
  field strength or dip angle strays from their running means are rejected.

The Jacobians A (5.20) and C (5.21) come from complex-step differentiation (5.26,
complex_step.complex_step_jacobian) of the functions below, written in complex-safe
arithmetic; tests compare them with the analytic derivatives.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from companion.attitude.base import (
    AttitudeEstimate,
    AttitudeEstimator,
    CommonParams,
    non_negative,
    positive,
)
from companion.attitude.complex_step import atan2_cs, complex_step_jacobian
from companion.attitude.rotations import (
    euler_from_quat,
    magnetic_heading,
    quat_exp,
    quat_from_euler,
    quat_multiply,
    quat_normalize,
    tilt_from_accel,
    wrap_pi,
)

GYRO_VAR_19_5 = (1.264e-6, 2.221e-6, 0.757e-6)  # (rad/s)^2, (19.5)


# -- complex-safe model functions (used with real and complex-step arguments) --------
def exp_cs(rx, ry, rz):
    """Exp of a rotation vector, analytic in its argument (no abs, no branches on the
    perturbed part)."""
    a2 = rx * rx + ry * ry + rz * rz
    if abs(a2) < 1e-12:
        s = 0.5 - a2 / 48.0
        return (1.0 - a2 / 8.0, s * rx, s * ry, s * rz)
    a = cmath.sqrt(a2)
    s = cmath.sin(0.5 * a) / a
    return (cmath.cos(0.5 * a), s * rx, s * ry, s * rz)


def chart_cs(q):
    """Rotation vector of a quaternion near identity to first order, 2 v / w (twice the
    Gibbs vector): analytic, and equal to Log at first order, which is all the
    Jacobians at dx = 0 need."""
    w = q[0]
    return (2.0 * q[1] / w, 2.0 * q[2] / w, 2.0 * q[3] / w)


def attitude_error_after_step(dtheta, rot_u):
    """The attitude error after a prediction step as a function of the error before
    it: q+ (x) Exp(dtheta+) = q (x) Exp(dtheta) (x) Exp(u) with q+ = q (x) Exp(u), so
    Exp(dtheta+) = Exp(u)^-1 (x) Exp(dtheta) (x) Exp(u)."""
    inv_u = (rot_u[0], -rot_u[1], -rot_u[2], -rot_u[3])
    return chart_cs(quat_multiply(inv_u, quat_multiply(exp_cs(*dtheta), rot_u)))


def attitude_error_from_bias(dbias, rot_u, u, dt):
    """The attitude error after a step caused by a bias error db:
    q (x) Exp(u - db dt) = q+ (x) Exp(dtheta+)."""
    inv_u = (rot_u[0], -rot_u[1], -rot_u[2], -rot_u[3])
    step = exp_cs(u[0] - dbias[0] * dt, u[1] - dbias[1] * dt, u[2] - dbias[2] * dt)
    return chart_cs(quat_multiply(inv_u, step))


def process_jacobian(rot_u, u, dt) -> np.ndarray:
    """A of (5.20) for the error state [dtheta, db], by complex step (5.26):
    [[d dtheta+/d dtheta, d dtheta+/d db], [0, I]] (the bias is a random walk)."""
    a = np.eye(6)
    zero3 = (0.0, 0.0, 0.0)
    a[:3, :3] = complex_step_jacobian(lambda e: attitude_error_after_step(e, rot_u), zero3)
    a[:3, 3:] = complex_step_jacobian(lambda e: attitude_error_from_bias(e, rot_u, u, dt), zero3)
    return a


def gravity_direction(dx, q):
    """Predicted accelerometer direction a/|a| = -(Rot e3) for q (x) Exp(dtheta)."""
    w, x, y, z = quat_multiply(q, exp_cs(dx[0], dx[1], dx[2]))
    return (-2.0 * (x * z - w * y), -2.0 * (y * z + w * x), -(1.0 - 2.0 * (x * x + y * y)))


def yaw_of(dx, q):
    """Yaw of q (x) Exp(dtheta)."""
    w, x, y, z = quat_multiply(q, exp_cs(dx[0], dx[1], dx[2]))
    return (atan2_cs(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)),)


@dataclass(frozen=True, kw_only=True)
class EkfParams(CommonParams):
    """gyro_var_rad2_s2: per-sample gyro variance (19.5), propagated as Ts^2 var.
    attitude_psd: extra attitude random walk (rad^2/s) for what the gyro model misses.
    bias_psd: gyro-bias random walk ((rad/s)^2/s).
    accel_var: variance of the measured unit gravity direction (19.4, about 2.3e-4).
    accel_norm_sigma_mps2: adaptive R, R * (1 + ((|a| - g) / sigma)^2).
    heading_var_rad2: variance of the magnetic heading.
    mag_norm_gate, mag_dip_gate_rad: reject a magnetometer sample whose strength differs
        by more than this fraction, or whose dip differs by more than this angle, from
        their running means (time constant mag_ref_tau_s).
    initial_angle_var_rad2, initial_bias_var: initial covariance (bias: (0.1 rad/s)^2
        covers the report's 6 deg/s bias, 19.2)."""

    gyro_var_rad2_s2: tuple[float, float, float] = GYRO_VAR_19_5
    attitude_psd: float = 1e-6
    bias_psd: float = 1e-8
    accel_var: float = 2.3e-4
    accel_norm_sigma_mps2: float = 0.5
    heading_var_rad2: float = 3e-3
    mag_norm_gate: float = 0.15
    mag_dip_gate_rad: float = math.radians(10.0)
    mag_ref_tau_s: float = 30.0
    initial_angle_var_rad2: float = 0.3
    initial_bias_var: float = 0.01

    def __post_init__(self) -> None:
        super().__post_init__()
        v = self.gyro_var_rad2_s2
        if len(v) != 3 or not all(math.isfinite(x) and x >= 0 for x in v):
            raise ValueError(f"gyro_var_rad2_s2 must be 3 values >= 0, got {v!r}")
        non_negative("attitude_psd", self.attitude_psd)
        non_negative("bias_psd", self.bias_psd)
        for name in (
            "accel_var",
            "accel_norm_sigma_mps2",
            "heading_var_rad2",
            "mag_norm_gate",
            "mag_dip_gate_rad",
            "mag_ref_tau_s",
            "initial_angle_var_rad2",
            "initial_bias_var",
        ):
            positive(name, getattr(self, name))


class ExtendedKalmanFilter(AttitudeEstimator):
    Params = EkfParams
    name = "ekf"
    params: EkfParams

    def _reset_state(self) -> None:
        p = self.params
        self._q: tuple[float, float, float, float] | None = None
        self._b = (0.0, 0.0, 0.0)
        self._p = np.diag([p.initial_angle_var_rad2] * 3 + [p.initial_bias_var] * 3)
        self._mag_ref: list[float] | None = None  # running mean of |m| and dip
        self._qd_dt = -1.0

    def _start(self, accel, accel_norm, mag) -> None:
        p = self.params
        if p.initial_quat_wxyz is not None:
            self._q = p.initial_quat_wxyz
            return
        roll, pitch = tilt_from_accel(*accel) if accel_norm > 0.0 else (0.0, 0.0)
        yaw = 0.0
        if mag is not None:
            yaw = wrap_pi(magnetic_heading(*mag, roll, pitch) + p.declination_rad)
        self._q = quat_from_euler(roll, pitch, yaw)

    def _update(self, gyro, accel, accel_norm, mag, dt, motor_input) -> AttitudeEstimate:
        p = self.params
        if self._q is None:  # the first sample sets the state: no prediction
            self._start(accel, accel_norm, mag)
            q, b, cov = self._q, self._b, self._p
        else:
            q, b = self._q, self._b
            # predict (5.18), A by complex step (5.20)
            u = ((gyro[0] - b[0]) * dt, (gyro[1] - b[1]) * dt, (gyro[2] - b[2]) * dt)
            rot_u = quat_exp(*u)
            a = process_jacobian(rot_u, u, dt)
            q = quat_multiply(q, rot_u)
            cov = a @ self._p @ a.T + self._process_noise(dt)
        if accel_norm > 0.0:
            # accelerometer direction, C by complex step (5.21)
            h = complex_step_jacobian(
                lambda e: gravity_direction(e, q), (0.0,) * 6, columns=(0, 1, 2)
            )
            pred = gravity_direction((0.0, 0.0, 0.0), q)
            inv_n = 1.0 / accel_norm
            mismatch = (accel_norm - p.g_mps2) / p.accel_norm_sigma_mps2
            r = p.accel_var * (1.0 + mismatch * mismatch)
            nu = np.array(
                [accel[0] * inv_n - pred[0], accel[1] * inv_n - pred[1], accel[2] * inv_n - pred[2]]
            )
            ph = cov @ h.T
            s = h @ ph
            s[0, 0] += r
            s[1, 1] += r
            s[2, 2] += r
            k = ph @ np.linalg.inv(s)  # (5.10)
            dx = k @ nu
            cov = cov - k @ ph.T  # (5.11)
            q, b = self._inject(q, b, dx)
        if mag is not None and self._mag_ok(mag, accel, accel_norm, q, dt):
            roll, pitch, yaw = euler_from_quat(q)
            heading = wrap_pi(magnetic_heading(*mag, roll, pitch) + p.declination_rad)
            h = complex_step_jacobian(lambda e: yaw_of(e, q), (0.0,) * 6, columns=(0, 1, 2))
            nu_h = wrap_pi(heading - yaw)
            ph = cov @ h[0]
            s = float(h[0] @ ph) + p.heading_var_rad2
            k = ph / s
            cov = cov - k[:, None] * ph[None, :]
            q, b = self._inject(q, b, k * nu_h)
        cov = 0.5 * (cov + cov.T)
        self._q, self._b, self._p = q, b, cov
        roll, pitch, yaw = euler_from_quat(q)
        b0 = p.gyro_bias_rad_s
        return AttitudeEstimate(
            q,
            roll,
            pitch,
            yaw,
            (gyro[0] - b[0], gyro[1] - b[1], gyro[2] - b[2]),
            (b[0] + b0[0], b[1] + b0[1], b[2] + b0[2]),
            cov.copy(),
        )

    def _process_noise(self, dt: float) -> np.ndarray:
        """Q of one step: gyro noise through the integration, attitude and bias walks."""
        if dt != self._qd_dt:
            p = self.params
            gv = p.gyro_var_rad2_s2
            att = p.attitude_psd * dt
            self._qd = np.diag([v * dt * dt + att for v in gv] + [p.bias_psd * dt] * 3)
            self._qd_dt = dt
        return self._qd

    @staticmethod
    def _inject(q, b, dx):
        """Fold the estimated error into the nominal state (the error resets to 0)."""
        q = quat_normalize(quat_multiply(q, quat_exp(float(dx[0]), float(dx[1]), float(dx[2]))))
        return q, (b[0] + float(dx[3]), b[1] + float(dx[4]), b[2] + float(dx[5]))

    def _mag_ok(self, mag, accel, accel_norm, q, dt) -> bool:
        """Reject magnetometer samples whose strength or dip angle strays from their
        running means (a magnet or a motor nearby)."""
        p = self.params
        norm = math.sqrt(mag[0] * mag[0] + mag[1] * mag[1] + mag[2] * mag[2])
        # dip: angle between the field and the horizontal, using the estimated down axis
        w, x, y, z = q
        down = (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))
        sin_dip = (mag[0] * down[0] + mag[1] * down[1] + mag[2] * down[2]) / norm
        dip = math.asin(max(-1.0, min(1.0, sin_dip)))
        ref = self._mag_ref
        if ref is None:
            self._mag_ref = [norm, dip]
            return True
        alpha = min(1.0, dt / p.mag_ref_tau_s)
        ok = abs(norm / ref[0] - 1.0) <= p.mag_norm_gate and abs(dip - ref[1]) <= p.mag_dip_gate_rad
        ref[0] += alpha * (norm - ref[0])
        ref[1] += alpha * (dip - ref[1])
        return ok
