"""The simulator and the companion stepped together in one process: no sockets, no clock.

Two ways of flying, for tests and benchmarks that need a flying vehicle but not the
MAVLink links (which the SITL tier covers over UDP):

- `PipelineFlight`: the whole companion pipeline (estimators, GPS filter, controller and
  the autopilot's commands, modes and failsafes) flying `sim.vehicle.Vehicle`:

      f = PipelineFlight(profile="seed", estimator="cf1")
      f.take_off(10.0)            # arm when ready, take off, wait for GUIDED
      f.run(5.0, until=None)      # seconds of sensor time
      f.autopilot.command(...), f.texts(), f.distance_from_home_m()

- `ControlLoop`: companion.control's FlightController alone, fed the simulator's truth
  or an attitude estimator, the sonar or companion.gps_kf; `closed_loop` flies a
  set-point script with it and returns a `Trace`:

      tr = closed_loop(config=VehicleConfig(noise=False), script=lambda t_s: setpoint,
                       duration_s=10.0)   # tr.pos_ned_m, tr.euler_rad, tr.landed, ...

`sitl.flights` (flight data sets) and `sitl.control_scenarios` (attitude steps, hover,
straight leg, wind step) are built on `ControlLoop`.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from companion.attitude.settings import DEFAULT_ESTIMATOR
from companion.autopilot import FlightAutopilot
from companion.control import FlightController
from companion.pipeline import Pipeline, PipelineConfig
from companion.vehicle_link import GpsReading, ImuSample, SonarReading
from sim.vehicle import Vehicle, VehicleConfig

CONTROL_HZ = 50.0  # report 7.2: Ts = 20 ms
GYRO_CAL_S = 2.0  # gyro bias from rest before take-off (19.2), when an estimator flies


def convert(s) -> tuple[ImuSample, GpsReading | None, SonarReading | None]:
    """The simulator's sensor sample as the companion's readings (what its link decodes)."""
    imu = ImuSample(s.time_us, s.gyro_rad_s, s.accel_mps2, s.mag_gauss, s.baro_alt_m,
                    s.baro_pressure_hpa)  # fmt: skip
    gps = None
    if s.gps is not None:
        f = s.gps
        gps = GpsReading(f.time_us, f.fix_type, f.lat_deg, f.lon_deg, f.alt_msl_m,
                         f.vel_ned_mps, f.speed_mps, f.course_deg, f.eph_m, f.epv_m,
                         f.satellites)  # fmt: skip
    sonar = SonarReading(s.time_us, s.sonar_m, 0.02, 4.0) if s.sonar_new else None
    return imu, gps, sonar


# ------------------------------------------------------------------ the whole pipeline
class PipelineFlight:
    """The real simulator and the real companion pipeline with its autopilot; by default
    with the companion's own default estimator (what `quad-companion` flies)."""

    def __init__(self, *, seed: int = 1, profile: str = "modern",
                 estimator: str = DEFAULT_ESTIMATOR,
                 sim_config: VehicleConfig | None = None, params: dict | None = None):  # fmt: skip
        self.vehicle = Vehicle(sim_config or VehicleConfig(seed=seed, gps_profile=profile,
                                                           sensor_profile=profile))  # fmt: skip
        self.autopilot = FlightAutopilot(params=params)
        self.pipeline = Pipeline(PipelineConfig(estimator=estimator, gps_profile=profile,
                                                declination_deg=-2.6),
                                 autopilot=self.autopilot)  # fmt: skip
        self.wall_s = 0.0  # a wall clock the caller controls (ground-station failsafe)
        self.heartbeats = False  # send a GCS heartbeat every simulated second

    @property
    def t(self) -> float:
        return self.vehicle.time_s

    def step(self) -> tuple[float, ...]:
        """One IMU period: the pipeline takes the last sample, the vehicle its pulses."""
        imu, gps, sonar = convert(self.vehicle.last_sample)
        pulses = self.pipeline.step(imu, gps, sonar, wall_time_s=self.wall_s)
        self.vehicle.step(pulses)
        self.wall_s += self.vehicle.dt_imu_s
        return pulses

    def run(self, seconds: float, until=None) -> bool:
        """Step for `seconds` of sensor time (or until `until(self)` is true)."""
        steps = round(seconds * self.vehicle.config.imu_hz)
        for k in range(steps):
            self.step()
            if self.heartbeats and k % 250 == 0:
                self.autopilot.gcs_heartbeat(self.wall_s)
            if until is not None and until(self):
                return True
        return until is None

    def arm_when_ready(self, timeout_s: float = 30.0):
        """Arm as soon as the autopilot accepts (once a second); AssertionError if never."""
        ap = self.autopilot
        result = None
        for _ in range(round(timeout_s)):
            result = ap.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
            if result.accepted:
                return result
            self.run(1.0)
        raise AssertionError(f"not ready to arm after {timeout_s}s: {result}")

    def take_off(self, alt_m: float = 10.0) -> None:
        """Arm, take off to alt_m and wait for the hover in GUIDED."""
        self.arm_when_ready()
        takeoff = (0, 0, 0, 0, 0, 0, alt_m)
        assert self.autopilot.command(mavlink.MAV_CMD_NAV_TAKEOFF, takeoff).accepted
        assert self.run(40.0, until=lambda f: f.autopilot.mode == "guided"), "no take-off"

    def texts(self) -> list[str]:
        return [e.text for e in self.autopilot.drain_events() if e.kind == "text"]

    def distance_from_home_m(self) -> float:
        n, e, _ = self.vehicle.truth.pos_ned_m
        return math.hypot(n, e)

    def copy(self) -> PipelineFlight:
        return copy.deepcopy(self)


