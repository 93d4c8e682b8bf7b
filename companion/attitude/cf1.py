"""First-order complementary filter (4.2), Tustin-discretised (4.7, E.1.1).

Roll and pitch: the accelerometer tilt (3.17) low-passed, the gyro's Euler-angle rates
(3.19, the full mapping, not the small-angle shortcut of 4.1.2) high-passed, with one
time constant tau: theta = theta_a / (1 + tau s) + tau s / (1 + tau s) (w / s).
Yaw: the same filter on the tilt-compensated magnetic heading (rotations.magnetic_heading)
with its own time constant; without a magnetometer, yaw integrates the gyro.

A constant gyro bias b leaves an angle offset of about tau * b (17.1.2): this filter
cannot remove it; give ``gyro_bias_rad_s`` from a rest calibration, or use cf2.
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.attitude.axis import ComplementaryAxis
from companion.attitude.base import AttitudeEstimate, AttitudeEstimator, CommonParams, positive
from companion.attitude.rotations import (
    euler_rates,
    initial_euler,
    magnetic_heading,
    quat_from_euler,
    tilt_from_accel,
    wrap_pi,
)


@dataclass(frozen=True, kw_only=True)
class Cf1Params(CommonParams):
    """tau_s: roll and pitch time constant, 0.468 s (8.1.1, the report's best).
    yaw_tau_s: time constant on the magnetic heading (the report filters tilt only;
    chosen: the compass is noisier and slower to trust than the accelerometer)."""

    tau_s: float = 0.468
    yaw_tau_s: float = 2.0

    def __post_init__(self) -> None:
        super().__post_init__()
        positive("tau_s", self.tau_s)
        positive("yaw_tau_s", self.yaw_tau_s)


class FirstOrderComplementaryFilter(AttitudeEstimator):
    Params = Cf1Params
    name = "cf1"
    params: Cf1Params

    def _reset_state(self) -> None:
        p = self.params
        self._roll = ComplementaryAxis(1.0 / p.tau_s, 0.0)  # Kp = 1/tau, Ki = 0: (4.2)
        self._pitch = ComplementaryAxis(1.0 / p.tau_s, 0.0)
        self._yaw = ComplementaryAxis(1.0 / p.yaw_tau_s, 0.0)

    def _update(self, gyro, accel, accel_norm, mag, dt, motor_input) -> AttitudeEstimate:
        p = self.params
        r, pa, y = self._roll, self._pitch, self._yaw
        if not r.started:
            roll0, pitch0, yaw0 = initial_euler(
                p.initial_quat_wxyz, accel, accel_norm, mag, p.declination_rad
            )
            rates = euler_rates(roll0, pitch0, *gyro)
            r.start(roll0, rates[0])
            pa.start(pitch0, rates[1])
            y.start(yaw0, rates[2])
            roll, pitch, yaw = r.theta, pa.theta, y.theta  # the first sample sets the state
            return AttitudeEstimate(quat_from_euler(roll, pitch, yaw), roll, pitch, yaw, gyro)
        droll, dpitch, dyaw = euler_rates(r.theta, pa.theta, *gyro)  # (3.19)
        if accel_norm > 0.0:
            roll_a, pitch_a = tilt_from_accel(*accel)  # (3.17)
        else:
            roll_a = pitch_a = None
        roll = r.step(droll, roll_a, dt)  # (4.7)
        pitch = pa.step(dpitch, pitch_a, dt)
        heading = None
        if mag is not None:
            heading = wrap_pi(magnetic_heading(*mag, roll, pitch) + p.declination_rad)
        yaw = y.step(dyaw, heading, dt)
        return AttitudeEstimate(quat_from_euler(roll, pitch, yaw), roll, pitch, yaw, gyro)
