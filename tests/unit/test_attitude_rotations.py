"""Rotation helpers against scipy (an independent implementation) and closed forms."""

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from companion.attitude.rotations import (
    body_rates,
    down_in_body,
    euler_from_quat,
    euler_rates,
    expm_s,
    expm_s_series,
    magnetic_heading,
    quat_from_euler,
    quat_to_rotmat,
    skew_s,
    tilt_from_accel,
    wrap_pi,
)


def test_closed_form_expm_equals_scipy_expm_of_s_times_ts():
    rng = np.random.default_rng(1)
    for scale in (1e-7, 1e-3, 1.0, 10.0, 300.0):
        for _ in range(20):
            w = rng.standard_normal(3) * scale
            ts = 0.004
            assert np.allclose(expm_s(*w, ts), expm(skew_s(*w) * ts), atol=1e-13, rtol=0)


def test_truncated_series_error_shrinks_with_terms_and_three_terms_is_not_exact():
    w, ts = (3.0, -2.0, 5.0), 0.03  # fast rotation at the report's 30 ms
    exact = expm(skew_s(*w) * ts)
    errors = [np.abs(expm_s_series(*w, ts, n) - exact).max() for n in range(1, 8)]
    assert all(a > b for a, b in zip(errors, errors[1:], strict=False))
    assert 1e-4 < errors[2] < 1e-2  # 6.2.1's "third term is enough": about 1e-3 here
    assert errors[5] < 1e-7  # (6.2) as printed, six terms


def test_euler_quaternion_conversions_match_scipy_zyx():
    rng = np.random.default_rng(2)
    for _ in range(200):
        roll, yaw = rng.uniform(-math.pi, math.pi, 2)
        pitch = rng.uniform(-1.5, 1.5)
        q = quat_from_euler(roll, pitch, yaw)
        ref = Rotation.from_euler("ZYX", [yaw, pitch, roll])
        assert np.allclose(quat_to_rotmat(q), ref.as_matrix(), atol=1e-12)
        assert np.allclose(euler_from_quat(q), (roll, pitch, yaw), atol=1e-9)


def test_down_axis_is_the_third_column_of_rot_and_matches_accelerometer_tilt():
    for roll, pitch in [(0.3, -0.2), (2.9, 0.4), (-3.0, -1.2), (0.0, 0.0)]:
        q = quat_from_euler(roll, pitch, 1.0)
        d = down_in_body(q)
        expected = (
            -math.sin(pitch),
            math.cos(pitch) * math.sin(roll),
            math.cos(pitch) * math.cos(roll),
        )
        assert np.allclose(d, expected, atol=1e-12)  # (3.16) / (3.13)
        accel = -9.81 * np.array(d)  # specific force at rest
        assert np.allclose(tilt_from_accel(*accel), (roll, pitch), atol=1e-12)


@pytest.mark.parametrize("yaw_deg", [-179.9, -135, -90, -10, 0, 45, 90, 179.9, 180])
def test_tilt_compensated_heading_recovers_yaw_for_an_inclined_field(yaw_deg):
    field_ned = np.array([0.193, 0.0, 0.446])  # 66.6 degrees inclination, magnetic north
    for roll, pitch in [(0.0, 0.0), (0.4, -0.3), (-0.5, 0.5)]:
        yaw = math.radians(yaw_deg)
        r = quat_to_rotmat(quat_from_euler(roll, pitch, yaw))
        m = r.T @ field_ned * 1e5  # any unit
        assert abs(wrap_pi(magnetic_heading(*m, roll, pitch) - yaw)) < 1e-9


def test_euler_rates_invert_body_rates_3_18_3_19():
    rng = np.random.default_rng(3)
    for _ in range(100):
        roll, pitch = rng.uniform(-1, 1, 2)
        w = rng.standard_normal(3)
        assert np.allclose(body_rates(roll, pitch, *euler_rates(roll, pitch, *w)), w, atol=1e-12)


def test_euler_rates_match_a_numerical_derivative_of_the_attitude():
    roll, pitch, yaw = 0.3, -0.4, 2.0
    w = np.array([0.2, -0.5, 0.7])
    dt = 1e-6
    r = Rotation.from_euler("ZYX", [yaw, pitch, roll])
    r2 = r * Rotation.from_rotvec(w * dt)  # body rate: right multiplication
    yaw2, pitch2, roll2 = r2.as_euler("ZYX")
    numeric = np.array([roll2 - roll, pitch2 - pitch, yaw2 - yaw]) / dt
    assert np.allclose(euler_rates(roll, pitch, *w), numeric, atol=1e-5)


def test_wrap_pi_keeps_angles_in_half_open_interval():
    assert wrap_pi(math.pi) == pytest.approx(math.pi)
    assert wrap_pi(-math.pi) == pytest.approx(math.pi)
    assert wrap_pi(3 * math.pi + 0.1) == pytest.approx(-math.pi + 0.1)
