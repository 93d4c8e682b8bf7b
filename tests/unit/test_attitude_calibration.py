"""Calibration procedures recover known sensor errors from synthetic recordings."""

import math

import numpy as np
import pytest
from attitude_streams import SEED_GYRO_BIAS, make_stream
from scipy.spatial.transform import Rotation

from companion.attitude.calibration import (
    accel_six_position,
    gyro_bias_from_rest,
    mag_hard_iron,
    noise_from_rest,
)


def test_gyro_bias_and_variance_from_a_rest_period_19_2_19_5():
    stream = make_stream(seed=11, duration_s=20, rate_hz=100, gyro_bias=SEED_GYRO_BIAS)
    rest = gyro_bias_from_rest(stream.gyro)
    assert np.allclose(rest.bias_rad_s, SEED_GYRO_BIAS, atol=3e-4)
    assert np.allclose(rest.variance_rad2_s2, 1e-6, rtol=0.1)


def test_gyro_rest_calibration_refuses_a_moving_vehicle():
    stream = make_stream(
        seed=12, duration_s=5, rate_hz=100, omega=lambda t: (0.5 * math.sin(t), 0, 0)
    )
    with pytest.raises(ValueError, match="not a rest period"):
        gyro_bias_from_rest(stream.gyro)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        gyro_bias_from_rest(np.zeros((20, 2)))


def test_six_position_calibration_recovers_bias_and_sensitivity_16_1_16_2():
    g = 9.81
    bias = np.array([0.20, -0.15, 0.30])
    sens = np.array([1.02, 0.97, 1.05]) * g
    # specific force in each position of Figure 16.1 (the axis pointing up reads +g)
    ups = [(0, 1, 0), (1, 0, 0), (0, -1, 0), (-1, 0, 0), (0, 0, 1), (0, 0, -1)]
    readings = np.array([bias + sens * np.array(u) for u in ups])
    cal = accel_six_position(readings)
    assert np.allclose(cal.bias_mps2, bias, atol=1e-12)
    assert np.allclose(cal.sensitivity_mps2, sens, atol=1e-12)
    assert np.allclose(cal.apply(readings[5]), (0, 0, -g), atol=1e-12)
    # the printed (16.2) uses a_x for B_y: it would not recover the y bias
    printed_b_y = np.mean(readings[[1, 3, 4, 5], 0])
    assert abs(printed_b_y - bias[1]) > 0.1


def test_six_position_calibration_rejects_positions_out_of_order():
    readings = np.tile([0.0, 0.0, -9.81], (6, 1))
    with pytest.raises(ValueError, match="order"):
        accel_six_position(readings)


def test_measurement_noise_from_rest_data_6_3():
    stream = make_stream(seed=13, duration_s=60, rate_hz=100, accel_sigma=9.81 * math.sqrt(2.71e-4))
    r = noise_from_rest(stream.accel, stream.gyro)
    assert r.roll_var_rad2 == pytest.approx(2.71e-4, rel=0.05)
    assert r.pitch_var_rad2 == pytest.approx(2.71e-4, rel=0.05)
    assert np.allclose(r.gyro_var_rad2_s2, 1e-6, rtol=0.05)


def test_hard_iron_sphere_fit_after_a_full_rotation():
    rng = np.random.default_rng(14)
    field = np.array([0.19, -0.01, 0.45])
    offset = np.array([0.06, -0.04, 0.09])
    rots = Rotation.random(500, random_state=15)
    m = rots.inv().apply(field) + offset + 0.002 * rng.standard_normal((500, 3))
    fit = mag_hard_iron(m)
    assert np.allclose(fit.offset, offset, atol=1e-3)
    assert fit.field_strength == pytest.approx(np.linalg.norm(field), rel=0.01)


def test_hard_iron_with_tilt_from_turns_at_moderate_tilt_as_in_flight():
    rng = np.random.default_rng(16)
    field = np.array([0.19, -0.01, 0.45])
    offset = np.array([0.06, -0.04, 0.09])
    n = 800
    yaw = np.linspace(0, 4 * np.pi, n)
    roll = np.radians(15) * np.sin(0.7 * yaw)
    pitch = np.radians(12) * np.cos(1.3 * yaw)
    rots = Rotation.from_euler("ZYX", np.stack([yaw, pitch, roll], 1))
    m = rots.inv().apply(field) + offset + 0.002 * rng.standard_normal((n, 3))
    aided = mag_hard_iron(m, roll_rad=roll, pitch_rad=pitch)
    assert np.allclose(aided.offset, offset, atol=2e-3)
    assert aided.rms_residual < 0.01
    with pytest.raises(ValueError, match="both"):
        mag_hard_iron(m, roll_rad=roll)
