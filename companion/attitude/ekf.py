"""Extended Kalman filter on the full attitude with gyro-bias states (5.2.4, 20.2).

Nominal state: the quaternion q (body -> NED) and the gyro bias b. The filter's error
state is dx = [dtheta, db] (6), with the true attitude q (x) Exp(dtheta) (a rotation
vector in the body frame): the multiplicative form of the EKF, which keeps q a unit
quaternion instead of carrying its four components with a singular covariance.

Process (5.16), (5.18): q[k] = q[k-1] (x) Exp((w - b) Ts), b[k] = b[k-1].
Measurements (5.17), (5.19), each with the gain (5.10) and covariance update (5.11):
- accelerometer, unnormalised: z = a (m/s^2, specific force), h = -g Rot e3, with R
  adapted to the innovations' low-frequency power in motion and the report's rest R
  (19.4) at rest; in motion the bias is a consider state (not learnt from the
  accelerometer), and a gate (CommonParams.accel_gate_mps2);
- zero-rate update at rest (RestDetector): z = w, h = b;
- magnetic heading: the azimuth of the measured field turned into NED (field_azimuth),
  at most mag_update_hz. Its correction turns the estimate about the vertical only and
  never touches the bias, so no field, however disturbed (hard iron, a magnet), can tilt
  the estimate through it; a disturbed field (strength or dip off the reference learnt
  from undisturbed samples, mag_disturbance.MagDisturbance, after VQF) is not used and
  the heading holds on the gyro; each heading step is limited to
  mag_max_correction_rad_s, so the return from a disturbance is a glide, not a jump.

The Jacobians C (5.21) come from complex-step differentiation (5.26,
complex_step.complex_step_jacobian) of the functions below, written in complex-safe
arithmetic; A (5.20) is in closed form (process_jacobian: the complex step of the
report's functions, attitude_error_after_step and attitude_error_from_bias, was a third
of the time per sample). Tests hold each to the other and to the analytic derivatives.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from companion.attitude.base import (
    AttitudeEstimate,
    AttitudeEstimator,
    CommonParams,
    non_negative,
    positive,
)
from companion.attitude.complex_step import atan2_cs, complex_step_jacobian
from companion.attitude.mag_disturbance import MagDisturbance
from companion.attitude.rotations import (
    down_in_body,
    euler_from_quat,
    magnetic_heading,
    quat_exp,
    quat_from_euler,
    quat_multiply,
    quat_normalize,
    quat_to_rotmat,
    tilt_from_accel,
    wrap_pi,
)

GYRO_VAR_19_5 = (1.264e-6, 2.221e-6, 0.757e-6)  # (rad/s)^2, (19.5)
ZERO3 = (0.0, 0.0, 0.0)
SETTLED_VAR_RAD2 = math.radians(3.0) ** 2  # attitude variance below which it is "known"
EYE6 = np.eye(6)


# -- complex-safe model functions (used with real and complex-step arguments) --------
def exp_cs(rx, ry, rz):
    """Exp of a rotation vector, analytic in its argument (no abs, no branches on the
    perturbed part)."""
    a2 = rx * rx + ry * ry + rz * rz
    if abs(a2) < 1e-12:
        s = 0.5 - a2 / 48.0
        return (1.0 - a2 / 8.0, s * rx, s * ry, s * rz)
    a = cmath.sqrt(a2)
    s = cmath.sin(0.5 * a) / a
    return (cmath.cos(0.5 * a), s * rx, s * ry, s * rz)


def chart_cs(q):
    """Rotation vector of a quaternion near identity to first order, 2 v / w (twice the
    Gibbs vector): analytic, and equal to Log at first order, which is all the
    Jacobians at dx = 0 need."""
    w = q[0]
    return (2.0 * q[1] / w, 2.0 * q[2] / w, 2.0 * q[3] / w)


def attitude_error_after_step(dtheta, rot_u):
    """The attitude error after a prediction step as a function of the error before
    it: q+ (x) Exp(dtheta+) = q (x) Exp(dtheta) (x) Exp(u) with q+ = q (x) Exp(u), so
    Exp(dtheta+) = Exp(u)^-1 (x) Exp(dtheta) (x) Exp(u)."""
    inv_u = (rot_u[0], -rot_u[1], -rot_u[2], -rot_u[3])
    return chart_cs(quat_multiply(inv_u, quat_multiply(exp_cs(*dtheta), rot_u)))


def attitude_error_from_bias(dbias, rot_u, u, dt):
    """The attitude error after a step caused by a bias error db:
    q (x) Exp(u - db dt) = q+ (x) Exp(dtheta+)."""
    inv_u = (rot_u[0], -rot_u[1], -rot_u[2], -rot_u[3])
    step = exp_cs(u[0] - dbias[0] * dt, u[1] - dbias[1] * dt, u[2] - dbias[2] * dt)
    return chart_cs(quat_multiply(inv_u, step))


def process_jacobian(rot_u, u, dt) -> np.ndarray:
    """A of (5.20) for the error state [dtheta, db]:
    [[d dtheta+/d dtheta, d dtheta+/d db], [0, I]] (the bias is a random walk), in
    closed form: d dtheta+/d dtheta = Exp(u)^T, and d dtheta+/d db = -J_r(u) dt with the
    right Jacobian of SO(3), J_r(u) = I - (1 - cos a)/a^2 [u]x + (a - sin a)/a^3 [u]x^2,
    a = |u|. The report takes both by complex step (5.26) of attitude_error_after_step
    and attitude_error_from_bias; tests/unit/test_attitude_complex_step.py holds the
    two equal to 1e-12. Closed form, because the complex step's six evaluations of
    complex quaternion products were a third of the EKF's time per sample."""
    ux, uy, uz = u
    a2 = ux * ux + uy * uy + uz * uz
    if a2 < 1e-12:  # the series, to well below double precision at these angles
        c1, c2 = 0.5 - a2 / 24.0, 1.0 / 6.0 - a2 / 120.0
    else:
        ang = math.sqrt(a2)
        c1, c2 = (1.0 - math.cos(ang)) / a2, (ang - math.sin(ang)) / (a2 * ang)
    m = EYE6.copy()
    m[:3, :3] = quat_to_rotmat(rot_u).T  # Exp(u)^T
    # [u]x^2 = u u^T - a2 I
    jr = (
        (1 + c2 * (ux * ux - a2), c1 * uz + c2 * ux * uy, -c1 * uy + c2 * ux * uz),
        (-c1 * uz + c2 * ux * uy, 1 + c2 * (uy * uy - a2), c1 * ux + c2 * uy * uz),
        (c1 * uy + c2 * ux * uz, -c1 * ux + c2 * uy * uz, 1 + c2 * (uz * uz - a2)),
    )
    m[:3, 3:] = np.array(jr) * -dt
    return m


