"""companion.gps_kf on synthetic flights with known truth (seeded)."""

import math

import numpy as np
import pytest

from companion.gps_kf import (
    MODERN_RECEIVER,
    SEED_RECEIVER,
    GpsKalmanFilter,
    GpsKfParams,
    Status,
)
from core import geodesy

HOME = (51.8935, -8.4920, 20.0)
LEVEL = (1.0, 0.0, 0.0, 0.0)
IMU_HZ = 100
G = 9.81


def fix_kwargs(time_us, pos_ned, vel_ned, rng=None, receiver=MODERN_RECEIVER, jump=(0, 0, 0)):
    """update_gps keyword arguments for a fix of the given truth, with receiver noise."""
    pos = np.array(pos_ned, dtype=float) + np.array(jump, dtype=float)
    vel = np.array(vel_ned, dtype=float)
    if rng is not None:
        pos += rng.standard_normal(3) * np.sqrt(receiver.pos_var_ned_m2)
        vel += rng.standard_normal(3) * np.sqrt(receiver.vel_var_ned_m2s2)
    lat, lon, alt = geodesy.ned2geodetic(*pos, *HOME)
    speed, course = geodesy.ned2speed_course(vel[0], vel[1])
    return dict(
        time_us=time_us, fix_type=3, lat_deg=lat, lon_deg=lon, alt_msl_m=alt,
        speed_mps=speed, course_deg=course, vel_down_mps=float(vel[2]), satellites=12,
    )  # fmt: skip


class Flight:
    """Constant-velocity (or given) truth with an IMU, GPS and barometer, fed to a filter."""

    def __init__(self, kf, rng, receiver, velocity=(2.0, -1.0, 0.0), start=(0.0, 0.0, -10.0)):
        self.kf, self.rng, self.receiver = kf, rng, receiver
        self.velocity = np.array(velocity, dtype=float)
        self.start = np.array(start, dtype=float)
        self.k = 0
        self.gps_every = round(IMU_HZ / receiver.rate_hz)
        self.statuses = []

    def truth(self, k):
        t = k / IMU_HZ
        return self.start + self.velocity * t, self.velocity

    def time_us(self, k):
        return k * 1_000_000 // IMU_HZ

    def run(self, seconds, *, gps=True, jump=(0, 0, 0), fix_type=3, record=None):
        for _ in range(round(seconds * IMU_HZ)):
            self.k += 1
            k, t_us = self.k, self.time_us(self.k)
            accel = (0.05, -0.03, -G + 0.05) + 0.05 * self.rng.standard_normal(3)
            self.kf.predict(time_us=t_us, quat_wxyz=LEVEL, accel_body_mps2=accel)
            pos, vel = self.truth(k)
            if gps and k % self.gps_every == 0:
                kwargs = fix_kwargs(t_us, pos, vel, self.rng, self.receiver, jump)
                kwargs["fix_type"] = fix_type
                self.statuses.append(self.kf.update_gps(**kwargs))
            if k % 4 == 0:
                baro = HOME[2] - pos[2] + 3.0 + 0.1 * self.rng.standard_normal()
                self.kf.update_baro(time_us=t_us, baro_alt_m=baro)
            if record is not None:
                record.append((self.kf.pos_ned_m, pos, self.kf.horizontal_sigma_m,
                               self.kf.position_valid))  # fmt: skip

    def error_m(self):
        pos, _ = self.truth(self.k)
        return about_home(self.kf, self.kf.pos_ned_m) - pos


def about_home(kf, pos_ned_m):
    """The filter's NED (about its own origin) as NED about HOME, where the truth is."""
    if kf.origin == HOME:
        return np.asarray(pos_ned_m)
    pos = np.asarray(pos_ned_m)
    return np.column_stack(geodesy.geodetic2ned(*geodesy.ned2geodetic(*pos.T, *kf.origin), *HOME))


def recorded_errors(kf, record):
    """(errors about HOME (n, 3), sigmas, valid flags) from a Flight.run record."""
    estimates = np.array([r[0] for r in record])
    truths = np.array([r[1] for r in record])
    errors = about_home(kf, estimates) - truths
    return errors, np.array([r[2] for r in record]), np.array([r[3] for r in record])