# --------------------------------------------------------------- the controller alone
@dataclass(frozen=True, slots=True)
class Attitude:
    """What FlightController.update reads of an attitude estimate."""

    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_rad_s: tuple[float, float, float]


@dataclass
class Trace:
    """One closed-loop flight: truth at each control period, and the controller status."""

    t_s: list[float] = field(default_factory=list)
    pos_ned_m: list[tuple] = field(default_factory=list)
    vel_ned_mps: list[tuple] = field(default_factory=list)
    euler_rad: list[tuple] = field(default_factory=list)
    waypoint_index: list[int] = field(default_factory=list)
    done: list[bool] = field(default_factory=list)
    landed: list[bool] = field(default_factory=list)
    thrust_cmd_n: list[float] = field(default_factory=list)
    hard_landings: int = 0

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "t": np.array(self.t_s),
            "pos": np.array(self.pos_ned_m),
            "vel": np.array(self.vel_ned_mps),
            "euler": np.array(self.euler_rad),
            "index": np.array(self.waypoint_index),
            "done": np.array(self.done),
            "landed": np.array(self.landed),
            "thrust_cmd": np.array(self.thrust_cmd_n),
        }


class ControlLoop:
    """The simulated vehicle flown by companion.control.FlightController at CONTROL_HZ.

    estimator: None feeds truth attitude, else a companion.attitude name (the gyro bias
    is first averaged over GYRO_CAL_S at rest, motors off). altitude: "truth" or "sonar"
    (tilt-corrected range, NaN between readings) or "gps_kf". position: "truth" or
    "gps_kf" (companion.gps_kf, receiver profile gps_kf_profile)."""

    def __init__(
        self,
        config: VehicleConfig,
        *,
        estimator: str | None = None,
        altitude: str = "truth",
        position: str = "truth",
        gps_kf_profile: str | None = None,
        estimator_params: dict | None = None,
    ) -> None:
        self.vehicle = veh = Vehicle(config)
        self.decimation = max(1, round(config.imu_hz / CONTROL_HZ))
        self.controller = FlightController(ts_s=self.decimation / config.imu_hz)
        self.altitude, self.position = altitude, position
        self.dt_s = 1.0 / config.imu_hz
        self.est = self.kf = None
        self.bias = (0.0, 0.0, 0.0)
        self.sonar_offset = 0.0  # the sonar's reading on the ground (its height on the frame)
        self.t_fly = 0.0
        if estimator is not None or altitude == "sonar":
            # At rest, motors off: gyro bias (19.2) and the sonar's reading on the ground.
            n_cal = round(GYRO_CAL_S * config.imu_hz)
            acc = np.zeros(3)
            ranges = []
            for _ in range(n_cal):
                s = veh.step(None)
                acc += s.gyro_rad_s
                if s.sonar_m is not None:
                    ranges.append(s.sonar_m)
            self.bias = tuple(acc / n_cal)
            self.sonar_offset = float(np.mean(ranges)) if ranges else 0.0
            self.t_fly = veh.time_s
        if estimator is not None:
            from dataclasses import fields

            from companion.attitude import ESTIMATORS, make_estimator
            from companion.attitude.settings import CALIBRATED_BIAS_VAR

            # as the companion's start-up after a rest calibration (companion/estimation.py)
            has_bias_var = "initial_bias_var" in {
                f.name for f in fields(ESTIMATORS[estimator].Params)
            }
            startup = {"initial_bias_var": CALIBRATED_BIAS_VAR} if has_bias_var else {}
            self.est = make_estimator(
                estimator,
                declination_rad=math.radians(config.mag_field.declination_deg),
                **{**startup, **(estimator_params or {})},
            )
        if position == "gps_kf" or altitude == "gps_kf":
            from companion.gps_kf import RECEIVERS, GpsKalmanFilter, GpsKfParams

            receiver = RECEIVERS[gps_kf_profile or "seed"]
            self.kf = GpsKalmanFilter(params=GpsKfParams(receiver=receiver))
            self.kf.set_origin(*config.home)
        self.sample = veh.last_sample
        self.pulse: tuple[float, ...] | None = None
        self._sonar_alt = math.nan
        self._last_sonar = 0.0  # the vehicle starts on the ground
        self._k = 0

    @property
    def t_s(self) -> float:
        """Seconds since take-off was allowed (after the rest calibration, if any)."""
        return self.vehicle.time_s - self.t_fly

    def _estimate(self) -> tuple[Attitude, tuple]:
        sample, tr = self.sample, self.vehicle.truth
        if self.est is None:
            return Attitude(*tr.euler_rad, tr.rates_rad_s), tr.quat_wxyz
        gyro = tuple(g - b for g, b in zip(sample.gyro_rad_s, self.bias, strict=True))
        status = self.controller.status
        torque = status.torque_cmd_nm if status else None
        e = self.est.update(gyro, sample.accel_mps2, sample.mag_gauss, dt_s=self.dt_s,
                            motor_input=torque)  # fmt: skip
        return Attitude(e.roll_rad, e.pitch_rad, e.yaw_rad, e.rates_rad_s), e.quat_wxyz

    def _filter(self, quat) -> None:
        kf, sample = self.kf, self.sample
        t_us = sample.time_us
        kf.predict(time_us=t_us, quat_wxyz=quat, accel_body_mps2=sample.accel_mps2)
        if (g := sample.gps) is not None:
            kf.update_gps(
                time_us=g.time_us, fix_type=g.fix_type, lat_deg=g.lat_deg,
                lon_deg=g.lon_deg, alt_msl_m=g.alt_msl_m, speed_mps=g.speed_mps,
                course_deg=g.course_deg, vel_down_mps=g.vel_ned_mps[2], eph_m=g.eph_m,
                epv_m=g.epv_m, satellites=g.satellites,
            )  # fmt: skip
        if sample.sonar_new:
            kf.update_sonar(time_us=t_us, range_m=sample.sonar_m, quat_wxyz=quat)
        kf.update_baro(time_us=t_us, baro_alt_m=sample.baro_alt_m)

    def step(self, script: Callable[[float], object], on_control=None):
        """One IMU period: the estimators take the last sample; every `decimation`-th
        period the controller flies `script(t_s)` and `on_control(truth)` sees the truth
        it flew from; then the vehicle steps. Returns the new sensor sample."""
        sample, tr = self.sample, self.vehicle.truth
        att, quat = self._estimate()
        if self.kf is not None:
            self._filter(quat)
        if sample.sonar_m is not None:
            tilt = math.cos(att.roll_rad) * math.cos(att.pitch_rad)
            self._sonar_alt = sample.sonar_m * tilt - self.sonar_offset
            self._last_sonar = self._sonar_alt
        elif sample.sonar_new and self._last_sonar < 1.0:
            self._sonar_alt = 0.0  # no echo while the last one was low: closer than its 2 cm
        if self._k % self.decimation == 0:
            pos, vel = list(tr.pos_ned_m), list(tr.vel_ned_mps)
            if self.position == "gps_kf":
                pos[:2], vel = list(self.kf.pos_ned_m[:2]), list(self.kf.vel_ned_mps)
            if self.altitude == "sonar":
                pos[2] = -self._sonar_alt  # NaN until the next reading: the observer predicts
                self._sonar_alt = math.nan
            elif self.altitude == "gps_kf":
                pos[2] = float(self.kf.pos_ned_m[2])
            self.pulse = tuple(self.controller.update(att, pos, vel, script(self.t_s)))
            if on_control is not None:
                on_control(tr)
        self._k += 1
        self.sample = self.vehicle.step(self.pulse)
        return self.sample


