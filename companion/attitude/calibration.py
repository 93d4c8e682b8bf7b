"""Sensor calibration from recorded data: the report's procedures as functions.

- ``gyro_bias_from_rest``: the gyro bias and noise from a rest period (19.2, 19.5).
- ``accel_six_position``: accelerometer bias and sensitivity from six static positions
  (16.1, 16.2, with the bias fix of docs/SEED_NOTES.md).
- ``noise_from_rest``: the measurement variances R from rest data (6.3, 19.3, 19.4).
- ``mag_hard_iron``: the magnetometer's hard-iron offset from a rotation (not in the
  report, which neglects it; an uncalibrated offset turns into a heading error).

Arrays are (N, 3) in the sensor's units (rad/s, m/s^2, any magnetometer unit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from companion.attitude.rotations import tilt_from_accel


def _samples(name: str, a, min_rows: int) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must be an (N, 3) array, got shape {arr.shape}")
    if len(arr) < min_rows:
        raise ValueError(f"{name} needs at least {min_rows} samples, got {len(arr)}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


@dataclass(frozen=True)
class GyroRest:
    bias_rad_s: tuple[float, float, float]  # (19.2): the mean at rest
    variance_rad2_s2: tuple[float, float, float]  # (19.5): R of the gyro


def gyro_bias_from_rest(
    gyro_rad_s,
    accel_mps2=None,
    *,
    max_std_rad_s: float = math.radians(1.0),
    g_mps2: float = 9.81,
    max_accel_dev_mps2: float = 0.5,
) -> GyroRest:
    """Mean and variance of the gyro over a rest period (19.2: five minutes on a flat
    surface; a few seconds suffice for the mean). ValueError if any gyro axis moves more
    than max_std_rad_s, or (with the accelerometer of the same samples) if the specific
    force's norm strays more than max_accel_dev_mps2 from g in RMS or on average: the
    vehicle was not at rest (propellers spinning, rocking, carried), and its mean gyro
    is not the bias (a real log took 4.9 deg/s so)."""
    g = _samples("gyro_rad_s", gyro_rad_s, 10)
    std = g.std(axis=0, ddof=1)
    if (std > max_std_rad_s).any():
        raise ValueError(
            f"not a rest period: gyro standard deviation {std.tolist()} rad/s exceeds "
            f"{max_std_rad_s} rad/s"
        )
    if accel_mps2 is not None:
        a = _samples("accel_mps2", accel_mps2, 10)
        dev = np.linalg.norm(a, axis=1) - g_mps2
        rms = float(np.sqrt(np.mean((dev - dev.mean()) ** 2)))
        if rms > max_accel_dev_mps2 or abs(float(dev.mean())) > max_accel_dev_mps2:
            raise ValueError(
                f"not a rest period: accelerometer norm {g_mps2 + dev.mean():.2f} m/s^2 "
                f"(RMS {rms:.2f} about it), g is {g_mps2}"
            )
    return GyroRest(tuple(g.mean(axis=0).tolist()), tuple((std**2).tolist()))


@dataclass(frozen=True)
class AccelCalibration:
    """a_corrected = g (a_raw - bias) / sensitivity (16.1, 16.2)."""

    bias_mps2: tuple[float, float, float]
    sensitivity_mps2: tuple[float, float, float]  # reading change per g, S_xx, S_yy, S_zz
    g_mps2: float = 9.81

    def apply(self, accel_mps2) -> np.ndarray:
        a = np.asarray(accel_mps2, dtype=float)
        return self.g_mps2 * (a - np.array(self.bias_mps2)) / np.array(self.sensitivity_mps2)


def accel_six_position(position_means, *, g_mps2: float = 9.81) -> AccelCalibration:
    """Bias and sensitivity from the mean reading in each of the six positions of
    Figure 16.1, rows 1 to 6 of a (6, 3) array:
    1: +y up, 2: +x up, 3: +y down, 4: +x down, 5: +z up ("top"), 6: +z down ("bottom",
    the resting pose of an FRD vehicle, reading about (0, 0, -g)).

    (16.1) S_xx = (a_x2 - a_x4) / 2, S_yy = (a_y1 - a_y3) / 2, S_zz = (a_z5 - a_z6) / 2.
    (16.2) as printed uses a_x for B_y and B_z (docs/SEED_NOTES.md); each axis's bias is the mean
    of that axis in the four positions where it is horizontal:
    B_x = mean(a_x1, a_x3, a_x5, a_x6), B_y = mean(a_y2, a_y4, a_y5, a_y6),
    B_z = mean(a_z1, a_z2, a_z3, a_z4).
    """
    a = np.asarray(position_means, dtype=float)
    if a.shape != (6, 3) or not np.isfinite(a).all():
        raise ValueError(f"position_means must be a finite (6, 3) array, got shape {a.shape}")
    x, y, z = a[:, 0], a[:, 1], a[:, 2]
    s = ((x[1] - x[3]) / 2, (y[0] - y[2]) / 2, (z[4] - z[5]) / 2)  # (16.1)
    if min(s) <= 0.1 * g_mps2:
        raise ValueError(f"sensitivities {s} implausible: check the order of the positions")
    b = (  # (16.2), corrected
        float(np.mean(x[[0, 2, 4, 5]])),
        float(np.mean(y[[1, 3, 4, 5]])),
        float(np.mean(z[[0, 1, 2, 3]])),
    )
    return AccelCalibration(b, tuple(float(v) for v in s), g_mps2)


@dataclass(frozen=True)
class RestNoise:
    """Measurement variances from rest data."""

    roll_var_rad2: float  # (19.4) cov(phi) of the accelerometer tilt
    pitch_var_rad2: float  # cov(theta)
    accel_direction_var: tuple[float, float, float]  # of the unit vector a/|a|
    accel_var_mps2: tuple[float, float, float]
    gyro_var_rad2_s2: tuple[float, float, float]  # (19.5)


def noise_from_rest(accel_mps2, gyro_rad_s) -> RestNoise:
    """R from data recorded at rest, as the report did with cov() (6.3, 19.3): the
    variance of the accelerometer's tilt angles (3.17), of its direction, and of the
    gyro."""
    a = _samples("accel_mps2", accel_mps2, 10)
    g = _samples("gyro_rad_s", gyro_rad_s, 10)
    roll, pitch = np.array([tilt_from_accel(*row) for row in a]).T
    roll = np.unwrap(roll)
    unit = a / np.linalg.norm(a, axis=1, keepdims=True)
    return RestNoise(
        float(np.var(roll, ddof=1)),
        float(np.var(pitch, ddof=1)),
        tuple(np.var(unit, axis=0, ddof=1).tolist()),
        tuple(np.var(a, axis=0, ddof=1).tolist()),
        tuple(np.var(g, axis=0, ddof=1).tolist()),
    )


@dataclass(frozen=True)
class HardIron:
    offset: tuple[float, float, float]  # subtract from each reading
    field_strength: float  # |m - offset|, the local field in the sensor's unit
    rms_residual: float  # of | |m - offset| - strength |


def mag_hard_iron(mag, *, roll_rad=None, pitch_rad=None) -> HardIron:
    """Hard-iron offset o of a magnetometer rotated through many attitudes, m = R^T B + o.

    Without attitude: the algebraic sphere fit |m - o|^2 = r^2, linear least squares in
    (o, r^2 - |o|^2); it needs rotations about more than one axis.
    With roll and pitch (from the accelerometer or a tilt estimator; heading is unknown):
    the levelled field Ry(pitch) Rx(roll) (m - o) must have a constant horizontal
    strength and a constant vertical component; solved by nonlinear least squares
    (scipy.optimize.least_squares), which also works for turns about the vertical with
    moderate tilt, as in flight.
    """
    m = _samples("mag", mag, 10)
    # sphere fit: |m|^2 = 2 m.o + (r^2 - |o|^2)
    a = np.hstack([2 * m, np.ones((len(m), 1))])
    sol, *_ = np.linalg.lstsq(a, (m * m).sum(axis=1), rcond=None)
    offset = sol[:3]
    if roll_rad is not None or pitch_rad is not None:
        if roll_rad is None or pitch_rad is None:
            raise ValueError("give both roll_rad and pitch_rad, or neither")
        roll = np.asarray(roll_rad, dtype=float)
        pitch = np.asarray(pitch_rad, dtype=float)
        if roll.shape != (len(m),) or pitch.shape != (len(m),):
            raise ValueError(f"roll_rad and pitch_rad must have shape ({len(m)},)")
        cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)

        def residual(params):
            d = m - params[:3]
            hx = d[:, 0] * cp + (d[:, 1] * sr + d[:, 2] * cr) * sp
            hy = d[:, 1] * cr - d[:, 2] * sr
            hz = -d[:, 0] * sp + (d[:, 1] * sr + d[:, 2] * cr) * cp
            return np.concatenate([np.hypot(hx, hy) - params[3], hz - params[4]])

        d0 = m - offset
        x0 = np.concatenate([offset, [np.median(np.hypot(d0[:, 0], d0[:, 1])), 0.0]])
        offset = least_squares(residual, x0).x[:3]
    r = np.linalg.norm(m - offset, axis=1)
    strength = float(r.mean())
    return HardIron(
        tuple(float(v) for v in offset), strength, float(np.sqrt(np.mean((r - strength) ** 2)))
    )
