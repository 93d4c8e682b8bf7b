"""Time in the comparison of an estimate with a reference: the clock lag of a dataset
(logs.datasets.estimate_lag_s) and our attitude between two IMU steps
(logs.replay_real.quat_at), on a synthetic rotation whose every value is known."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from logs.datasets import estimate_lag_s
from logs.replay_real import quat_at

IMU_HZ = 120.0
LAG_S = 0.137  # not on the 5 ms coarse grid


def _attitude(t_s: np.ndarray) -> Rotation:
    """A lively rotation: rates of 1-3 rad/s about every axis."""
    rotvec = np.column_stack([0.6 * np.sin(1.3 * t_s), 0.5 * np.sin(2.1 * t_s + 1.0),
                              0.4 * t_s + 0.3 * np.sin(0.7 * t_s)])  # fmt: skip
    return Rotation.from_rotvec(rotvec)


def test_the_lag_is_found_to_a_millisecond_with_each_gyro_sample_ending_at_its_time():
    imu_t_s = np.arange(0.0, 40.0, 1.0 / IMU_HZ)
    att = _attitude(imu_t_s)
    # each sample the mean rate over the period that ends at its time (a delta angle / dt)
    gyro = np.vstack([np.zeros(3), (att[:-1].inv() * att[1:]).as_rotvec() * IMU_HZ])
    ref_t_s = np.arange(2.0, 35.0, 0.1)  # the reference's clock: its t is the IMU's t + lag
    ref_rot = _attitude(ref_t_s + LAG_S)
    assert estimate_lag_s(imu_t_s, gyro, ref_t_s, ref_rot) == pytest.approx(LAG_S, abs=1.5e-3)


def test_our_attitude_between_two_steps_is_interpolated_not_held():
    t_us = np.arange(0, 1_000_000, 8333)
    att = _attitude(t_us * 1e-6)
    q = att.as_quat()[:, [3, 0, 1, 2]]
    q[1::2] *= -1.0  # the same rotations, half of them in the other hemisphere
    at_us = np.arange(10_000, 990_000, 7_919)
    got = Rotation.from_quat(quat_at(t_us, q, at_us)[:, [1, 2, 3, 0]])
    error_deg = np.degrees((got.inv() * _attitude(at_us * 1e-6)).magnitude())
    assert error_deg.max() < 0.01  # holding the step before would be up to 1.5 deg off
    held = Rotation.from_quat(q[np.searchsorted(t_us, at_us, side="right") - 1][:, [1, 2, 3, 0]])
    assert np.degrees((held.inv() * _attitude(at_us * 1e-6)).magnitude()).max() > 0.5
    exact = quat_at(t_us, q, t_us[5:8])  # at a step's own time: that step
    assert np.allclose(np.abs(np.einsum("ij,ij->i", exact, q[5:8])), 1.0)
