"""Start-up honest about rest (issue 21): the gyro bias only from a window that tests as
rest, the initial attitude from the window's mean, arming only once converged."""

import math

import numpy as np
import pytest
from attitude_streams import SEED_GYRO_BIAS, make_stream, tilt_error_deg

from companion.attitude.calibration import gyro_bias_from_rest
from companion.attitude.rotations import quat_from_euler
from companion.estimation import GYRO_CAL_S, Estimation
from companion.vehicle_link import ImuSample


def rocking(t):  # propellers spinning on the ground: the vehicle rocks at 2 Hz
    return (0.15 * math.sin(12.6 * t), 0.1 * math.cos(12.6 * t), 0.02)


def test_a_moving_window_is_refused_as_rest():
    still = make_stream(seed=50, duration_s=2, rate_hz=200, gyro_bias=SEED_GYRO_BIAS)
    rest = gyro_bias_from_rest(still.gyro, still.accel)
    assert np.allclose(rest.bias_rad_s, SEED_GYRO_BIAS, atol=math.radians(0.02))
    moving = make_stream(seed=51, duration_s=2, rate_hz=200, omega=rocking)
    with pytest.raises(ValueError, match="not a rest period"):
        gyro_bias_from_rest(moving.gyro, moving.accel)
    # a slow steady turn passes the gyro's spread test, but not while it is carried
    carried = make_stream(seed=52, duration_s=2, rate_hz=200,
                          accel_ned=lambda t: (2.0 * math.sin(3.0 * t), 0.0, -1.5))  # fmt: skip
    with pytest.raises(ValueError, match="accelerometer norm"):
        gyro_bias_from_rest(carried.gyro, carried.accel)


def _feed(est, stream, n=None):
    for k in range(len(stream.gyro) if n is None else n):
        imu = ImuSample(round((k + 1) * stream.dt_s * 1e6), tuple(stream.gyro[k]),
                        tuple(stream.accel[k]), tuple(stream.mag[k]), 10.0, 1013.0)  # fmt: skip
        est.step(imu, None, None)


@pytest.mark.parametrize("name", ["cf1", "ekf"])
def test_start_up_at_rest_calibrates_and_converges_from_the_mean_attitude(name):
    q0 = quat_from_euler(math.radians(4.0), math.radians(-3.0), 1.0)
    stream = make_stream(seed=53, duration_s=12, rate_hz=200, q0=q0, gyro_bias=SEED_GYRO_BIAS)
    said = []
    est = Estimation(name, "modern", say=said.append)
    _feed(est, stream, n=round((GYRO_CAL_S + 0.1) * 200))
    assert est.rest_at_start and "calibrated at rest" in said[0]
    assert np.allclose(est.gyro_bias, SEED_GYRO_BIAS, atol=math.radians(0.02))
    # the first estimate is the window's mean tilt: within a fraction of a degree at once
    assert tilt_error_deg(est.att.quat_wxyz, stream.quat[round(GYRO_CAL_S * 200)]) < 0.5
    assert not est.estimator_ok  # not yet: it has to converge first
    _feed(est, stream)
    assert est.estimator_ok and any("converged" in s for s in said)


def test_a_start_in_motion_is_not_calibrated_and_arming_waits_for_the_bias():
    # rocking with the seed gyro's bias for 4 s, then standing still: the EKF starts
    # without the bias, says so, learns it at rest (zero-rate update), then converges
    def omega(t):
        return rocking(t) if t < 4.0 else (0.0, 0.0, 0.0)

    stream = make_stream(seed=54, duration_s=14, rate_hz=200, omega=omega,
                         gyro_bias=SEED_GYRO_BIAS)  # fmt: skip
    said = []
    est = Estimation("ekf", "modern", say=said.append)
    _feed(est, stream, n=round(4.0 * 200))
    assert not est.rest_at_start and "no rest" in said[0]
    assert est.gyro_bias == (0.0, 0.0, 0.0)  # the rocking's mean gyro was not taken
    assert not est.estimator_ok
    _feed(est, stream)
    assert est.estimator_ok
    learnt = np.array(est.att.gyro_bias_rad_s)
    assert np.allclose(learnt, SEED_GYRO_BIAS, atol=math.radians(0.1))
