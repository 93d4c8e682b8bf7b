"""EKF specifics: rest detection with the zero-rate update, heading-only magnetometer,
the handheld preset."""

import math

import numpy as np
from attitude_streams import MAG_NED, SEED_GYRO_BIAS, make_stream, run, tilt_error_deg

from companion.attitude import make_estimator
from companion.attitude.ekf import HANDHELD, RestDetector
from companion.attitude.rotations import quat_from_euler


def test_zero_rate_update_learns_the_seed_bias_within_seconds_at_rest():
    stream = make_stream(seed=30, duration_s=8, rate_hz=100, gyro_bias=SEED_GYRO_BIAS)
    outs = run(make_estimator("ekf"), stream)
    err = np.degrees(np.array(outs[-1].gyro_bias_rad_s) - SEED_GYRO_BIAS)
    assert np.abs(err).max() < 0.05  # deg/s, after 8 s (rest needs 1.5 s to be trusted)


def test_a_steady_turn_is_not_taken_for_rest_when_the_magnetometer_sees_it():
    def turn(t):
        return (0.0, 0.0, math.radians(10.0))  # constant 10 deg/s yaw, accelerometer still

    stream = make_stream(seed=31, duration_s=10, rate_hz=100, omega=turn)
    detector = RestDetector(make_estimator("ekf").params)
    flags = [
        detector.update(tuple(g), tuple(a), float(np.linalg.norm(a)), tuple(m), stream.dt_s)
        for g, a, m in zip(stream.gyro, stream.accel, stream.mag, strict=True)
    ]
    assert not any(flags)
    outs = run(make_estimator("ekf"), stream)
    assert abs(math.degrees(outs[-1].gyro_bias_rad_s[2])) < 1.0  # the turn is not bias


def test_a_disturbed_magnetometer_never_tilts_the_estimate():
    q0 = quat_from_euler(0.2, -0.1, 1.0)
    clean = make_stream(seed=32, duration_s=20, rate_hz=100, q0=q0)
    mag = clean.mag.copy()
    # a magnet nearby for 10 s: the field seen by the sensor turns by 60 degrees
    c, s = math.cos(1.0), math.sin(1.0)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    mag[500:1500] = mag[500:1500] @ turn.T * 1.4
    est = make_estimator("ekf")
    outs = [
        est.update(g, a, m, dt_s=clean.dt_s)
        for g, a, m in zip(clean.gyro, clean.accel, mag, strict=True)
    ]
    tilt = [tilt_error_deg(o.quat_wxyz, q) for o, q in zip(outs, clean.quat, strict=True)]
    assert max(tilt[300:]) < 0.6
    yaw0 = outs[450].yaw_rad
    # the stronger field is rejected by the gate: heading holds during the disturbance
    assert abs(math.degrees(math.remainder(outs[1400].yaw_rad - yaw0, 2 * math.pi))) < 2.0


def test_handheld_preset_rides_out_shaking_after_a_rest():
    def wave(t):  # 5 s at rest, as BROAD's trials start, then turning and shaking
        return (1.5 * math.sin(2.0 * t), 1.0 * math.cos(1.7 * t), 0.8) if t > 5 else (0, 0, 0)

    def shake(t):  # hand translation: +-5 m/s^2 at 1.5 Hz
        return (5.0 * math.sin(9.4 * t), 3.0 * math.cos(9.4 * t), 0.0) if t > 5 else (0, 0, 0)

    bias = np.radians([1.0, -0.5, 0.8])
    stream = make_stream(
        seed=33, duration_s=20, rate_hz=200, omega=wave, accel_ned=shake, gyro_bias=bias
    )
    for params in (HANDHELD, {}):
        outs = run(make_estimator("ekf", **params), stream)
        tilt = [tilt_error_deg(o.quat_wxyz, q) for o, q in zip(outs, stream.quat, strict=True)]
        assert math.sqrt(np.mean(np.square(tilt[1000:]))) < 0.5
    assert MAG_NED[2] > 0  # the stream's field points down (northern hemisphere)
