"""Flight data sets: the simulated vehicle flown by the companion's controller on truth.

    from sitl.flights import fly
    f = fly(sensor_profile="seed", gps_profile="seed", seed=0, manoeuvre="survey",
            duration_s=60.0, imu_hz=250.0, wind=None)

The controller (companion.control.FlightController at 50 Hz, i.e. every round(imu_hz /
50) IMU samples, in a `sitl.closed_loop.ControlLoop`) is fed the simulator's truth, so
the flight does not depend on any estimator: this is a data set for estimator and
GPS-filter benchmarks (bench/estimators.py, bench/gps_kf.py; bench/flights.py prints
one flight's summary). Manoeuvres:

- "hover": take off to 3 m (inside the sonar's range) and hold over home;
- "survey": take off to 10 m, fly a lawn-mower pattern of 40 m legs at 5 m/s facing the
  direction of travel (90 degree turns), land at the last waypoint when done;
- "aggressive": take off to 10 m, then repeat: roll steps to +-25 deg, pitch steps to
  +-25 deg, yaw turns through +-180 deg (altitude held), and a return to home.

Every array is sampled at the IMU rate (N samples), except the gps_* arrays, which hold
one row per fix. The command arrays hold what the motors were given during the period
that ends at each sample (zero-order hold of the 50 Hz controller output).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.control import (
    AttitudeSetpoint,
    FlightController,
    Mission,
    PositionSetpoint,
    Waypoint,
)
from sim.environment import WindConfig
from sim.vehicle import Faults, VehicleConfig
from sitl.closed_loop import ControlLoop

MANOEUVRES = ("hover", "survey", "aggressive")


@dataclass(frozen=True)
class FlightData:
    """One simulated flight. Frames and units: docs/ARCHITECTURE.md."""

    manoeuvre: str
    seed: int
    sensor_profile: str
    gps_profile: str
    imu_hz: float
    control_ts_s: float
    home: tuple[float, float, float]  # lat_deg, lon_deg, alt_msl_m of the NED origin
    mag_ned_gauss: tuple[float, float, float]  # true Earth field at home
    # sensors, at the IMU rate
    t_s: np.ndarray  # (N,)
    gyro_rad_s: np.ndarray  # (N, 3)
    accel_mps2: np.ndarray  # (N, 3) specific force, body FRD
    mag_gauss: np.ndarray  # (N, 3)
    baro_alt_m: np.ndarray  # (N,) altitude MSL from the barometer
    sonar_m: np.ndarray  # (N,) slant range, NaN when no new reading (20 Hz) or out of range
    # GPS, one row per fix
    gps_t_s: np.ndarray  # (M,)
    gps_lat_deg: np.ndarray
    gps_lon_deg: np.ndarray
    gps_alt_m: np.ndarray  # MSL
    gps_vel_ned_mps: np.ndarray  # (M, 3)
    gps_fix_type: np.ndarray  # (M,) 3 = 3D fix, 1 = none
    gps_eph_m: np.ndarray
    gps_epv_m: np.ndarray
    # truth, at the IMU rate
    quat_wxyz: np.ndarray  # (N, 4) body -> NED
    euler_rad: np.ndarray  # (N, 3) roll, pitch, yaw
    rates_rad_s: np.ndarray  # (N, 3) body
    pos_ned_m: np.ndarray  # (N, 3)
    vel_ned_mps: np.ndarray  # (N, 3)
    accel_ned_mps2: np.ndarray  # (N, 3) kinematic acceleration (0 on the ground)
    gyro_bias_rad_s: np.ndarray  # (N, 3) the simulator's gyro bias
    on_ground: np.ndarray  # (N,) bool
    # commands, at the IMU rate (held over each control period)
    pulse_ms: np.ndarray  # (N, 4) motors 1-4
    thrust_cmd_n: np.ndarray  # (N,) before the mixer
    torque_cmd_nm: np.ndarray  # (N, 3) body torques before the mixer: the static Kalman
    # filter's motor_input (companion/attitude/static_kf.py)
    events: tuple[tuple[float, str], ...]
    hard_landings: int

    @property
    def motor_input(self) -> np.ndarray:
        """Alias of torque_cmd_nm: what companion.attitude's static KF takes."""
        return self.torque_cmd_nm


