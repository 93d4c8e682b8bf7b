"""Sensor noise and bias match the profiles (within 10 %), and sensor geometry is right."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.geodesy import NedOrigin
from sim.gps import GpsReceiver
from sim.params import G_MPS2
from sim.sensors import GPS_PROFILES, IMU_PROFILES, NoiseBank
from sim.vehicle import Vehicle, VehicleConfig


def rest_samples(profile: str, seconds: float = 40.0):
    v = Vehicle(VehicleConfig(seed=11, sensor_profile=profile))
    samples = [v.step(None) for _ in range(round(seconds * v.config.imu_hz))]
    return v, samples


@pytest.mark.parametrize("profile", ["seed", "modern"])
def test_imu_noise_variance_and_bias_match_the_profile_within_10_percent(profile):
    v, samples = rest_samples(profile)
    imu = IMU_PROFILES[profile]
    gyro = np.array([s.gyro_rad_s for s in samples])
    accel = np.array([s.accel_mps2 for s in samples])
    mag = np.array([s.mag_gauss for s in samples])
    assert gyro.mean(axis=0) == pytest.approx(imu.gyro_bias_rad_s, rel=0.10)
    assert gyro.var(axis=0) == pytest.approx(np.square(imu.gyro_noise_rad_s), rel=0.10)
    accel_bias = accel.mean(axis=0) - [0.0, 0.0, -G_MPS2]
    assert accel_bias == pytest.approx(imu.accel_bias_mps2, rel=0.10)
    assert accel.var(axis=0) == pytest.approx(np.square(imu.accel_noise_mps2), rel=0.10)
    field_body = np.array(v.config.mag_field.ned_gauss)  # level, facing north
    assert mag.mean(axis=0) - field_body == pytest.approx(imu.mag_hard_iron_gauss, rel=0.10)
    assert mag.var(axis=0) == pytest.approx([imu.mag_noise_gauss**2] * 3, rel=0.10)


def test_seed_gyro_bias_is_the_reports_raw_bias_in_rad_per_s():
    # (19.2): -34.163, 20.156, -88.66 LSB at 14.375 LSB/(deg/s) = -2.38, 1.40, -6.17 deg/s
    bias_deg_s = np.degrees(IMU_PROFILES["seed"].gyro_bias_rad_s)
    assert bias_deg_s == pytest.approx([-2.3766, 1.4022, -6.1677], abs=1e-3)


def test_motor_vibration_dominates_accelerometer_noise_with_motors_on():
    v = Vehicle(VehicleConfig(seed=2, initial_altitude_m=50.0))
    h = v.hover_pulse_ms
    accel = np.array([v.step([h] * 4).accel_mps2 for _ in range(2000)])
    _, rest = rest_samples("seed", seconds=8.0)
    rest_accel = np.array([s.accel_mps2 for s in rest])
    assert accel[:, 0].std() > 2.0 * rest_accel[:, 0].std()


def gps_errors(profile: str, n: int) -> np.ndarray:
    origin = NedOrigin(51.8935, -8.4920, 20.0)
    rx = GpsReceiver(GPS_PROFILES[profile], NoiseBank(np.random.default_rng(5)), origin)
    return np.array([rx.error_ned_m() for _ in range(n)])


def test_seed_gps_position_variance_is_the_reports_23_1_and_23_2():
    err = gps_errors("seed", 20000)
    assert err[:, 0].var() == pytest.approx(132.58, rel=0.10)  # (23.1)
    assert err[:, 1].var() == pytest.approx(159.48, rel=0.10)  # (23.2)


def test_modern_gps_is_about_1_5_m_horizontal_and_time_correlated():
    err = gps_errors("modern", 200000)
    h_sigma = math.sqrt(err[:, 0].var() + err[:, 1].var())
    assert h_sigma == pytest.approx(1.5, rel=0.10)
    e = err[:, 0] - err[:, 0].mean()
    lag_10s = np.mean(e[:-100] * e[100:]) / e.var()  # 100 fixes at 10 Hz
    assert 0.1 < lag_10s < 0.5  # 0.7^2 exp(-10/20) / 1.13 = 0.26 in theory


def test_gps_fix_is_lost_on_demand_and_reports_no_fix():
    from sim.vehicle import Faults, Window

    v = Vehicle(VehicleConfig(faults=Faults(gps_loss=(Window(1.0, 2.0),))))
    fixes = [s.gps for s in (v.step(None) for _ in range(800)) if s.gps is not None]
    types = [(round(f.time_us / 1e6), f.fix_type) for f in fixes]
    assert types == [(1, 1), (2, 3), (3, 3)]


def test_gps_course_and_speed_follow_true_velocity():
    origin = NedOrigin(51.8935, -8.4920, 20.0)
    prof = GPS_PROFILES["seed"]
    rx = GpsReceiver(prof, NoiseBank(np.random.default_rng(1)), origin, noise_on=False)
    fix = rx.measure(0, (0.0, 0.0, -10.0), (-3.0, -4.0, 0.0))
    assert fix.speed_mps == pytest.approx(5.0)
    assert fix.course_deg == pytest.approx(math.degrees(math.atan2(-4, -3)) % 360)  # 233.13


def test_sonar_reads_slant_range_and_is_invalid_out_of_range_or_tilted():
    v = Vehicle(VehicleConfig(noise=False, initial_altitude_m=2.0))
    h = v.hover_pulse_ms
    readings = [s.sonar_m for s in (v.step([h] * 4) for _ in range(25)) if s.sonar_new]
    assert readings and all(r == pytest.approx(2.1, abs=1e-3) for r in readings)  # + 0.1 m mount
    for _ in range(50):  # a roll lengthens the slant range by 1/cos
        v.step([h, h + 0.05, h, h - 0.05])
    roll = v.truth.euler_rad[0]
    s = next(s for s in (v.step([h] * 4) for _ in range(15)) if s.sonar_new)
    expected = (-v.truth.pos_ned_m[2] + 0.1) / (
        math.cos(v.truth.euler_rad[0]) * math.cos(v.truth.euler_rad[1])
    )
    assert roll > 0.01 and s.sonar_m == pytest.approx(expected, abs=2e-3)
    v = Vehicle(VehicleConfig(noise=False, initial_altitude_m=6.0))
    readings = [s for s in (v.step([h] * 4) for _ in range(25)) if s.sonar_new]
    assert readings and all(s.sonar_m is None for s in readings)  # beyond 4 m


def test_magnetometer_sees_inclination_and_declination_at_home():
    v = Vehicle(VehicleConfig(noise=False))
    mx, my, mz = v.last_sample.mag_gauss
    assert math.degrees(math.atan2(mz, math.hypot(mx, my))) == pytest.approx(66.6)
    assert math.degrees(math.atan2(my, mx)) == pytest.approx(-2.6)
