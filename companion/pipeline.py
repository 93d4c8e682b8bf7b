"""The flight pipeline, once per IMU sample (the companion's clock is the sensor time):

calibration -> attitude estimator -> GPS filter -> (every control period) mode logic ->
xy controller -> attitude and altitude controller -> mixer -> pulse widths.

Positions handed to the autopilot and controllers are NED metres about home, with home
on the ground: the GPS filter's origin is its first good fixes, and the ground level
under the vehicle at arming (learned from the sonar) is taken off the down axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.attitude import make_estimator
from companion.autopilot import FlightAutopilot, NavState, Target
from companion.control import FlightController
from companion.control.setpoints import PositionSetpoint
from companion.control.xy import XyWeights
from companion.gps_kf import GpsKalmanFilter, hardware_params
from companion.model import VehicleModel
from companion.vehicle_link import GpsReading, ImuSample, SonarReading

GYRO_CAL_S = 2.0  # gyro bias from the first seconds at rest (19.2)
CONVERGE_S = 3.0  # then let the estimator settle before allowing arming
SONAR_HEIGHT_LANDED_M = 0.10  # the sonar's reading when the vehicle stands on the ground
GPS_TIMEOUT_S = 2.5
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
# Take-off spool-up: equal pulses ramp up until lift-off, then the controllers take over.
# On the ground the attitude loop would only wind up (the legs hold the vehicle level
# whatever torque it asks for), as it would on a real vehicle.
SPOOL_START_MS, SPOOL_END_MS, SPOOL_S = 1.5, 1.85, 1.5
LIFTOFF_M = 0.25


# The horizontal loop is as stiff as the position estimate allows: with the report's
# receiver (12 m per fix, about 4 m after the filter) a 0.5 m position weight would chase
# the filter's wander with 30 degree tilts, so the seed profile's table is softer.
XY_WEIGHTS = {
    "modern": XyWeights(),
    "seed": XyWeights(
        position_max_m=3.0,
        velocity_max_mps=1.5,
        integral_max_m_s=10.0,
        accel_max_mps2=1.0,
        tilt_limit_rad=math.radians(15.0),
    ),
}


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


@dataclass
class PipelineConfig:
    estimator: str = "cf1"
    gps_profile: str = "seed"
    control_period_s: float = 0.02  # Ts of the report
    estimator_params: dict | None = None
    declination_deg: float = 0.0  # magnetic declination at home: yaw is reported true


class Pipeline:
    def __init__(self, config: PipelineConfig | None = None, *, autopilot: FlightAutopilot):
        self.config = config = config or PipelineConfig()
        self.model = VehicleModel()
        est_params = {**FLIGHT_ESTIMATOR_PARAMS.get(config.estimator, {}),
                      **(config.estimator_params or {})}  # fmt: skip
        if config.declination_deg:
            est_params.setdefault("declination_rad", math.radians(config.declination_deg))
        self.estimator = make_estimator(config.estimator, **est_params)
        self.estimator_params = est_params  # the settings actually used (logged in meta)
        kf_params = hardware_params(
            config.gps_profile,
            sonar_offset_m=SONAR_HEIGHT_LANDED_M,
            position_valid_limit_m=POSITION_VALID_LIMIT_M[config.gps_profile],
        )
        self.kf = GpsKalmanFilter(params=kf_params)
        self.controller = FlightController(
            model=self.model,
            ts_s=config.control_period_s,
            xy_weights=XY_WEIGHTS[config.gps_profile],
        )
        self.autopilot = autopilot
        self.pulse_ms: tuple[float, ...] | None = None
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
        self._setpoint = None
        self.target: Target | None = None
        self._flying = False
        self._spool_s: float | None = None
        self._landed_since_us: int | None = None
        self.nav: NavState | None = None
        self.estimator_ok = False
        self.step_count = 0
        self.control_count = 0
        self._accel_sum = [0.0, 0.0, 0.0]
        self._accel_n = 0
        self._baro_count = 0
        self._was_armed = False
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
        wall_time_s: float,
    ) -> tuple[float, ...] | None:
        """Run one IMU sample; returns the pulse widths to send (None: motors stopped)."""
        if self.time_us is not None and imu.time_us <= self.time_us:
            self._reject("out-of-order imu")
            return self.pulse_ms
        values = (*imu.gyro_rad_s, *imu.accel_mps2)
        if not all(math.isfinite(v) for v in values):
            self._reject("non-finite imu")
            return self.pulse_ms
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
                self.autopilot.say(
                    "gyro calibrated: bias "
                    + ", ".join(f"{math.degrees(b):.2f}" for b in self.gyro_bias) + " deg/s"
                )  # fmt: skip
            return self.pulse_ms
        gyro = tuple(g - b for g, b in zip(imu.gyro_rad_s, self.gyro_bias, strict=True))
        # -- attitude
        torque = self.controller.status.torque_cmd_nm if self.controller.status else None
        p = self.autopilot.p
        mag = (
            (imu.mag_gauss[0] - p["COMPASS_OFS_X"], imu.mag_gauss[1] - p["COMPASS_OFS_Y"],
             imu.mag_gauss[2] - p["COMPASS_OFS_Z"])
            if all(math.isfinite(v) for v in imu.mag_gauss) else None
        )  # fmt: skip
        try:
            self.att = self.estimator.update(gyro, imu.accel_mps2, mag, dt_s=dt_s,
                                             motor_input=torque)  # fmt: skip
        except ValueError:
            self._reject("estimator input")
            return self.pulse_ms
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
        # -- control, at the control rate
        if imu.time_us >= self._next_control_us:
            period_us = round(self.config.control_period_s * 1e6)
            self._next_control_us = (
                imu.time_us + period_us if self._next_control_us == 0
                else self._next_control_us + period_us
            )  # fmt: skip
            self.pulse_ms = self._control(imu, wall_time_s)
            self.control_count += 1
        return self.pulse_ms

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

    def _nav(self) -> NavState:
        kf = self.kf
        ap = self.autopilot
        pos = kf.x
        vel = kf.vel_ned_mps
        if kf.initialised and (ap.home is None or (ap.s.armed and not self._was_armed)):
            # Home is on the ground under the vehicle, at the filter's ground level: set
            # at the first fixes, its altitude refreshed at arming, fixed in flight.
            lat, lon, alt = kf.origin
            ap.home = (lat, lon, alt - float(pos[10]))
        self._was_armed = ap.s.armed
        # The vertical: height above the (flat) ground, which the filter keeps well even
        # when the absolute altitude moves with the GPS's metres of vertical noise.
        height_m = float(pos[10] - pos[2])
        rel = (float(pos[0]), float(pos[1]), -height_m)
        gps_ok = (self.time_us - self.last_gps_us) * 1e-6 < GPS_TIMEOUT_S
        return NavState(
            time_s=self.time_s,
            pos_ned_m=rel,
            vel_ned_mps=(float(vel[0]), float(vel[1]), float(vel[2])),
            position_valid=kf.position_valid,
            gps_ok=gps_ok and kf.initialised,
            estimator_ok=self.estimator_ok,
            landed=self._landed(rel, vel),
        )

    def _spool_up(self, nav: NavState) -> tuple[float, ...] | None:
        """Equal pulses while the vehicle is still on the ground; None once it flies."""
        sonar = self.last_sonar
        up = -nav.pos_ned_m[2] > LIFTOFF_M or (
            sonar is not None and sonar.range_m is not None
            and sonar.range_m > SONAR_HEIGHT_LANDED_M + LIFTOFF_M
        )  # fmt: skip
        if up:
            self._spool_s = None
            self.controller.reset(on_ground=False)
            self.autopilot.say("lift-off")
            return None
        self._spool_s += self.config.control_period_s
        frac = min(1.0, self._spool_s / SPOOL_S)
        return (SPOOL_START_MS + (SPOOL_END_MS - SPOOL_START_MS) * frac,) * 4

    def _landed(self, pos, vel) -> bool:
        """Near the ground, not moving vertically, and little thrust, for 0.5 s."""
        st = self.controller.status
        low_thrust = st is None or st.thrust_cmd_n < 0.8 * self.model.mass_kg * 9.81
        near = -pos[2] < 0.4 and abs(vel[2]) < 0.4
        sonar = self.last_sonar
        if (
            sonar is not None and sonar.range_m is not None
            and self.time_us - sonar.time_us < 200_000
            and sonar.range_m < SONAR_HEIGHT_LANDED_M + 0.15
        ):  # fmt: skip
            near = True  # the sonar sees the ground under the legs, whatever the filter says
        if not self._flying:
            return True
        if near and low_thrust:
            if self._landed_since_us is None:
                self._landed_since_us = self.time_us
            return (self.time_us - self._landed_since_us) > 500_000
        self._landed_since_us = None
        return False

    def _control(self, imu: ImuSample, wall_time_s: float) -> tuple[float, ...] | None:
        ap = self.autopilot
        nav = self.nav = self._nav()
        yaw = self.att.yaw_rad
        target = ap.step(nav, wall_time_s=wall_time_s, yaw_rad=yaw)
        self.target = target
        if target.motors == "off":
            self._flying = False
            return None
        if target.motors == "idle":
            self._flying = False
            self.controller.reset(on_ground=True)
            self._setpoint = None
            return (self.model.pulse_min_ms,) * 4
        if not self._flying:
            self._flying = True
            self._spool_s = 0.0
            self._landed_since_us = None
            self.controller.reset(on_ground=True)
            self._setpoint = None
        if self._spool_s is not None:
            pulses = self._spool_up(nav)
            if pulses is not None:
                return pulses
        n, e, d = target.pos_ned_m
        alt = -d
        if target.landing:
            alt = -1.0  # aim below the ground: the descent ends at touch-down
        sp = PositionSetpoint(
            north_m=n, east_m=e, alt_m=alt,
            yaw_rad=target.yaw_rad,
            yaw_mode="hold" if target.yaw_rad is not None else "travel",
            speed_mps=max(0.2, target.speed_mps),
            acceptance_m=0.5,
        )  # fmt: skip
        if sp != self._setpoint:
            self._setpoint = sp
        pulses = self.controller.update(self.att, nav.pos_ned_m, nav.vel_ned_mps, self._setpoint)
        k_t = self.model.thrust_coeff_n_per_rad2s2
        k_w = self.model.motor_gain_rad_s_per_ms
        thrusts = tuple(k_t * (k_w * p) ** 2 for p in pulses)
        ap.battery.update(thrusts, self.config.control_period_s)
        return tuple(float(p) for p in pulses)
