"""The simulated vehicle obeys the report's model with the right signs."""

from __future__ import annotations

import math

import pytest

from sim.params import G_MPS2, VehicleParams
from sim.vehicle import Vehicle, VehicleConfig


def ideal(**kw) -> Vehicle:
    return Vehicle(VehicleConfig(noise=False, **kw))


def test_thrust_coefficient_is_derived_from_hover_facts_not_table_b():
    p = VehicleParams()
    assert p.thrust_coeff_n_per_rad2s2 == pytest.approx(7.625e-6, rel=1e-3)
    full_thrust = 4 * p.thrust_coeff_n_per_rad2s2 * (p.motor_gain_rad_s_per_ms * 2.0) ** 2
    # docs/SEED_NOTES.md: close to Table A.1's 32 N
    assert full_thrust == pytest.approx(30.7, abs=0.1)
    assert p.hover_pulse_ms == pytest.approx(1.7)


def test_hover_pulse_holds_altitude_within_5cm_for_10s():
    v = ideal(initial_altitude_m=10.0)
    h = v.hover_pulse_ms
    heights = []
    for _ in range(round(10.0 * v.config.imu_hz)):
        v.step([h] * 4)
        heights.append(-v.truth.pos_ned_m[2])
    assert max(abs(z - 10.0) for z in heights) < 0.05
    assert max(abs(a) for a in v.truth.euler_rad) < 1e-9


def test_free_fall_with_motors_off_accelerates_at_g():
    v = Vehicle(VehicleConfig(noise=False, initial_altitude_m=100.0,
                              params=VehicleParams(linear_drag_nspm=(0.0, 0.0, 0.0))))  # fmt: skip
    steps = 250  # 1 s; rotors spin down with tau_m = 0.07 s, so skip the first 0.5 s
    for _ in range(125):
        v.step(None)
    v0, t0 = v.truth.vel_ned_mps[2], v.time_s
    for _ in range(steps - 125):
        v.step(None)
    accel = (v.truth.vel_ned_mps[2] - v0) / (v.time_s - t0)
    assert accel == pytest.approx(G_MPS2, rel=0.01)
    # the accelerometer reads almost nothing in free fall (3.15)
    assert math.hypot(*v.last_sample.accel_mps2) < 0.1


def test_positive_roll_torque_rolls_right_wing_down():
    v = ideal(initial_altitude_m=20.0)
    h = v.hover_pulse_ms
    for _ in range(50):  # motor 2 (left) faster than motor 4 (right), (3.4)
        v.step([h, h + 0.02, h, h - 0.02])
    roll, pitch, _ = v.truth.euler_rad
    assert roll > 0.005 and abs(pitch) < 1e-6
    assert v.truth.rates_rad_s[0] > 0
    # tilted right, the thrust pushes the vehicle east (+y in NED)
    for _ in range(100):
        v.step([h] * 4)
    assert v.truth.vel_ned_mps[1] > 0


def test_positive_pitch_torque_raises_the_nose_and_moves_back():
    v = ideal(initial_altitude_m=20.0)
    h = v.hover_pulse_ms
    for _ in range(50):  # motor 1 (front) faster than motor 3 (back), (3.3)
        v.step([h + 0.02, h, h - 0.02, h])
    assert v.truth.euler_rad[1] > 0.005
    for _ in range(100):
        v.step([h] * 4)
    assert v.truth.vel_ned_mps[0] < 0


def test_yaw_torque_sign_matches_propeller_directions():
    # Motors 1 and 3 spin counter-clockwise seen from above: speeding them up turns
    # the body clockwise seen from above, i.e. positive yaw about NED down (3.8).
    v = ideal(initial_altitude_m=20.0)
    h = v.hover_pulse_ms
    for _ in range(100):
        v.step([h + 0.02, h - 0.02, h + 0.02, h - 0.02])
    assert v.truth.rates_rad_s[2] > 0
    assert v.truth.euler_rad[2] > 0


def test_vehicle_rests_on_ground_and_lands_without_falling_through():
    v = ideal()
    for _ in range(500):
        v.step([1.0] * 4)  # idle: 1.0 ms gives far less than the weight
    assert v.truth.pos_ned_m[2] == 0.0 and v.on_ground
    assert v.last_sample.accel_mps2[2] == pytest.approx(-G_MPS2)
    # a gentle landing is not hard; dropping from 10 m with motors off is
    v = ideal(initial_altitude_m=10.0)
    for _ in range(750):
        v.step(None)
    assert v.on_ground and v.truth.pos_ned_m[2] == 0.0
    assert len(v.hard_landings) == 1 and v.hard_landings[0][1] > 5.0
    assert any("HARD LANDING" in text for _, text in v.events)


def test_attitude_has_no_gimbal_lock_through_pitch_90_degrees():
    v = ideal(initial_altitude_m=500.0)
    h = v.hover_pulse_ms
    for _ in range(250):  # a strong pitch-up through the vertical
        v.step([h + 0.25, h, h - 0.25, h])
    qw, qx, qy, qz = v.truth.quat_wxyz
    assert math.isclose(qw * qw + qx * qx + qy * qy + qz * qz, 1.0, rel_tol=1e-12)
    assert all(math.isfinite(x) for x in v.state)


def test_same_seed_gives_the_same_run_bit_for_bit():
    def run(seed):
        v = Vehicle(VehicleConfig(seed=seed, initial_altitude_m=5.0))
        return [v.step([1.7, 1.71, 1.69, 1.7]) for _ in range(300)]

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_bad_pulse_input_is_refused_with_a_clear_error():
    v = ideal()
    with pytest.raises(ValueError, match="four finite"):
        v.step([1.5, 1.5, float("nan"), 1.5])
    with pytest.raises(ValueError, match="four finite"):
        v.step([1.5, 1.5])
    with pytest.raises(ValueError, match="sensor profile"):
        VehicleConfig(sensor_profile="cheap")
