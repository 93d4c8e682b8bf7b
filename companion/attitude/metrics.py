"""Error metrics of an attitude estimate against a reference, as the VQF paper and BROAD
take them (bench/estimators.py's figures rest on these).

The error quaternion in the reference frame, q_est q_ref^-1, with its mean heading
(circular mean over the evaluated samples) removed; total = the whole error angle
2 acos(|w|) (BROAD's "total", heading included); tilt = the inclination error
2 acos(sqrt(w^2 + z^2)), heading = 2 atan(|z/w|); roll, pitch, yaw = the wrapped
differences of the Euler angles (3.13) after the heading offset is removed; lag_s = the
cross-correlation peak (4.21) of estimated against true pitch. Quaternion arrays are
(N, 4), [w, x, y, z], Hamilton.
"""

from __future__ import annotations

import math

import numpy as np

from companion.attitude.tuning import lag_samples

# ENU <- NED: the half turn about (1, 1, 0) / sqrt(2) that swaps north and east, flips down
Q_ENU_NED = np.array([0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0])


def qmul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    p = np.broadcast_to(p, np.broadcast_shapes(np.shape(p), np.shape(q)))
    q = np.broadcast_to(q, p.shape)
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def qconj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def euler(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=1)


def errors(q_est: np.ndarray, q_ref: np.ndarray, mask: np.ndarray, dt_s: float) -> dict:
    """Error metrics in degrees of q_est against q_ref (body -> reference frame, (N, 4)
    [w, x, y, z]) where `mask` and both are finite: see the module docstring."""
    ok = mask & np.isfinite(q_ref).all(axis=1) & np.isfinite(q_est).all(axis=1)
    e, r = q_est[ok], q_ref[ok]
    e = e / np.linalg.norm(e, axis=1, keepdims=True)
    d = qmul(e, qconj(r))  # error in the reference (NED) frame
    offset = np.angle(np.mean(np.exp(1j * 2 * np.arctan2(d[:, 3], d[:, 0]))))
    rz = np.array([math.cos(offset / 2), 0.0, 0.0, -math.sin(offset / 2)])
    e = qmul(rz, e)  # heading offset removed
    d = qmul(e, qconj(r))
    d *= np.sign(d[:, :1] + 1e-300)
    total = 2 * np.arccos(np.clip(np.abs(d[:, 0]), 0, 1))
    tilt = 2 * np.arccos(np.clip(np.sqrt(d[:, 0] ** 2 + d[:, 3] ** 2), 0, 1))
    heading = 2 * np.arctan(np.abs(d[:, 3] / d[:, 0]))
    diff = euler(e) - euler(r)
    diff = (diff + np.pi) % (2 * np.pi) - np.pi

    def rmse(v):
        return float(np.degrees(np.sqrt(np.mean(v**2))))

    pitch_est = euler(q_est)[:, 1]
    pitch_ref = euler(np.where(np.isfinite(q_ref), q_ref, 0.0) + 0)[:, 1]
    valid = ok.copy()
    pitch_ref[~valid] = 0.0
    pitch_est = np.where(valid, pitch_est, 0.0)
    lag = lag_samples(pitch_est[valid], pitch_ref[valid], max_lag=int(1.0 / dt_s))
    return {
        "total_rmse_deg": rmse(total),
        "tilt_rmse_deg": rmse(tilt),
        "heading_rmse_deg": rmse(heading),
        "roll_rmse_deg": rmse(diff[:, 0]),
        "pitch_rmse_deg": rmse(diff[:, 1]),
        "yaw_rmse_deg": rmse(diff[:, 2]),
        "lag_s": lag * dt_s,
    }
