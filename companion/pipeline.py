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

from companion.attitude.settings import DEFAULT_ESTIMATOR
from companion.autopilot import FlightAutopilot, NavState, Target
from companion.control import FlightController
from companion.control.setpoints import PositionSetpoint
from companion.control.xy import XyWeights

# The estimation front end and its settings live in companion/estimation.py (replay runs
# it too); the names are kept here for the modules that import them from the pipeline.
from companion.estimation import (  # noqa: F401
    BARO_EVERY,
    CONVERGE_S,
    FLIGHT_ESTIMATOR_PARAMS,
    GPS_EPV_FLOOR_M,
    GYRO_CAL_S,
    MAX_TILT_RAD,
    POSITION_VALID_LIMIT_M,
    SONAR_HEIGHT_LANDED_M,
    Estimation,
)
from companion.model import VehicleModel
from companion.vehicle_link import GpsReading, ImuSample, SonarReading

GPS_TIMEOUT_S = 2.5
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


@dataclass
class PipelineConfig:
    estimator: str = DEFAULT_ESTIMATOR
    gps_profile: str = "seed"
    control_period_s: float = 0.02  # Ts of the report
    estimator_params: dict | None = None
    declination_deg: float = 0.0  # magnetic declination at home: yaw is reported true


class Pipeline:
    def __init__(self, config: PipelineConfig | None = None, *, autopilot: FlightAutopilot):
        self.config = config = config or PipelineConfig()
        self.model = VehicleModel()
        self.estimation = Estimation(
            config.estimator,
            config.gps_profile,
            control_period_s=config.control_period_s,
            estimator_params=config.estimator_params,
            declination_deg=config.declination_deg,
            say=autopilot.say,
        )
        self.controller = FlightController(
            model=self.model,
            ts_s=config.control_period_s,
            xy_weights=XY_WEIGHTS[config.gps_profile],
        )
        self.autopilot = autopilot
        self.pulse_ms: tuple[float, ...] | None = None
        self._setpoint = None
        self.target: Target | None = None
        self._flying = False
        self._spool_s: float | None = None
        self._landed_since_us: int | None = None
        self.nav: NavState | None = None
        self.control_count = 0
        self._was_armed = False

    # The estimation's state, read by the service, telemetry and tests as the pipeline's.
    estimator = property(lambda self: self.estimation.estimator)
    estimator_params = property(lambda self: self.estimation.estimator_params)
    kf = property(lambda self: self.estimation.kf)
    att = property(lambda self: self.estimation.att)
    time_us = property(lambda self: self.estimation.time_us)
    t0_us = property(lambda self: self.estimation.t0_us)
    time_s = property(lambda self: self.estimation.time_s)
    gyro_bias = property(lambda self: self.estimation.gyro_bias)
    calibrated = property(lambda self: self.estimation.calibrated)
    estimator_ok = property(lambda self: self.estimation.estimator_ok)
    last_gps = property(lambda self: self.estimation.last_gps)
    last_gps_us = property(lambda self: self.estimation.last_gps_us)
    last_sonar = property(lambda self: self.estimation.last_sonar)
    step_count = property(lambda self: self.estimation.step_count)
    rejected = property(lambda self: self.estimation.rejected)

    def step(
        self,
        imu: ImuSample,
        gps: GpsReading | None,
        sonar: SonarReading | None,
        *,
        wall_time_s: float,
    ) -> tuple[float, ...] | None:
        """Run one IMU sample; returns the pulse widths to send (None: motors stopped)."""
        torque = self.controller.status.torque_cmd_nm if self.controller.status else None
        due = self.estimation.step(
            imu,
            gps,
            sonar,
            mag_offset_gauss=self.autopilot.si.mag_offset_gauss,
            motor_input=torque,
        )
        # -- control, at the control rate
        if due:
            self.pulse_ms = self._control(imu, wall_time_s)
            self.control_count += 1
        return self.pulse_ms

    def _nav(self) -> NavState:
        kf = self.kf
        ap = self.autopilot
        pos = kf.pos_ned_m
        vel = kf.vel_ned_mps
        ground_m = kf.ground_down_m
        if kf.initialised and (ap.home is None or (ap.armed and not self._was_armed)):
            # Home is on the ground under the vehicle, at the filter's ground level: set
            # at the first fixes, its altitude refreshed at arming, fixed in flight.
            lat, lon, alt = kf.origin
            ap.set_home(lat, lon, alt - ground_m)
        self._was_armed = ap.armed
        # The vertical: height above the (flat) ground, which the filter keeps well even
        # when the absolute altitude moves with the GPS's metres of vertical noise.
        height_m = float(ground_m - pos[2])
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
