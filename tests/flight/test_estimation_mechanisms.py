"""The mechanisms that make the estimators hold on real data, each on its own (issue 21):
magnetic disturbance rejection, rest-tested start-up, GPS-aided tilt in a sustained turn,
gyro bias learnt in flight."""

import math
from dataclasses import replace

import numpy as np
from attitude_streams import MAG_NED, make_stream, tilt_error_deg, yaw_error_deg

from companion.attitude import make_estimator
from companion.attitude.rotations import euler_from_quat, quat_to_rotmat
from companion.estimation import FLIGHT_ESTIMATOR_PARAMS

COMPANION_EKF = FLIGHT_ESTIMATOR_PARAMS["ekf"]  # the companion's one setting


def test_a_magnet_near_the_sensor_moves_the_heading_less_than_5_deg():
    # A magnet passes the sensor (BROAD's trial 30 kind): for 12 s a field as strong as
    # the Earth's, pointing up and east, fades in and out over 2 s, while the vehicle
    # turns and tilts; the raw field's heading then swings by tens of degrees. Before,
    # 5 s at rest, as a vehicle starts.
    def omega(t):
        if t < 5.0:
            return (0.0, 0.0, 0.0)
        return (0.3 * math.sin(0.9 * t), 0.25 * math.cos(0.7 * t), 0.25 * math.sin(0.3 * t))

    clean = make_stream(seed=41, duration_s=50, rate_hz=100, omega=omega)
    t = np.arange(1, len(clean.gyro) + 1) * clean.dt_s
    fade = np.clip((t - 15.0) / 2.0, 0.0, 1.0) * np.clip((29.0 - t) / 2.0, 0.0, 1.0)
    magnet_ned = np.linalg.norm(MAG_NED) * np.array([0.0, 0.8, -0.6])
    r_t = np.array([quat_to_rotmat(q).T for q in clean.quat])  # NED -> body
    mag = clean.mag + np.einsum("kij,j->ki", r_t, magnet_ned) * fade[:, None]
    seen = np.einsum("kji,kj->ki", r_t, mag)  # back into NED with the true attitude
    raw_heading = np.degrees(
        np.arctan2(seen[:, 1], seen[:, 0]) - math.atan2(MAG_NED[1], MAG_NED[0])
    )
    assert np.abs(np.remainder(raw_heading + 180, 360) - 180).max() > 40  # a real disturbance
    est = make_estimator("ekf", **COMPANION_EKF)
    outs = [
        est.update(g, a, m, dt_s=clean.dt_s)
        for g, a, m in zip(clean.gyro, clean.accel, mag, strict=True)
    ]
    true_yaw = [euler_from_quat(tuple(q))[2] for q in clean.quat]
    yaw_err = np.array([yaw_error_deg(o.yaw_rad, y) for o, y in zip(outs, true_yaw, strict=True)])
    offset = np.mean(yaw_err[500:1400])  # before the magnet: what the filter had converged to
    assert np.abs(yaw_err[500:] - offset).max() < 5.0
    assert est.mag.episodes >= 1  # it was detected, not merely averaged away
    # and the return is a glide: no step between samples larger than the gyro's own
    steps = np.abs(np.diff(np.unwrap([o.yaw_rad for o in outs]))) / clean.dt_s
    true_steps = np.abs(np.diff(np.unwrap(true_yaw))) / clean.dt_s
    assert (steps[2900:3300] - true_steps[2900:3300]).max() < math.radians(6.0)
    tilt = [tilt_error_deg(o.quat_wxyz, q) for o, q in zip(outs, clean.quat, strict=True)]
    assert max(tilt[500:]) < 1.0


def test_a_new_steady_field_becomes_the_reference_after_turning():
    # A different place (or a new mounting): the field is 20 % stronger for good. Steady
    # while the vehicle turns, it is taken as the new reference and heading works again.
    def omega(t):
        return (0.0, 0.0, math.radians(40.0))

    clean = make_stream(seed=42, duration_s=40, rate_hz=100, omega=omega)
    strong = replace(
        clean, mag=np.where(np.arange(len(clean.mag))[:, None] > 1000, 1.2, 1.0) * clean.mag
    )
    est = make_estimator("ekf", **COMPANION_EKF)
    for g, a, m in zip(strong.gyro, strong.accel, strong.mag, strict=True):
        est.update(g, a, m, dt_s=clean.dt_s)
    assert est.mag.episodes == 1
    assert not est.mag.disturbed
    assert abs(est.mag.ref[0] / np.linalg.norm(MAG_NED) - 1.2) < 0.02


