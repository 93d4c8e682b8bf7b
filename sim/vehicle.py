"""The simulated quad-rotor: physics, ground, wind, faults and sensors, in process.

`Vehicle.step(pulse_ms)` holds four pulse widths for one IMU period, integrates the
physics in fixed RK4 sub-steps and returns the sensor sample at the new time. The
MAVLink process (`sim/link.py`) and the benchmarks both drive this class.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from sim import dynamics
from sim.dynamics import I_POS, I_QUAT, I_RATE, I_ROTOR, I_VEL, Forces
from sim.environment import MagneticField, Wind, WindConfig, isa_pressure_hpa, isa_temperature_c
from sim.geodesy import NedOrigin
from sim.gps import GpsFix, GpsReceiver
from sim.params import G_MPS2, VehicleParams
from sim.realism import Rocking, Vibration, clip, draw_vehicle, rotate
from sim.sensors import GPS_PROFILES, IMU_PROFILES, GpsProfile, ImuProfile, NoiseBank

HOME_UCC = (51.8935, -8.4920, 20.0)  # University College Cork campus
HARD_LANDING_MPS = 1.5  # vertical speed at touch-down above which a landing is "hard"
# Ground contact (issue 17: a crashed vehicle skated 745 m on frictionless ground)
GROUND_FRICTION = 0.8  # Coulomb coefficient of the legs on grass (dimensionless)
CRASH_MPS = 5.0  # a touch-down faster than this is a crash
CRASH_TILT_DEG = 60.0  # touching the ground tilted beyond this is a crash (rotors strike)
SONAR_HZ = 20.0
ROTOR_PHASE0_RAD = (0.0, 1.3, 2.6, 3.9)


@dataclass(frozen=True)
class Window:
    """A fault switch active for start_s <= t < end_s (simulated time)."""

    start_s: float
    end_s: float

    @classmethod
    def parse(cls, spec: str) -> Window:
        """'START:END' in simulated seconds."""
        try:
            a, b = (float(v) for v in spec.split(":"))
        except ValueError:
            raise ValueError(f"window {spec!r}: expected START:END in seconds") from None
        if not (math.isfinite(a) and math.isfinite(b)) or b <= a or a < 0:
            raise ValueError(f"window {spec!r}: need 0 <= START < END")
        return cls(a, b)

    def active(self, t_s: float) -> bool:
        return self.start_s <= t_s < self.end_s


@dataclass(frozen=True, kw_only=True)
class Faults:
    gps_loss: tuple[Window, ...] = ()
    sensor_freeze: tuple[Window, ...] = ()
    gps_glitch: tuple[Window, ...] = ()  # position jumps by gps_glitch_ned_m in the window
    gps_glitch_ned_m: tuple[float, float, float] = (50.0, 0.0, 0.0)
    gust: tuple[Window, ...] = ()  # an extra wind of gust_ned_mps in the window
    gust_ned_mps: tuple[float, float, float] = (0.0, 5.0, 0.0)


@dataclass(frozen=True, kw_only=True)
class VehicleConfig:
    seed: int = 0
    sensor_profile: str = "seed"
    gps_profile: str = "seed"
    imu_hz: float = 250.0
    physics_hz: float = 500.0  # rounded up to a whole number of sub-steps per IMU sample
    home: tuple[float, float, float] = HOME_UCC  # lat_deg, lon_deg, ground alt_msl_m
    initial_yaw_deg: float = 0.0
    initial_altitude_m: float = 0.0  # > 0: start in the air with the rotors at hover speed
    wind: WindConfig | None = None
    mag_field: MagneticField = field(default_factory=MagneticField)
    faults: Faults = field(default_factory=Faults)
    params: VehicleParams = field(default_factory=VehicleParams)
    noise: bool = True  # False: ideal sensors (no noise, bias or vibration)
    startup_idle: bool = True  # real profile: the motors idle on the ground until first armed

    def __post_init__(self) -> None:
        if self.sensor_profile not in IMU_PROFILES:
            raise ValueError(f"sensor profile {self.sensor_profile!r}: one of {list(IMU_PROFILES)}")
        if self.gps_profile not in GPS_PROFILES:
            raise ValueError(f"GPS profile {self.gps_profile!r}: one of {list(GPS_PROFILES)}")
        if not 10.0 <= self.imu_hz <= 2000.0:
            raise ValueError(f"imu_hz {self.imu_hz} outside 10..2000")
        if self.physics_hz < 400.0:
            raise ValueError(f"physics_hz {self.physics_hz} below 400")


@dataclass(frozen=True, slots=True)
class SensorSample:
    time_us: int
    gyro_rad_s: tuple[float, float, float]
    accel_mps2: tuple[float, float, float]
    mag_gauss: tuple[float, float, float]
    baro_pressure_hpa: float
    baro_alt_m: float
    temperature_c: float
    sonar_m: float | None  # None: no new reading or out of range
    gps: GpsFix | None  # a new fix only on the steps where one arrives
    sonar_new: bool = False


@dataclass(frozen=True, slots=True)
class TruthState:
    time_s: float
    pos_ned_m: tuple[float, float, float]
    vel_ned_mps: tuple[float, float, float]
    accel_ned_mps2: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float]
    rates_rad_s: tuple[float, float, float]
    euler_rad: tuple[float, float, float]
    rotor_rad_s: tuple[float, float, float, float]
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    on_ground: bool
    wind_ned_mps: tuple[float, float, float]
    gyro_bias_rad_s: tuple[float, float, float]


class Vehicle:
    def __init__(self, config: VehicleConfig | None = None) -> None:
        self.config = config = config or VehicleConfig()
        self.params = config.params
        self.imu: ImuProfile = IMU_PROFILES[config.sensor_profile]
        self.gps_profile: GpsProfile = GPS_PROFILES[config.gps_profile]
        self.origin = NedOrigin(*config.home)
        self.substeps = max(1, math.ceil(config.physics_hz / config.imu_hz - 1e-9))
        self.dt_imu_s = 1.0 / config.imu_hz
        self.dt_phys_s = self.dt_imu_s / self.substeps
        # The first seven streams are those of the seed and modern profiles (spawning more
        # children does not change them); the real profile's own effects draw from the rest.
        seeds = np.random.SeedSequence(config.seed).spawn(11)
        gens = [np.random.default_rng(s) for s in seeds]
        self._n_accel, self._n_gyro, self._n_mag, self._n_baro = (NoiseBank(g) for g in gens[:4])
        self._n_sonar = NoiseBank(gens[4])
        self._gps_rng = gens[5]
        self._wind = Wind(config.wind or WindConfig(), gens[6], self.dt_imu_s)
        self._mag_ned = config.mag_field.ned_gauss
        self._w_hover = self.params.hover_pulse_ms * self.params.motor_gain_rad_s_per_ms
        real = self.imu.real if config.noise else None
        self.draw = draw_vehicle(real, gens[7]) if real is not None else None
        self._real_gens = gens[8:10]
        self.noise_scale = math.sqrt(config.imu_hz / real.reference_hz) if real else 1.0  # (N)
        g = self.gps_profile
        self.gps_delay_s = 0.0
        if g.delay_range_s is not None and config.noise:
            self.gps_delay_s = float(gens[10].uniform(*g.delay_range_s))
        # (G1) the fix holds the state of gps_delay_s ago, to the IMU step
        self._gps_delay_steps = round(self.gps_delay_s / self.dt_imu_s)
        self.reset()

    # -- state -------------------------------------------------------------------
    def reset(self) -> None:
        cfg = self.config
        self.state = dynamics.initial_state(math.radians(cfg.initial_yaw_deg))
        self.step_count = 0
        self.on_ground = cfg.initial_altitude_m <= 0.0
        if not self.on_ground:
            self.state[I_POS + 2] = -cfg.initial_altitude_m
            w_hover = self.params.hover_pulse_ms * self.params.motor_gain_rad_s_per_ms
            self.state[I_ROTOR : I_ROTOR + 4] = [w_hover] * 4
        self.hard_landings: list[tuple[float, float]] = []  # (time_s, vertical speed m/s)
        self.crashed_at_s: float | None = None  # a crashed vehicle stays where it crashed
        self._crash_state: np.ndarray | None = None
        self._touching = self.on_ground  # in contact with the ground (resting or not)
        self.events: list[tuple[float, str]] = []
        self._wind_now = (0.0, 0.0, 0.0)
        self._accel_ned = (0.0, 0.0, 0.0)
        self._rotor_phase = list(ROTOR_PHASE0_RAD)
        self._rotor_sweep = [0.0, 0.0, 0.0, 0.0]
        self._gyro_bias = list(self.imu.gyro_bias_rad_s) if self.config.noise else [0.0] * 3
        self.clip_counts = {"accel": 0, "gyro": 0}  # samples with an axis at its range
        self._armed_once = False
        self._vibration = self._rocking = None
        if self.draw is not None:
            self._gyro_bias = list(self.draw.gyro_bias_rad_s)
            self._vibration = Vibration(
                self.imu.real, NoiseBank(self._real_gens[0]), self._w_hover, self.noise_scale
            )
            self._rocking = Rocking(self.imu.real, self._real_gens[1], self.dt_imu_s)
        self._gps_history: deque = deque(maxlen=self._gps_delay_steps + 1)
        self.gps_receiver = GpsReceiver(
            self.gps_profile, NoiseBank(self._gps_rng), self.origin, noise_on=self.config.noise
        )
        self._next_gps_s = 0.0
        self._next_sonar_s = 0.0
        self._frozen: SensorSample | None = None
        self.last_sample = self._sample()

    @property
    def time_s(self) -> float:
        return self.step_count * self.dt_imu_s

    @property
    def hover_pulse_ms(self) -> float:
        return self.params.hover_pulse_ms

    @property
    def motor_current_a(self) -> float:
        """(M1) The motors' battery current: I_hover mean_i (w_i / w_hover)^3, the shaft
        power ~ w^3 drawn at a constant battery voltage."""
        rotors = self.state[I_ROTOR : I_ROTOR + 4]
        load = sum((w / self._w_hover) ** 3 for w in rotors) / 4.0
        return self.params.hover_current_a * load

    def step(self, pulse_ms: Sequence[float] | None) -> SensorSample:
        """Hold `pulse_ms` (four widths, ms; None = motors stopped) for one IMU period."""
        p = self.params
        idling = (
            pulse_ms is None
            and self._rocking is not None
            and self.config.startup_idle
            and not self._armed_once
            and self.on_ground
        )
        if pulse_ms is not None:
            self._armed_once = True
        if idling:  # (S1) the ESCs' idle before the first arming, below the pulse map
            cmd = (self.imu.real.idle_rotor_fraction * self._w_hover,) * 4
        elif pulse_ms is None:
            cmd = (0.0, 0.0, 0.0, 0.0)
        else:
            if len(pulse_ms) != 4 or not all(math.isfinite(v) for v in pulse_ms):
                raise ValueError(f"pulse_ms must be four finite numbers, got {pulse_ms!r}")
            lo, hi, k_w = p.pulse_min_ms, p.pulse_max_ms, p.motor_gain_rad_s_per_ms
            cmd = tuple(k_w * min(hi, max(lo, v)) for v in pulse_ms)
        t = self.time_s
        wind = self._wind.step()
        faults = self.config.faults
        if any(w.active(t) for w in faults.gust):
            gx = faults.gust_ned_mps
            wind = (wind[0] + gx[0], wind[1] + gx[1], wind[2] + gx[2])
        self._wind_now = wind
        forces = Forces(rotor_cmd_rad_s=cmd, wind_ned_mps=wind)
        if self._rocking is not None:
            rotors = self.state[I_ROTOR : I_ROTOR + 4]
            drive = sum((w / self._w_hover) ** 2 for w in rotors) / 4.0 if self.on_ground else 0.0
            self._rocking.step(drive)
        for _ in range(self.substeps):
            self.state = dynamics.rk4_step(self.state, forces, p, self.dt_phys_s)
            self._ground_contact()
        d = dynamics.derivative(self.state, forces, p)
        self._accel_ned = (0.0, 0.0, 0.0) if self.on_ground else tuple(d[I_VEL : I_VEL + 3])
        for i in range(4):
            sweep = self.state[I_ROTOR + i] * self.dt_imu_s  # rotor angle over the period
            self._rotor_sweep[i] = sweep
            self._rotor_phase[i] = (self._rotor_phase[i] + sweep) % (2 * math.pi)
        self.step_count += 1
        self.last_sample = self._sample()
        return self.last_sample

    def _ground_contact(self) -> None:
        """The ground is the plane down = 0 through home. The vehicle rests on it (no
        falling through, no bounce); touching down faster than HARD_LANDING_MPS is
        recorded as a hard landing, faster than CRASH_MPS or tilted beyond
        CRASH_TILT_DEG as a crash, after which the vehicle stays where it crashed.
        Pressed on the ground with the motors running, it meets Coulomb friction."""
        s = self.state
        if self._crash_state is not None:
            s[:I_ROTOR] = self._crash_state[:I_ROTOR]  # rotors spin on, nothing moves
            return
        if s[I_POS + 2] < 0.0:
            if self.on_ground:
                self.on_ground = False
                self.events.append((self.time_s, "lift-off"))
            self._touching = False
            return
        vd = s[I_VEL + 2]
        q = s[I_QUAT : I_QUAT + 4]
        up = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2])  # cos(tilt): body z against NED z
        if not self._touching:
            self._touching = True
            if vd > HARD_LANDING_MPS:
                self.hard_landings.append((self.time_s, vd))
                self.events.append((self.time_s, f"HARD LANDING at {vd:.2f} m/s"))
            else:
                self.events.append((self.time_s, f"touch-down at {vd:.2f} m/s"))
        s[I_POS + 2] = 0.0
        if vd > CRASH_MPS or up < math.cos(math.radians(CRASH_TILT_DEG)):
            self._crash(vd, up)
            return
        k_t = self.params.thrust_coeff_n_per_rad2s2
        thrust = k_t * sum(w * w for w in s[I_ROTOR : I_ROTOR + 4])
        if thrust <= self.params.mass_kg * G_MPS2:
            # Resting on the legs: level, still, heading kept.
            self.on_ground = True
            _, _, yaw = dynamics.quat_to_euler(*s[I_QUAT : I_QUAT + 4])
            s[I_QUAT : I_QUAT + 4] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
            s[I_VEL : I_VEL + 3] = [0.0, 0.0, 0.0]
            s[I_RATE : I_RATE + 3] = [0.0, 0.0, 0.0]
            if self._rocking is not None:
                self._rock(yaw)
        else:
            s[I_VEL + 2] = min(vd, 0.0)
            # Coulomb friction: normal force N = m g - T cos(tilt) when pressed down,
            # a deceleration of mu N / m against the horizontal velocity, never past 0.
            normal_n = self.params.mass_kg * G_MPS2 - thrust * up
            speed = math.hypot(s[I_VEL], s[I_VEL + 1])
            if normal_n > 0.0 and speed > 0.0:
                dv = GROUND_FRICTION * normal_n / self.params.mass_kg * self.dt_phys_s
                scale = max(0.0, speed - dv) / speed
                s[I_VEL] *= scale
                s[I_VEL + 1] *= scale

    def _crash(self, vd: float, up: float) -> None:
        tilt_deg = math.degrees(math.acos(max(-1.0, min(1.0, up))))
        self.crashed_at_s = self.time_s
        self.events.append((self.time_s, f"CRASH at {vd:.2f} m/s, tilted {tilt_deg:.0f} deg"))
        s = self.state
        s[I_VEL : I_VEL + 3] = [0.0, 0.0, 0.0]
        s[I_RATE : I_RATE + 3] = [0.0, 0.0, 0.0]
        self.on_ground = True
        self._crash_state = s.copy()

    def _rock(self, yaw: float) -> None:
        """(S1) on its legs the airframe rocks: heading yaw, then the rocking roll and pitch."""
        (roll, pitch), (p, q) = self._rocking.angle_rad, self._rocking.rate_rad_s
        cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
        cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
        cr, sr = math.cos(roll / 2), math.sin(roll / 2)
        s = self.state
        s[I_QUAT : I_QUAT + 4] = [
            cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
        ]
        s[I_RATE : I_RATE + 2] = [p, q]

    # -- truth -------------------------------------------------------------------
    @property
    def truth(self) -> TruthState:
        s = self.state
        q = tuple(s[I_QUAT : I_QUAT + 4])
        pos = tuple(s[I_POS : I_POS + 3])
        lat, lon, alt = self.origin.ned_to_geodetic(*pos)
        return TruthState(
            time_s=self.time_s,
            pos_ned_m=pos,
            vel_ned_mps=tuple(s[I_VEL : I_VEL + 3]),
            accel_ned_mps2=self._accel_ned,
            quat_wxyz=q,
            rates_rad_s=tuple(s[I_RATE : I_RATE + 3]),
            euler_rad=dynamics.quat_to_euler(*q),
            rotor_rad_s=tuple(s[I_ROTOR : I_ROTOR + 4]),
            lat_deg=lat,
            lon_deg=lon,
            alt_msl_m=alt,
            on_ground=self.on_ground,
            wind_ned_mps=self._wind_now,
            gyro_bias_rad_s=tuple(self._gyro_bias),
        )

    # -- sensors -----------------------------------------------------------------
    def _sample(self) -> SensorSample:
        t = self.time_s
        time_us = round(t * 1e6)
        gps = self._gps(t, time_us)
        sonar, sonar_new = self._sonar(t)
        faults = self.config.faults
        if any(w.active(t) for w in faults.sensor_freeze) and self._frozen is not None:
            f = self._frozen
            return SensorSample(
                time_us, f.gyro_rad_s, f.accel_mps2, f.mag_gauss, f.baro_pressure_hpa,
                f.baro_alt_m, f.temperature_c, sonar, gps, sonar_new,
            )  # fmt: skip
        imu, noisy = self.imu, self.config.noise
        s = self.state
        q = tuple(s[I_QUAT : I_QUAT + 4])
        # Accelerometer (3.15): specific force a - g in body, plus bias, noise, vibration.
        a = self._accel_ned
        f_body = dynamics.ned_to_body(q, (a[0], a[1], a[2] - G_MPS2))
        gyro = list(s[I_RATE : I_RATE + 3])
        mag = list(dynamics.ned_to_body(q, self._mag_ned))
        if noisy and self.draw is not None:
            accel, gyro, mag = self._real_imu(f_body, gyro, mag)
            baro_noise = imu.baro_noise_m * self._n_baro.take(1)[0]
        elif noisy:
            na, ng, nm = self._n_accel.take(3), self._n_gyro.take(6), self._n_mag.take(3)
            w_hover = self.params.hover_pulse_ms * self.params.motor_gain_rad_s_per_ms
            vib = 0.0
            vib_z = 0.0
            for i in range(4):
                # The sensor averages over its sample period (its internal low-pass): the
                # mean of sin over the rotor angle swept since the last sample. Without it,
                # a rotor frequency near a multiple of the sample rate aliases to a bias.
                amp = imu.accel_vibration_mps2 * (s[I_ROTOR + i] / w_hover) ** 2
                end, sweep = self._rotor_phase[i], self._rotor_sweep[i]
                if sweep > 1e-6:
                    amp /= sweep
                    vib += amp * (math.cos(end - sweep) - math.cos(end))
                    vib_z += 0.5 * amp * (math.sin(end) - math.sin(end - sweep))
                else:
                    vib += amp * math.sin(end)
                    vib_z += 0.5 * amp * math.cos(end)
            accel = tuple(
                f_body[k] + imu.accel_bias_mps2[k] + imu.accel_noise_mps2[k] * na[k]
                for k in range(3)
            )
            accel = (accel[0] + vib, accel[1] - 0.7 * vib, accel[2] + vib_z)
            walk = imu.gyro_bias_walk_rad_s_sqrt_s * math.sqrt(self.dt_imu_s)
            for k in range(3):
                self._gyro_bias[k] += walk * ng[3 + k]
            gyro = tuple(
                gyro[k] + self._gyro_bias[k] + imu.gyro_noise_rad_s[k] * ng[k] for k in range(3)
            )
            mag = tuple(
                mag[k] + imu.mag_hard_iron_gauss[k] + imu.mag_noise_gauss * nm[k] for k in range(3)
            )
            baro_noise = imu.baro_noise_m * self._n_baro.take(1)[0]
        else:
            accel, gyro, mag, baro_noise = f_body, tuple(gyro), tuple(mag), 0.0
        alt_msl = self.config.home[2] - s[I_POS + 2]
        sample = SensorSample(
            time_us, gyro, accel, mag, isa_pressure_hpa(alt_msl + baro_noise),
            alt_msl + baro_noise, isa_temperature_c(alt_msl), sonar, gps, sonar_new,
        )  # fmt: skip
        self._frozen = sample
        return sample

    def _real_imu(self, f_body, rate, mag_body):
        """The real profile's IMU and compass (docs/SITL.md, "The real profile")."""
        imu, real, d = self.imu, self.imu.real, self.draw
        na, ng, nm = self._n_accel.take(3), self._n_gyro.take(6), self._n_mag.take(3)
        rotors = self.state[I_ROTOR : I_ROTOR + 4]
        angles = [
            (a - a0) % (2 * math.pi)
            for a, a0 in zip(self._rotor_phase, ROTOR_PHASE0_RAD, strict=True)
        ]
        vib_a, vib_g = self._vibration.sample(rotors, angles, self._rotor_sweep)
        f_s, w_s = rotate(d.misalignment, f_body), rotate(d.misalignment, rate)  # (R1)
        walk = imu.gyro_bias_walk_rad_s_sqrt_s * math.sqrt(self.dt_imu_s)
        for k in range(3):
            self._gyro_bias[k] += walk * ng[3 + k]
        c = self.noise_scale
        accel = [f_s[k] + d.accel_bias_mps2[k] + c * imu.accel_noise_mps2[k] * na[k] + vib_a[k]
                 for k in range(3)]  # fmt: skip
        gyro = [w_s[k] + self._gyro_bias[k] + c * imu.gyro_noise_rad_s[k] * ng[k] + vib_g[k]
                for k in range(3)]  # fmt: skip
        accel, clipped_a = clip(accel, real.accel_range_mps2)  # (C1)
        gyro, clipped_g = clip(gyro, real.gyro_range_rad_s)
        self.clip_counts["accel"] += clipped_a
        self.clip_counts["gyro"] += clipped_g
        # (M1) the field of the motors' current, b = k I (ArduPilot's COMPASS_MOT model)
        amps = self.motor_current_a
        mag = tuple(mag_body[k] + d.hard_iron_gauss[k] + amps * d.mag_motor_gauss_per_a[k]
                    + imu.mag_noise_gauss * nm[k] for k in range(3))  # fmt: skip
        return accel, gyro, mag

    def _sonar(self, t: float) -> tuple[float | None, bool]:
        if t + 1e-9 < self._next_sonar_s:
            return None, False
        self._next_sonar_s += 1.0 / SONAR_HZ
        imu = self.imu
        roll, pitch, _ = dynamics.quat_to_euler(*self.state[I_QUAT : I_QUAT + 4])
        cos_tilt = math.cos(roll) * math.cos(pitch)
        height = -self.state[I_POS + 2] + imu.sonar_height_landed_m
        if cos_tilt < math.cos(math.radians(imu.sonar_max_tilt_deg)):
            return None, True
        # The beam runs along body z: slant range = height / (cos(roll) cos(pitch)).
        rng_m = height / cos_tilt
        if self.config.noise:
            rng_m += imu.sonar_noise_m * self._n_sonar.take(1)[0]
        if not imu.sonar_min_m <= rng_m <= imu.sonar_max_m:
            return None, True
        return rng_m, True

    def _gps(self, t: float, time_us: int) -> GpsFix | None:
        if self._gps_delay_steps:
            self._gps_history.append((self.state[I_POS : I_POS + 3], self.state[I_VEL : I_VEL + 3]))
        if t + 1e-9 < self._next_gps_s:
            return None
        self._next_gps_s += 1.0 / self.gps_profile.rate_hz
        faults = self.config.faults
        pos, vel = self._gps_history[0] if self._gps_delay_steps else (
            self.state[I_POS : I_POS + 3], self.state[I_VEL : I_VEL + 3])  # fmt: skip
        return self.gps_receiver.measure(
            time_us,
            pos,
            vel,
            lost=any(w.active(t) for w in faults.gps_loss),
            offset_ned_m=faults.gps_glitch_ned_m
            if any(w.active(t) for w in faults.gps_glitch)
            else None,
        )
