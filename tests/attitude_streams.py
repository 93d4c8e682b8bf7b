"""Synthetic IMU streams with known truth, for the attitude tests (not a test module).

The truth is integrated in quaternions (docs/SEED_NOTES.md) with the body rate held over each
sample, q[k] = q[k-1] (x) Exp(w[k] dt), the same convention the estimators use; the
sensors read the truth plus bias and seeded Gaussian noise.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from companion.attitude.rotations import quat_exp, quat_multiply, quat_to_rotmat

G = 9.81
# The Earth's field at Cork, NED, gauss (66.6 deg inclination, -2.6 deg declination)
MAG_NED = np.array(
    [0.1929 * math.cos(math.radians(-2.6)), 0.1929 * math.sin(math.radians(-2.6)), 0.446]
)
SEED_GYRO_BIAS = np.radians(np.array([-34.163, 20.156, -88.66]) / 14.375)  # (19.2)


@dataclass(frozen=True)
class Stream:
    dt_s: float
    gyro: np.ndarray  # (N, 3) rad/s
    accel: np.ndarray  # (N, 3) m/s^2
    mag: np.ndarray  # (N, 3) gauss
    quat: np.ndarray  # (N, 4) truth, body -> NED
    rate: np.ndarray  # (N, 3) true body rate


def make_stream(
    *,
    seed: int,
    duration_s: float,
    rate_hz: float = 250.0,
    omega: Callable[[float], tuple[float, float, float]] = lambda t: (0.0, 0.0, 0.0),
    accel_ned: Callable[[float], tuple[float, float, float]] = lambda t: (0.0, 0.0, 0.0),
    q0: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
    gyro_bias: np.ndarray | None = None,
    gyro_sigma: float = 1e-3,
    accel_sigma: float = 0.15,
    mag_sigma: float = 0.003,
) -> Stream:
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    n = round(duration_s * rate_hz)
    q = q0
    quats, rates, accels, mags = [], [], [], []
    for k in range(n):
        t = (k + 1) * dt
        w = omega(t)
        q = quat_multiply(q, quat_exp(w[0] * dt, w[1] * dt, w[2] * dt))
        r = quat_to_rotmat(q)
        a = np.array(accel_ned(t))
        accels.append(r.T @ (a - np.array([0.0, 0.0, G])))
        mags.append(r.T @ MAG_NED)
        quats.append(q)
        rates.append(w)
    rates_a = np.array(rates)
    bias = np.zeros(3) if gyro_bias is None else np.asarray(gyro_bias)
    gyro = rates_a + bias + gyro_sigma * rng.standard_normal((n, 3))
    accel = np.array(accels) + accel_sigma * rng.standard_normal((n, 3))
    mag = np.array(mags) + mag_sigma * rng.standard_normal((n, 3))
    return Stream(dt, gyro, accel, mag, np.array(quats), rates_a)


def wobble(t: float) -> tuple[float, float, float]:
    """A smooth rotation: roll and pitch within about +-30 degrees, yaw turning through
    several full turns (so across +-180 degrees)."""
    return (
        0.8 * math.sin(1.1 * t),
        0.7 * math.cos(0.9 * t),
        0.9 + 0.5 * math.sin(0.3 * t),
    )


def run(est, stream: Stream, *, with_mag: bool = True, start: int = 0):
    """Feed a stream to an estimator; returns the list of estimates."""
    out = []
    for k in range(start, len(stream.gyro)):
        m = stream.mag[k] if with_mag else None
        out.append(est.update(stream.gyro[k], stream.accel[k], m, dt_s=stream.dt_s))
    return out


def tilt_error_deg(q_est, q_true) -> float:
    """Angle between the estimated and true down axes seen in the body."""
    d1 = quat_to_rotmat(q_est)[2]
    d2 = quat_to_rotmat(q_true)[2]
    # atan2(|d1 x d2|, d1 . d2): acos of a dot product near 1 cannot resolve less than
    # about 1.2e-6 deg (one rounding of the dot product), atan2 resolves to 1e-14
    return math.degrees(math.atan2(float(np.linalg.norm(np.cross(d1, d2))), float(d1 @ d2)))


def yaw_error_deg(yaw_est: float, yaw_true: float) -> float:
    return math.degrees(math.remainder(yaw_est - yaw_true, 2 * math.pi))
