"""The attitude at a start in motion, heading included, from the gyro, the
accelerometer and the GPS velocity: an in-motion alignment, for an IMU without a
magnetometer that is already flying when the estimator starts (the qdr paths).

The accelerometer's tilt is tens of degrees off in a manoeuvre (qdr: 30-47 deg at
2-3 s), and the heading filter on GPS velocity (yaw_gsf) predicts with that tilt, so
its heading comes 16-60 deg off. But the GPS velocity tells the acceleration the
accelerometer left out. The specific force is f = R^T (a - g e_down); let G be the frame
of the gyro's integral alone, R_g (body -> G), good to the gyro's bias over a few
seconds, and C the constant rotation G -> NED (R = C R_g). For each fix k against the
oldest kept fix 0 (their measured times)

    u_k = v_k - v_0 - g e_down (t_k - t_0) = integral of R f dt      (NED, from GPS)
    w_k = integral of R_g f dt over the same time                    (G, from the IMU)

and u_k = C w_k: Wahba's problem, which scipy's Rotation.align_vectors solves. Gravity
alone makes every u_k vertical and leaves the heading unobserved; the manoeuvres'
velocity changes make the vectors part and the heading observable, and the solution's
sensitivity (rad of heading per m/s of vector error) says how well. Nothing is assumed
about the heading or the tilt; GPS velocity noise (0.1 m/s) against g t is under a
degree after a second. docs/COMPANION.md gives the measured effect.
"""

from __future__ import annotations

import bisect
import math
import warnings
from collections import deque

import numpy as np
from scipy.spatial.transform import Rotation

from companion.attitude.rotations import Quat, quat_exp, quat_multiply, quat_normalize

G_MPS2 = 9.80665
KEEP_S = 3.0  # the fixes and samples kept: the gyro frame drifts by its bias beyond
MIN_SPAN_S = 0.5  # a vector over less time than this from the oldest fix is not used


class MotionTilt:
    """``add_imu`` per sample (bias-corrected gyro, specific force), ``add_gps`` per fix
    (its measured time); ``wahba()`` the attitude now."""

    def __init__(self, keep_s: float = KEEP_S) -> None:
        self.keep_us = round(keep_s * 1e6)
        self._q: Quat = (1.0, 0.0, 0.0, 0.0)  # R_g body -> G: the gyro's integral alone
        self._sum = (0.0, 0.0, 0.0)  # running integral of R_g f dt
        self._imu: deque[tuple[int, tuple[float, float, float]]] = deque()  # (t_us, integral)
        self._fixes: deque[tuple[int, np.ndarray]] = deque()  # (measured_us, v_ned)

    def add_imu(self, time_us: int, gyro_rad_s, accel_mps2, dt_s: float) -> None:
        """One sample (pure Python: a few microseconds, run per sample until aligned)."""
        wx, wy, wz = gyro_rad_s
        self._q = q = quat_normalize(quat_multiply(self._q, quat_exp(wx * dt_s, wy * dt_s,
                                                                     wz * dt_s)))  # fmt: skip
        w, x, y, z = q
        fx, fy, fz = accel_mps2
        sx, sy, sz = self._sum
        self._sum = (  # + R_g f dt, R_g row by row
            sx + ((1 - 2 * (y * y + z * z)) * fx + 2 * (x * y - w * z) * fy
                  + 2 * (x * z + w * y) * fz) * dt_s,
            sy + (2 * (x * y + w * z) * fx + (1 - 2 * (x * x + z * z)) * fy
                  + 2 * (y * z - w * x) * fz) * dt_s,
            sz + (2 * (x * z - w * y) * fx + 2 * (y * z + w * x) * fy
                  + (1 - 2 * (x * x + y * y)) * fz) * dt_s,
        )  # fmt: skip
        self._imu.append((int(time_us), self._sum))
        while self._imu and self._imu[0][0] < time_us - self.keep_us:
            self._imu.popleft()

    def add_gps(self, measured_us: int, vel_ned_mps) -> None:
        self._fixes.append((int(measured_us), np.asarray(vel_ned_mps, float)))
        while self._fixes and self._fixes[0][0] < measured_us - self.keep_us:
            self._fixes.popleft()

    def _integral_at(self, time_us: int) -> np.ndarray | None:
        """The integral at the last sample at or before time_us, None outside the kept."""
        imu = self._imu
        if not imu or not imu[0][0] <= time_us <= imu[-1][0]:
            return None
        return np.array(imu[bisect.bisect_right(imu, time_us, key=lambda e: e[0]) - 1][1])

    def wahba(self) -> tuple[Rotation, float, float] | None:
        """(R body -> NED now, the fit's RMS residual in m/s, the heading's sensitivity in
        rad per m/s) from every fix against the oldest kept one: Wahba's problem on
        u_k = v_k - v_0 - g e_down (t_k - t_0) and the integral of R_g f over the same
        time. The horizontal velocity changes make the heading observable as well as the
        tilt. None with fewer than two vectors."""
        inside = [(t, v, s) for t, v in self._fixes if (s := self._integral_at(t)) is not None]
        if len(inside) < 3:
            return None
        t0, v0, s0 = inside[0]
        u_true, u_g = [], []
        for t, v, s in inside[1:]:
            if t - t0 < MIN_SPAN_S * 1e6:
                continue
            u_true.append(v - v0 - np.array([0.0, 0.0, G_MPS2]) * (t - t0) * 1e-6)
            u_g.append(s - s0)
        if len(u_true) < 2:
            return None
        with warnings.catch_warnings():  # an unobserved heading: said by the sensitivity
            warnings.simplefilter("ignore", UserWarning)
            c, rssd, sens = Rotation.align_vectors(np.array(u_true), np.array(u_g),
                                                   return_sensitivity=True)  # fmt: skip
        yaw_sens = float(sens[2, 2])
        yaw_sens = math.sqrt(yaw_sens) if math.isfinite(yaw_sens) and yaw_sens >= 0 else math.inf
        w, x, y, z = self._q
        now = c * Rotation.from_quat((x, y, z, w))
        return now, float(rssd) / math.sqrt(len(u_true)), yaw_sens