def closed_loop(
    *,
    config: VehicleConfig,
    script: Callable[[float], object],
    duration_s: float,
    estimator: str | None = None,
    altitude: str = "truth",
    position: str = "truth",
    gps_kf_profile: str | None = None,
    estimator_params: dict | None = None,
) -> Trace:
    """Fly `script(t_s) -> set-point` (t_s from take-off) for duration_s with a
    `ControlLoop` (its arguments) and return the truth at each control period."""
    loop = ControlLoop(
        config,
        estimator=estimator,
        altitude=altitude,
        position=position,
        gps_kf_profile=gps_kf_profile,
        estimator_params=estimator_params,
    )
    trace = Trace()

    def record(tr) -> None:
        status = loop.controller.status
        trace.t_s.append(loop.t_s)
        trace.pos_ned_m.append(tr.pos_ned_m)
        trace.vel_ned_mps.append(tr.vel_ned_mps)
        trace.euler_rad.append(tr.euler_rad)
        trace.waypoint_index.append(status.waypoint_index)
        trace.done.append(status.done)
        trace.landed.append(status.landed)
        trace.thrust_cmd_n.append(status.thrust_cmd_n)

    for _ in range(round(duration_s * config.imu_hz)):
        loop.step(script, record)
    trace.hard_landings = len(loop.vehicle.hard_landings)
    return trace
