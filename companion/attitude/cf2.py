"""Second-order complementary filter (4.8-4.16, E.1.2, with docs/SEED_NOTES.md's fixes).

Per angle: d(theta)/dt = w + (Kp + Ki/s)(theta_a - theta) (4.13 with the corrected
sign), Tustin-discretised (axis.ComplementaryAxis, the same transfer function as 4.16).
The integral term converges to minus a constant gyro bias, so this filter removes it
(the reason 4.1.3 gives for it). Roll and pitch use the accelerometer tilt (3.17), yaw
the tilt-compensated magnetic heading, each with the gyro's Euler-angle rates (3.19).
E.1.2 filters roll with the pitch gyro (a copy error, docs/SEED_NOTES.md): here each angle uses
its own rate.

The reported gyro bias is the integral terms mapped from Euler-angle rates back to body
rates (3.18).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.attitude.axis import ComplementaryAxis
from companion.attitude.base import AttitudeEstimate, AttitudeEstimator, CommonParams, positive
from companion.attitude.rotations import (
    body_rates,
    euler_rates,
    initial_euler,
    magnetic_heading,
    quat_from_euler,
    tilt_from_accel,
    wrap_pi,
)


@dataclass(frozen=True, kw_only=True)
class Cf2Params(CommonParams):
    """kp, ki (1/s, 1/s^2): roll and pitch gains; defaults Kp = 3.5902, Ki = 2.0522, the
    report's tuned pitch filter (19.3, Figure 19.1): w0 = sqrt(Ki) = 1.43 rad/s,
    damping Kp / (2 sqrt(Ki)) = 1.25 (4.9), flat since damping >= 1 (4.10).
    yaw_kp, yaw_ki: the same on the magnetic heading (chosen, not in the report:
    slower, w0 = 0.22 rad/s, damping 1.1)."""

    kp: float = 3.5902
    ki: float = 2.0522
    yaw_kp: float = 0.5
    yaw_ki: float = 0.05

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("kp", "ki", "yaw_kp", "yaw_ki"):
            positive(name, getattr(self, name))

    @staticmethod
    def gains_from_natural_frequency(w0_rad_s: float, damping: float) -> tuple[float, float]:
        """(Kp, Ki) from resonance frequency and damping (4.9): Ki = w0^2,
        Kp = 2 damping w0."""
        positive("w0_rad_s", w0_rad_s)
        positive("damping", damping)
        return 2.0 * damping * w0_rad_s, w0_rad_s * w0_rad_s

    @property
    def natural_frequency_rad_s(self) -> float:
        return math.sqrt(self.ki)  # (4.9)

    @property
    def damping(self) -> float:
        return self.kp / (2.0 * math.sqrt(self.ki))  # (4.9)


class SecondOrderComplementaryFilter(AttitudeEstimator):
    Params = Cf2Params
    name = "cf2"
    params: Cf2Params

    def _reset_state(self) -> None:
        p = self.params
        self._roll = ComplementaryAxis(p.kp, p.ki)
        self._pitch = ComplementaryAxis(p.kp, p.ki)
        self._yaw = ComplementaryAxis(p.yaw_kp, p.yaw_ki)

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
        else:
            droll, dpitch, dyaw = euler_rates(r.theta, pa.theta, *gyro)  # (3.19)
            if accel_norm > 0.0:
                roll_a, pitch_a = tilt_from_accel(*accel)  # (3.17)
            else:
                roll_a = pitch_a = None
            roll = r.step(droll, roll_a, dt)  # (4.16)
            pitch = pa.step(dpitch, pitch_a, dt)
            heading = None
            if mag is not None:
                heading = wrap_pi(magnetic_heading(*mag, roll, pitch) + p.declination_rad)
            yaw = y.step(dyaw, heading, dt)
        # the integrals are -bias in Euler-rate terms; (3.18) maps them to body rates
        bias = body_rates(roll, pitch, -r.integral, -pa.integral, -y.integral)
        rates = (gyro[0] - bias[0], gyro[1] - bias[1], gyro[2] - bias[2])
        b0 = p.gyro_bias_rad_s
        total_bias = (bias[0] + b0[0], bias[1] + b0[1], bias[2] + b0[2])
        return AttitudeEstimate(
            quat_from_euler(roll, pitch, yaw), roll, pitch, yaw, rates, total_bias
        )
