"""Behaviour every attitude estimator must have, on synthetic streams with known truth."""

import math

import numpy as np
import pytest
from attitude_streams import (
    MAG_NED,
    SEED_GYRO_BIAS,
    make_stream,
    run,
    tilt_error_deg,
    wobble,
    yaw_error_deg,
)

from companion.attitude import ESTIMATORS, AttitudeEstimate, make_estimator
from companion.attitude.rotations import euler_from_quat, quat_from_euler

NAMES = sorted(ESTIMATORS)
DECLINATION = math.atan2(MAG_NED[1], MAG_NED[0])  # so that yaw is against true north


def errors(outs, stream):
    tilt = np.array(
        [tilt_error_deg(o.quat_wxyz, q) for o, q in zip(outs, stream.quat, strict=True)]
    )
    yaw = np.array(
        [
            yaw_error_deg(o.yaw_rad, euler_from_quat(tuple(q))[2])
            for o, q in zip(outs, stream.quat, strict=True)
        ]
    )
    return tilt, yaw


@pytest.fixture(scope="module")
def wobble_stream():
    return make_stream(seed=2, duration_s=40, omega=wobble)


def test_make_estimator_knows_the_six_names_and_rejects_others():
    # the report's five and ours, the INS (ins.py)
    assert NAMES == ["cf1", "cf2", "ekf", "ins", "kinematic_kf", "static_kf"]
    with pytest.raises(ValueError, match="valid.*cf1"):
        make_estimator("madgwick")
    with pytest.raises(ValueError, match="tau_s"):
        make_estimator("cf2", tau_s=0.5)  # cf1's parameter


@pytest.mark.parametrize("name", NAMES)
def test_bad_parameters_raise_value_error_with_the_value(name):
    with pytest.raises(ValueError, match="-1"):
        make_estimator(name, g_mps2=-1.0)
    with pytest.raises(ValueError, match="initial_quat"):
        make_estimator(name, initial_quat_wxyz=(0.0, 0.0, 0.0, 0.0))


@pytest.mark.parametrize("name", NAMES)
def test_converges_from_a_wrong_initial_attitude(name):
    stream = make_stream(seed=1, duration_s=30, rate_hz=100)  # level, facing north
    wrong = quat_from_euler(0.5, -0.4, 2.0)  # 29, -23 and 115 degrees off
    est = make_estimator(name, initial_quat_wxyz=wrong, declination_rad=DECLINATION)
    tilt, yaw = errors(run(est, stream), stream)
    assert max(tilt[0], abs(yaw[0])) > 20  # the wrong start was taken (Kalman filters
    # with a large initial covariance may correct much of it in the first update)
    assert tilt[500:].max() < 1.5  # within 5 s
    assert np.abs(yaw[-100:]).max() < 3.0  # within 30 s (cf2 and kinematic_kf slowest)


# tilt RMSE bound (deg) and worst yaw error (deg) after 10 s of the wobble stream
TRACKING_BOUNDS = {
    "cf1": (0.4, 4.0),
    "cf2": (0.4, 4.0),
    "static_kf": (0.4, 4.0),
    "kinematic_kf": (0.4, 3.0),
    "ekf": (0.15, 2.0),
    "ins": (0.15, 2.0),  # without GPS the ekf, bit for bit
}


@pytest.mark.parametrize("name", NAMES)
def test_tracks_a_known_rotation_through_the_yaw_wrap(name, wobble_stream):
    est = make_estimator(name, declination_rad=DECLINATION)
    outs = run(est, wobble_stream)
    tilt, yaw = errors(outs, wobble_stream)
    true_yaw = [euler_from_quat(tuple(q))[2] for q in wobble_stream.quat]
    assert max(true_yaw) > 3.1 and min(true_yaw) < -3.1  # crosses +-180 degrees
    tilt_bound, yaw_bound = TRACKING_BOUNDS[name]
    assert math.sqrt(np.mean(tilt[2500:] ** 2)) < tilt_bound
    assert np.abs(yaw[2500:]).max() < yaw_bound
    for o in outs[-5:]:
        assert isinstance(o, AttitudeEstimate)
        assert abs(sum(v * v for v in o.quat_wxyz) - 1.0) < 1e-9
        assert -math.pi < o.yaw_rad <= math.pi
        q = quat_from_euler(o.roll_rad, o.pitch_rad, o.yaw_rad)
        assert tilt_error_deg(q, o.quat_wxyz) < 1e-6