def started_filter(receiver=MODERN_RECEIVER, seed=7, **params):
    kf = GpsKalmanFilter(params=GpsKfParams(receiver=receiver, **params))
    kf.set_origin(*HOME)
    flight = Flight(kf, np.random.default_rng(seed), receiver)
    return kf, flight


# ----------------------------------------------------------------------- behaviour
def test_converges_from_a_start_30_m_wrong():
    kf, flight = started_filter()
    # the first fix, which starts the state, is 30 m off
    kf.predict(time_us=0, quat_wxyz=LEVEL, accel_body_mps2=(0, 0, -G))
    kf.update_gps(**fix_kwargs(0, flight.start, flight.velocity, jump=(30.0, -10.0, 0.0)))
    assert np.linalg.norm(flight.error_m()[:2]) > 25.0
    flight.run(15.0)
    assert np.linalg.norm(flight.error_m()[:2]) < 1.0
    assert kf.position_valid


def test_converges_with_the_seed_receiver_from_its_first_fixes():
    kf = GpsKalmanFilter(params=GpsKfParams(receiver=SEED_RECEIVER))
    flight = Flight(kf, np.random.default_rng(3), SEED_RECEIVER)
    flight.run(10.0)
    assert kf.initialised and kf.origin is not None
    record = []
    flight.run(60.0, record=record)
    errors, _, _ = recorded_errors(kf, record[-30 * IMU_HZ :])
    h_rmse = math.sqrt(np.mean(errors[:, 0] ** 2 + errors[:, 1] ** 2))
    raw_h_rms = math.sqrt(SEED_RECEIVER.pos_var_ned_m2[0] + SEED_RECEIVER.pos_var_ned_m2[1])
    assert h_rmse < 0.3 * raw_h_rms


def test_tracks_a_constant_velocity_truth_within_its_claimed_uncertainty():
    kf, flight = started_filter(seed=11)
    record = []
    flight.run(60.0, record=record)
    errors, sigmas, _ = recorded_errors(kf, record[20 * IMU_HZ :])
    h_err = np.hypot(errors[:, 0], errors[:, 1])
    assert math.sqrt(np.mean(h_err**2)) < 0.6  # raw fixes: 1.8 m rms
    assert np.mean(h_err < 2.0 * sigmas) > 0.95  # the covariance is not optimistic
    assert np.allclose(kf.vel_ned_mps[:2], flight.velocity[:2], atol=0.1)


def test_rejects_an_injected_50_m_jump():
    kf, flight = started_filter(seed=5)
    flight.run(20.0)
    before = len(flight.statuses)
    flight.run(2.0, jump=(50.0, 0.0, 0.0))
    glitched = flight.statuses[before:]
    assert all(s.position is Status.GATED for s in glitched)
    assert all(s.velocity is Status.ACCEPTED for s in glitched)  # the velocity was fine
    assert np.linalg.norm(flight.error_m()[:2]) < 1.0
    assert kf.counts["gps_position:gated"] == len(glitched)


def test_rejects_a_50_m_jump_against_the_seed_receivers_large_noise():
    kf, flight = started_filter(receiver=SEED_RECEIVER, seed=5)
    flight.run(60.0)
    flight.run(0.5, gps=False)
    t_us = flight.time_us(flight.k)
    pos, vel = flight.truth(flight.k)
    result = kf.update_gps(**fix_kwargs(t_us, pos, vel, receiver=SEED_RECEIVER, jump=(50, 0, 0)))
    assert result.position is Status.GATED
    assert kf.state.last_sensor == "gps_altitude"
    assert kf.counts["gps_position:gated"] >= 1


def test_a_persistent_disagreement_resets_to_gps_and_recovers():
    kf, flight = started_filter(seed=9)
    flight.run(10.0)
    kf.x[0] += 40.0  # the filter, not the receiver, is wrong now
    flight.run(kf.params.reset_after_s + 1.0)
    positions = [s.position for s in flight.statuses[-70:]]
    assert Status.GATED in positions and Status.RESET in positions
    flight.run(5.0)
    assert np.linalg.norm(flight.error_m()[:2]) < 1.5


