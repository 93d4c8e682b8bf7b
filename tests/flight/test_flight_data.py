"""sitl/flights.py, the flight data generator for the estimator and GPS-filter benchmarks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.flights import fly


def test_hover_flight_has_every_array_at_the_imu_rate_and_gps_at_its_own():
    f = fly(manoeuvre="hover", duration_s=10.0, imu_hz=250.0, seed=3)
    n = 2500
    for name in ("gyro_rad_s", "accel_mps2", "mag_gauss", "euler_rad", "pos_ned_m",
                 "vel_ned_mps", "accel_ned_mps2", "torque_cmd_nm"):  # fmt: skip
        assert getattr(f, name).shape == (n, 3), name
    assert f.quat_wxyz.shape == (n, 4) and f.pulse_ms.shape == (n, 4)
    assert f.t_s.shape == f.baro_alt_m.shape == f.sonar_m.shape == f.thrust_cmd_n.shape == (n,)
    np.testing.assert_allclose(np.diff(f.t_s), 0.004)
    assert len(f.gps_t_s) == 10 and f.gps_vel_ned_mps.shape == (10, 3)  # seed GPS: 1 Hz
    assert np.all(f.gps_fix_type == 3)
    sonar = f.sonar_m[np.isfinite(f.sonar_m)]
    assert 150 <= len(sonar) <= 200  # 20 Hz, NaN between readings
    assert np.all((f.pulse_ms >= 0.9) & (f.pulse_ms <= 2.0))
    assert -f.pos_ned_m[-1, 2] == pytest.approx(3.0, abs=0.1)  # hovering at 3 m
    np.testing.assert_allclose(np.linalg.norm(f.quat_wxyz, axis=1), 1.0, atol=1e-9)
    assert f.motor_input is f.torque_cmd_nm


def test_flight_is_reproducible_from_its_seed():
    a = fly(manoeuvre="hover", duration_s=1.0, seed=7)
    b = fly(manoeuvre="hover", duration_s=1.0, seed=7)
    c = fly(manoeuvre="hover", duration_s=1.0, seed=8)
    np.testing.assert_array_equal(a.accel_mps2, b.accel_mps2)
    assert not np.array_equal(a.accel_mps2, c.accel_mps2)


def test_survey_flies_its_legs_at_5mps_and_turns_to_face_the_travel():
    f = fly(manoeuvre="survey", duration_s=25.0, gps_profile="modern")
    speed = np.hypot(f.vel_ned_mps[:, 0], f.vel_ned_mps[:, 1])
    assert 4.8 <= speed.max() <= 5.3
    assert np.max(f.pos_ned_m[:, 0]) == pytest.approx(40.0, abs=1.0)  # the first leg
    second_leg = (f.pos_ned_m[:, 0] > 39.0) & (f.pos_ned_m[:, 1] > 5.0) & (f.pos_ned_m[:, 1] < 10.0)
    yaw_deg = np.degrees(f.euler_rad[second_leg, 2])
    assert second_leg.any()
    np.testing.assert_allclose(yaw_deg, 90.0, atol=5.0)  # facing east on the east leg
    assert len(f.gps_t_s) == 250  # modern GNSS: 10 Hz


def test_aggressive_flight_tilts_to_25_degrees_and_yaws_through_180():
    f = fly(manoeuvre="aggressive", duration_s=22.0)
    tilt = np.degrees(np.abs(f.euler_rad[:, :2])).max(axis=0)
    assert np.all(tilt >= 24.0) and np.all(tilt <= 30.0)
    assert np.degrees(np.abs(f.euler_rad[:, 2])).max() > 178.0
    assert f.hard_landings == 0


def test_fly_rejects_an_unknown_manoeuvre():
    with pytest.raises(ValueError, match="loop"):
        fly(manoeuvre="loop")
    with pytest.raises(ValueError, match="-1"):
        fly(duration_s=-1.0)
    assert math.isfinite(fly(duration_s=0.1, manoeuvre="hover").t_s[-1])
