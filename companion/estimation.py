"""The estimation front end of the flight pipeline, once per IMU sample:

gyro calibration (19.2) -> attitude estimator -> GPS/INS filter (at the control rate).

The companion's pipeline (companion/pipeline.py) runs it in flight; ``quad-logs replay``
runs the same class over a recorded or imported log, so a replay is the companion's own
code with the companion's own settings, not a copy.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from companion.attitude import make_estimator
from companion.gps_kf import GpsKalmanFilter, hardware_params
from companion.vehicle_link import GpsReading, ImuSample, SonarReading

GYRO_CAL_S = 2.0  # gyro bias from the first seconds at rest (19.2)
CONVERGE_S = 3.0  # then let the estimator settle before allowing arming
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


# Flight settings of each estimator (the report's defaults are for a vehicle on a bench).
# In flight this vehicle's accelerometer sees little of the tilt while it accelerates
# (thrust along body z, the horizontal specific force is only drag), so with the gyro
# bias calibrated at rest (19.2) every filter should lean on the gyro for tens of
# seconds. Tilt RMSE on the seed sensors, 60 s survey of bench/flights.py (seed 0,
# truth-flown), report defaults -> these: cf1 5.26 -> 1.36 deg, cf2 5.87 -> 1.41,
# kinematic_kf 5.76 -> 1.61, static_kf 5.75 -> 1.27 (0.70 on the modern sensors; its yaw
# measurement variance mattered most). ekf: its defaults are for flight (adaptive R, rest
# detection) but its initial gyro-bias variance, (0.1 rad/s)^2, is for an uncalibrated gyro
# (19.2); calibrated here, (0.5 deg/s)^2 (the 2 s mean's own error is 0.004 deg/s). With
# (0.1 rad/s)^2 the bias, not learnt in motion, kept the tilt variance at ~4 deg, the
# drag-dominated accelerometer steered the tilt and the closed-loop hover of
# tests/flight/test_control_flight.py oscillated to 17.7 deg; with this, 0.04 deg.
FLIGHT_ESTIMATOR_PARAMS: dict[str, dict] = {
    "cf1": {"tau_s": 20.0},
    "cf2": {"kp": 0.05, "ki": 0.001},
    "kinematic_kf": {"accel_var": (0.1, 0.1, 0.1), "tilt_noise_var_per_s": 2e-7},
    "static_kf": {"angle_var": (2.7, 2.7, 0.1), "angle_psd": 1e-8, "bias_psd": 1e-10},
    "ekf": {"initial_bias_var": math.radians(0.5) ** 2},
}


class Estimation:
    """Calibration, attitude and position from the sensor samples, as the companion flies.

    ``step`` takes one IMU sample (with the GPS fix and sonar reading that came with it,
    or None) and returns True when a control period is due (the filter has just been
    predicted and corrected); ``say`` receives the operator messages (calibration done).
    """

    def __init__(
        self,
        estimator: str = "cf1",
        gps_profile: str = "seed",
        *,
        control_period_s: float = 0.02,
        estimator_params: dict | None = None,
        declination_deg: float = 0.0,
        say: Callable[[str], None] | None = None,
    ):
        self.control_period_s = control_period_s
        est_params = {**FLIGHT_ESTIMATOR_PARAMS.get(estimator, {}), **(estimator_params or {})}
        if declination_deg:
            est_params.setdefault("declination_rad", math.radians(declination_deg))
        self.estimator = make_estimator(estimator, **est_params)
        self.estimator_params = est_params  # the settings actually used (logged in meta)
        kf_params = hardware_params(
            gps_profile,
            sonar_offset_m=SONAR_HEIGHT_LANDED_M,
            position_valid_limit_m=POSITION_VALID_LIMIT_M[gps_profile],
        )
        self.kf = GpsKalmanFilter(params=kf_params)
        self.say = say or (lambda text: None)
        self.time_us: int | None = None
        self.t0_us: int | None = None
        self._gyro_sum = [0.0, 0.0, 0.0]
        self._gyro_n = 0
        self.gyro_bias = (0.0, 0.0, 0.0)
        self.calibrated = False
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
        values = (*imu.gyro_rad_s, *imu.accel_mps2)
        if not all(math.isfinite(v) for v in values):
            self._reject("non-finite imu")
            return False
        dt_s = 0.004 if self.time_us is None else (imu.time_us - self.time_us) * 1e-6
        self.time_us = imu.time_us
        if self.t0_us is None:
            self.t0_us = imu.time_us
        self.step_count += 1
        # -- calibration (19.2): gyro bias from the first seconds at rest
        if not self.calibrated:
            for k in range(3):
                self._gyro_sum[k] += imu.gyro_rad_s[k]
            self._gyro_n += 1
            if self.time_s >= GYRO_CAL_S:
                self.gyro_bias = tuple(s / self._gyro_n for s in self._gyro_sum)
                self.calibrated = True
                self.estimator.reset()
                self.say(
                    "gyro calibrated: bias "
                    + ", ".join(f"{math.degrees(b):.2f}" for b in self.gyro_bias) + " deg/s"
                )  # fmt: skip
            return False
        gyro = tuple(g - b for g, b in zip(imu.gyro_rad_s, self.gyro_bias, strict=True))
        # -- attitude
        ofs = mag_offset_gauss
        mag = (
            (imu.mag_gauss[0] - ofs[0], imu.mag_gauss[1] - ofs[1], imu.mag_gauss[2] - ofs[2])
            if all(math.isfinite(v) for v in imu.mag_gauss) else None
        )  # fmt: skip
        try:
            self.att = self.estimator.update(gyro, imu.accel_mps2, mag, dt_s=dt_s,
                                             motor_input=motor_input)  # fmt: skip
        except ValueError:
            self._reject("estimator input")
            return False
        att = self.att
        tilt_ok = abs(att.roll_rad) < MAX_TILT_RAD and abs(att.pitch_rad) < MAX_TILT_RAD
        self.estimator_ok = (
            self.time_s >= GYRO_CAL_S + CONVERGE_S
            and all(math.isfinite(v) for v in att.quat_wxyz)
            and tilt_ok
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