def gravity_direction(dx, q):
    """Predicted accelerometer direction a/|a| = -(Rot e3) for q (x) Exp(dtheta)."""
    w, x, y, z = quat_multiply(q, exp_cs(dx[0], dx[1], dx[2]))
    return (-2.0 * (x * z - w * y), -2.0 * (y * z + w * x), -(1.0 - 2.0 * (x * x + y * y)))


def specific_force_direction(dx, q, kin):
    """Predicted accelerometer a/g = R^T (kin - e3) for q (x) Exp(dtheta), kin the
    vehicle's acceleration in NED over g (GPS-aided tilt). Unlike gravity alone it
    depends on the heading: with a horizontal acceleration known, a heading error is a
    specific-force error, and the heading becomes observable (as in an INS)."""
    w, x, y, z = quat_multiply(q, exp_cs(dx[0], dx[1], dx[2]))
    n, e, d = kin[0], kin[1], kin[2] - 1.0
    return (
        (1.0 - 2.0 * (y * y + z * z)) * n + 2.0 * (x * y + w * z) * e + 2.0 * (x * z - w * y) * d,
        2.0 * (x * y - w * z) * n + (1.0 - 2.0 * (x * x + z * z)) * e + 2.0 * (y * z + w * x) * d,
        2.0 * (x * z + w * y) * n + 2.0 * (y * z - w * x) * e + (1.0 - 2.0 * (x * x + y * y)) * d,
    )


