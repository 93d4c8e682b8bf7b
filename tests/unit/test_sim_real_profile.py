"""The real profile's effects, measured from the simulator's own output (docs/SITL.md,
"The real profile"): rotor lines, bias walk, GPS delay and noise, clipping, compass
interference, start-up idle, vehicles drawn from the seed, determinism."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import signal

from sim.sensors import GPS_PROFILES, IMU_PROFILES
from sim.vehicle import Vehicle, VehicleConfig

REAL = IMU_PROFILES["real"].real


def real_vehicle(**kw) -> Vehicle:
    return Vehicle(VehicleConfig(sensor_profile="real", gps_profile="real", **kw))


def test_accelerometer_spectrum_has_lines_at_the_rotor_frequency_and_its_harmonic():
    v = real_vehicle(seed=4, imu_hz=1000.0, initial_altitude_m=100.0)
    pulse = [v.hover_pulse_ms] * 4
    accel = np.array([v.step(pulse).accel_mps2 for _ in range(4000)])
    rotor_hz = v.truth.rotor_rad_s[0] / (2 * math.pi)  # w in rad/s -> Hz
    f, p = signal.welch(accel[:, 2], fs=1000.0, nperseg=1000)
    for h in (1, 2):
        near = (f > 0.8 * h * rotor_hz) & (f < 1.2 * h * rotor_hz)
        peak = f[near][np.argmax(p[near])]
        assert peak == pytest.approx(h * rotor_hz, rel=0.02)
        assert p[near].max() > 50 * np.median(p[(f > 20) & (f < 480)])


def test_gyro_bias_walks_with_the_profiles_variance():
    # Rest, motors stopped: consecutive 10 s means of the gyro differ by the walk,
    # E[(M2 - M1)^2] = 2 sigma^2 T / 3 (Allan), plus the white noise's 2 sigma_n^2 / N.
    hz, window_s, windows = 50.0, 10.0, 20
    v = real_vehicle(seed=8, imu_hz=hz, startup_idle=False)
    n = round(window_s * hz)
    gyro = np.array([v.step(None).gyro_rad_s for _ in range(n * windows)])
    means = gyro.reshape(windows, n, 3).mean(axis=1)
    diffs = np.diff(means, axis=0)
    sigma = IMU_PROFILES["real"].gyro_bias_walk_rad_s_sqrt_s
    white = np.square(IMU_PROFILES["real"].gyro_noise_rad_s) * v.noise_scale**2
    expected = 2 * sigma**2 * window_s / 3 + 2 * white.mean() / n
    assert np.mean(diffs**2) == pytest.approx(expected, rel=0.4)


def test_gyro_turn_on_bias_is_several_deg_per_s_and_drawn_per_seed():
    draws = [real_vehicle(seed=s).draw for s in range(30)]
    for d in draws:
        bias_deg_s = np.abs(np.degrees(d.gyro_bias_rad_s))
        assert np.all(bias_deg_s >= REAL.gyro_turn_on_bias_deg_s[0])
        assert np.all(bias_deg_s <= REAL.gyro_turn_on_bias_deg_s[1])
        assert np.all(np.abs(d.accel_bias_mps2) <= REAL.accel_bias_max_mps2)
        assert 0.0 <= d.misalignment_deg <= REAL.misalignment_max_deg
        assert np.all(np.abs(d.hard_iron_gauss) <= REAL.hard_iron_max_gauss)
        size = np.linalg.norm(d.mag_motor_gauss_per_a)
        assert REAL.mag_motor_gauss_per_a[0] <= size <= REAL.mag_motor_gauss_per_a[1]
        # the misalignment is a rotation of that angle
        m = np.array(d.misalignment)
        assert m @ m.T == pytest.approx(np.eye(3), abs=1e-12)
        angle = math.degrees(math.acos((np.trace(m) - 1) / 2))
        assert angle == pytest.approx(d.misalignment_deg, abs=1e-6)
    assert len({d.gyro_bias_rad_s for d in draws}) == 30
    # the gyro at rest reads the drawn bias
    v = real_vehicle(seed=3, startup_idle=False)
    gyro = np.array([v.step(None).gyro_rad_s for _ in range(2500)])
    assert gyro.mean(axis=0) == pytest.approx(v.draw.gyro_bias_rad_s, abs=math.radians(0.02))


def fall(seed: int, hz: float = 250.0):
    v = real_vehicle(seed=seed, imu_hz=hz, initial_altitude_m=500.0)
    truth, fixes = [], []
    for k in range(round(6 * hz)):
        s = v.step(None)
        truth.append(v.truth.vel_ned_mps)
        if s.gps is not None:
            fixes.append((k, s.gps))
    return v, np.array(truth), fixes


@pytest.mark.parametrize("seed", [1, 2])
def test_gps_reports_late_by_100_to_200_ms(seed):
    hz = 250.0
    v, truth, fixes = fall(seed, hz)
    lags = np.arange(0, 100)
    cost = [sum((g.vel_ned_mps[2] - truth[k - lag, 2]) ** 2 for k, g in fixes if k >= lag)
            for lag in lags]  # fmt: skip
    lag_s = lags[int(np.argmin(cost))] / hz
    assert 0.10 <= lag_s <= 0.20
    assert lag_s == pytest.approx(v.gps_delay_s, abs=1.5 / hz)


def test_gps_velocity_noise_is_above_5_cm_per_s_and_accuracies_change():
    v = real_vehicle(seed=6, imu_hz=50.0, initial_altitude_m=50.0)
    pulse = [v.hover_pulse_ms] * 4
    fixes = [s.gps for s in (v.step(pulse) for _ in range(50 * 150)) if s.gps is not None]
    vel = np.array([g.vel_ned_mps for g in fixes])  # truth stays ~0 in the open-loop hover
    assert np.all(vel.std(axis=0) > 0.05)
    eph = np.array([g.eph_m for g in fixes])
    sacc = np.array([g.speed_acc_mps for g in fixes])
    assert eph.max() > 1.2 * eph.min()
    assert np.corrcoef(eph, sacc)[0, 1] > 0.99  # one set of conditions drives both
    # the errors follow the reported accuracy: larger when it says so
    speed_err = np.hypot(vel[:, 0], vel[:, 1])
    hi = sacc > np.median(sacc)
    assert speed_err[hi].mean() > speed_err[~hi].mean()


def test_seed_and_modern_gps_do_not_change_their_accuracy():
    for name in ("seed", "modern"):
        v = Vehicle(VehicleConfig(seed=1, gps_profile=name))
        eph = {s.gps.eph_m for s in (v.step(None) for _ in range(2500)) if s.gps is not None}
        assert len(eph) == 1 and v.gps_delay_s == 0.0
    assert GPS_PROFILES["modern"].delay_range_s is None


def test_gyro_clips_at_its_range_in_a_hard_roll():
    # The vehicle's full roll torque reaches about 18 rad/s, short of the +-2000 deg/s of
    # the profile: a range of 10 rad/s shows the saturation.
    v = real_vehicle(seed=2, initial_altitude_m=300.0)
    v.imu = replace(v.imu, real=replace(REAL, gyro_range_rad_s=10.0))
    h = v.hover_pulse_ms
    gyro, true_rate = [], []
    for _ in range(round(4.0 * 250)):
        gyro.append(v.step([h, 2.0, h, 0.9]).gyro_rad_s)  # full roll torque (3.4)
        true_rate.append(v.truth.rates_rad_s[0])
    gyro, true_rate = np.array(gyro), np.array(true_rate)
    limit = 10.0
    assert np.abs(true_rate).max() > limit * 1.05
    assert np.abs(gyro).max() == limit
    assert v.clip_counts["gyro"] == np.sum(np.abs(gyro).max(axis=1) >= limit) > 0
    assert v.clip_counts["accel"] == 0


def test_accelerometer_clips_at_its_range():
    v = real_vehicle(seed=2, initial_altitude_m=50.0)
    v.imu = replace(v.imu, real=replace(REAL, accel_range_mps2=10.5))
    pulse = [v.hover_pulse_ms] * 4
    az = np.array([v.step(pulse).accel_mps2[2] for _ in range(2500)])
    assert az.min() == -10.5
    assert 0 < v.clip_counts["accel"] == np.sum(az <= -10.5) < len(az)


def test_compass_sees_the_motors_in_proportion_to_their_power():
    rest = real_vehicle(seed=5, startup_idle=False, initial_altitude_m=0.0)
    m_rest = np.array([rest.step(None).mag_gauss for _ in range(1000)]).mean(axis=0)
    k = np.array(rest.draw.mag_motor_gauss_per_a)
    hover_a = rest.params.hover_current_a
    for factor in (1.0, 1.06):
        air = real_vehicle(seed=5, initial_altitude_m=50.0)
        pulse = [air.hover_pulse_ms * factor] * 4
        for _ in range(250):
            air.step(pulse)  # the rotors settle (tau_m = 0.07 s)
        m_air = np.array([air.step(pulse).mag_gauss for _ in range(1000)]).mean(axis=0)
        # level and facing north in both: the difference is k I, I ~ w^3 (power)
        amps = hover_a * factor**3
        assert air.motor_current_a == pytest.approx(amps, rel=1e-3)
        assert m_air - m_rest == pytest.approx(k * amps, abs=3e-4)
    assert REAL.mag_motor_gauss_per_a[0] <= np.linalg.norm(k) <= REAL.mag_motor_gauss_per_a[1]


def test_start_up_idles_the_motors_on_the_ground_until_the_first_arming():
    hz = 1000.0
    v = real_vehicle(seed=9, imu_hz=hz)
    still = real_vehicle(seed=9, imu_hz=hz, startup_idle=False)
    idle = [v.step(None) for _ in range(10000)]
    rest = [still.step(None) for _ in range(10000)]
    w_idle = REAL.idle_rotor_fraction * v.params.hover_pulse_ms * v.params.motor_gain_rad_s_per_ms
    assert v.truth.rotor_rad_s == pytest.approx((w_idle,) * 4, rel=1e-3)
    assert v.truth.on_ground and v.truth.pos_ned_m[2] == 0.0
    # the idling rotors' line in the accelerometer, where a vehicle at rest has none
    f, p_idle = signal.welch(np.array([s.accel_mps2[2] for s in idle[1000:]]), fs=hz, nperseg=2000)
    _, p_rest = signal.welch(np.array([s.accel_mps2[2] for s in rest[1000:]]), fs=hz, nperseg=2000)
    near = np.abs(f - w_idle / (2 * math.pi)) < 1.0
    assert p_idle[near].max() > 30 * np.median(p_idle)
    assert p_rest[near].max() < 5 * np.median(p_rest)
    assert max(abs(x) for x in v.truth.euler_rad[:2]) > 0.0  # rocking on its legs
    v.step([0.9] * 4)  # armed: the flight stack's command from now on
    for _ in range(1000):
        v.step(None)  # disarmed again: the motors stop
    assert max(v.truth.rotor_rad_s) < 0.1 * w_idle


def samples_bytes(v: Vehicle, n: int) -> list:
    h = v.hover_pulse_ms
    out = []
    for k in range(n):
        s = v.step(None if k < 300 else [h + 0.05, h, h - 0.02, h])
        out.append((s.gyro_rad_s, s.accel_mps2, s.mag_gauss, s.baro_alt_m, s.sonar_m, s.gps,
                    v.truth.pos_ned_m, v.truth.quat_wxyz))  # fmt: skip
    return out


def test_same_seed_gives_the_same_flight_bit_for_bit():
    a = samples_bytes(real_vehicle(seed=12), 1200)
    b = samples_bytes(real_vehicle(seed=12), 1200)
    assert repr(a) == repr(b)
    c = samples_bytes(real_vehicle(seed=13), 1200)
    assert repr(a) != repr(c)


def test_white_noise_is_the_logs_at_its_rate_and_scales_as_averaging_does():
    stds = {}
    for hz in (222.4, 55.6):
        v = real_vehicle(seed=7, imu_hz=hz, startup_idle=False)
        gyro = np.array([v.step(None).gyro_rad_s for _ in range(round(20 * hz))])
        stds[hz] = gyro.std(axis=0)
    assert stds[222.4] == pytest.approx(IMU_PROFILES["real"].gyro_noise_rad_s, rel=0.08)
    assert stds[55.6] / stds[222.4] == pytest.approx([0.5] * 3, rel=0.08)
