"""One angle of a complementary filter, Tustin-discretised, with angle wrap.

The continuous filter (4.13, with the sign docs/SEED_NOTES.md corrects) is

    d(theta)/dt = w + Kp e + I,   dI/dt = Ki e,   e = theta_a - theta,

that is theta = [(Kp s + Ki) theta_a + s w] / (s^2 + Kp s + Ki) (4.8). Ki = 0 and
Kp = 1/tau give the first-order filter (4.2): (1 + tau s) theta = theta_a + tau w.

Tustin's rule (trapezoidal integration) applied to the two states gives, with
E = e[k-1] + wrap(theta_a[k] - theta[k-1]) and d = theta[k] - theta[k-1],

    d (1 + T Kp/2 + T^2 Ki/4) = T/2 (w[k] + w[k-1]) + (T Kp/2 + T^2 Ki/4) E + T I[k-1]

which is the same transfer function as the difference equations (4.7) (Ki = 0) and
(4.16): the tests run both through scipy.signal.lfilter. Written with the innovations
e = theta_a - theta wrapped into (-pi, pi], the filter survives the +-180 degree wrap of
roll and yaw; with a variable T (dt) it stays a trapezoidal integration.

When theta_a is missing (accelerometer gated, no magnetometer) the angle integrates the
rate plus the integral term (gyro bias correction) and the integral holds.
"""

from __future__ import annotations

import math

from companion.attitude.rotations import wrap_pi


class ComplementaryAxis:
    __slots__ = ("kp", "ki", "theta", "integral", "e_prev", "rate_prev", "started")

    def __init__(self, kp: float, ki: float) -> None:
        self.kp = kp
        self.ki = ki
        self.reset()

    def reset(self, theta: float = 0.0, integral: float = 0.0) -> None:
        self.theta = theta
        self.integral = integral
        self.e_prev = 0.0
        self.rate_prev: float | None = None
        self.started = False

    def start(self, theta: float, rate: float) -> None:
        """First sample: take the measured angle as it is."""
        self.theta = wrap_pi(theta)
        self.e_prev = 0.0
        self.rate_prev = rate
        self.started = True

    def step(self, rate: float, measured: float | None, dt: float) -> float:
        """Advance one sample: rate (rad/s, the Euler-angle rate), measured angle
        theta_a (rad) or None; returns the filtered angle."""
        rate_prev = rate if self.rate_prev is None else self.rate_prev
        half_t = 0.5 * dt
        if measured is None:
            d = half_t * (rate + rate_prev) + dt * self.integral
            self.e_prev = 0.0
        else:
            ea = wrap_pi(measured - self.theta)
            big_e = ea + self.e_prev
            gain = half_t * self.kp + 0.25 * dt * dt * self.ki
            d = (half_t * (rate + rate_prev) + gain * big_e + dt * self.integral) / (1.0 + gain)
            self.integral += half_t * self.ki * (big_e - d)  # Tustin on dI/dt = Ki e
            self.e_prev = ea - d
        self.rate_prev = rate
        theta = self.theta + d
        if theta > math.pi or theta <= -math.pi:
            theta = wrap_pi(theta)
        self.theta = theta
        return theta
