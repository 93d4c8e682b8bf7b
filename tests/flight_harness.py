"""The real simulator and the real companion pipeline, stepped together in process.

For tests of the autopilot's logic (modes, commands, failsafes) that need a flying
vehicle but not the MAVLink links, which other tests cover over UDP.
"""

from __future__ import annotations

import copy
import math

from companion.autopilot import FlightAutopilot
from companion.pipeline import Pipeline, PipelineConfig
from companion.vehicle_link import GpsReading, ImuSample, SonarReading
from sim.vehicle import Vehicle, VehicleConfig


def convert(s) -> tuple[ImuSample, GpsReading | None, SonarReading | None]:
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


class Flight:
    def __init__(self, *, seed: int = 1, profile: str = "modern", estimator: str = "cf1",
                 sim_config: VehicleConfig | None = None, params: dict | None = None):  # fmt: skip
        self.vehicle = Vehicle(sim_config or VehicleConfig(seed=seed, gps_profile=profile,
                                                           sensor_profile=profile))  # fmt: skip
        self.autopilot = FlightAutopilot(params=params)
        self.pipeline = Pipeline(PipelineConfig(estimator=estimator, gps_profile=profile,
                                                declination_deg=-2.6),
                                 autopilot=self.autopilot)  # fmt: skip
        self.wall_s = 0.0  # a wall clock the test controls (ground-station failsafe)
        self.heartbeats = False  # send a GCS heartbeat every simulated second

    @property
    def t(self) -> float:
        return self.vehicle.time_s

    def run(self, seconds: float, until=None) -> bool:
        """Step for `seconds` of sensor time (or until `until(self)` is true)."""
        steps = round(seconds * self.vehicle.config.imu_hz)
        for k in range(steps):
            imu, gps, sonar = convert(self.vehicle.last_sample)
            pulses = self.pipeline.step(imu, gps, sonar, wall_time_s=self.wall_s)
            self.vehicle.step(pulses)
            self.wall_s += self.vehicle.dt_imu_s
            if self.heartbeats and k % 250 == 0:
                self.autopilot.gcs_heartbeat(self.wall_s)
            if until is not None and until(self):
                return True
        return until is None

    def arm_when_ready(self, timeout_s: float = 30.0):
        ap = self.autopilot
        result = None
        for _ in range(round(timeout_s)):
            result = ap.command(400, (1.0,))
            if result.accepted:
                return result
            self.run(1.0)
        raise AssertionError(f"not ready to arm after {timeout_s}s: {result}")

    def take_off(self, alt_m: float = 10.0) -> None:
        self.arm_when_ready()
        assert self.autopilot.command(22, (0, 0, 0, 0, 0, 0, alt_m)).accepted
        assert self.run(40.0, until=lambda f: f.autopilot.s.mode == "guided"), "no take-off"

    def texts(self) -> list[str]:
        return [e.text for e in self.autopilot.drain_events() if e.kind == "text"]

    def distance_from_home_m(self) -> float:
        n, e, _ = self.vehicle.truth.pos_ned_m
        return math.hypot(n, e)

    def copy(self) -> Flight:
        return copy.deepcopy(self)