def test_a_velocity_reset_after_a_heading_turn_is_taken_at_once_and_said():
    kf, flight = started_filter(seed=3)
    assert not kf.reset_horizontal_velocity(0, (1.0, 0.0), 0.5, "too early")  # not started
    flight.run(10.0)
    # dead-reckoned on a heading 90 deg wrong: the velocity turned, the bias learnt it
    kf.x[3:5] = (1.0, 2.0)
    kf.x[6:9] = (0.3, -0.2, 0.0)
    t_us = flight.time_us(flight.k)
    assert kf.reset_horizontal_velocity(t_us, tuple(flight.velocity[:2]), 0.5, "heading turned")
    assert kf.vel_ned_mps[:2] == pytest.approx(flight.velocity[:2])
    assert kf.x[6:9] == pytest.approx((0.0, 0.0, 0.0))
    assert kf.P[3, 3] == pytest.approx(0.25) and kf.P[3, 0] == 0.0
    assert kf.pop_events() == [(t_us, "position filter velocity reset: heading turned")]
    flight.run(2.0)  # and the fixes that follow are taken, none gated
    assert all(s.velocity == Status.ACCEPTED for s in flight.statuses[-20:])
    assert not kf.reset_horizontal_velocity(t_us, (math.nan, 0.0), 0.5, "bad input")


def test_outage_grows_the_covariance_flags_invalid_and_recovers():
    kf, flight = started_filter(seed=13, position_valid_limit_m=3.0)
    flight.run(20.0)
    sigma_before = kf.horizontal_sigma_m
    record = []
    flight.run(10.0, fix_type=1, record=record)
    _, sigmas, valid = recorded_errors(kf, record)
    assert np.all(np.diff(sigmas) > 0.0)  # dead reckoning: the uncertainty only grows
    assert sigmas[-1] > 5 * sigma_before
    assert valid[0] and not valid[-1]  # position_valid went false on the way
    assert np.linalg.norm(flight.error_m()[:2]) < 3.0 * sigmas[-1]
    assert flight.statuses[-1].position is Status.NO_FIX
    flight.run(5.0)
    assert kf.position_valid
    assert kf.horizontal_sigma_m < 2 * sigma_before
    assert np.linalg.norm(flight.error_m()[:2]) < 1.0


def test_origin_is_the_mean_of_the_first_fixes_and_never_moves():
    kf = GpsKalmanFilter(params=GpsKfParams(receiver=MODERN_RECEIVER, origin_fixes=4))
    flight = Flight(kf, np.random.default_rng(1), MODERN_RECEIVER, velocity=(0, 0, 0))
    flight.run(0.35)
    assert kf.origin is None and not kf.initialised
    flight.run(0.1)
    origin = kf.origin
    assert origin is not None
    # standing still: the state starts at the mean of the four fixes, with R / 4
    assert kf.P[0, 0] == pytest.approx(MODERN_RECEIVER.pos_var_ned_m2[0] / 4, rel=0.05)
    lat, lon, alt = geodesy.ned2geodetic(*flight.start, *HOME)
    north, east, _ = geodesy.geodetic2ned(*origin, lat, lon, alt)
    assert math.hypot(north, east) < 3.0  # the mean of four noisy fixes at the start
    flight.run(20.0)
    assert kf.origin == origin
    with pytest.raises(ValueError, match="never moves"):
        kf.set_origin(*HOME)


# ------------------------------------------------------------ model and mechanisation
def test_inertial_prediction_rotates_specific_force_into_ned():
    kf, _ = started_filter()
    kf.predict(time_us=0, quat_wxyz=LEVEL, accel_body_mps2=(0, 0, -G))
    kf.update_gps(**fix_kwargs(0, (0, 0, 0), (0, 0, 0)))
    yaw_90 = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))  # facing east
    for k in range(1, 101):  # 1 s of 1 m/s^2 forward
        kf.predict(time_us=10_000 * k, quat_wxyz=yaw_90, accel_body_mps2=(1.0, 0.0, -G))
    assert kf.vel_ned_mps == pytest.approx([0.0, 1.0, 0.0], abs=1e-9)
    assert kf.pos_ned_m == pytest.approx([0.0, 0.5, 0.0], abs=1e-6)


