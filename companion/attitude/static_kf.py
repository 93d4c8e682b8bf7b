"""Steady-state ("static") Kalman filter (5.2.1, 5.2.2, 5.12, 15.2, E.2.1).

One filter per axis (roll, pitch, yaw) on the report's rigid-body model, (3.3), (3.4)
and (3.8) written with the commanded torque: I theta'' = tau - beta theta'. With
``motor_time_constant_s`` > 0 the torque lags the command through the motor (3.1),
tau' = (u - tau) / tau_m, and becomes a state. A gyro-bias state (random walk) is added
so that a constant gyro bias is removed; the report's filter has angle and rate only
(5.12). States per axis: [angle, rate, (torque,) bias].

Measurements (5.12): z1 the angle, from the accelerometer (3.17) for roll and pitch and
from the tilt-compensated magnetic heading for yaw; z2 the gyro's Euler-angle rate
(3.19), which reads rate + bias.

The continuous model is discretised with the matrix exponential (Van Loan's method,
scipy.linalg.expm, for both Phi and Q), and the constant gain comes from the discrete
algebraic Riccati equation (scipy.linalg.solve_discrete_are): the limit the report's
loop E.2.1 converges to, computed directly. Each step is then (5.5)-(5.8):
x- = Phi x + B u, x = x- + K (z - C x-), with the angle innovation wrapped into
(-pi, pi]. The gains are for one sample period; a sample whose dt differs by more than
1 % from the design period gets gains for its own period (computed once and cached).

motor_input: the commanded body torques (tau_roll, tau_pitch, tau_yaw) in N m about the
body FRD axes, as the attitude controller computes them before the mixer. With the
numbering of docs/ARCHITECTURE.md and thrust k_T w^2 per motor:
tau_roll = l k_T (w2^2 - w4^2) (3.4), tau_pitch = l k_T (w1^2 - w3^2) (3.3),
tau_yaw = d (w1^2 - w2^2 + w3^2 - w4^2) (3.8, the rotor-inertia term neglected).
None means zero torque: the filter then assumes the vehicle is free of torques (a
handheld IMU), and the rate follows the gyro.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, solve_discrete_are

from companion.attitude.base import (
    AttitudeEstimate,
    AttitudeEstimator,
    CommonParams,
    non_negative,
    positive,
)
from companion.attitude.rotations import (
    body_rates,
    euler_rates,
    initial_euler,
    magnetic_heading,
    quat_from_euler,
    tilt_from_accel,
    wrap_pi,
)

INERTIA_A1 = (0.1274, 0.1221, 0.237)  # kg m^2, Table A.1 (14.1)
DAMPING_A1 = (0.0194, 0.0194, 0.0)  # N m s, (14.2)


@dataclass(frozen=True, kw_only=True)
class StaticKfParams(CommonParams):
    """dt_s: design sample period (250 Hz).
    inertia_kgm2, damping_nms: the model (Table A.1); motor_time_constant_s: tau_m of
        (3.1), 0 for the report's two-state model with the torque applied at once.
    angle_var: R of the angle measurements, rad^2: (19.4) for roll and pitch, yaw
        chosen (the report has NaN); rate_var: R of the gyro, (19.5).
    accel_psd: process noise, the angular acceleration the model misses
        ((rad/s^2)^2 s); angle_psd: random walk on the angle (rad^2/s); bias_psd:
        gyro-bias random walk ((rad/s)^2/s). Chosen values, tuned by tuning.tune_kalman
        as in 6.4 (the report could not measure Q without flight data)."""

    dt_s: float = 0.004
    inertia_kgm2: tuple[float, float, float] = INERTIA_A1
    damping_nms: tuple[float, float, float] = DAMPING_A1
    motor_time_constant_s: float = 0.07
    angle_var: tuple[float, float, float] = (2.710e-4, 1.980e-4, 1e-3)
    rate_var: tuple[float, float, float] = (1.264e-6, 2.221e-6, 0.757e-6)
    accel_psd: float = 10.0
    angle_psd: float = 1e-4
    bias_psd: float = 1e-6

    def __post_init__(self) -> None:
        super().__post_init__()
        positive("dt_s", self.dt_s)
        non_negative("motor_time_constant_s", self.motor_time_constant_s)
        for name in ("inertia_kgm2", "angle_var", "rate_var"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(x) and x > 0 for x in v):
                raise ValueError(f"{name} must be 3 positive values, got {v!r}")
        v = self.damping_nms
        if len(v) != 3 or not all(math.isfinite(x) and x >= 0 for x in v):
            raise ValueError(f"damping_nms must be 3 values >= 0, got {v!r}")
        positive("accel_psd", self.accel_psd)
        non_negative("angle_psd", self.angle_psd)
        positive("bias_psd", self.bias_psd)


@dataclass(frozen=True)
class AxisModel:
    """The discrete model and steady-state gain of one axis."""

    phi: np.ndarray  # transition
    b: np.ndarray  # input (per N m)
    c: np.ndarray  # measurement matrix (2 x n)
    k: np.ndarray  # steady-state Kalman gain (n x 2)
    p: np.ndarray  # steady-state (posterior) covariance


def axis_model(params: StaticKfParams, axis: int, dt_s: float) -> AxisModel:
    """Continuous model of one axis, discretised by the matrix exponential; constant gain
    from the discrete Riccati equation."""
    p = params
    inertia, beta, tau_m = p.inertia_kgm2[axis], p.damping_nms[axis], p.motor_time_constant_s
    if tau_m > 0:
        # x = [angle, rate, torque, bias]; torque' = (u - torque) / tau_m (3.1)
        a = np.array(
            [
                [0.0, 1.0, 0.0, 0.0],
                [0.0, -beta / inertia, 1.0 / inertia, 0.0],
                [0.0, 0.0, -1.0 / tau_m, 0.0],
                [0.0, 0.0, 0.0, 0.0],
            ]
        )
        b = np.array([[0.0], [0.0], [1.0 / tau_m], [0.0]])
    else:
        # x = [angle, rate, bias]; rate' = (u - beta rate) / I (3.3, 3.4, 3.8)
        a = np.array([[0.0, 1.0, 0.0], [0.0, -beta / inertia, 0.0], [0.0, 0.0, 0.0]])
        b = np.array([[0.0], [1.0 / inertia], [0.0]])
    n = a.shape[0]
    qc = np.zeros((n, n))  # continuous process noise density
    qc[0, 0] = p.angle_psd
    qc[1, 1] = p.accel_psd
    qc[n - 1, n - 1] = p.bias_psd
    c = np.zeros((2, n))
    c[0, 0] = 1.0  # z1 = angle
    c[1, 1] = 1.0  # z2 = rate + bias
    c[1, n - 1] = 1.0
    # Van Loan: expm([[A, B, Qc], ...]) gives Phi, the input matrix and Q in one go
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = -a
    m[:n, n : 2 * n] = qc
    m[n : 2 * n, n : 2 * n] = a.T
    big = expm(m * dt_s)
    phi = big[n : 2 * n, n : 2 * n].T
    qd = phi @ big[:n, n : 2 * n]
    qd = 0.5 * (qd + qd.T)
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a
    aug[:n, n:] = b
    bd = expm(aug * dt_s)[:n, n:]  # zero-order hold on u
    r = np.diag([p.angle_var[axis], p.rate_var[axis]])
    p_prior = solve_discrete_are(phi.T, c.T, qd, r)  # (5.9)-(5.11) at steady state
    k = p_prior @ c.T @ np.linalg.inv(c @ p_prior @ c.T + r)  # (5.10)
    p_post = (np.eye(n) - k @ c) @ p_prior  # (5.11)
    return AxisModel(phi=phi, b=bd[:, 0], c=c, k=k, p=p_post)


class StaticKalmanFilter(AttitudeEstimator):
    Params = StaticKfParams
    name = "static_kf"
    params: StaticKfParams

    def _reset_state(self) -> None:
        self._models: dict[int, tuple[list[list[float]], ...]] = {}
        self._design_key = self._key(self.params.dt_s)
        self._x: list[list[float]] | None = None

    @staticmethod
    def _key(dt_s: float) -> int:
        return round(math.log(dt_s) / math.log(1.01))  # 1 % bins

    def models(self, dt_s: float) -> tuple[AxisModel, AxisModel, AxisModel]:
        """The three axis models for a sample period (for inspection and tests)."""
        return tuple(axis_model(self.params, i, dt_s) for i in range(3))

    def _gains(self, dt_s: float) -> tuple:
        key = self._key(dt_s)
        if abs(dt_s / self.params.dt_s - 1.0) <= 0.01:
            key = self._design_key
            dt_s = self.params.dt_s
        got = self._models.get(key)
        if got is None:
            if len(self._models) > 32:
                self._models.clear()
            models = self.models(dt_s)
            got = tuple((m.phi.tolist(), m.b.tolist(), m.k.tolist()) for m in models)
            cov = np.stack([m.p for m in models])
            cov.setflags(write=False)
            got = (*got, cov)
            self._models[key] = got
        return got

    def _update(self, gyro, accel, accel_norm, mag, dt, motor_input) -> AttitudeEstimate:
        p = self.params
        gains = self._gains(dt)
        n = len(gains[0][0])
        if self._x is None:
            roll0, pitch0, yaw0 = initial_euler(
                p.initial_quat_wxyz, accel, accel_norm, mag, p.declination_rad
            )
            rates0 = euler_rates(roll0, pitch0, *gyro)
            angles0 = (roll0, pitch0, yaw0)
            self._x = [[angles0[i], rates0[i]] + [0.0] * (n - 2) for i in range(3)]
            return self._estimate(self._x, n, gains[3])  # the first sample sets the state
        x_all = self._x
        u = motor_input or (0.0, 0.0, 0.0)
        rates = euler_rates(x_all[0][0], x_all[1][0], *gyro)  # z2 (3.19)
        if accel_norm > 0.0:
            roll_a, pitch_a = tilt_from_accel(*accel)  # z1 (3.17)
        else:
            roll_a = pitch_a = None
        out = []
        for axis in range(3):
            phi, bd, k = gains[axis]
            x = x_all[axis]
            if len(x) != n:  # the design changed (motor lag on/off): keep angle and rate
                x = x[:2] + [0.0] * (n - 2)
            # predict: x- = Phi x + B u (5.3)
            xp = [sum(phi[i][j] * x[j] for j in range(n)) + bd[i] * u[axis] for i in range(n)]
            if axis == 0:
                z1 = roll_a
            elif axis == 1:
                z1 = pitch_a
            elif mag is not None:
                roll, pitch = out[0][0], out[1][0]
                z1 = wrap_pi(magnetic_heading(*mag, roll, pitch) + p.declination_rad)
            else:
                z1 = None
            nu1 = 0.0 if z1 is None else wrap_pi(z1 - xp[0])  # (5.4), wrapped
            nu2 = rates[axis] - (xp[1] + xp[n - 1])
            # correct with the constant gain (5.5)
            x = [xp[i] + k[i][0] * nu1 + k[i][1] * nu2 for i in range(n)]
            x[0] = wrap_pi(x[0])
            out.append(x)
        self._x = out
        return self._estimate(out, n, gains[3])

    def _estimate(self, out, n, cov) -> AttitudeEstimate:
        p = self.params
        roll, pitch, yaw = out[0][0], out[1][0], out[2][0]
        bias = body_rates(roll, pitch, out[0][n - 1], out[1][n - 1], out[2][n - 1])
        b0 = p.gyro_bias_rad_s
        body = body_rates(roll, pitch, out[0][1], out[1][1], out[2][1])
        return AttitudeEstimate(
            quat_from_euler(roll, pitch, yaw),
            roll,
            pitch,
            yaw,
            body,
            (bias[0] + b0[0], bias[1] + b0[1], bias[2] + b0[2]),
            cov,  # steady-state covariance per axis, (3, n, n)
        )
