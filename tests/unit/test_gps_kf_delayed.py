"""The GPS/INS filter's delayed fusion, accuracy-based noise and resets (issue 21)."""

import math

import numpy as np

from companion.gps_kf import MODERN_RECEIVER, GpsKalmanFilter, GpsKfParams, Status
from core import geodesy

HOME = (51.8935, -8.4920, 20.0)
LEVEL = (1.0, 0.0, 0.0, 0.0)
G = 9.81
ACCEL_N = 2.0  # m/s^2 north from 1 s on, from rest: the delay matters as the speed grows


def truth(t_s):
    t_s = max(0.0, t_s - 1.0)
    return (0.5 * ACCEL_N * t_s * t_s, 0.0, -10.0), (ACCEL_N * t_s, 0.0, 0.0)


def accel_body(t_s):
    return (ACCEL_N if t_s > 1.0 else 0.0, 0.0, -G)


def fix(time_us, t_meas_s, rng, **extra):
    (n, e, d), (vn, ve, vd) = truth(t_meas_s)
    n, e = n + 0.5 * rng.standard_normal(), e + 0.5 * rng.standard_normal()
    lat, lon, alt = geodesy.ned2geodetic(n, e, d, *HOME)
    speed, course = geodesy.ned2speed_course(vn + 0.05 * rng.standard_normal(), ve)
    return dict(time_us=time_us, fix_type=3, lat_deg=lat, lon_deg=lon, alt_msl_m=alt,
                speed_mps=speed, course_deg=course, vel_down_mps=vd, satellites=12,
                **extra)  # fmt: skip


def fly(kf, *, delay_s, handed_late, seconds=6.0, imu_hz=100, gps_hz=10, last_meas_s=None):
    """Feed kf an IMU (the true specific force) and fixes measured every 1/gps_hz s
    (up to last_meas_s). handed_late: each fix reaches the filter delay_s after it was
    measured (a real receiver); otherwise at once (the oracle). The first fix, at rest,
    starts both alike."""
    kf.set_origin(*HOME)
    kf.predict(time_us=0, quat_wxyz=LEVEL, accel_body_mps2=accel_body(0.0))
    kf.update_gps(**fix(0, 0.0, np.random.default_rng(4)))
    rng = np.random.default_rng(5)
    errors = []
    for k in range(1, round(seconds * imu_hz) + 1):
        t_s = k / imu_hz
        t_us = round(t_s * 1e6)
        kf.predict(time_us=t_us, quat_wxyz=LEVEL, accel_body_mps2=accel_body(t_s))
        k_meas = k - (round(delay_s * imu_hz) if handed_late else 0)
        late_enough = last_meas_s is None or k_meas / imu_hz <= last_meas_s + 1e-9
        if k_meas > 0 and k_meas % (imu_hz // gps_hz) == 0 and late_enough:
            kf.update_gps(**fix(t_us, k_meas / imu_hz, rng))
        errors.append(kf.pos_ned_m[0] - truth(t_s)[0][0])
    return np.array(errors)


def test_a_delayed_fix_is_fused_at_the_time_it_was_measured():
    delay = 0.15
    late = GpsKalmanFilter(params=GpsKfParams(receiver=MODERN_RECEIVER, gps_delay_s=delay))
    oracle = GpsKalmanFilter(params=GpsKfParams(receiver=MODERN_RECEIVER))
    naive = GpsKalmanFilter(params=GpsKfParams(receiver=MODERN_RECEIVER))
    e_late = fly(late, delay_s=delay, handed_late=True)
    fly(oracle, delay_s=delay, handed_late=False, last_meas_s=6.0 - delay)
    e_naive = fly(naive, delay_s=delay, handed_late=True)
    # the buffered replay is exact: with the same fixes in, the delayed filter's state is
    # the state of a filter that got each fix at the moment it was measured
    assert np.allclose(late.x, oracle.x, atol=1e-6)
    assert np.allclose(late.P, oracle.P, atol=1e-9)
    # a filter that fuses the late fix as if it were new lags the accelerating vehicle
    speed_end = ACCEL_N * 6.0
    assert abs(e_naive[-100:].mean()) > 0.3 * speed_end * delay
    assert abs(e_late[-100:].mean()) < 0.3 * abs(e_naive[-100:].mean())


def test_the_noise_comes_from_the_receivers_reported_accuracy_with_floors():
    kf = GpsKalmanFilter(params=GpsKfParams(receiver=MODERN_RECEIVER))
    pos, vel = kf._receiver_variances(4.0, 6.0, 0.5)
    assert np.allclose(pos, (16.0, 16.0, 36.0)) and np.allclose(vel[:2], 0.25)
    pos, vel = kf._receiver_variances(0.01, 0.01, 0.001)  # optimistic figures: the floors
    assert np.allclose(pos, 0.3**2) and np.allclose(vel[:2], 0.1**2)
    pos, vel = kf._receiver_variances(None, None, None)  # nothing reported: the profile
    assert np.allclose(pos, MODERN_RECEIVER.pos_var_ned_m2)


def test_a_persistent_disagreement_resets_and_says_so():
    kf = GpsKalmanFilter(params=GpsKfParams(receiver=MODERN_RECEIVER, reset_after_s=2.0))
    fly(kf, delay_s=0.0, handed_late=False, seconds=3.0)
    assert kf.pop_events() == []
    rng = np.random.default_rng(9)
    statuses = []
    for k in range(301, 901):  # the receiver now says 60 m further north, for good
        t_us = k * 10_000
        kf.predict(time_us=t_us, quat_wxyz=LEVEL, accel_body_mps2=(ACCEL_N, 0.0, -G))
        if k % 10 == 0:
            kw = fix(t_us, k / 100, rng)
            lat, lon, alt = geodesy.ned2geodetic(*(np.array(truth(k / 100)[0]) + (60, 0, 0)), *HOME)
            kw.update(lat_deg=lat, lon_deg=lon)
            statuses.append(kf.update_gps(**kw).position)
    assert Status.GATED in statuses and Status.RESET in statuses
    events = kf.pop_events()
    assert len(events) >= 1 and "reset" in events[0][1] and "gps_position" in events[0][1]
    assert kf.pop_events() == []  # said once
    assert math.isfinite(kf.pos_ned_m[0])