def test_thrust_prediction_accelerates_north_when_pitched_nose_down():
    params = GpsKfParams(prediction="thrust", receiver=MODERN_RECEIVER)
    kf = GpsKalmanFilter(params=params)
    kf.set_origin(*HOME)
    weight = params.model.mass_kg * G
    kf.predict(time_us=0, quat_wxyz=LEVEL, thrust_n=weight)
    kf.update_gps(**fix_kwargs(0, (0, 0, -5), (0, 0, 0)))
    for k in range(1, 51):  # hover: thrust = weight, level
        kf.predict(time_us=10_000 * k, quat_wxyz=LEVEL, thrust_n=weight)
    assert kf.vel_ned_mps == pytest.approx([0, 0, 0], abs=1e-12)
    pitch = math.radians(-10.0)  # nose down
    nose_down = (math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0)
    for k in range(51, 151):
        kf.predict(time_us=10_000 * k, quat_wxyz=nose_down, thrust_n=weight / math.cos(pitch))
    vel = kf.vel_ned_mps
    drag_per_s = params.model.linear_drag_nspm[0] / params.model.mass_kg
    expected = G * math.tan(-pitch) * (1 - math.exp(-drag_per_s)) / drag_per_s  # (23.3)
    assert vel[0] == pytest.approx(expected, rel=1e-6)
    assert abs(vel[1]) < 1e-9 and abs(vel[2]) < 1e-9


def test_thrust_model_predicts_no_acceleration_while_landed():
    params = GpsKfParams(prediction="thrust", receiver=MODERN_RECEIVER)
    kf = GpsKalmanFilter(params=params)
    kf.set_origin(*HOME)
    kf.predict(time_us=0, quat_wxyz=LEVEL, thrust_n=0.0, landed=True)
    kf.update_gps(**fix_kwargs(0, (0, 0, 0), (0, 0, 0)))
    for k in range(1, 101):  # motors stopped on the ground: no free fall
        kf.predict(time_us=10_000 * k, quat_wxyz=LEVEL, thrust_n=0.0, landed=True)
    assert kf.vel_ned_mps == pytest.approx([0, 0, 0], abs=1e-12)
    status = kf.predict(time_us=1_010_000, quat_wxyz=LEVEL, thrust_n=0.0)
    assert status is Status.ACCEPTED and kf.vel_ned_mps[2] > 0.09  # airborne: it falls
    assert kf.predict(time_us=1_020_000, quat_wxyz=LEVEL, thrust_n=0.0, landed=1) is (
        Status.INVALID
    )


def test_a_gap_in_the_imu_stream_is_coasted_at_constant_velocity():
    kf, flight = started_filter(seed=8)
    flight.run(10.0)
    t_us, vel, sigma = kf.time_us, kf.vel_ned_mps, kf.horizontal_sigma_m
    pos = kf.pos_ned_m
    # two seconds without IMU data, then a sample with a wild acceleration
    status = kf.predict(time_us=t_us + 2_000_000, quat_wxyz=LEVEL, accel_body_mps2=(30, 0, 0))
    assert status is Status.COASTED
    assert kf.vel_ned_mps == pytest.approx(vel, abs=1e-9)  # the sample's acceleration unused
    assert kf.pos_ned_m == pytest.approx(pos + 2.0 * vel, abs=1e-6)
    assert kf.horizontal_sigma_m > sigma
    assert kf.counts["predict:coasted"] == 1