@pytest.mark.parametrize("name", ["cf2", "static_kf", "ekf"])
def test_removes_the_seed_gyro_bias(name):
    stream = make_stream(seed=3, duration_s=60, rate_hz=100, gyro_bias=SEED_GYRO_BIAS)
    est = make_estimator(name, declination_rad=DECLINATION)
    outs = run(est, stream)
    tilt, yaw = errors(outs, stream)
    assert tilt[-1000:].max() < 0.8
    assert np.abs(yaw[-1000:]).max() < 2.0
    bias_error = np.array(outs[-1].gyro_bias_rad_s) - SEED_GYRO_BIAS
    assert np.abs(np.degrees(bias_error)).max() < (0.05 if name == "ekf" else 0.2)
    rates_error = np.array(outs[-1].rates_rad_s) - stream.rate[-1]
    assert np.abs(np.degrees(rates_error)).max() < 0.5


def test_first_order_filter_keeps_the_tau_times_bias_offset_17_1_2():
    bias = np.array([0.0, math.radians(2.0), 0.0])  # pitch gyro only
    stream = make_stream(seed=4, duration_s=20, rate_hz=100, gyro_bias=bias, accel_sigma=0.01)
    est = make_estimator("cf1", tau_s=0.468)
    pitch = np.mean([o.pitch_rad for o in run(est, stream)[-500:]])
    assert math.degrees(pitch) == pytest.approx(0.468 * 2.0, rel=0.05)
    est = make_estimator("cf1", tau_s=0.468, gyro_bias_rad_s=tuple(bias))  # calibrated
    pitch = np.mean([o.pitch_rad for o in run(est, stream)[-500:]])
    assert abs(math.degrees(pitch)) < 0.05


@pytest.mark.parametrize("name", NAMES)
def test_stays_put_on_a_still_vehicle_for_three_minutes(name):
    q0 = quat_from_euler(0.05, -0.08, 3.0)
    stream = make_stream(seed=5, duration_s=180, rate_hz=100, q0=q0)
    est = make_estimator(name, declination_rad=DECLINATION)
    tilt, yaw = errors(run(est, stream), stream)
    assert tilt[300:].max() < 1.0
    assert np.abs(yaw[3000:]).max() < 3.0
    assert abs(np.mean(yaw[-3000:])) < 1.0  # no drift


@pytest.mark.parametrize("name", NAMES)
def test_recovers_after_an_acceleration_and_ekf_rides_it_out_best(name):
    def accel(t):
        return (2.0, 0, 0) if 10 <= t < 11 else (-2.0, 0, 0) if 11 <= t < 12 else (0, 0, 0)

    stream = make_stream(seed=6, duration_s=20, rate_hz=100, accel_ned=accel)
    est = make_estimator(name, declination_rad=DECLINATION)
    tilt, _ = errors(run(est, stream), stream)
    static_tilt = math.degrees(math.atan(2.0 / 9.81))  # what the accelerometer alone says
    assert tilt[1000:1200].max() < (0.7 if name == "ekf" else 1.2) * static_tilt
    assert tilt[-200:].mean() < 0.5