def _wind_config(wind) -> WindConfig | None:
    if wind is None or isinstance(wind, WindConfig):
        return wind
    if isinstance(wind, str):
        return WindConfig.parse(wind)
    steady = tuple(float(v) for v in wind)
    if len(steady) == 2:
        steady = (*steady, 0.0)
    if len(steady) != 3:
        raise ValueError(f"wind must be a WindConfig, 'N,E[,D]' or 2/3 numbers, got {wind!r}")
    return WindConfig(steady_ned_mps=steady)


class _Script:
    """The set-point for each moment of a manoeuvre."""

    def __init__(self, manoeuvre: str) -> None:
        self.manoeuvre = manoeuvre
        self.phase = "takeoff"
        self.phase_t0 = 0.0
        self.alt_m = 3.0 if manoeuvre == "hover" else 10.0
        self.takeoff = PositionSetpoint(north_m=0.0, east_m=0.0, alt_m=self.alt_m)
        legs = [(40.0, 0.0), (40.0, 15.0), (0.0, 15.0), (0.0, 30.0), (40.0, 30.0)]
        self.survey = Mission(
            waypoints=tuple(
                Waypoint(north_m=n, east_m=e, alt_m=self.alt_m, speed_mps=5.0) for n, e in legs
            ),
            yaw_mode="travel",
        )
        self.land = PositionSetpoint(north_m=40.0, east_m=30.0, alt_m=0.0)
        d = math.radians
        steps = [(25, 0, 0), (0, 0, 0), (-25, 0, 0), (0, 0, 0)]
        steps += [(0, 25, 0), (0, 0, 0), (0, -25, 0), (0, 0, 0)]
        self.attitude_steps = [(d(r), d(p), d(y), 1.0) for r, p, y in steps]
        for yaw in (90, 180, -90, 0, -90, 180, 90, 0):
            self.attitude_steps.append((0.0, 0.0, d(yaw), 2.2))
        self.home = PositionSetpoint(north_m=0.0, east_m=0.0, alt_m=self.alt_m, yaw_rad=0.0)

    def setpoint(self, t_s: float, fc: FlightController, alt_m: float):
        if self.phase == "takeoff":
            if self.manoeuvre == "hover" or alt_m < self.alt_m - 0.5:
                return self.takeoff
            self.phase, self.phase_t0 = ("survey" if self.manoeuvre == "survey" else "steps"), t_s
        if self.phase == "survey":
            if fc.status is not None and fc.status.mode == "mission" and fc.status.done:
                self.phase = "land"
            else:
                return self.survey
        if self.phase == "land":
            return self.land
        # aggressive: attitude steps, then back home for 6 s, repeated
        t = t_s - self.phase_t0
        for roll, pitch, yaw, hold_s in self.attitude_steps:
            if t < hold_s:
                return AttitudeSetpoint(roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw,
                                        alt_m=self.alt_m)  # fmt: skip
            t -= hold_s
        if t < 6.0:
            return self.home
        self.phase_t0 = t_s
        return self.setpoint(t_s, fc, alt_m)