def test_discretisation_matches_the_closed_form_of_a_double_integrator():
    kf = GpsKalmanFilter(params=GpsKfParams(accel_bias_psd_m2_s5=0.0))
    dt, q = 0.004, kf.params.inertial_accel_psd_m2_s3
    model = kf._model(4000)
    assert model.phi[0, 3] == pytest.approx(dt)
    assert model.phi[0, 6] == pytest.approx(-(dt**2) / 2)  # the bias enters as -b
    block = model.q[np.ix_([0, 3], [0, 3])]
    closed = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    assert block == pytest.approx(closed, rel=1e-9)
    assert model.gamma[3, 0] == pytest.approx(dt) and model.gamma[0, 0] == pytest.approx(dt**2 / 2)


# -------------------------------------------------------------- altitude channel
def test_sonar_sets_the_height_and_hands_over_to_the_barometer_smoothly():
    kf, flight = started_filter(seed=21)
    flight.velocity[:] = (0.0, 0.0, 0.0)
    flight.start[:] = (0.0, 0.0, 0.0)
    rng = np.random.default_rng(4)
    downs, heights = [], []
    for k in range(1, 30 * IMU_HZ):
        t_us = flight.time_us(k)
        t = k / IMU_HZ
        climb = 0.2 if t > 5.0 else 0.0
        true_down = -climb * (t - 5.0) if t > 5.0 else 0.0
        kf.predict(time_us=t_us, quat_wxyz=LEVEL, accel_body_mps2=(0, 0, -G))
        if k % 10 == 0:
            pos, vel = (0.0, 0.0, true_down), (0.0, 0.0, -climb)
            kf.update_gps(**fix_kwargs(t_us, pos, vel, rng, MODERN_RECEIVER))
        if k % 4 == 0:
            baro = HOME[2] - true_down + 3.0 + 0.1 * rng.standard_normal()
            kf.update_baro(time_us=t_us, baro_alt_m=baro)
        if k % 5 == 0 and -true_down < 3.9:
            kf.update_sonar(
                time_us=t_us, range_m=-true_down + 0.005 * rng.standard_normal(), quat_wxyz=LEVEL
            )
        downs.append(kf.pos_ned_m[2] - true_down)
        heights.append(kf.state.height_above_ground_m + true_down)
    downs, heights = np.array(downs), np.array(heights)
    under = slice(10 * IMU_HZ, 24 * IMU_HZ)  # climbing under the sonar's ceiling
    assert np.max(np.abs(heights[under])) < 0.1  # the sonar holds the height to centimetres
    # the sonar stops at 3.9 m (t = 24.5 s): no step in the estimate beyond the usual
    usual = np.max(np.abs(np.diff(downs[12 * IMU_HZ : 22 * IMU_HZ])))
    handover = np.max(np.abs(np.diff(downs[23 * IMU_HZ : 27 * IMU_HZ])))
    assert handover < 1.5 * usual
    before = np.mean(downs[round(23.5 * IMU_HZ) : round(24.5 * IMU_HZ)])
    after = np.mean(downs[round(24.5 * IMU_HZ) : round(25.5 * IMU_HZ)])
    assert abs(after - before) < 0.1
    assert kf.state.baro_bias_m == pytest.approx(
        3.0, abs=0.5
    )  # learned: the test's barometer reads 3 m high
    assert kf.counts["sonar:accepted"] > 200


