"""Heading from GPS velocity without a magnetometer: a Gaussian sum of yaw hypotheses.

A vehicle without a usable magnetometer (none fitted, or one the motors disturb) has no
heading at start-up, and every filter that rotates the vehicle's acceleration into NED
(the GPS-aided tilt, the GPS/INS filter) needs one. Its acceleration tells it, once the
vehicle manoeuvres: the specific force measured in the level (heading-free) frame,
turned by the right heading, integrates to the velocity change that GPS measures. An
EKF started at one wrong heading does not converge from far away (the model is not
linear in yaw), so, as PX4's EKF2 does (its EKF-GSF yaw estimator), N small filters
start at headings spread around the circle, each with the state

    x_i = [v_north, v_east, yaw]  (m/s, m/s, rad)

predicted with the level-frame velocity increment dv_l (m/s) and the heading change
dpsi (rad) of the period:

    v_n += cos(yaw) dv_lx - sin(yaw) dv_ly,   v_e += sin(yaw) dv_lx + cos(yaw) dv_ly,
    yaw += dpsi,

and corrected by each GPS velocity (north, east). Each filter's weight is multiplied by
the likelihood of its innovation, N(y; 0, S); the composite heading is the weighted
circular mean and its variance the weighted spread plus the filters' own variances.
Weights are kept above WEIGHT_FLOOR so that a hypothesis dropped during a hover (when
nothing is observable) can come back. Gravity drops out in the level frame; a tilt error
(1 deg is 0.17 m/s^2 of false acceleration) is covered by the accelerations' noise,
ACCEL_NOISE_MPS2.

The level frame comes from a tilt filter of its own (TiltAhrs), not from the attitude
estimator it is to align: before its heading is known, that estimator has only the
accelerometer, and on a lively start its tilt can be tens of degrees off (the qdr
paths), which would feed the wrong acceleration to every hypothesis. TiltAhrs is a
complementary filter with a slow gain (AHRS_TILT_GAIN_PER_S, a 5 s time constant, and
an integral for the gyro bias, AHRS_BIAS_GAIN_PER_S2), as PX4's EKF-GSF gives each of its
models: slow enough to average the vehicle's own accelerations out.

The filter is cheap (vectorised over the N models) and runs at the control rate.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

N_MODELS = 8
ACCEL_NOISE_MPS2 = 2.0  # white acceleration noise of the level-frame specific force
YAW_RATE_NOISE_RAD_S = 0.05
INITIAL_VEL_VAR_M2_S2 = 0.5**2
WEIGHT_FLOOR = 1e-3
MIN_VEL_NOISE_MPS = 0.3  # a receiver's velocity, at least this noisy (1 sigma)
AHRS_TILT_GAIN_PER_S = 0.2  # tilt correction (1/s): a 5 s time constant, after 1/t
AHRS_BIAS_GAIN_PER_S2 = 0.04  # integral of the correction: the gyro's bias
AHRS_BIAS_LIMIT_RAD_S = math.radians(10.0)


class TiltAhrs:
    """A slow complementary tilt filter (module docstring): ``update`` per IMU sample;
    ``rot`` is R body -> NED (its heading is the gyro's integral, not a heading)."""

    def __init__(self) -> None:
        self.rot: np.ndarray | None = None
        self.bias = np.zeros(3)
        self.elapsed_s = 0.0

    def update(self, gyro_rad_s, accel_mps2, dt_s: float) -> None:
        a = np.asarray(accel_mps2, float)
        n = float(np.linalg.norm(a))
        if self.rot is None:
            if n < 1e-3:
                return
            down = -a / n  # the measured down in the body
            rot, _ = Rotation.align_vectors([[0.0, 0.0, 1.0]], [down])
            self.rot = rot.as_matrix()
            return
        w = np.asarray(gyro_rad_s, float) - self.bias
        self.elapsed_s += dt_s
        if n > 1e-3:
            d_meas = -a / n
            d_est = self.rot[2]  # NED down in the body: the third row of R body -> NED
            err = np.cross(d_meas, d_est)  # turns d_est toward d_meas
            # at first the running mean of all the samples so far (gain 1/t: the first
            # sample is no better than the others), then the slow gain
            gain = max(AHRS_TILT_GAIN_PER_S, 1.0 / max(self.elapsed_s, dt_s))
            w = w + min(gain, 0.5 / dt_s) * err
            self.bias = np.clip(self.bias - AHRS_BIAS_GAIN_PER_S2 * err * dt_s,
                                -AHRS_BIAS_LIMIT_RAD_S, AHRS_BIAS_LIMIT_RAD_S)  # fmt: skip
        self.rot = self.rot @ Rotation.from_rotvec(w * dt_s).as_matrix()

    def level(self, accel_mps2, gyro_rad_s):
        """The specific force in the heading frame (x forward-level, y right-level) and
        the rate of turn about the vertical (rad/s), or None before the first sample."""
        if self.rot is None:
            return None
        r = self.rot
        f_n = r @ np.asarray(accel_mps2, float)
        heading = math.atan2(r[1, 0], r[0, 0])
        c, s = math.cos(heading), math.sin(heading)
        rate = float(r[2] @ (np.asarray(gyro_rad_s, float) - self.bias))
        return (c * f_n[0] + s * f_n[1], -s * f_n[0] + c * f_n[1]), rate


class YawGsf:
    """``predict`` once per control period, ``update`` per GPS velocity; ``yaw_rad`` and
    ``yaw_var_rad2`` give the composite heading (None before the first GPS velocity)."""

    def __init__(self, n_models: int = N_MODELS) -> None:
        if n_models < 2:
            raise ValueError(f"n_models must be >= 2, got {n_models}")
        self.n = n_models
        self.reset()

    def reset(self) -> None:
        self.x: np.ndarray | None = None  # (N, 3)
        self.p: np.ndarray | None = None  # (N, 3, 3)
        self.w = np.full(self.n, 1.0 / self.n)
        self.updates = 0

    def _start(self, vel_ne_mps) -> None:
        n = self.n
        self.x = np.zeros((n, 3))
        self.x[:, 0], self.x[:, 1] = vel_ne_mps
        self.x[:, 2] = -math.pi + 2.0 * math.pi * (np.arange(n) + 0.5) / n
        spread = (math.pi / n) ** 2  # each hypothesis covers its share of the circle
        self.p = np.zeros((n, 3, 3))
        self.p[:, 0, 0] = self.p[:, 1, 1] = INITIAL_VEL_VAR_M2_S2
        self.p[:, 2, 2] = spread

    def predict(self, dvel_level_mps, dyaw_rad: float, dt_s: float) -> None:
        """One period: the level-frame velocity increment (x forward-level, y
        right-level, m/s) and the heading change (rad) over dt_s."""
        if self.x is None or dt_s <= 0.0:
            return
        dvx, dvy = float(dvel_level_mps[0]), float(dvel_level_mps[1])
        yaw = self.x[:, 2]
        c, s = np.cos(yaw), np.sin(yaw)
        self.x[:, 0] += c * dvx - s * dvy
        self.x[:, 1] += s * dvx + c * dvy
        self.x[:, 2] = np.angle(np.exp(1j * (yaw + dyaw_rad)))
        f02 = -s * dvx - c * dvy  # d v_n / d yaw
        f12 = c * dvx - s * dvy  # d v_e / d yaw
        p = self.p
        # P <- F P F^T + Q with F = I + [[0, 0, f02], [0, 0, f12], [0, 0, 0]]
        col2 = p[:, :, 2].copy()
        p[:, :, 0] += f02[:, None] * col2
        p[:, :, 1] += f12[:, None] * col2
        row2 = p[:, 2, :].copy()
        p[:, 0, :] += f02[:, None] * row2
        p[:, 1, :] += f12[:, None] * row2
        q_v = (ACCEL_NOISE_MPS2 * dt_s) ** 2
        p[:, 0, 0] += q_v
        p[:, 1, 1] += q_v
        p[:, 2, 2] += (YAW_RATE_NOISE_RAD_S * dt_s) ** 2

    def update(self, vel_ne_mps, vel_sigma_mps: float) -> None:
        """One GPS velocity (north, east, m/s) with its 1-sigma accuracy."""
        vel = np.array([float(vel_ne_mps[0]), float(vel_ne_mps[1])])
        if not np.isfinite(vel).all():
            return
        if self.x is None:
            self._start(vel)
            return
        r = max(vel_sigma_mps if math.isfinite(vel_sigma_mps) else 0.0, MIN_VEL_NOISE_MPS) ** 2
        p = self.p
        y = vel[None, :] - self.x[:, :2]  # (N, 2)
        s = p[:, :2, :2] + r * np.eye(2)[None]
        det = s[:, 0, 0] * s[:, 1, 1] - s[:, 0, 1] * s[:, 1, 0]
        inv = np.empty_like(s)
        inv[:, 0, 0], inv[:, 1, 1] = s[:, 1, 1] / det, s[:, 0, 0] / det
        inv[:, 0, 1], inv[:, 1, 0] = -s[:, 0, 1] / det, -s[:, 1, 0] / det
        k = np.einsum("nij,njk->nik", p[:, :, :2], inv)  # (N, 3, 2)
        self.x += np.einsum("nij,nj->ni", k, y)
        self.x[:, 2] = np.angle(np.exp(1j * self.x[:, 2]))
        self.p = p - np.einsum("nij,njk->nik", k, p[:, :2, :])
        self.p = 0.5 * (self.p + np.transpose(self.p, (0, 2, 1)))
        m = np.einsum("ni,nij,nj->n", y, inv, y)
        log_l = -0.5 * m - 0.5 * np.log(det)
        w = self.w * np.exp(log_l - log_l.max())
        w /= w.sum()
        w = np.maximum(w, WEIGHT_FLOOR)
        self.w = w / w.sum()
        self.updates += 1

    @property
    def yaw_rad(self) -> float | None:
        if self.x is None:
            return None
        return float(np.angle(np.sum(self.w * np.exp(1j * self.x[:, 2]))))

    @property
    def yaw_var_rad2(self) -> float:
        if self.x is None:
            return math.inf
        mean = self.yaw_rad
        spread = np.angle(np.exp(1j * (self.x[:, 2] - mean)))
        return float(np.sum(self.w * (self.p[:, 2, 2] + spread**2)))