def inv3_symmetric(s: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric 3 x 3 matrix by cofactors (faster than numpy's LAPACK
    call at this size; S of the accelerometer update is positive definite)."""
    (a, b, c), (_, d, e), (_, _, f) = s.tolist()
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * c00 + b * c01 + c * c02
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    return np.array([[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]]) / det


def field_azimuth(dx, q, m):
    """Azimuth (from north towards east) of the measured field m turned into NED by
    q (x) Exp(dtheta). Unlike the yaw angle it is defined at any attitude (no gimbal
    lock at pitch +-90 degrees), and it needs neither the field's strength nor its
    inclination. A rotation s about the vertical changes it by exactly s; a tilt error
    changes it too (by up to tan(inclination) times the tilt error), which the
    Jacobian carries into the innovation variance."""
    w, x, y, z = quat_multiply(q, exp_cs(dx[0], dx[1], dx[2]))
    mx, my, mz = m
    north = (
        (1.0 - 2.0 * (y * y + z * z)) * mx + 2.0 * (x * y - w * z) * my + 2.0 * (x * z + w * y) * mz
    )
    east = (
        2.0 * (x * y + w * z) * mx + (1.0 - 2.0 * (x * x + z * z)) * my + 2.0 * (y * z - w * x) * mz
    )
    return (atan2_cs(east, north),)


@dataclass(frozen=True, kw_only=True)
class EkfParams(CommonParams):
    """gyro_var_rad2_s2: per-sample gyro variance (19.5), propagated as Ts^2 var.
    attitude_psd: extra attitude random walk (rad^2/s) for what the gyro model misses.
    bias_psd: gyro-bias random walk ((rad/s)^2/s).
    accel_var_mps2: R of each accelerometer axis in motion, (m/s^2)^2. At rest the
        report's R (19.4) is g^2 * 2.3e-4 = 0.022 (m/s^2)^2, but in flight the vehicle's
        own accelerations dominate (6.4), and a quad-rotor accelerates for seconds on
        end: treated as white noise they need a large variance. The default, 100, came
        from the Q/R search of 6.4 (tuning.tune_kalman) on simulated flights with seeds
        11-13 (not the benchmark's): tilt then follows the calibrated gyro and the
        accelerometer only removes slow drift, and at rest (accel_rest_var_mps2) it
        takes over. The companion's one setting: companion/attitude/settings.py.
    accel_adaptive, accel_adaptive_tau_s, accel_adaptive_avg_s: adaptive R in motion
        (ExtendedKalmanFilter._adaptive_r), between accel_rest_var_mps2 and
        accel_var_mps2; off, R is accel_var_mps2.
    bias_from_accel_in_motion: False (default) keeps the accelerometer from updating
        the bias while moving (the bias is then a consider state, learnt at rest and
        from the heading); True is the plain EKF.
    heading_var_rad2: variance of the magnetic heading per update.
    mag_update_hz: the heading update runs at most this often (the report's HMC5883L
        gives at most 75 Hz; heading needs no more, and the IMU loop saves the cost).
    mag_norm_gate, mag_dip_gate_rad, mag_ref_tau_s, mag_min_undisturbed_s, mag_new_s,
        mag_new_min_gyro_rad_s: magnetic disturbance detection (MagDisturbance): a sample
        whose strength differs by more than mag_norm_gate (fraction) or whose dip differs
        by more than mag_dip_gate_rad from the reference (learnt from undisturbed samples,
        time constant mag_ref_tau_s) is not used; trust returns after
        mag_min_undisturbed_s; a new field steady for mag_new_s of turning becomes the
        reference. VQF's defaults (magNormTh 0.1, magDipTh 10 deg, magMinUndisturbedTime
        0.5 s, magNewTime 20 s, magNewMinGyr 20 deg/s).
    mag_max_correction_rad_s: the most one second of heading updates may turn the
        estimate (after a disturbance the heading variance has grown and the first
        update would otherwise jump by the whole gyro drift); from the first disturbance
        on, so that a wrong start still converges at once).
    accel_lowpass_tau_s: 0 (default) uses each accelerometer sample; > 0 low-passes it
        in the NED frame first (second-order Butterworth, as VQF), which suits handheld
        motion with short, large accelerations (the companion uses 2 s, settings.py).
    accel_rest_var_mps2: R of the accelerometer while at rest (the report's rest R,
        19.4, g^2 * 2.3e-4 = 0.022, with margin).
    rest_*: rest detection (RestDetector): the gyro, accelerometer and magnetometer
        (relative to its norm) must stay within these RMS deviations from their
        low-pass (time constant rest_filter_tau_s) and |a| within 0.5 m/s^2 of g, for
        rest_min_s; at rest the gyro is taken as a direct measurement of its bias
        (variance rest_gyro_var_factor times the gyro's), the zero-rate update.
    initial_angle_var_rad2, initial_bias_var: initial covariance (bias, (rad/s)^2:
        (0.1 rad/s)^2 covers the report's uncalibrated 6 deg/s bias, 19.2). Give a gyro
        calibrated at rest its residual instead (the companion does, FLIGHT_ESTIMATOR_
        PARAMS): in motion the bias is not learnt, so this variance keeps feeding the
        tilt variance, and with it the weight of the accelerometer.
    bias_limit_rad_s: the estimated bias (beyond gyro_bias_rad_s) is kept within this,
        10 deg/s (the report's gyro has 6 deg/s)."""

    gyro_var_rad2_s2: tuple[float, float, float] = GYRO_VAR_19_5
    attitude_psd: float = 1e-7
    bias_psd: float = 1e-10
    accel_var_mps2: float = 100.0
    accel_adaptive: bool = True
    bias_from_accel_in_motion: bool = False
    accel_adaptive_tau_s: float = 2.0
    accel_adaptive_avg_s: float = 10.0
    accel_lowpass_tau_s: float = 0.0
    accel_rest_var_mps2: float = 0.05
    rest_gyro_rms_rad_s: float = 0.01
    rest_accel_rms_mps2: float = 0.5
    rest_mag_rms: float = 0.02
    rest_min_s: float = 1.5
    rest_filter_tau_s: float = 0.5
    rest_gyro_var_factor: float = 10.0
    heading_var_rad2: float = 0.05
    mag_update_hz: float = 50.0
    mag_norm_gate: float = 0.1
    mag_dip_gate_rad: float = math.radians(10.0)
    mag_ref_tau_s: float = 20.0
    mag_min_undisturbed_s: float = 0.5
    mag_new_s: float = 20.0
    mag_new_min_gyro_rad_s: float = math.radians(20.0)
    mag_max_correction_rad_s: float = math.radians(5.0)
    initial_angle_var_rad2: float = 0.3
    initial_bias_var: float = 0.01
    bias_limit_rad_s: float = math.radians(10.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        v = self.gyro_var_rad2_s2
        if len(v) != 3 or not all(math.isfinite(x) and x >= 0 for x in v):
            raise ValueError(f"gyro_var_rad2_s2 must be 3 values >= 0, got {v!r}")
        non_negative("attitude_psd", self.attitude_psd)
        non_negative("bias_psd", self.bias_psd)
        non_negative("accel_lowpass_tau_s", self.accel_lowpass_tau_s)
        for name in (
            "accel_rest_var_mps2",
            "rest_gyro_rms_rad_s",
            "rest_accel_rms_mps2",
            "rest_mag_rms",
            "rest_min_s",
            "rest_filter_tau_s",
            "rest_gyro_var_factor",
            "accel_var_mps2",
            "accel_adaptive_tau_s",
            "accel_adaptive_avg_s",
            "heading_var_rad2",
            "mag_norm_gate",
            "mag_dip_gate_rad",
            "mag_ref_tau_s",
            "mag_min_undisturbed_s",
            "mag_new_s",
            "mag_new_min_gyro_rad_s",
            "mag_max_correction_rad_s",
            "mag_update_hz",
            "initial_angle_var_rad2",
            "initial_bias_var",
            "bias_limit_rad_s",
        ):
            positive(name, getattr(self, name))


class RestDetector:
    """Rest: the gyro, accelerometer and magnetometer stay close to their low-pass
    values (RMS deviation, first-order filters) and the low-passed |a| close to g, for
    rest_min_s.
    A constant rotation is not rest as long as the magnetometer sees it turn (any axis
    but the field's); without a magnetometer a slow constant turn about the vertical
    cannot be told from rest by these tests."""

    def __init__(self, p: EkfParams) -> None:
        self.p = p
        self.lp: list[float] | None = None  # gyro (3), accel (3), mag direction (3)
        self.dev = [0.0, 0.0, 0.0]  # mean squared deviations: gyro, accel, mag
        self.rest_s = 0.0

    def update(self, gyro, accel, accel_norm, mag, dt) -> bool:
        p = self.p
        if mag is not None:
            n = math.sqrt(mag[0] * mag[0] + mag[1] * mag[1] + mag[2] * mag[2])
            m = (mag[0] / n, mag[1] / n, mag[2] / n)
        else:
            m = (0.0, 0.0, 0.0)
        x = [*gyro, *accel, *m]
        if self.lp is None:
            self.lp = x
            return False
        alpha = min(1.0, dt / p.rest_filter_tau_s)
        lp = self.lp
        sq = [0.0, 0.0, 0.0]
        for i in range(9):
            d = x[i] - lp[i]
            sq[i // 3] += d * d
            lp[i] += alpha * d
        dev = self.dev
        for j in range(3):
            dev[j] += alpha * (sq[j] - dev[j])
        lp_norm = math.sqrt(lp[3] * lp[3] + lp[4] * lp[4] + lp[5] * lp[5])
        still = (
            accel_norm > 0.0
            and abs(lp_norm - p.g_mps2) < 0.5
            and dev[0] < p.rest_gyro_rms_rad_s**2
            and dev[1] < p.rest_accel_rms_mps2**2
            and dev[2] < p.rest_mag_rms**2
        )
        self.rest_s = self.rest_s + dt if still else 0.0
        return self.rest_s >= p.rest_min_s


class ExtendedKalmanFilter(AttitudeEstimator):
    Params = EkfParams
    name = "ekf"
    params: EkfParams
    kinematic_in_model = True  # accel_ned_mps2 enters h (specific_force_direction)

    def _reset_state(self) -> None:
        p = self.params
        self._q: tuple[float, float, float, float] | None = None
        self._b = (0.0, 0.0, 0.0)
        self._p = np.diag([p.initial_angle_var_rad2] * 3 + [p.initial_bias_var] * 3)
        self.mag = MagDisturbance(
            norm_gate=p.mag_norm_gate,
            dip_gate_rad=p.mag_dip_gate_rad,
            ref_tau_s=p.mag_ref_tau_s,
            min_undisturbed_s=p.mag_min_undisturbed_s,
            new_s=p.mag_new_s,
            new_min_gyro_rad_s=p.mag_new_min_gyro_rad_s,
        )
        self._qd_dt = -1.0
        self._mag_wait_s = 0.0
        self._since_mag_s = 0.0
        self._since_heading_s = 0.0
        self._lp_dt = -1.0
        self._rest = RestDetector(p)
        self._nu_lp = [0.0, 0.0, 0.0]
        self._nu_ms: float | None = None
        self._lp_state: list[list[float]] | None = None
        self._lp_q = (1.0, 0.0, 0.0, 0.0)

    def _start(self, accel, accel_norm, mag) -> None:
        p = self.params
        if p.initial_quat_wxyz is not None:
            self._q = p.initial_quat_wxyz
            return
        roll, pitch = tilt_from_accel(*accel) if accel_norm > 0.0 else (0.0, 0.0)
        yaw = 0.0
        if mag is not None:
            yaw = wrap_pi(magnetic_heading(*mag, roll, pitch) + p.declination_rad)
        self._q = quat_from_euler(roll, pitch, yaw)

    def _update(self, gyro, accel, accel_norm, mag, dt, motor_input) -> AttitudeEstimate:
        """One IMU sample: predict, then one correction per sensor (as VQF orders them)."""
        rest = self._rest.update(gyro, accel, accel_norm, mag, dt)
        q, b, cov = self._predict(gyro, accel, accel_norm, mag, dt)
        settled = self._tilt_var(cov, q) < SETTLED_VAR_RAD2  # the tilt is known
        if accel_norm > 0.0:
            q, b, cov = self._update_accel(q, b, cov, accel, dt, rest=rest, settled=settled)
        if rest:
            q, b, cov = self._update_rest(q, b, cov, gyro)
        q, b, cov = self._update_mag(q, b, cov, gyro, mag, dt, settled=settled)
        cov = 0.5 * (cov + cov.T)
        self._q, self._b, self._p = q, b, cov
        roll, pitch, yaw = euler_from_quat(q)
        b0 = self.params.gyro_bias_rad_s
        return AttitudeEstimate(
            q,
            roll,
            pitch,
            yaw,
            (gyro[0] - b[0], gyro[1] - b[1], gyro[2] - b[2]),
            (b[0] + b0[0], b[1] + b0[1], b[2] + b0[2]),
            cov.copy(),
        )

    def _predict(self, gyro, accel, accel_norm, mag, dt):
        """(q, b, P) after the gyro's rotation over dt; the first sample sets the state."""
        if self._q is None:  # the first sample sets the state: no prediction
            self._start(accel, accel_norm, mag)
            q, b, cov = self._q, self._b, self._p
        else:
            q, b = self._q, self._b
            # predict (5.18), A (5.20) in closed form (process_jacobian)
            u = ((gyro[0] - b[0]) * dt, (gyro[1] - b[1]) * dt, (gyro[2] - b[2]) * dt)
            rot_u = quat_exp(*u)
            a = process_jacobian(rot_u, u, dt)
            cov = self._propagate(a, q, accel, dt)
            q = quat_multiply(q, rot_u)
            if self._lp_state is not None:
                self._lp_q = quat_normalize(quat_multiply(self._lp_q, rot_u))
        return q, b, cov

    def _propagate(self, a: np.ndarray, q, accel, dt: float) -> np.ndarray:
        """P after one step with the Jacobian A (5.20) from attitude q (the step's
        start) and specific force ``accel``: A P A^T + Q (ins.py adds its velocity)."""
        return a @ self._p @ a.T + self._process_noise(dt)

    def _update_accel(self, q, b, cov, accel, dt, *, rest: bool, settled: bool):
        """The accelerometer's correction (5.21), with the vehicle's acceleration if known."""
        p = self.params
        # accelerometer (5.21): z = a (specific force, m/s^2), h = -g Rot e3; C by
        # complex step. The measurement is not normalised: the vehicle's own
        # acceleration then enters linearly and averages out over the filter's time
        # constant (it integrates to a bounded velocity), where a normalised
        # direction would turn a hard shake into a large, one-sided tilt error.
        g0 = p.g_mps2
        # H = [h3, 0]: the accelerometer does not depend on the bias states
        kin = self._kinematic
        # With the vehicle's acceleration known (GPS) the measurement model is exact and
        # the low-pass, whose work was to average unknown accelerations out, is not
        # used: its delay would only blur the known ones, and the model makes a
        # heading error observable (measured on a real qdr path with the RTK track as
        # GPS: tilt 14.5 deg through the low-pass, 11.5 modelled; scratch, see
        # docs/COMPANION.md)
        modelled = kin is not None
        if modelled:
            kin = (kin[0] / g0, kin[1] / g0, kin[2] / g0)
            h3 = complex_step_jacobian(lambda e: specific_force_direction(e, q, kin), ZERO3)
            h3 *= g0
            pred = specific_force_direction(ZERO3, q, kin)
        else:
            h3 = complex_step_jacobian(lambda e: gravity_direction(e, q), ZERO3) * g0
            pred = gravity_direction((0.0, 0.0, 0.0), q)
        if p.accel_lowpass_tau_s > 0.0 and not modelled:
            # while the attitude is still uncertain (start, recovery) the low-pass
            # would hold gravity in a wrong frame: use the raw sample, and start the
            # filter afresh once the attitude is known to a few degrees
            if settled:
                accel = self._lowpass_accel(accel, q, dt)
            else:
                self._lp_state = None
        nu = np.array([accel[0] - g0 * pred[0], accel[1] - g0 * pred[1], accel[2] - g0 * pred[2]])
        r = p.accel_rest_var_mps2 if rest else self._adaptive_r(nu, dt)
        ph = cov[:, :3] @ h3.T  # P H^T
        s_mat = h3 @ ph[:3]
        s_mat[0, 0] += r
        s_mat[1, 1] += r
        s_mat[2, 2] += r
        k = ph @ inv3_symmetric(s_mat)  # (5.10)
        if rest or (p.bias_from_accel_in_motion and settled):
            cov = cov - k @ ph.T  # (5.11)
        else:
            # in motion the bias is a "consider" state (Schmidt): the vehicle's own
            # accelerations must not be learnt as gyro bias (nor, before the attitude
            # has settled, a tilt error), so its gain is zero and P is updated for
            # that gain (Joseph form); the bias is learnt at rest (zero-rate update)
            # and, about the vertical, from the magnetometer
            k[3:] = 0.0
            i_kh = np.eye(len(cov))  # 6, or more in a subclass with more states
            i_kh[:, :3] -= k @ h3
            cov = i_kh @ cov @ i_kh.T + r * (k @ k.T)
        dx = k @ nu
        q, b = self._inject(q, b, dx)
        return q, b, cov

    def _update_rest(self, q, b, cov, gyro):
        """At rest the gyro reads its bias: the zero-rate update."""
        p = self.params
        # zero-rate update: at rest the gyro reads its bias, z = w, h = b (H = [0 I])
        r_g = p.rest_gyro_var_factor
        for i in range(3):
            ph = cov[:, 3 + i]
            k = ph / (ph[3 + i] + r_g * max(p.gyro_var_rad2_s2[i], 1e-12))
            dx = k * (gyro[i] - b[i])
            cov = cov - k[:, None] * ph[None, :]
            q, b = self._inject(q, b, dx)
        return q, b, cov

    def _update_mag(self, q, b, cov, gyro, mag, dt, *, settled: bool):
        """The magnetometer's heading correction, about the vertical only."""
        p = self.params
        mag_ok = False
        self._mag_wait_s -= dt  # every sample: the magnetometer may be slower than the IMU
        self._since_mag_s += dt
        self._since_heading_s += dt
        if mag is not None:
            w_n = math.sqrt(gyro[0] * gyro[0] + gyro[1] * gyro[1] + gyro[2] * gyro[2])
            mag_ok = self.mag.update(
                mag, down_in_body(q), w_n, self._since_mag_s, tilt_known=settled
            )
            self._since_mag_s = 0.0
        if mag_ok and self._mag_wait_s <= 0.0:
            self._mag_wait_s += 1.0 / p.mag_update_hz
            if self._mag_wait_s < 0.0:
                self._mag_wait_s = 0.0
            # magnetic heading: the field's azimuth in NED should be the declination
            # (0 when yaw is reported against magnetic north)
            down = down_in_body(q)
            h3 = complex_step_jacobian(lambda e: field_azimuth(e, q, mag), ZERO3)[0]
            nu_h = wrap_pi(p.declination_rad - field_azimuth(ZERO3, q, mag)[0].real)
            ph = cov[:, :3] @ h3
            k = ph / (float(h3 @ ph[:3]) + p.heading_var_rad2)
            # S holds the tilt uncertainty through h (a tilt error moves the azimuth),
            # but the correction may only turn the estimate about the vertical:
            # - attitude: the gain is projected on the body's down axis d, so the step
            #   is q (x) Exp(s d) = Exp(s e3) (x) q, a turn about the NED vertical,
            #   which leaves the gravity direction in the body (the tilt) exactly as
            #   it was, whatever the field (a hard-iron offset, a magnet nearby);
            # - bias: no gain. A hard-iron offset gives a heading error that changes
            #   with the heading; learnt as gyro bias (measured: 5.8 deg/s of yaw bias
            #   in 15 s of the closed-loop hover of tests/flight/test_control_flight.py with
            #   the raw magnetometer) it tilts the estimate as soon as the body z axis
            #   is not vertical. The bias is learnt at rest (zero-rate update).
            # P is updated for the gain actually used (Joseph form of (5.11)).
            along = k[0] * down[0] + k[1] * down[1] + k[2] * down[2]
            # after a disturbance the step about the vertical, along * nu_h, is limited to
            # the correction rate: the gain is scaled down and P updated for that gain
            max_step = p.mag_max_correction_rad_s * max(1.0 / p.mag_update_hz,
                                                        self._since_heading_s)  # fmt: skip
            self._since_heading_s = 0.0
            if self.mag.episodes and abs(along * nu_h) > max_step:
                along *= max_step / abs(along * nu_h)
            k[0], k[1], k[2] = along * down[0], along * down[1], along * down[2]
            k[3:] = 0.0
            i_kh = np.eye(len(cov))  # 6, or more in a subclass with more states
            i_kh[:, :3] -= k[:, None] * h3[None, :]
            cov = i_kh @ cov @ i_kh.T + p.heading_var_rad2 * (k[:, None] * k[None, :])
            q, b = self._inject(q, b, k * nu_h)
        return q, b, cov

    @staticmethod
    def _tilt_var(cov: np.ndarray, q) -> float:
        """Variance of the tilt error per horizontal axis: the attitude covariance
        without its part about the vertical (heading, unobservable without a
        magnetometer, may grow without bound while tilt is well known)."""
        (a, b, c), (_, e, f), (_, _, i) = cov[:3, :3].tolist()
        x, y, z = down_in_body(q)
        quad = a * x * x + e * y * y + i * z * z + 2.0 * (b * x * y + c * x * z + f * y * z)
        return 0.5 * (a + e + i - quad)

    def _adaptive_r(self, nu: np.ndarray, dt: float) -> float:
        """Adaptive R for the accelerometer in motion. The vehicle's own acceleration is
        not white: what a slow filter feels is its low-frequency power. The innovation is
        low-passed (time constant tau_L = accel_adaptive_tau_s) and its mean square
        averaged over accel_adaptive_avg_s; the white noise with the same power at low
        frequency has variance R = (2 tau_L / dt) * mean square (white noise of variance
        sigma^2 gives back sigma^2). R is kept within [accel_rest_var_mps2,
        accel_var_mps2]; without adaptation it is accel_var_mps2."""
        p = self.params
        if not p.accel_adaptive:
            return p.accel_var_mps2
        if self._nu_ms is None:  # start cautious, at the largest R
            self._nu_ms = p.accel_var_mps2 * dt / (2.0 * p.accel_adaptive_tau_s)
        lp = self._nu_lp
        a_l = min(1.0, dt / p.accel_adaptive_tau_s)
        ms = 0.0
        for i in range(3):
            lp[i] += a_l * (float(nu[i]) - lp[i])
            ms += lp[i] * lp[i]
        a_v = min(1.0, dt / p.accel_adaptive_avg_s)
        self._nu_ms += a_v * (ms / 3.0 - self._nu_ms)
        r = 2.0 * p.accel_adaptive_tau_s / dt * self._nu_ms
        return min(p.accel_var_mps2, max(p.accel_rest_var_mps2, r))

    def _lowpass_accel(self, accel, q, dt):
        """The accelerometer low-passed in a frame that follows the gyro alone (as VQF
        does): the sample is turned by q_gyro (integrated from the bias-corrected gyro,
        started at the estimate q), filtered there by a second-order Butterworth filter
        with time constant accel_lowpass_tau_s (cut-off sqrt(2) / (2 pi tau)), and
        turned back into the body. Gravity hardly moves in that frame (only as fast as
        the gyro drifts), so the filter removes the vehicle's own zero-mean
        accelerations without lagging the rotation; and since the frame does not take
        the filter's corrections, the low-pass is not inside the correction loop."""
        p = self.params
        if abs(dt - self._lp_dt) > 0.05 * dt:  # a real log's jitter: not a new design
            fc = math.sqrt(2.0) / (2.0 * math.pi * p.accel_lowpass_tau_s)
            fs = 1.0 / dt
            from scipy.signal import butter  # here: a slow import the CLI need not pay

            b, a = butter(2, min(fc, 0.45 * fs), fs=fs)
            self._lp_coef = (b.tolist(), a.tolist())
            self._lp_dt = dt
        (b0, b1, b2), (_, a1, a2) = self._lp_coef
        if self._lp_state is None:
            self._lp_q = q
        w, x, y, z = self._lp_q  # R(q_gyro) a, then R^T back: plain floats (cheaper here)
        r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
        r10, r11, r12 = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
        r20, r21, r22 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
        ax, ay, az = accel
        a_i = (
            r00 * ax + r01 * ay + r02 * az,
            r10 * ax + r11 * ay + r12 * az,
            r20 * ax + r21 * ay + r22 * az,
        )
        st = self._lp_state
        if st is None:  # start at steady state
            st = self._lp_state = [[x * (1.0 - b0), x * (b2 - a2)] for x in a_i]
        out = []
        for i, v in enumerate(a_i):
            z1, z2 = st[i]
            o = b0 * v + z1
            st[i] = [b1 * v - a1 * o + z2, b2 * v - a2 * o]
            out.append(o)
        n, e, d = out
        return [
            r00 * n + r10 * e + r20 * d,
            r01 * n + r11 * e + r21 * d,
            r02 * n + r12 * e + r22 * d,
        ]

    def _process_noise(self, dt: float) -> np.ndarray:
        """Q of one step: gyro noise through the integration, attitude and bias walks."""
        if dt != self._qd_dt:
            p = self.params
            gv = p.gyro_var_rad2_s2
            att = p.attitude_psd * dt
            self._qd = np.diag([v * dt * dt + att for v in gv] + [p.bias_psd * dt] * 3)
            self._qd_dt = dt
        return self._qd

    def set_attitude(self, quat_wxyz, tilt_var_rad2: float, yaw_var_rad2: float) -> None:
        """Start the attitude afresh at ``quat_wxyz`` (from elsewhere: the GPS heading
        and its tilt filter, companion.attitude.yaw_gsf), with these variances about
        the horizontal axes and the vertical; the bias and its variance are kept."""
        if self._q is None:
            return
        self._q = quat_normalize(tuple(float(v) for v in quat_wxyz))
        d = np.array(down_in_body(self._q))
        vertical = np.outer(d, d)
        cov = self._p
        cov[:3, :] = 0.0
        cov[:, :3] = 0.0
        cov[:3, :3] = tilt_var_rad2 * (np.eye(3) - vertical) + yaw_var_rad2 * vertical
        self._lp_state = None

    def set_heading(self, yaw_rad: float, yaw_var_rad2: float) -> None:
        """Turn the estimate about the NED vertical to heading ``yaw_rad`` (a heading
        from elsewhere: companion.attitude.yaw_gsf), its variance about the vertical
        set to ``yaw_var_rad2`` and its correlations about the vertical dropped. The
        tilt and the bias are unchanged."""
        if self._q is None:
            return
        _, _, yaw = euler_from_quat(self._q)
        turn = wrap_pi(yaw_rad - yaw)
        half = 0.5 * turn
        self._q = quat_normalize(quat_multiply((math.cos(half), 0.0, 0.0, math.sin(half)),
                                               self._q))  # fmt: skip
        d = np.array(down_in_body(self._q))
        m = np.eye(len(self._p))
        m[:3, :3] -= np.outer(d, d)
        cov = m @ self._p @ m.T
        cov[:3, :3] += yaw_var_rad2 * np.outer(d, d)
        self._p = cov
        self._lp_state = None  # the low-pass frame turned with it: start it afresh

    def _inject(self, q, b, dx):
        """Fold the estimated error into the nominal state (the error resets to 0). The
        bias is kept within +-bias_limit_rad_s (a gyro's specified bias range, as VQF
        clips its bias), which stops a bad start from being explained by bias."""
        q = quat_normalize(quat_multiply(q, quat_exp(float(dx[0]), float(dx[1]), float(dx[2]))))
        lim = self.params.bias_limit_rad_s
        bx, by, bz = b[0] + float(dx[3]), b[1] + float(dx[4]), b[2] + float(dx[5])
        if abs(bx) > lim or abs(by) > lim or abs(bz) > lim:
            bx, by, bz = (max(-lim, min(lim, v)) for v in (bx, by, bz))
        return q, (bx, by, bz)