# --------------------------------------------------------------------- bad input
def test_never_produces_nan_on_nan_or_out_of_order_input():
    kf, flight = started_filter(seed=17)
    flight.run(5.0)
    rng = np.random.default_rng(99)
    t_us = flight.time_us(flight.k)
    garbage = [math.nan, math.inf, -math.inf, None, "x", (1.0, 2.0)]
    for i in range(3000):
        t_us += 10_000
        kind = rng.integers(0, 8)
        bad = garbage[rng.integers(len(garbage))]
        if kind == 0:
            status = kf.predict(time_us=t_us, quat_wxyz=LEVEL, accel_body_mps2=(0.0, bad, -G))
        elif kind == 1:
            status = kf.predict(time_us=t_us, quat_wxyz=(bad, 0, 0, 0), accel_body_mps2=(0, 0, -G))
        elif kind == 2:
            status = kf.predict(time_us=kf.time_us - 1, quat_wxyz=LEVEL, accel_body_mps2=(0, 0, -G))
        elif kind == 3:
            kwargs = fix_kwargs(t_us, (0, 0, -10), (1, 0, 0))
            kwargs[("lat_deg", "lon_deg", "alt_msl_m", "speed_mps")[i % 4]] = bad
            status = kf.update_gps(**kwargs).position
        elif kind == 4:
            status = kf.update_gps(
                **fix_kwargs(kf.time_us - 2_000_000, (0, 0, -10), (1, 0, 0))
            ).position
        elif kind == 5:
            status = kf.update_baro(time_us=t_us, baro_alt_m=bad)
        elif kind == 6:
            status = kf.update_sonar(time_us=t_us, range_m=bad, quat_wxyz=LEVEL)
        else:
            status = kf.predict(time_us=float(t_us), quat_wxyz=LEVEL, accel_body_mps2=(0, 0, -G))
        assert not status.accepted
        assert np.all(np.isfinite(kf.x)) and np.all(np.isfinite(kf.P))
    rejected = sum(
        v for key, v in kf.counts.items() if key.endswith((":invalid", ":out_of_order", ":stale"))
    )
    assert rejected >= 3000
    flight.k = (t_us * IMU_HZ) // 1_000_000  # carry on with good data: the filter still works
    flight.run(10.0)
    assert np.linalg.norm(flight.error_m()[:2]) < 1.5


def test_out_of_order_and_repeated_measurements_are_rejected_and_counted():
    kf, flight = started_filter(seed=2)
    flight.run(3.0)
    t_us = flight.time_us(flight.k)
    pos, vel = flight.truth(flight.k)
    assert kf.update_gps(**fix_kwargs(t_us, pos, vel)).position is Status.OUT_OF_ORDER
    assert kf.update_baro(time_us=t_us - 40_000, baro_alt_m=30.0) is Status.OUT_OF_ORDER
    assert kf.predict(time_us=t_us, quat_wxyz=LEVEL, accel_body_mps2=(0, 0, -G)) is (
        Status.OUT_OF_ORDER
    )
    assert kf.update_baro(time_us=t_us + 2_000_000, baro_alt_m=30.0) is Status.STALE
    assert kf.counts["gps_position:out_of_order"] == 1
    assert kf.counts["predict:out_of_order"] == 1


def test_no_fix_is_not_used_and_before_the_origin_nothing_is_estimated():
    kf = GpsKalmanFilter(params=GpsKfParams(receiver=MODERN_RECEIVER))
    assert kf.predict(time_us=0, quat_wxyz=LEVEL, accel_body_mps2=(0, 0, -G)) is Status.STARTED
    assert kf.predict(time_us=10_000, quat_wxyz=LEVEL, accel_body_mps2=(0, 0, -G)) is (
        Status.NO_ORIGIN
    )
    assert kf.update_baro(time_us=10_000, baro_alt_m=20.0) is Status.NO_ORIGIN
    kwargs = fix_kwargs(10_000, (0, 0, 0), (0, 0, 0))
    kwargs["fix_type"] = 1
    assert kf.update_gps(**kwargs).position is Status.NO_FIX
    assert kf.origin is None and not kf.position_valid
    with pytest.raises(ValueError):
        kf.position_geodetic()


@pytest.mark.parametrize(
    "overrides",
    [
        {"prediction": "kalman"},
        {"inertial_accel_psd_m2_s3": -1.0},
        {"baro_sigma_m": math.nan},
        {"origin_fixes": 0},
        {"gate_probability": 1.0},
        {"sonar_min_m": 5.0},
        {"receiver": "seed"},
    ],
)
def test_bad_parameters_raise_value_error(overrides):
    with pytest.raises(ValueError):
        GpsKfParams(**overrides)


def test_state_snapshot_carries_the_innovation_for_the_logs():
    kf, flight = started_filter(seed=4)
    flight.run(2.0)
    state = kf.state
    assert state.covariance.shape == (11, 11)
    assert state.last_innovation.shape == state.last_innovation_cov.shape[:1]
    assert state.origin == HOME and state.position_valid
    state.covariance[0, 0] = 1e9  # a copy: the filter is unaffected
    assert kf.P[0, 0] < 1e3
