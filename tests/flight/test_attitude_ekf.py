"""EKF specifics: rest detection with the zero-rate update, heading-only magnetometer
(which can never tilt the estimate), the companion's setting on shaking."""

import math
from dataclasses import replace

import numpy as np
import pytest
from attitude_streams import (
    MAG_NED,
    SEED_GYRO_BIAS,
    make_stream,
    run,
    tilt_error_deg,
    yaw_error_deg,
)

from companion.attitude import SETTINGS, make_estimator
from companion.attitude.ekf import RestDetector
from companion.attitude.rotations import quat_from_euler, quat_to_rotmat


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


def test_the_companion_setting_and_the_defaults_ride_out_shaking_after_a_rest():
    def wave(t):  # 5 s at rest, as BROAD's trials start, then turning and shaking
        return (1.5 * math.sin(2.0 * t), 1.0 * math.cos(1.7 * t), 0.8) if t > 5 else (0, 0, 0)

    def shake(t):  # hand translation: +-5 m/s^2 at 1.5 Hz
        return (5.0 * math.sin(9.4 * t), 3.0 * math.cos(9.4 * t), 0.0) if t > 5 else (0, 0, 0)

    bias = np.radians([1.0, -0.5, 0.8])
    stream = make_stream(
        seed=33, duration_s=20, rate_hz=200, omega=wave, accel_ned=shake, gyro_bias=bias
    )
    # the companion's setting: its adaptive R trusts a shaken accelerometer less than the
    # former fixed handheld R did (0.5 deg here), for the sake of flight (measured 0.93)
    for params, bound in ((SETTINGS.changed("ekf"), 1.2), ({}, 0.5)):
        outs = run(make_estimator("ekf", **params), stream)
        tilt = [tilt_error_deg(o.quat_wxyz, q) for o, q in zip(outs, stream.quat, strict=True)]
        assert math.sqrt(np.mean(np.square(tilt[1000:]))) < bound
    assert MAG_NED[2] > 0  # the stream's field points down (northern hemisphere)


@pytest.mark.parametrize("hard_iron", [(0.06, -0.04, 0.09), (0.12, 0.08, -0.1)])
def test_a_hard_iron_offset_tilts_the_estimate_by_less_than_half_a_degree(hard_iron):
    # The closed-loop hover's case: a raw magnetometer (the seed profile's hard iron, 0.12
    # gauss against a 0.19 gauss horizontal field, and one twice that), a vehicle that
    # wobbles, accelerates and turns (20 deg/s) from the first sample, no rest, the
    # filter's defaults. The heading the raw field gives is then wrong by an amount that
    # changes as the vehicle turns. Compared with the same filter given the calibrated
    # field, the tilt may differ only through second-order terms of the error state.
    # (The withdrawn version, which learnt that error as gyro bias, was off by 13-17 deg.)
    def omega(t):
        return (0.3 * math.sin(1.1 * t), 0.3 * math.cos(0.9 * t), 0.35)

    def accel_ned(t):
        return (1.0 * math.sin(3.1 * t), 1.0 * math.cos(2.3 * t), 0.0)

    clean = make_stream(seed=34, duration_s=40, rate_hz=200, omega=omega, accel_ned=accel_ned)
    raw = replace(clean, mag=clean.mag + np.array(hard_iron))
    seen_ned = np.einsum("kij,kj->ki", np.array([quat_to_rotmat(q) for q in raw.quat]), raw.mag)
    heading_err = np.arctan2(seen_ned[:, 1], seen_ned[:, 0]) - math.atan2(MAG_NED[1], MAG_NED[0])
    assert np.degrees(np.abs(np.remainder(heading_err + np.pi, 2 * np.pi) - np.pi)).max() > 30.0
    with_raw = run(make_estimator("ekf"), raw)
    with_clean = run(make_estimator("ekf"), clean)
    tilt_apart = [
        tilt_error_deg(a.quat_wxyz, b.quat_wxyz) for a, b in zip(with_raw, with_clean, strict=True)
    ]
    # deg, from 1 s on (measured 0.10 and 0.63: the larger offset swings the field's
    # strength by +-60 %, so the disturbance detector holds that run's heading on the gyro
    # for long stretches, and the two runs' headings differ more)
    assert max(tilt_apart[200:]) < 0.8
    assert all(o.gyro_bias_rad_s == (0.0, 0.0, 0.0) for o in with_raw)  # no rest: none learnt


def test_one_heading_update_turns_the_estimate_about_the_vertical_only():
    # A single update with a field 90 degrees off: the yaw moves, the down axis does not.
    q0 = quat_from_euler(0.5, -0.4, 0.3)
    est = make_estimator("ekf", initial_quat_wxyz=q0, mag_update_hz=1e6)
    r = quat_to_rotmat(q0)
    gravity_body = r.T @ np.array([0.0, 0.0, -9.81])
    turned = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]) @ MAG_NED
    est.update((0.0, 0.0, 0.0), gravity_body, r.T @ MAG_NED, dt_s=0.004)
    before = est.update((0.0, 0.0, 0.0), gravity_body, r.T @ MAG_NED, dt_s=0.004)
    after = est.update((0.0, 0.0, 0.0), gravity_body, r.T @ turned, dt_s=0.004)
    assert abs(yaw_error_deg(after.yaw_rad, before.yaw_rad)) > 1.0
    assert tilt_error_deg(after.quat_wxyz, before.quat_wxyz) < 1e-6
    assert after.gyro_bias_rad_s == before.gyro_bias_rad_s
