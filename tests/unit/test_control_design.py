"""companion.model and companion.control without the simulator: discretisation, gains,
stability margins over the model's uncertainty, observer poles, mixer, guidance."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm
from scipy.signal import butter

from companion.control import (
    AttitudeSetpoint,
    FlightController,
    HoverController,
    Mission,
    Mixer,
    PositionSetpoint,
    Waypoint,
    XyController,
    tilt_from_accel,
)
from companion.control.attitude import closed_loop_poles
from companion.control.design import augment_integral, bryson, butterworth_poles, dlqr
from companion.control.guidance import AltitudeReference, PathReference, YawReference
from companion.model import G_MPS2, VehicleModel, horizontal_channel, hover_channels

MODEL = VehicleModel()


def perturbed(mass_factor: float, inertia_factor: float) -> VehicleModel:
    """The same rotors (k_T unchanged) on a vehicle of other mass and inertia: the hover
    pulse moves with sqrt(mass)."""
    return dataclasses.replace(
        MODEL,
        mass_kg=MODEL.mass_kg * mass_factor,
        inertia_kgm2=tuple(v * inertia_factor for v in MODEL.inertia_kgm2),
        hover_pulse_ms=MODEL.hover_pulse_ms * math.sqrt(mass_factor),
    )


# ----------------------------------------------------------------------------- model
def test_model_derives_thrust_coefficient_from_hover_facts():
    # docs/SEED_NOTES.md: m g / 4 at w = K_w * 1.7 ms gives k_T = 7.6e-6 N/(rad/s)^2
    assert MODEL.thrust_coeff_n_per_rad2s2 == pytest.approx(7.625e-6, rel=1e-3)
    assert perturbed(1.2, 1.0).thrust_coeff_n_per_rad2s2 == pytest.approx(
        MODEL.thrust_coeff_n_per_rad2s2
    )


def test_model_channels_are_the_zero_order_hold_of_the_continuous_model():
    for ch in (*hover_channels(MODEL, 0.02), horizontal_channel(MODEL, 0, 0.02)):
        n = ch.n
        # ZOH: expm([[A, B], [0, 0]] Ts) = [[Phi, Gamma], [0, I]] (Van Loan)
        block = np.zeros((n + 1, n + 1))
        block[:n, :n], block[:n, n:] = ch.a, ch.b
        e = expm(block * 0.02)
        np.testing.assert_allclose(ch.phi, e[:n, :n], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(ch.gamma, e[:n, n:], rtol=1e-10, atol=1e-12)


def test_model_rejects_bad_parameters_with_the_value():
    with pytest.raises(ValueError, match="-1"):
        VehicleModel(mass_kg=-1.0)
    with pytest.raises(ValueError, match="hover"):
        VehicleModel(hover_pulse_ms=2.5)
    with pytest.raises(ValueError, match="ts_s"):
        hover_channels(MODEL, 0.0)


# ----------------------------------------------------------------------------- design
def test_bryson_weights_are_inverse_squares_of_the_maxima():
    np.testing.assert_allclose(bryson([0.1, 2.0]), np.diag([100.0, 0.25]))
    with pytest.raises(ValueError, match="0"):
        bryson([1.0, 0.0])


def test_dlqr_gain_is_the_limit_of_the_riccati_difference_equation():
    ch = hover_channels(MODEL, 0.02)[0]
    phi, gamma = augment_integral(ch.phi, ch.gamma, 0, 0.02)
    q = bryson([0.05, 0.3, 300.0, 0.3])
    r = bryson([200.0])
    k = dlqr(phi, gamma, q, r)
    # slow but obviously correct: iterate P <- Q + Phi' P Phi - Phi' P G (R + G' P G)^-1 G' P Phi
    p = q.copy()
    for _ in range(20000):
        k_it = np.linalg.solve(r + gamma.T @ p @ gamma, gamma.T @ p @ phi)
        p = q + phi.T @ p @ (phi - gamma @ k_it)
    np.testing.assert_allclose(k, k_it, rtol=1e-6)


def test_butterworth_constellation_is_scipys_analog_butterworth():
    for order in (2, 3, 4, 8):
        poles = butterworth_poles(order, 0.5)
        zeta = math.sin(math.pi / (2 * order))
        w_n = 4.0 / (zeta * 0.5)  # (7.4)
        _, ref, _ = butter(order, w_n, analog=True, output="zpk")
        np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(ref), rtol=1e-9)
        # the least damped pair settles (2 %) in the requested time: Re = -zeta w_n = -4/Ts
        assert max(p.real for p in poles) == pytest.approx(-4.0 / 0.5)


def test_observer_error_poles_are_the_discrete_butterworth_poles():
    hc = HoverController()
    want = [np.exp(butterworth_poles(3, s) * hc.ts_s) for s in hc.weights.observer_settle_s]
    got = list(hc.observer.error_poles)
    for pole in np.concatenate(want):  # the same multiset, each pole matched once
        i = int(np.argmin([abs(pole - g) for g in got]))
        assert abs(got.pop(i) - pole) < 1e-6
    assert got == []


def test_hover_gains_are_finite_and_designed_per_channel():
    for ts in (0.004, 0.02):
        hc = HoverController(ts_s=ts)
        for g in hc.gains:
            assert all(math.isfinite(v) for v in (*g.k_p, g.k_i))
            assert g.k_p[0] > 0 and g.k_i > 0  # the angle / altitude error is fought


@pytest.mark.parametrize("mass_factor", [0.8, 1.0, 1.2])
@pytest.mark.parametrize("inertia_factor", [0.8, 1.0, 1.2])
def test_hover_closed_loop_is_stable_over_20pct_mass_and_inertia_errors(
    mass_factor, inertia_factor
):
    hc = HoverController()
    poles = closed_loop_poles(hc, perturbed(mass_factor, inertia_factor))
    assert np.all(np.isfinite(poles))
    assert np.abs(poles).max() < 1.0


@pytest.mark.parametrize("mass_factor", [0.8, 1.0, 1.2])
def test_xy_closed_loop_is_stable_over_20pct_mass_error(mass_factor):
    xy = XyController()
    plant = horizontal_channel(perturbed(mass_factor, 1.0), 0, xy.ts_s)
    phi, gamma = augment_integral(plant.phi, plant.gamma, 0, xy.ts_s)
    k = np.array(xy.gains[0])[None, :]
    assert np.abs(np.linalg.eigvals(phi - gamma @ k)).max() < 1.0


# ----------------------------------------------------------------------------- mixer
def rotor_forces(pulse_ms):
    """Thrust and torques of four pulse widths at steady state, written from
    docs/ARCHITECTURE.md independently of the mixer."""
    w = [MODEL.motor_gain_rad_s_per_ms * p for p in pulse_ms]
    t = [MODEL.thrust_coeff_n_per_rad2s2 * v * v for v in w]
    d = MODEL.yaw_drag_nm_per_rad2s2
    return (
        sum(t),
        MODEL.arm_m * (t[1] - t[3]),  # roll: left (2) minus right (4)
        MODEL.arm_m * (t[0] - t[2]),  # pitch: front (1) minus back (3)
        d * (w[0] ** 2 - w[1] ** 2 + w[2] ** 2 - w[3] ** 2),  # 1, 3 counter-clockwise
    )


@settings(max_examples=200, deadline=None)
@given(
    thrust=st.floats(15.0, 28.0),
    tx=st.floats(-1.0, 1.0),
    ty=st.floats(-1.0, 1.0),
    tz=st.floats(-0.05, 0.05),
)
def test_mixer_gives_exactly_the_thrust_and_torques_it_can_fit(thrust, tx, ty, tz):
    mix = Mixer(model=MODEL).mix(thrust, (tx, ty, tz))
    assert all(0.9 - 1e-12 <= p <= 2.0 + 1e-12 for p in mix.pulse_ms)
    got = rotor_forces(mix.pulse_ms)
    np.testing.assert_allclose(got, (mix.thrust_n, *mix.torque_nm), rtol=1e-9, atol=1e-9)
    if not mix.saturated:
        np.testing.assert_allclose(got, (thrust, tx, ty, tz), rtol=1e-9, atol=1e-9)


def test_mixer_spins_the_motors_the_torque_needs():
    m = Mixer(model=MODEL)
    p = m.mix(MODEL.weight_n, (0.3, 0.0, 0.0)).pulse_ms
    assert p[1] > p[3] and p[0] == pytest.approx(p[2])  # roll right: left motor faster
    p = m.mix(MODEL.weight_n, (0.0, 0.3, 0.0)).pulse_ms
    assert p[0] > p[2] and p[1] == pytest.approx(p[3])  # nose up: front motor faster
    p = m.mix(MODEL.weight_n, (0.0, 0.0, 0.02)).pulse_ms
    assert p[0] > p[1] and p[2] > p[3]  # yaw right: counter-clockwise 1 and 3 faster


def test_mixer_keeps_roll_and_pitch_over_climb_and_gives_yaw_up_first():
    m = Mixer(model=MODEL)
    mix = m.mix(32.0, (1.5, 0.0, 0.0))  # more than full thrust with a big roll torque
    assert mix.saturated
    assert mix.torque_nm[0] == pytest.approx(1.5)
    assert mix.thrust_n < 30.0
    mix = m.mix(MODEL.weight_n, (0.0, 0.0, 1.0))  # impossible yaw at hover
    assert mix.saturated
    assert mix.thrust_n == pytest.approx(MODEL.weight_n)  # altitude kept
    assert 0.0 < mix.torque_nm[2] < 1.0
    with pytest.raises(ValueError, match="nan"):
        m.mix(float("nan"), (0.0, 0.0, 0.0))


# ----------------------------------------------------------------------------- xy
@settings(max_examples=100, deadline=None)
@given(a_n=st.floats(-5.0, 5.0), a_e=st.floats(-5.0, 5.0), yaw=st.floats(-math.pi, math.pi))
def test_tilt_from_accel_inverts_the_report_horizontal_equations(a_n, a_e, yaw):
    roll, pitch = tilt_from_accel(a_n, a_e, yaw)
    thrust_per_kg = G_MPS2 / (math.cos(roll) * math.cos(pitch))  # altitude held (3.9)
    s_r, c_r, s_p = math.sin(roll), math.cos(roll), math.sin(pitch)
    s_y, c_y = math.sin(yaw), math.cos(yaw)
    # (3.10), (3.11) in NED with thrust along -z_body
    got_n = -thrust_per_kg * (c_r * s_p * c_y + s_r * s_y)
    got_e = -thrust_per_kg * (c_r * s_p * s_y - s_r * c_y)
    assert got_n == pytest.approx(a_n, abs=1e-9)
    assert got_e == pytest.approx(a_e, abs=1e-9)


def test_xy_command_stays_within_the_30_degree_tilt_limit_and_does_not_wind_up():
    xy = XyController()
    for _ in range(500):  # 10 s, 100 m away
        a = xy.update((0.0, 0.0), (0.0, 0.0), (100.0, 0.0))
        roll, pitch = tilt_from_accel(*a, 0.0)
        assert math.degrees(math.acos(math.cos(roll) * math.cos(pitch))) <= 30.0 + 1e-9
    assert xy.limited
    assert xy.integral == [0.0, 0.0]


# ----------------------------------------------------------------------------- guidance
def test_path_reference_ramps_to_the_speed_limit_and_stops_at_the_waypoint():
    wp = Waypoint(north_m=60.0, east_m=80.0, alt_m=10.0, speed_mps=5.0)
    ref = PathReference(waypoints=[wp], start_ne_m=(0.0, 0.0), ts_s=0.02)
    speeds, last = [], None
    for _ in range(2000):
        pos = last.pos_ne_m if last else (0.0, 0.0)  # a vehicle that follows perfectly
        last = ref.update(pos, 10.0)
        speeds.append(math.hypot(*last.vel_ne_mps))
        if last.done:
            break
    assert last.done and last.index == 0
    assert last.pos_ne_m == pytest.approx((60.0, 80.0))
    assert max(speeds) == pytest.approx(5.0)
    assert last.course_rad == pytest.approx(math.atan2(80.0, 60.0))


def test_path_reference_waits_for_a_lagging_vehicle():
    wp = Waypoint(north_m=100.0, east_m=0.0, alt_m=10.0)
    ref = PathReference(waypoints=[wp], start_ne_m=(0.0, 0.0), ts_s=0.02)
    for _ in range(1000):
        pp = ref.update((0.0, 0.0), 10.0)  # the vehicle does not move
    assert pp.pos_ne_m[0] <= ref.limits.leash_m
    assert not pp.done


def test_altitude_reference_limits_climb_and_descent_and_slows_near_the_ground():
    ref = AltitudeReference(ts_s=0.02)
    h, rates = 0.0, []
    for _ in range(500):
        h, v = ref.update(10.0, h)
        rates.append(v)
    assert h == pytest.approx(10.0) and max(rates) == pytest.approx(2.0)
    low = []
    for _ in range(1500):
        h, v = ref.update(0.0, h)
        rates.append(v)
        if h < 1.5:
            low.append(v)
    assert min(rates) == pytest.approx(-1.0)
    assert min(low) >= -0.4 - 1e-9
    assert h < 0.0  # landing aims below the ground


def test_yaw_reference_turns_the_short_way_through_180_within_its_rate_limit():
    ref = YawReference(ts_s=0.02)
    yaw = math.radians(170.0)
    ref.update(yaw, yaw)
    angles = []
    for _ in range(200):
        y, rate = ref.update(math.radians(-170.0), yaw)
        angles.append(y)
        assert abs(rate) <= math.radians(60.0) + 1e-9
    assert angles[-1] == pytest.approx(math.radians(-170.0))
    unwrapped = np.degrees(np.unwrap(angles))
    assert unwrapped.min() >= 170.0 - 1e-6 and unwrapped.max() <= 190.0 + 1e-6


# ----------------------------------------------------------------------------- facade
def test_setpoints_reject_bad_values_with_the_value():
    with pytest.raises(ValueError, match="-2"):
        Waypoint(north_m=0.0, east_m=0.0, alt_m=5.0, speed_mps=-2.0)
    with pytest.raises(ValueError, match="inf"):
        AttitudeSetpoint(roll_rad=math.inf)
    with pytest.raises(ValueError, match="sideways"):
        PositionSetpoint(north_m=0.0, east_m=0.0, alt_m=1.0, yaw_mode="sideways")
    with pytest.raises(ValueError, match="Waypoint"):
        Mission(waypoints=())


def test_flight_controller_returns_four_pulses_in_range_and_rejects_bad_attitude():
    fc = FlightController(ts_s=0.02)

    @dataclasses.dataclass
    class Att:
        roll_rad: float = 0.0
        pitch_rad: float = 0.0
        yaw_rad: float = 0.0
        rates_rad_s: tuple = (0.0, 0.0, 0.0)

    sp = Mission(waypoints=(Waypoint(north_m=50.0, east_m=0.0, alt_m=10.0),))
    pulse = fc.update(Att(), (0.0, 0.0, -10.0), (0.0, 0.0, 0.0), sp)
    assert pulse.shape == (4,)
    assert np.all((pulse >= 0.9) & (pulse <= 2.0))
    assert fc.status.mode == "mission" and fc.status.waypoint_index == 0
    with pytest.raises(ValueError, match="nan"):
        fc.update(Att(roll_rad=math.nan), (0.0, 0.0, -10.0), (0.0, 0.0, 0.0), sp)
    with pytest.raises(ValueError, match="ts_s"):
        FlightController(ts_s=0.5)


def hover_step(hc: HoverController, roll: float, roll_ref: float):
    return hc.update(
        euler_rad=(roll, 0.0, 0.0),
        rates_rad_s=(0.0, 0.0, 0.0),
        alt_m=5.0,
        euler_ref_rad=(roll_ref, 0.0, 0.0),
        alt_ref_m=5.0,
    )


def test_hover_controller_limits_the_tilt_set_point_to_30_degrees():
    hc = HoverController()
    hover_step(hc, math.radians(30.0), math.radians(40.0))
    assert hc.torque_cmd_nm[0] == pytest.approx(0.0, abs=1e-9)  # 30 deg is the set-point
    hover_step(hc, math.radians(30.0), math.radians(-40.0))
    assert hc.torque_cmd_nm[0] < 0.0


def test_hover_integrators_stop_while_the_motors_saturate_and_run_otherwise():
    hc = HoverController()
    for _ in range(200):  # a 20 deg error the vehicle does not follow: saturated
        mix = hover_step(hc, 0.0, math.radians(20.0))
        assert mix.saturated
    assert hc.state.integral[0] == 0.0
    hc.reset()
    for _ in range(50):  # a small error within the motors' range: integrated
        mix = hover_step(hc, 0.0, math.radians(0.5))
        assert not mix.saturated
    assert hc.state.integral[0] == pytest.approx(-50 * 0.02 * math.radians(0.5))
