"""The EKF (ekf.py) with the vehicle's velocity in its state: attitude aided by GPS velocity.

Why: in flight the accelerometer measures the specific force f = R^T (a - g e3), and
on a lively path (the real qdr flights: 4.5 m/s^2 RMS of horizontal acceleration,
for seconds on end) no time constant separates gravity from the vehicle's own
acceleration: the EKF's tilt there was 20-30 deg off the flight controller's. With
the velocity in the state the accelerometer is the input of the velocity, as in an
inertial navigator (PX4's EKF2, ArduPilot's EKF3), and a tilt error d shows up as a
velocity error growing at g d, which the receiver's velocity measures: 1 deg of tilt
is 0.17 m/s after one second, where a receiver's velocity is good to 0.1-0.3 m/s.

State: ekf.py's q and b, the IMU's velocity v (m/s, NED) and the lever arm l (m, body:
where the receiver sits seen from the IMU). Error state (12):
    [dtheta (body, 3), db (3), dv (3), dl (3)]
Process, per IMU sample (the specific force f with the attitude error through
R Exp(dtheta) f = R f - R [f]x dtheta):
    v[k] = v[k-1] + (R f + g e3) Ts,    dv[k] = dv[k-1] - R [f]x dtheta Ts + w_v,
with w_v of spectral density ``vel_psd_m2_s3`` (the accelerometer's noise and its
vibration, integrated). The velocity is not corrected by the accelerometer, the rest
or the heading updates (their gains on it are those of the ekf's consider states).

GPS velocity (``update_gps_velocity``): z = v(t - delay) + R (w x l) + n (the receiver
moves with the IMU and with the rotation about it; w the bias-corrected gyro and R the
attitude at the time it measured), H = [-R [w x l]x, 0, I, R [w]x], and
the innovation taken against the velocity the filter had at the time the receiver
measured (a short history of v): the delayed measurement's approximation of EKF2's
delayed horizon, the correction applied now. R: the receiver's own speed accuracy,
floored at ``gps_vel_floor_mps``. A chi-square gate (``gps_vel_gate``, 3 degrees of
freedom) rejects a glitch; ``gps_vel_reset_after`` rejections in a row reset the
velocity to the measurement (the filter, not the receiver, was wrong), counted in
``velocity_resets``. While a velocity was fused within ``aided_timeout_s`` the
accelerometer's own tilt correction is not made (its information is in the velocity
already, and the vehicle's accelerations would bias it); without GPS the filter is
ekf.py's, unchanged.

The lever arm is learnt, not configured (PX4's EKF2_GPS_POS and EKF2_IMU_POS are
set by hand): the rotation makes it observable, and a sensor strapped on anywhere is
then as good as one at the centre. On the real qdr paths (an Xsens strapped under a
DJI Phantom, rates of 0.7-1.6 rad/s RMS) w x l is 0.1-0.3 m/s RMS, up to 0.9 m/s, and
the filter finds l = (0.01, -0.05, -0.17) m on every path, within 3-5 cm, as a
least-squares fit of the accelerometer's residual against DJI's attitude and the RTK
track does (w x (w x r) + dw/dt x r, r = -l: (0.01, 0.055, 0.17) m). Tilt there: 1.14 deg
mean after alignment without it, 1.00 with (bench/real_flights.py, 2026-12-17).

The heading: with a magnetometer as ekf.py; the velocity also observes it whenever
the vehicle accelerates horizontally. Without a magnetometer, the caller must give the
heading first (set_heading, companion.attitude.yaw_gsf): companion/estimation.py fuses
velocities only once the heading is known.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from companion.attitude.ekf import EkfParams, ExtendedKalmanFilter
from companion.attitude.rotations import down_in_body, quat_to_rotmat, skew_s

CHI2_3DOF_P999 = 16.27
HISTORY_S = 0.5  # the longest receiver delay the velocity history covers
_EYE12 = np.eye(12)
_VEL_DIAG = (np.arange(6, 9), np.arange(6, 9))  # the covariance's diagonal, by block
_LEVER_DIAG = (np.arange(9, 12), np.arange(9, 12))


@dataclass(frozen=True)
class InsParams(EkfParams):
    """EkfParams, and:
    vel_psd_m2_s3: velocity random walk (m^2/s^3): the accelerometer's noise and
        vibration as seen by the velocity.
    initial_vel_var_m2_s2: the velocity's variance until the first GPS velocity.
    gps_vel_floor_mps: the least 1-sigma noise of a GPS velocity.
    gps_vel_gate: chi-square gate of the velocity innovation (3 degrees of freedom).
    gps_vel_reset_after: rejections in a row after which the velocity is reset.
    aided_timeout_s: a velocity within this long makes the filter "aided".
    aiding_tilt_var_rad2: the least tilt variance when aiding starts (_start_aiding).
    initial_lever_var_m2: the lever arm's variance at the start, per axis (m^2).
    lever_psd_m2_s: its random walk (m^2/s; it is a constant of the airframe).
    lever_limit_m: the estimated lever arm is kept within +-this per axis."""

    vel_psd_m2_s3: float = 0.5
    initial_vel_var_m2_s2: float = 100.0
    gps_vel_floor_mps: float = 0.3
    gps_vel_gate: float = CHI2_3DOF_P999
    gps_vel_reset_after: int = 5
    aided_timeout_s: float = 1.0
    aiding_tilt_var_rad2: float = math.radians(10.0) ** 2
    initial_lever_var_m2: float = 0.2**2
    lever_psd_m2_s: float = 1e-6
    lever_limit_m: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("vel_psd_m2_s3", "initial_vel_var_m2_s2", "gps_vel_floor_mps",
                     "gps_vel_gate", "aided_timeout_s", "aiding_tilt_var_rad2",
                     "initial_lever_var_m2", "lever_psd_m2_s", "lever_limit_m"):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if self.gps_vel_reset_after < 1:
            raise ValueError(f"gps_vel_reset_after must be >= 1, got {self.gps_vel_reset_after}")


class GpsAidedInsEkf(ExtendedKalmanFilter):
    Params = InsParams
    name = "ins"
    params: InsParams

    def _reset_state(self) -> None:
        super()._reset_state()
        p = self.params
        cov = np.zeros((12, 12))
        cov[:6, :6] = self._p
        cov[6:9, 6:9] = np.eye(3) * p.initial_vel_var_m2_s2
        cov[9:, 9:] = np.eye(3) * p.initial_lever_var_m2
        self._p = cov
        self._v: np.ndarray | None = None  # no velocity before the first GPS velocity
        self.lever_m = np.zeros(3)  # the receiver's position seen from the IMU, body
        self._rate = np.zeros(3)  # the last bias-corrected gyro (rad/s)
        self._t_s = 0.0
        self._history: deque = deque()  # (t_s, v - shift, q, rate) of the last HISTORY_S
        self._shift = np.zeros(3)  # the corrections since: the history's v is v + shift
        self._since_vel_s = math.inf
        self._rejected_in_row = 0
        self.velocity_resets = 0
        self.velocity_rejected = 0

    @property
    def aided(self) -> bool:
        return self._since_vel_s <= self.params.aided_timeout_s

    @property
    def vel_ned_mps(self) -> tuple[float, float, float] | None:
        return None if self._v is None else tuple(float(x) for x in self._v)

    def _update(self, gyro, accel, accel_norm, mag, dt, motor_input):
        self._since_vel_s += dt
        b = self._b
        self._rate = np.array([gyro[0] - b[0], gyro[1] - b[1], gyro[2] - b[2]])
        return super()._update(gyro, accel, accel_norm, mag, dt, motor_input)

    def _update_accel(self, q, b, cov, accel, dt, *, rest: bool, settled: bool):
        if self.aided:  # the tilt comes through the velocity (module docstring)
            return q, b, cov
        return super()._update_accel(q, b, cov, accel, dt, rest=rest, settled=settled)

    def _propagate(self, a6, q, accel, dt):
        """The ekf's attitude and bias block, the velocity rows added (module docstring),
        and the nominal velocity integrated."""
        p = self.params
        r = quat_to_rotmat(q)  # body -> NED
        f = np.asarray(accel, float)
        phi = _EYE12.copy()
        phi[:6, :6] = a6
        phi[6:9, :3] = (r @ skew_s(*f)) * dt  # d(dv) / d(dtheta) = -R [f]x dt, S = -[.]x
        cov = phi @ self._p @ phi.T
        cov[:6, :6] += self._process_noise(dt)
        cov[_VEL_DIAG] += p.vel_psd_m2_s3 * dt
        cov[_LEVER_DIAG] += p.lever_psd_m2_s * dt
        self._t_s += dt
        if self._v is not None:
            self._v = self._v + (r @ f + np.array([0.0, 0.0, p.g_mps2])) * dt
            hist = self._history
            hist.append((self._t_s, self._v - self._shift, r, self._rate))
            while hist and hist[0][0] < self._t_s - HISTORY_S:
                hist.popleft()
        return cov

    def _inject(self, q, b, dx):
        q, b = super()._inject(q, b, dx)
        if len(dx) > 6 and self._v is not None:
            dv = np.asarray(dx[6:9], float)
            self._v = self._v + dv
            self._shift = self._shift + dv  # the whole history moves with it
            lim = self.params.lever_limit_m
            self.lever_m = np.clip(self.lever_m + np.asarray(dx[9:12], float), -lim, lim)
        return q, b

    def update_gps_velocity(self, vel_ned_mps, sigma_mps: float, delay_s: float = 0.0) -> bool:
        """One GPS velocity (NED, m/s), measured ``delay_s`` ago; True if fused."""
        z = np.asarray(vel_ned_mps, float)
        if self._q is None or z.shape != (3,) or not np.isfinite(z).all():
            return False
        p = self.params
        sigma = max(sigma_mps if math.isfinite(sigma_mps) else 0.0, p.gps_vel_floor_mps)
        if not self.aided:
            self._start_aiding()
        if self._v is None:  # (the lever arm is still 0: it is learnt from velocities)
            self._reset_velocity(z, sigma)
            return True
        # the newest at or before the measured time, else the oldest (never empty here)
        hist = self._history
        entry = next((e for e in reversed(hist) if e[0] <= self._t_s - delay_s), hist[0])
        then, r_then, rate_then = entry[1] + self._shift, entry[2], entry[3]
        # the receiver moves with the IMU plus the rotation about it: z = v + R (w x l)
        lever = self.lever_m
        arm = np.cross(rate_then, lever)
        y = z - then - r_then @ arm
        h = np.zeros((3, 12))
        h[:, 6:9] = np.eye(3)
        h[:, 9:] = -(r_then @ skew_s(*rate_then))  # d(R (w x l)) / dl = R [w]x
        h[:, :3] = r_then @ skew_s(*arm)  # d(R Exp(dtheta) (w x l)) / dtheta = -R [w x l]x
        cov = self._p
        ph = cov @ h.T
        s = h @ ph + np.eye(3) * sigma**2
        s_inv = np.linalg.inv(s)
        if float(y @ s_inv @ y) > p.gps_vel_gate:
            self.velocity_rejected += 1
            self._rejected_in_row += 1
            if self._rejected_in_row >= p.gps_vel_reset_after:
                self._reset_velocity(z - r_then @ arm + (self._v - then), sigma)
                self.velocity_resets += 1
            return False
        self._rejected_in_row = 0
        k = ph @ s_inv
        self._p = cov - k @ ph.T
        self._p = 0.5 * (self._p + self._p.T)
        self._q, self._b = self._inject(self._q, self._b, k @ y)
        self._since_vel_s = 0.0
        return True

    def _start_aiding(self) -> None:
        """Aiding (re)starts: the tilt the accelerometer alone gave is not known to the
        variance it claims (its model takes the vehicle's accelerations for white
        noise), so the tilt variance is raised to at least aiding_tilt_var_rad2 about
        both horizontal axes, and the velocities correct it from there."""
        d = np.array(down_in_body(self._q))
        horizontal = np.eye(3) - np.outer(d, d)
        tilt_var = self._tilt_var(self._p, self._q)
        self._p[:3, :3] += max(0.0, self.params.aiding_tilt_var_rad2 - tilt_var) * horizontal

    def _reset_velocity(self, v: np.ndarray, sigma: float) -> None:
        self._v = np.array(v, float)
        self._shift = np.zeros(3)
        self._history = deque([(self._t_s, self._v.copy(), quat_to_rotmat(self._q), self._rate)])
        cov = self._p
        cov[6:9, :] = 0.0
        cov[:, 6:9] = 0.0
        cov[6:9, 6:9] = np.eye(3) * sigma**2
        self._rejected_in_row = 0
        self._since_vel_s = 0.0