def fly(
    *,
    sensor_profile: str = "seed",
    gps_profile: str = "seed",
    seed: int = 0,
    manoeuvre: str = "survey",
    duration_s: float = 60.0,
    imu_hz: float = 250.0,
    wind=None,
    faults: Faults | None = None,
) -> FlightData:
    """Fly one manoeuvre with truth feedback and return every sensor, truth and command.

    wind: None, a sim WindConfig, a string 'N,E[,D][:SIGMA[:TAU]]' or 2/3 numbers (steady
    NED wind, m/s). faults: the simulator's Faults (GPS loss, gusts, ...)."""
    if manoeuvre not in MANOEUVRES:
        raise ValueError(f"manoeuvre must be one of {MANOEUVRES}, got {manoeuvre!r}")
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s must be positive, got {duration_s!r}")
    cfg = VehicleConfig(
        seed=seed,
        sensor_profile=sensor_profile,
        gps_profile=gps_profile,
        imu_hz=imu_hz,
        wind=_wind_config(wind),
        faults=faults or Faults(),
    )
    loop = ControlLoop(cfg)  # truth feedback: no rest calibration, t_s is the sim's time
    fc = loop.controller

    def setpoint(t_s: float):
        return script.setpoint(t_s, fc, -loop.vehicle.truth.pos_ned_m[2])

    script = _Script(manoeuvre)
    n = int(round(duration_s * imu_hz))
    cols: dict[str, list] = {k: [] for k in (
        "t", "gyro", "accel", "mag", "baro", "sonar", "quat", "euler", "rates", "pos", "vel",
        "acc", "bias", "ground", "pulse", "thrust", "torque",
    )}  # fmt: skip
    gps_rows: list[tuple] = []
    for _ in range(n):
        s = loop.step(setpoint)
        tr = loop.vehicle.truth
        pulse = loop.pulse
        thrust, torque = fc.status.thrust_cmd_n, fc.status.torque_cmd_nm
        cols["t"].append(tr.time_s)
        cols["gyro"].append(s.gyro_rad_s)
        cols["accel"].append(s.accel_mps2)
        cols["mag"].append(s.mag_gauss)
        cols["baro"].append(s.baro_alt_m)
        cols["sonar"].append(math.nan if s.sonar_m is None else s.sonar_m)
        cols["quat"].append(tr.quat_wxyz)
        cols["euler"].append(tr.euler_rad)
        cols["rates"].append(tr.rates_rad_s)
        cols["pos"].append(tr.pos_ned_m)
        cols["vel"].append(tr.vel_ned_mps)
        cols["acc"].append(tr.accel_ned_mps2)
        cols["bias"].append(tr.gyro_bias_rad_s)
        cols["ground"].append(tr.on_ground)
        cols["pulse"].append(pulse)
        cols["thrust"].append(thrust)
        cols["torque"].append(torque)
        if s.gps is not None:
            g = s.gps
            gps_rows.append((g.time_us * 1e-6, g.lat_deg, g.lon_deg, g.alt_msl_m,
                             *g.vel_ned_mps, g.fix_type, g.eph_m, g.epv_m))  # fmt: skip
    a = {k: np.array(v, dtype=bool if k == "ground" else float) for k, v in cols.items()}
    g = np.array(gps_rows, dtype=float).reshape(-1, 10)
    return FlightData(
        manoeuvre=manoeuvre,
        seed=seed,
        sensor_profile=sensor_profile,
        gps_profile=gps_profile,
        imu_hz=imu_hz,
        control_ts_s=loop.decimation / imu_hz,
        home=cfg.home,
        mag_ned_gauss=cfg.mag_field.ned_gauss,
        t_s=a["t"],
        gyro_rad_s=a["gyro"],
        accel_mps2=a["accel"],
        mag_gauss=a["mag"],
        baro_alt_m=a["baro"],
        sonar_m=a["sonar"],
        gps_t_s=g[:, 0],
        gps_lat_deg=g[:, 1],
        gps_lon_deg=g[:, 2],
        gps_alt_m=g[:, 3],
        gps_vel_ned_mps=g[:, 4:7],
        gps_fix_type=g[:, 7].astype(int),
        gps_eph_m=g[:, 8],
        gps_epv_m=g[:, 9],
        quat_wxyz=a["quat"],
        euler_rad=a["euler"],
        rates_rad_s=a["rates"],
        pos_ned_m=a["pos"],
        vel_ned_mps=a["vel"],
        accel_ned_mps2=a["acc"],
        gyro_bias_rad_s=a["bias"],
        on_ground=a["ground"],
        pulse_ms=a["pulse"],
        thrust_cmd_n=a["thrust"],
        torque_cmd_nm=a["torque"],
        events=tuple(loop.vehicle.events),
        hard_landings=len(loop.vehicle.hard_landings),
    )


def summary(f: FlightData) -> dict:
    """A few figures that say what the flight was."""
    tilt = np.degrees(np.arccos(np.cos(f.euler_rad[:, 0]) * np.cos(f.euler_rad[:, 1])))
    speed = np.hypot(f.vel_ned_mps[:, 0], f.vel_ned_mps[:, 1])
    step = np.diff(f.pos_ned_m[:, :2], axis=0)
    return {
        "manoeuvre": f.manoeuvre,
        "seed": f.seed,
        "duration_s": float(f.t_s[-1]),
        "samples": len(f.t_s),
        "gps_fixes": len(f.gps_t_s),
        "max_alt_m": float(-f.pos_ned_m[:, 2].min()),
        "max_tilt_deg": float(tilt.max()),
        "max_speed_mps": float(speed.max()),
        "path_length_m": float(np.hypot(step[:, 0], step[:, 1]).sum()),
        "yaw_span_deg": float(np.degrees(np.ptp(np.unwrap(f.euler_rad[:, 2])))),
        "airborne_s": float((~f.on_ground).sum() / f.imu_hz),
        "hard_landings": f.hard_landings,
    }
