"""companion.control flying the simulated vehicle in process (sitl/control_scenarios.py,
which bench/control.py prints): attitude steps, hover through the attitude estimators, a
straight leg with truth and with the GPS filter, a wind step, a landing."""

from __future__ import annotations

import pytest

from companion.control import PositionSetpoint
from companion.pipeline import FLIGHT_ESTIMATOR_PARAMS
from sim.vehicle import VehicleConfig
from sitl import control_scenarios as scenarios
from sitl.closed_loop import closed_loop


@pytest.mark.parametrize("axis", [0, 1], ids=["roll", "pitch"])
def test_10_degree_tilt_step_settles_within_1s_with_overshoot_below_10pct(axis):
    r = scenarios.attitude_step(axis, 10.0)
    assert r["settle_s"] <= 1.0, r
    assert r["overshoot_pct"] < 10.0, r
    assert r["alt_dev_m"] < 0.1, r  # thrust compensation for tilt (3.9)


def test_45_degree_yaw_step_settles_within_2_5s_with_overshoot_below_10pct():
    # The yaw torque (3.8) is a sixth of the roll torque: at best about 1.3 s for 45 deg.
    r = scenarios.attitude_step(2, 45.0)
    assert r["settle_s"] <= 2.5, r
    assert r["overshoot_pct"] < 10.0, r
    assert r["alt_dev_m"] < 0.1, r  # yaw never takes the thrust


@pytest.mark.parametrize("estimator", sorted(FLIGHT_ESTIMATOR_PARAMS))
def test_hover_through_each_estimator_holds_altitude_within_0p2m_and_tilt_within_2deg(
    estimator,
):
    # seed sensors (noise, biases, vibration), gyro bias from 2 s at rest, altitude from the
    # sonar, horizontal position truth
    r = scenarios.hover_with_estimator(estimator, seed=0, duration_s=16.0)
    assert r["alt_err_max_m"] <= 0.2, r
    assert r["tilt_max_deg"] <= 2.0, r


def test_straight_100m_leg_with_truth_keeps_cross_track_rmse_below_0p3m_at_5mps():
    r = scenarios.straight_leg(feedback="truth")
    assert r["reached"], r
    assert r["xtrack_rmse_m"] <= 0.3, r
    assert 4.8 <= r["max_speed_mps"] <= 5.3, r  # the speed limit holds
    assert r["leg_time_s"] < 100.0 / 5.0 + 8.0, r


def test_straight_100m_leg_through_the_gps_filter_keeps_cross_track_rmse_below_1p5m():
    # modern IMU and GNSS; position, velocity and altitude from companion.gps_kf, here
    # predicting at a 100 Hz IMU rate to keep the test short (bench/control.py: 250 Hz)
    r = scenarios.straight_leg(feedback="gps_kf", seed=0, imu_hz=100.0)
    assert r["reached"], r
    assert r["xtrack_rmse_m"] <= 1.5, r


def test_wind_step_is_rejected_by_integral_action_without_windup_overshoot():
    r = scenarios.wind_step(wind_mps=5.0, gust_s=12.0)
    assert r["gust_max_m"] < 2.0, r
    # integral action: back on the point in the wind (without it the drag, 0.5 N s/m at
    # 5 m/s, would hold the vehicle 0.3 m downwind)
    assert r["gust_end_err_m"] < 0.1, r
    assert r["after_max_m"] < 2.0, r  # no windup overshoot when the wind stops
    assert r["final_err_m"] < 0.2, r


def test_landing_touches_down_softly_and_backs_the_thrust_off():
    up = PositionSetpoint(north_m=0.0, east_m=0.0, alt_m=3.0)
    down = PositionSetpoint(north_m=0.0, east_m=0.0, alt_m=0.0)
    tr = closed_loop(
        config=VehicleConfig(noise=False),
        script=lambda t: up if t < 6.0 else down,
        duration_s=18.0,
    )
    assert max(-p[2] for p in tr.pos_ned_m) > 2.9
    assert tr.hard_landings == 0
    assert not any(tr.landed[: len(tr.landed) // 3])
    assert tr.landed[-1]
    assert tr.thrust_cmd_n[-1] < 0.5 * 2.26 * 9.81