def _coordinated_turn(seed: int, duration_s: float):
    """A level coordinated turn at 30 deg of bank and 10 m/s: the specific force stays on
    the body's z axis, so the accelerometer alone says "level"."""
    from companion.attitude.rotations import quat_from_euler

    bank = math.radians(30.0)
    speed = 10.0
    rate = 9.81 * math.tan(bank) / speed  # rad/s about the vertical

    def omega(t):
        return (0.0, math.sin(bank) * rate, math.cos(bank) * rate)

    def accel_ned(t):
        return (-speed * rate * math.sin(rate * t), speed * rate * math.cos(rate * t), 0.0)

    def vel_ned(t):
        return (speed * math.cos(rate * t), speed * math.sin(rate * t), 0.0)

    q0 = quat_from_euler(bank, 0.0, 0.0)
    return make_stream(seed=seed, duration_s=duration_s, rate_hz=100, omega=omega,
                       accel_ned=accel_ned, q0=q0, accel_sigma=0.3), vel_ned  # fmt: skip


def _fly_turn(name: str, with_gps: bool, *, delay_s: float = 0.1, gps_hz: float = 5.0):
    from companion.gps_accel import GpsAcceleration

    stream, vel_ned = _coordinated_turn(seed=43, duration_s=60)
    # yaw against true north (the stream's field has a declination), as with GPS; a gyro
    # calibrated at rest; the turn is under way with the attitude known to a degree or two
    extra = dict(FLIGHT_ESTIMATOR_PARAMS.get(name, {}))  # the companion's settings
    if name == "ekf":
        extra = {"initial_bias_var": math.radians(0.5) ** 2,
                 "initial_angle_var_rad2": math.radians(2.0) ** 2}  # fmt: skip
    declination = math.atan2(MAG_NED[1], MAG_NED[0])
    est = make_estimator(
        name, initial_quat_wxyz=tuple(stream.quat[0]), declination_rad=declination, **extra
    )
    kin = GpsAcceleration()
    rng = np.random.default_rng(7)
    period = round(100 / gps_hz)
    tilt = []
    if with_gps:  # the turn was under way before: its fixes are there
        for j in (3, 2, 1):
            kin.add_velocity(round((-j / gps_hz - delay_s) * 1e6), vel_ned(-j / gps_hz - delay_s))
    for k in range(len(stream.gyro)):
        t = (k + 1) * stream.dt_s
        a_ned = None
        if with_gps:
            if k % period == 0:  # the fix measured delay_s ago arrives now
                v = np.array(vel_ned(t - delay_s)) + 0.1 * rng.standard_normal(3)
                kin.add_velocity(round((t - delay_s) * 1e6), tuple(v))
            a_ned = kin.accel_ned(round(t * 1e6), euler_from_quat(est._last_quat)[2])
        o = est.update(
            stream.gyro[k], stream.accel[k], stream.mag[k], dt_s=stream.dt_s, accel_ned_mps2=a_ned
        )
        if with_gps:
            kin.record_yaw(round(t * 1e6), o.yaw_rad)
        tilt.append(tilt_error_deg(o.quat_wxyz, stream.quat[k]))
    return np.array(tilt)


def test_a_sustained_banked_turn_keeps_tilt_with_gps_and_drifts_without():
    for name in ("ekf", "cf1"):
        with_gps = _fly_turn(name, True)
        without = _fly_turn(name, False)
        assert with_gps.max() < 2.0, name
        # pulled toward "level" (the flight settings lean on the gyro: measured 10.7 and 4.7)
        assert without.max() > max(4.0, 2.0 * with_gps.max()), name


def _fly_turn_ins(with_gps: bool, *, delay_s: float = 0.1, assumed_delay_s: float = 0.1):
    """The 30 deg banked turn for the INS (companion.attitude.ins): GPS velocity fused
    into its velocity state, delay_s late, the filter told assumed_delay_s."""
    stream, vel_ned = _coordinated_turn(seed=43, duration_s=60)
    declination = math.atan2(MAG_NED[1], MAG_NED[0])
    extra = dict(FLIGHT_ESTIMATOR_PARAMS["ins"], initial_bias_var=math.radians(0.5) ** 2,
                 initial_angle_var_rad2=math.radians(2.0) ** 2)  # fmt: skip
    est = make_estimator("ins", initial_quat_wxyz=tuple(stream.quat[0]),
                         declination_rad=declination, **extra)  # fmt: skip
    rng = np.random.default_rng(7)
    tilt = []
    for k in range(len(stream.gyro)):
        t = (k + 1) * stream.dt_s
        o = est.update(stream.gyro[k], stream.accel[k], stream.mag[k], dt_s=stream.dt_s)
        if with_gps and k % 20 == 0:  # 5 Hz; the fix measured delay_s ago arrives now
            v = np.array(vel_ned(t - delay_s)) + 0.1 * rng.standard_normal(3)
            est.update_gps_velocity(tuple(v), 0.1, assumed_delay_s)
        tilt.append(tilt_error_deg(o.quat_wxyz, stream.quat[k]))
    return np.array(tilt), est