@pytest.mark.parametrize("name", NAMES)
def test_bad_input_raises_and_leaves_the_state_alone(name, wobble_stream):
    s = wobble_stream
    est, twin = make_estimator(name), make_estimator(name)
    for k in range(50):
        est.update(s.gyro[k], s.accel[k], s.mag[k], dt_s=s.dt_s)
        twin.update(s.gyro[k], s.accel[k], s.mag[k], dt_s=s.dt_s)
    g, a, m = s.gyro[50], s.accel[50], s.mag[50]
    bad_calls = [
        dict(gyro_rad_s=(math.nan, 0, 0), accel_mps2=a, mag=m, dt_s=s.dt_s),
        dict(gyro_rad_s=g, accel_mps2=(0, math.inf, -9.8), mag=m, dt_s=s.dt_s),
        dict(gyro_rad_s=g, accel_mps2=a, mag=(0.2, math.nan, 0.4), dt_s=s.dt_s),
        dict(gyro_rad_s=g, accel_mps2=a, mag=m, dt_s=0.0),
        dict(gyro_rad_s=g, accel_mps2=a, mag=m, dt_s=-0.004),
        dict(gyro_rad_s=g, accel_mps2=a, mag=m, dt_s=math.nan),
        dict(gyro_rad_s=(0.0, 0.0), accel_mps2=a, mag=m, dt_s=s.dt_s),
        dict(gyro_rad_s=g, accel_mps2="abc", mag=m, dt_s=s.dt_s),
    ]
    for call in bad_calls:
        with pytest.raises(ValueError):
            est.update(**call)
    for k in range(50, 60):
        a_out = est.update(s.gyro[k], s.accel[k], s.mag[k], dt_s=s.dt_s)
        b_out = twin.update(s.gyro[k], s.accel[k], s.mag[k], dt_s=s.dt_s)
        assert a_out.quat_wxyz == b_out.quat_wxyz


@pytest.mark.parametrize("name", NAMES)
def test_free_fall_zero_accelerometer_is_skipped_not_an_error(name):
    stream = make_stream(seed=7, duration_s=4, rate_hz=100, q0=quat_from_euler(0.2, 0.1, 0.5))
    est = make_estimator(name)
    outs = run(est, stream)
    before = outs[-1]
    # one second of free fall: the accelerometer reads zero, the gyro still works
    for _ in range(100):
        out = est.update(stream.gyro[-1] * 0, (0.0, 0.0, 0.0), stream.mag[-1], dt_s=0.01)
    assert tilt_error_deg(out.quat_wxyz, before.quat_wxyz) < 0.5
    assert all(math.isfinite(v) for v in out.quat_wxyz)


@pytest.mark.parametrize("name", NAMES)
def test_reset_starts_over_like_a_new_estimator(name, wobble_stream):
    s = wobble_stream
    est = make_estimator(name)
    run(est, s)
    est.reset()
    fresh = make_estimator(name)
    for k in range(20):
        a = est.update(s.gyro[k], s.accel[k], s.mag[k], dt_s=s.dt_s)
        b = fresh.update(s.gyro[k], s.accel[k], s.mag[k], dt_s=s.dt_s)
        assert a.quat_wxyz == b.quat_wxyz


@pytest.mark.parametrize("name", NAMES)
def test_works_without_a_magnetometer_and_keeps_tilt(name, wobble_stream):
    est = make_estimator(name)
    tilt, _ = errors(run(est, wobble_stream, with_mag=False), wobble_stream)
    assert math.sqrt(np.mean(tilt[2500:] ** 2)) < TRACKING_BOUNDS[name][0]


def test_ekf_tilt_agrees_with_vqf_as_an_independent_oracle(wobble_stream):
    vqf = pytest.importorskip("vqf")
    s = wobble_stream
    out = vqf.offlineVQF(
        np.ascontiguousarray(s.gyro), np.ascontiguousarray(s.accel), None, s.dt_s, {}
    )
    q_vqf = out["quat6D"]
    ours = run(make_estimator("ekf"), s, with_mag=False)
    diffs = []
    for k in range(2500, len(ours), 10):
        w, x, y, z = q_vqf[k]
        # VQF's reference z axis is up and it sees our body z (FRD) pointing down at
        # rest, so its inclination is the angle between body -z and its z axis.
        body_z_up = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
        ours_down = np.array(ours[k].quat_wxyz)
        w, x, y, z = ours_down
        body_z_down = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
        incl_vqf = math.degrees(math.acos(np.clip(-body_z_up[2], -1, 1)))
        incl_ours = math.degrees(math.acos(np.clip(body_z_down[2], -1, 1)))
        diffs.append(incl_vqf - incl_ours)
    assert np.sqrt(np.mean(np.square(diffs))) < 0.5
