"""The estimation front end of the flight pipeline, once per IMU sample:

gyro calibration (19.2) -> attitude estimator -> GPS/INS filter (at the control rate).

Start-up is honest about rest: the first GYRO_CAL_S of samples are a calibration
window, used for the gyro bias only if it tests as rest (calibration.gyro_bias_from_rest:
gyro spread and accelerometer norm); otherwise the estimator starts without a bias
(the EKF with its uncalibrated bias variance, and learns it) and says so. Either way the
initial attitude is the window's mean accelerometer (tilt) and magnetometer (heading),
not one sample. ``estimator_ok`` (arming) waits until the estimate has converged: the
EKF's own tilt and bias sigmas, or for the filters without a covariance, their tilt
against the accelerometer's (the vehicle on the ground); once converged it stays so
but for a non-finite or over-tilted estimate (the in-flight estimator failsafe).

GPS-aided attitude: each sample gives the estimator the vehicle's acceleration in NED
from the GPS/INS filter's accepted velocities (companion.gps_accel; docs/COMPANION.md).
That acceleration is turned into the body by the estimated heading, so it is given only
while the heading is known: from the magnetometer, or, on a vehicle whose IMU has none,
from GPS velocity (companion.attitude.yaw_gsf, a Gaussian sum of yaw hypotheses run on
the level-frame specific force, GPS_DELAY-late like the fixes it takes): once its
heading is known to HEADING_KNOWN_RAD (1 sigma) the estimator is turned to it, each
time said. Before that, on a start in motion, the whole attitude may come from the GPS
velocity against the gyro-propagated specific force (companion.attitude.motion_tilt,
Wahba's problem), as soon as the manoeuvres make its heading observable: then the
heading filter is not needed to start. Turned again later: the INS (ins.py) observes its
heading from the velocities it fuses, so only after it has had to reset its velocity
(its heading was wrong); the other estimators whenever the two part by more than
HEADING_REALIGN_RAD.

The companion's pipeline (companion/pipeline.py) runs it in flight; ``quad-logs replay``
runs the same class over a recorded or imported log, so a replay is the companion's own
code with the companion's own settings, not a copy.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from companion.attitude import DEFAULT_ESTIMATOR, ESTIMATORS, SETTINGS
from companion.attitude.calibration import gyro_bias_from_rest
from companion.attitude.motion_tilt import MotionTilt
from companion.attitude.rotations import initial_euler, quat_from_euler, quat_to_rotmat
from companion.attitude.settings import CALIBRATED_BIAS_VAR
from companion.attitude.yaw_gsf import TiltAhrs, YawGsf
from companion.gps_kf import GpsKalmanFilter, hardware_params
from companion.vehicle_link import GpsReading, ImuSample, SonarReading

GYRO_CAL_S = 2.0  # gyro bias from the first seconds, if they are at rest (19.2)
CONVERGE_S = 3.0  # then let the estimator settle before allowing arming
CONVERGED_TILT_SIGMA_RAD = math.radians(2.0)  # EKF: tilt known to this (1 sigma)
CONVERGED_BIAS_SIGMA_RAD_S = math.radians(0.5)  # EKF: gyro bias known to this
CONVERGED_TILT_AGREE_RAD = math.radians(3.0)  # others: tilt against the accelerometer's
SONAR_HEIGHT_LANDED_M = 0.10  # the sonar's reading when the vehicle stands on the ground
# The vertical flies on the barometer (and the sonar near the ground): GPS altitude is
# given almost no weight, since its metres of noise, and the filter's reset to it after
# an outage, moved the height above ground by 2 m in SITL (tests/sitl/test_sitl_faults.py).
GPS_EPV_FLOOR_M = 100.0
# 1-sigma horizontal error beyond which the position is not valid for flight. The seed
# receiver alone is 17 m (1 sigma, 23.1 and 23.2); its filtered position wanders by
# several metres and the limit must leave room for that.
POSITION_VALID_LIMIT_M = {"seed": 20.0, "modern": 8.0}
BARO_EVERY = 2  # control periods per barometer correction (25 Hz)
MAX_TILT_RAD = math.radians(60.0)
HEADING_KNOWN_RAD = math.radians(10.0)  # the GPS heading's sigma for it to be used
HEADING_REALIGN_RAD = math.radians(15.0)
GSF_MIN_UPDATES = 15  # GPS velocities (3 s at 5 Hz) before the GPS heading may be used
HEADING_SET_MIN_RAD = math.radians(30.0)  # the least heading sigma it is given with
GSF_TILT_VAR_RAD2 = math.radians(5.0) ** 2  # the heading filter's slow tilt, its variance
# A start in motion, no magnetometer: the attitude from GPS velocity (motion_tilt.wahba),
# taken once its heading's sensitivity is under MOTION_YAW_SENSITIVITY_MAX rad per m/s
# (qdr paths: heading errors of 1-5 deg under 1, 15-130 deg above 2.4), given with these
MOTION_YAW_SENSITIVITY_MAX = 1.0
MOTION_TILT_VAR_RAD2 = math.radians(5.0) ** 2
MOTION_YAW_VAR_RAD2 = math.radians(10.0) ** 2
# the position filter's velocity, reset from the fix when the heading is turned: the fix
# is a receiver's delay old (0.1 s of 4.5 m/s^2 of manoeuvre is 0.45 m/s)
GSF_VEL_SIGMA_MPS = 0.5


# The settings, one set: companion.attitude.settings.SETTINGS. This view of what differs
# from the report's defaults is kept for the modules that import it from here.
FLIGHT_ESTIMATOR_PARAMS: dict[str, dict] = {name: SETTINGS.changed(name) for name in ESTIMATORS}


class Estimation:
    """Calibration, attitude and position from the sensor samples, as the companion flies.

    ``step`` takes one IMU sample (with the GPS fix and sonar reading that came with it,
    or None) and returns True when a control period is due (the filter has just been
    predicted and corrected); ``say`` receives the operator messages (calibration done).
    """

    def __init__(
        self,
        estimator: str = DEFAULT_ESTIMATOR,
        gps_profile: str = "seed",
        *,
        control_period_s: float = 0.02,
        estimator_params: dict | None = None,
        declination_deg: float = 0.0,
        say: Callable[[str], None] | None = None,
        gps_delay_s: float = 0.0,
        gps_aided_attitude: bool = True,
    ):
        self.control_period_s = control_period_s
        self.estimator_name = estimator
        est_params = {**SETTINGS.changed(estimator), **(estimator_params or {})}
        if declination_deg:
            est_params.setdefault("declination_rad", math.radians(declination_deg))
        self._overrides = dict(estimator_params or {})
        self._declination_rad = math.radians(declination_deg)
        self.estimator = ESTIMATORS[estimator](params=self._params())
        self.estimator_params = est_params  # the settings actually used (logged in meta)
        self.gps_aided_attitude = gps_aided_attitude
        kf_params = hardware_params(
            gps_profile,
            sonar_offset_m=SONAR_HEIGHT_LANDED_M,
            position_valid_limit_m=POSITION_VALID_LIMIT_M[gps_profile],
            gps_delay_s=gps_delay_s,
        )
        self.kf = GpsKalmanFilter(params=kf_params)
        self.say = say or (lambda text: None)
        self.time_us: int | None = None
        self.t0_us: int | None = None
        self._window: list[tuple] = []  # (gyro, accel, mag) of the calibration window
        self.gyro_bias = (0.0, 0.0, 0.0)
        self.calibrated = False  # the calibration window is over (at rest or not)
        self.rest_at_start = False  # ... and it tested as rest: the bias is from it
        self.converged = False
        self._accel_lp: list[float] | None = None
        self._last_mag_raw: tuple | None = None
        self.att = None
        self.last_gps: GpsReading | None = None
        self.last_gps_us = -(10**12)
        self.last_sonar: SonarReading | None = None
        self._next_control_us = 0
        self.estimator_ok = False
        self.step_count = 0
        self._accel_sum = [0.0, 0.0, 0.0]
        self._accel_n = 0
        self._baro_count = 0
        self._pending_gps: GpsReading | None = None
        self._pending_sonar: tuple[int, float | None] | None = None
        self.rejected: dict[str, int] = {}
        self.mag_seen = False
        self.yaw_gsf = YawGsf()
        self._gsf_ahrs = TiltAhrs()
        # a start in motion: the attitude from GPS velocity, for an estimator that can be
        # set (the report's filters cannot: nothing to collect for them)
        can_set = hasattr(self.estimator, "set_attitude")
        self._motion_tilt: MotionTilt | None = MotionTilt() if can_set else None
        self.heading_from_gps = False  # the estimator's heading was set from yaw_gsf
        self._resets_at_heading: int | None = None  # the INS's velocity resets then
        self.gps_delay_s = gps_delay_s
        self._gsf_delay_us = round(gps_delay_s * 1e6)
        self._gsf_acc = [0.0, 0.0, 0.0]  # level-frame dv (2) and heading change, this period
        self._gsf_next_us = 0
        self._gsf_queue: deque = deque()  # (time_us, dvx, dvy, dyaw, dt_s) not yet predicted

    def _params(self, **startup: object):
        """The estimator's parameters: the settings, what start-up measured, then the
        caller's overrides (which win)."""
        extra = {"declination_rad": self._declination_rad} if self._declination_rad else {}
        extra.update(startup)
        valid = {f for f in type(SETTINGS.params(self.estimator_name)).__dataclass_fields__}
        extra = {k: v for k, v in extra.items() if k in valid}
        return SETTINGS.params(self.estimator_name, **{**extra, **self._overrides})

    def _finish_calibration(self) -> None:
        """The end of the calibration window: bias if it was rest, the initial attitude
        from its mean, a fresh estimator started there."""
        gyro = np.array([w[0] for w in self._window], dtype=float)  # float64 whatever came in
        accel = np.array([w[1] for w in self._window], dtype=float)
        mags = [w[2] for w in self._window if w[2] is not None]
        startup: dict[str, object] = {}
        try:
            rest = gyro_bias_from_rest(gyro, accel)
            self.gyro_bias = rest.bias_rad_s
            self.rest_at_start = True
            startup["initial_bias_var"] = CALIBRATED_BIAS_VAR
            self.say(
                "gyro calibrated at rest: bias "
                + ", ".join(f"{math.degrees(b):.2f}" for b in self.gyro_bias) + " deg/s"
            )  # fmt: skip
        except ValueError as exc:
            self.say(f"gyro not calibrated, no rest at start-up ({exc}): bias to be learnt")
        a_mean = tuple(accel.mean(axis=0).tolist())
        m_mean = tuple(np.mean(np.array(mags, dtype=float), axis=0).tolist()) if mags else None
        roll, pitch, yaw = initial_euler(
            None, a_mean, float(np.linalg.norm(a_mean)), m_mean, self._declination_rad
        )
        startup["initial_quat_wxyz"] = quat_from_euler(roll, pitch, yaw)
        self.estimator = ESTIMATORS[self.estimator_name](params=self._params(**startup))
        window, self._window = self._window, []
        self.calibrated = True
        if not self.rest_at_start:
            # a start in motion: the window's samples through the estimator (and its
            # GPS fixes through the heading filter and the INS), so that it is under
            # way now rather than starting at a mean attitude of the past seconds
            for gyro_raw, accel_s, mag_s, dt_s, time_us, fix in window[1:]:
                if self._attitude(time_us, gyro_raw, accel_s, mag_s, dt_s) is not None:
                    if fix is not None:
                        self._attitude_gps(fix)
            self.say(f"{len(window) - 1} start-up samples replayed through {self.estimator_name}")

    def _check_converged(self, att, accel) -> bool:
        """Once true, stays true (see the module docstring)."""
        if self.converged:
            return True
        if self.time_s < GYRO_CAL_S + CONVERGE_S:
            return False
        cov = att.covariance
        if cov is not None and cov.shape[0] >= 6:
            d = quat_to_rotmat(att.quat_wxyz)[2]  # down in the body
            tilt_var = 0.5 * (float(np.trace(cov[:3, :3])) - float(d @ cov[:3, :3] @ d))
            bias_sigma = math.sqrt(float(np.max(np.diag(cov)[3:6])))
            ok = tilt_var < CONVERGED_TILT_SIGMA_RAD**2 and bias_sigma < CONVERGED_BIAS_SIGMA_RAD_S
        else:
            lp = self._accel_lp
            r = quat_to_rotmat(att.quat_wxyz)
            down_est = r[2]
            a = np.array(lp)
            ok = float(np.arccos(np.clip(-a @ down_est / np.linalg.norm(a), -1, 1))) < (
                CONVERGED_TILT_AGREE_RAD
            )
        if ok:
            self.converged = True
            self.say(f"attitude estimate converged ({self.estimator_name})")
        return ok

    @property
    def time_s(self) -> float:
        return 0.0 if self.time_us is None or self.t0_us is None else (
            (self.time_us - self.t0_us) * 1e-6
        )  # fmt: skip

    def _reject(self, kind: str) -> None:
        self.rejected[kind] = self.rejected.get(kind, 0) + 1

    def step(
        self,
        imu: ImuSample,
        gps: GpsReading | None,
        sonar: SonarReading | None,
        *,
        mag_offset_gauss: tuple[float, float, float] = (0.0, 0.0, 0.0),
        motor_input=None,
    ) -> bool:
        """Run one IMU sample; True when a control period is due after it.

        ``mag_offset_gauss`` is taken off the magnetometer (the COMPASS_OFS parameters);
        ``motor_input`` is the controller's last torque command (the static KF's input)."""
        if self.time_us is not None and imu.time_us <= self.time_us:
            self._reject("out-of-order imu")
            return False
        g, a, m = imu.gyro_rad_s, imu.accel_mps2, imu.mag_gauss
        if type(g[0]) is not float or type(a[0]) is not float or type(m[0]) is not float:
            # numpy float32 from a log would keep its precision through the arithmetic
            # below (NEP 50): the same log read two ways must give the same estimate
            imu = ImuSample(imu.time_us, (float(g[0]), float(g[1]), float(g[2])),
                            (float(a[0]), float(a[1]), float(a[2])),
                            (float(m[0]), float(m[1]), float(m[2])),
                            imu.baro_alt_m, imu.baro_pressure_hpa)  # fmt: skip
        values = (*imu.gyro_rad_s, *imu.accel_mps2)
        if not all(math.isfinite(v) for v in values):
            self._reject("non-finite imu")
            return False
        dt_s = 0.004 if self.time_us is None else (imu.time_us - self.time_us) * 1e-6
        self.time_us = imu.time_us
        if self.t0_us is None:
            self.t0_us = imu.time_us
        self.step_count += 1
        ofs = mag_offset_gauss
        mag = (
            (imu.mag_gauss[0] - ofs[0], imu.mag_gauss[1] - ofs[1], imu.mag_gauss[2] - ofs[2])
            if all(math.isfinite(v) for v in imu.mag_gauss) else None
        )  # fmt: skip
        # A magnetometer slower than the IMU repeats its last sample: only a new one is a
        # measurement (a real PX4 log has it at 2 Hz; held over 0.5 s of a turn at
        # 100 deg/s, a stale field is 50 deg of heading error)
        if mag is not None:
            if imu.mag_gauss == self._last_mag_raw:
                mag = None
            else:
                self._last_mag_raw = imu.mag_gauss
        # -- calibration (19.2): the gyro bias from the first seconds, if they are rest
        if mag is not None:
            self.mag_seen = True
        if not self.calibrated:
            fix = gps if gps is not None and gps.fix_type >= 3 else None
            self._window.append((imu.gyro_rad_s, imu.accel_mps2, mag, dt_s, imu.time_us, fix))
            if self.time_s >= GYRO_CAL_S:
                self._finish_calibration()
            return False
        att = self._attitude(imu.time_us, imu.gyro_rad_s, imu.accel_mps2, mag, dt_s,
                             motor_input)  # fmt: skip
        if att is None:
            return False
        lp = self._accel_lp
        if lp is None:
            lp = self._accel_lp = list(imu.accel_mps2)
        for k in range(3):  # 1 s low-pass of the accelerometer, for the convergence test
            lp[k] += min(1.0, dt_s) * (imu.accel_mps2[k] - lp[k])
        tilt_ok = abs(att.roll_rad) < MAX_TILT_RAD and abs(att.pitch_rad) < MAX_TILT_RAD
        self.estimator_ok = (
            all(math.isfinite(v) for v in att.quat_wxyz)
            and tilt_ok
            and self._check_converged(att, imu.accel_mps2)
        )
        # -- position. The filter runs at the control rate: one prediction with the mean
        # specific force of the period (always the same step, so its discrete model is
        # computed once), then the measurements of the period, each with its own time.
        kf = self.kf
        acc = self._accel_sum
        for k in range(3):
            acc[k] += imu.accel_mps2[k]
        self._accel_n += 1
        if gps is not None:
            self.last_gps = gps
            if gps.fix_type >= 3:
                self.last_gps_us = gps.time_us
                self._attitude_gps(gps)
            self._pending_gps = gps
        if sonar is not None:
            self.last_sonar = sonar
            self._pending_sonar = (imu.time_us, sonar.range_m)
        due = imu.time_us >= self._next_control_us
        if due:
            mean = tuple(a / self._accel_n for a in acc)
            kf.predict(time_us=imu.time_us, quat_wxyz=att.quat_wxyz, accel_body_mps2=mean)
            self._accel_sum, self._accel_n = [0.0, 0.0, 0.0], 0
            self._correct(imu, att)
            period_us = round(self.control_period_s * 1e6)
            self._next_control_us = (
                imu.time_us + period_us if self._next_control_us == 0
                else self._next_control_us + period_us
            )  # fmt: skip
        return due

    def _attitude(self, time_us: int, gyro_raw, accel, mag, dt_s: float, motor_input=None):
        """The attitude estimator's step, its gravity reference corrected by the GPS/INS
        filter's acceleration (turned by the heading: only once the heading is known);
        None if the estimator refused the sample."""
        gyro = tuple(g - b for g, b in zip(gyro_raw, self.gyro_bias, strict=True))
        kin = None
        if self.gps_aided_attitude and (self.mag_seen or self.heading_from_gps):
            kin = self.kf.kinematic_accel_ned()
        try:
            self.att = self.estimator.update(gyro, accel, mag, dt_s=dt_s,
                                             motor_input=motor_input,
                                             accel_ned_mps2=kin)  # fmt: skip
        except ValueError:
            self._reject("estimator input")
            return None
        if not self.mag_seen:
            self._gsf_step(gyro, accel, dt_s, time_us)
            if self._aligning_in_motion():
                self._motion_tilt.add_imu(time_us, gyro, accel, dt_s)
        return self.att

    def _attitude_gps(self, gps: GpsReading) -> None:
        """A GPS fix for the attitude: the GPS heading filter (no magnetometer) and the
        INS's velocity (ins.py), once the heading is known."""
        if not self.mag_seen:
            if self._aligning_in_motion():
                self._motion_tilt.add_gps(gps.time_us - self._gsf_delay_us, gps.vel_ned_mps)
                self._align_in_motion(gps)
            self._gsf_gps(gps)
        fuse = getattr(self.estimator, "update_gps_velocity", None)
        if fuse is not None and (self.mag_seen or self.heading_from_gps):
            fuse(gps.vel_ned_mps, math.nan, self.gps_delay_s)

    def _aligning_in_motion(self) -> bool:
        """Whether motion_tilt is collecting: a start in motion, no heading yet."""
        return (self._motion_tilt is not None and not self.heading_from_gps
                and not self.rest_at_start)  # fmt: skip

    def _align_in_motion(self, gps: GpsReading) -> None:
        """A start in motion without a magnetometer: the whole attitude, heading and
        tilt, from the GPS velocity once the manoeuvres make it observable
        (motion_tilt.wahba), and the position filter's velocity from the fix."""
        solved = self._motion_tilt.wahba()
        if solved is None or solved[2] > MOTION_YAW_SENSITIVITY_MAX:
            return
        rot, residual_mps, _ = solved
        q = rot.as_quat()
        self.estimator.set_attitude((float(q[3]), float(q[0]), float(q[1]), float(q[2])),
                                    MOTION_TILT_VAR_RAD2, MOTION_YAW_VAR_RAD2)  # fmt: skip
        yaw_deg = math.degrees(rot.as_euler("ZYX")[0]) % 360.0
        self.say(f"attitude from GPS velocity in motion: heading {yaw_deg:.1f} deg "
                 f"(fit {residual_mps:.2f} m/s)")  # fmt: skip
        self.heading_from_gps = True
        self._motion_tilt = None  # done: its 3 s of samples are not needed again
        self._resets_at_heading = getattr(self.estimator, "velocity_resets", None)
        vn, ve, _ = gps.vel_ned_mps
        self.kf.reset_horizontal_velocity(gps.time_us, (vn, ve), GSF_VEL_SIGMA_MPS,
                                          "attitude from GPS velocity")  # fmt: skip

    def _gsf_step(self, gyro, accel, dt_s: float, time_us: int) -> None:
        """Accumulate the level-frame velocity increment and heading change (from the
        heading filter's own tilt, yaw_gsf.TiltAhrs); at each control period queue them,
        and predict the GPS heading filter up to the time the GPS fixes now arriving
        were measured (GPS delay ago)."""
        self._gsf_ahrs.update(gyro, accel, dt_s)
        level = self._gsf_ahrs.level(accel, gyro)
        if level is None:
            return
        (fx, fy), rate = level
        acc = self._gsf_acc
        acc[0] += fx * dt_s
        acc[1] += fy * dt_s
        acc[2] += rate * dt_s
        if time_us < self._gsf_next_us:
            return
        period_s = self.control_period_s
        self._gsf_next_us = time_us + round(period_s * 1e6)
        self._gsf_queue.append((time_us, acc[0], acc[1], acc[2], period_s))
        self._gsf_acc = [0.0, 0.0, 0.0]
        self._gsf_catch_up(time_us - self._gsf_delay_us)

    def _gsf_catch_up(self, until_us: int) -> None:
        queue = self._gsf_queue
        while queue and queue[0][0] <= until_us:
            _, dvx, dvy, dyaw, dt = queue.popleft()
            self.yaw_gsf.predict((dvx, dvy), dyaw, dt)

    def _gsf_gps(self, gps: GpsReading) -> None:
        """A GPS velocity into the heading filter; the estimator turned to its heading
        when that is known and differs (see the module docstring)."""
        gsf = self.yaw_gsf
        self._gsf_catch_up(gps.time_us - self._gsf_delay_us)
        vn, ve, _ = gps.vel_ned_mps
        gsf.update((vn, ve), math.nan)  # GpsReading has no speed accuracy: the floor
        yaw = gsf.yaw_rad
        if (yaw is None or self.att is None or gsf.updates < GSF_MIN_UPDATES
                or gsf.yaw_var_rad2 > HEADING_KNOWN_RAD**2):  # fmt: skip
            return
        yaw_now = yaw + sum(e[3] for e in self._gsf_queue)  # carried to now by the gyro
        diff = math.remainder(yaw_now - self.att.yaw_rad, 2.0 * math.pi)
        resets = getattr(self.estimator, "velocity_resets", None)
        if self.heading_from_gps:
            if resets is not None and resets == self._resets_at_heading:
                return  # an INS keeps its heading from the velocities it fuses
            if abs(diff) < HEADING_REALIGN_RAD:
                return
        self._resets_at_heading = resets
        set_heading = getattr(self.estimator, "set_heading", None)
        if set_heading is None:
            return
        yaw_var = max(gsf.yaw_var_rad2, HEADING_SET_MIN_RAD**2)
        if not self.heading_from_gps and not self.rest_at_start:
            # a start in motion that motion_tilt could not align (too little manoeuvre):
            # the estimator's tilt came from the accelerometer alone and the heading
            # filter's own slow tilt is the better one (yaw_gsf)
            r = self._gsf_ahrs.rot
            tilt = Rotation.from_matrix(r).as_euler("ZYX")
            q = quat_from_euler(float(tilt[2]), float(tilt[1]), yaw_now)
            self.estimator.set_attitude(q, GSF_TILT_VAR_RAD2, yaw_var)
        else:
            set_heading(yaw_now, yaw_var)
        self.say(f"heading from GPS velocity: {math.degrees(yaw_now) % 360.0:.1f} deg "
                 f"(+-{math.degrees(math.sqrt(gsf.yaw_var_rad2)):.1f}), turned by "
                 f"{math.degrees(diff):+.1f} deg")  # fmt: skip
        self.heading_from_gps = True
        # the position filter's velocity was dead-reckoned on the old heading
        turned = f"heading turned by {math.degrees(diff):+.0f} deg"
        self.kf.reset_horizontal_velocity(gps.time_us, (vn, ve), GSF_VEL_SIGMA_MPS, turned)

    def _correct(self, imu: ImuSample, att) -> None:
        kf = self.kf
        gps = self._pending_gps
        if gps is not None:
            self._pending_gps = None
            kf.update_gps(
                time_us=gps.time_us, fix_type=gps.fix_type, lat_deg=gps.lat_deg,
                lon_deg=gps.lon_deg, alt_msl_m=gps.alt_msl_m, speed_mps=gps.speed_mps,
                course_deg=gps.course_deg if gps.course_deg is not None else 0.0,
                vel_down_mps=gps.vel_ned_mps[2], eph_m=gps.eph_m,
                epv_m=max(gps.epv_m, GPS_EPV_FLOOR_M), satellites=gps.satellites,
            )  # fmt: skip
        if self._pending_sonar is not None:
            t_us, range_m = self._pending_sonar
            self._pending_sonar = None
            kf.update_sonar(time_us=t_us, range_m=range_m, quat_wxyz=att.quat_wxyz)
        self._baro_count += 1
        if self._baro_count >= BARO_EVERY:
            self._baro_count = 0
            kf.update_baro(time_us=imu.time_us, baro_alt_m=imu.baro_alt_m)
        for _, text in kf.pop_events():  # resets of the position filter, said
            self.say(text)