def test_the_ins_holds_a_banked_turn_on_gps_velocity_and_drifts_without():
    with_gps, est = _fly_turn_ins(True)
    without, _ = _fly_turn_ins(False)
    assert with_gps[500:].max() < 2.0  # after the first 5 s
    assert est.velocity_rejected == 0
    assert without.max() > max(4.0, 2.0 * with_gps.max())  # the accelerometer says level


def test_the_ins_fuses_a_late_velocity_at_the_time_it_was_measured():
    # 0.2 s late: in the turn the velocity turns by 13 deg meanwhile (2.3 m/s)
    known, _ = _fly_turn_ins(True, delay_s=0.2, assumed_delay_s=0.2)
    ignored, est = _fly_turn_ins(True, delay_s=0.2, assumed_delay_s=0.0)
    rms = lambda e: float(np.sqrt(np.mean(e[500:] ** 2)))  # noqa: E731
    assert rms(known) < 1.0
    assert rms(ignored) > 2.0 * rms(known)


def _fly_lever_arm(lever_var_m2: float, lever_m=(0.0, 0.1, -0.3)):
    """The INS on a rocking vehicle (rates up to 2 rad/s) whose receiver sits ``lever_m``
    from the IMU (body frame): the receiver's velocity is the IMU's plus R (w x l)."""
    lever = np.array(lever_m)

    def omega(t):
        return (2.0 * math.sin(2.1 * t), 1.6 * math.sin(1.7 * t + 1.0), 1.2 * math.sin(1.1 * t))

    def accel_ned(t):
        return (2.0 * math.sin(0.9 * t), 2.0 * math.cos(0.7 * t), 0.0)

    def vel_ned(t):  # the IMU's: the integral of accel_ned
        return np.array([-(2.0 / 0.9) * math.cos(0.9 * t), (2.0 / 0.7) * math.sin(0.7 * t), 0.0])

    stream = make_stream(seed=5, duration_s=60, rate_hz=100, omega=omega, accel_ned=accel_ned,
                         accel_sigma=0.3)  # fmt: skip
    extra = dict(FLIGHT_ESTIMATOR_PARAMS["ins"], initial_bias_var=math.radians(0.5) ** 2,
                 initial_angle_var_rad2=math.radians(2.0) ** 2,
                 initial_lever_var_m2=lever_var_m2)  # fmt: skip
    est = make_estimator("ins", initial_quat_wxyz=tuple(stream.quat[0]),
                         declination_rad=math.atan2(MAG_NED[1], MAG_NED[0]), **extra)  # fmt: skip
    rng = np.random.default_rng(3)
    tilt = []
    for k in range(len(stream.gyro)):
        t = (k + 1) * stream.dt_s
        o = est.update(stream.gyro[k], stream.accel[k], stream.mag[k], dt_s=stream.dt_s)
        if k % 20 == 0:  # 5 Hz
            r = quat_to_rotmat(stream.quat[k])
            v = vel_ned(t) + r @ np.cross(omega(t), lever) + 0.1 * rng.standard_normal(3)
            est.update_gps_velocity(tuple(v), 0.1, 0.0)
        tilt.append(tilt_error_deg(o.quat_wxyz, stream.quat[k]))
    tilt_rms = float(np.sqrt(np.mean(np.array(tilt)[1000:] ** 2)))  # after 10 s
    return tilt_rms, est


def test_the_ins_learns_where_the_receiver_sits_and_its_tilt_is_better_for_it():
    learnt, est = _fly_lever_arm(0.2**2)
    assert np.abs(est.lever_m - [0.0, 0.1, -0.3]).max() < 0.02  # measured 6 mm
    assert est.velocity_rejected == 0
    held_at_zero, est0 = _fly_lever_arm(1e-12)  # the lever arm not estimated
    assert np.abs(est0.lever_m).max() < 0.05
    assert learnt < 0.3 and learnt < 0.75 * held_at_zero  # measured 0.22 and 0.36 deg
