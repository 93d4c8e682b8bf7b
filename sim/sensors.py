"""Sensor models and their two profiles.

"seed" reproduces the report's hardware and the figures it measured (ADXL345, ITG-3200,
HMC5883L, HC-SR04, PMB-648; 19.2, 19.4, 19.5, 23.1, 23.2). "modern" is a documented
present-day set (an ICM-42688-class IMU, a BMM150-class magnetometer, a BMP388-class
barometer and a u-blox M8/M9-class GNSS receiver). "real" is that set as a real vehicle
carries it (docs/SITL.md, "The real profile"): rotor-driven vibration fitted to a real PX4
hover, turn-on biases, range limits, motor interference on the compass, a late GPS whose
accuracy changes, and a vehicle drawn from the seed (sim/realism.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GYRO_LSB_PER_DEG_S = 14.375  # ITG-3200 scale factor


def _lsb_to_rad_s(lsb: float) -> float:
    return math.radians(lsb / GYRO_LSB_PER_DEG_S)


@dataclass(frozen=True, kw_only=True)
class ImuProfile:
    name: str
    accel_noise_mps2: tuple[float, float, float]  # white noise standard deviation
    accel_bias_mps2: tuple[float, float, float]
    accel_vibration_mps2: float  # per motor at hover speed, before the sensor averages; ~w^2
    gyro_noise_rad_s: tuple[float, float, float]
    gyro_bias_rad_s: tuple[float, float, float]
    gyro_bias_walk_rad_s_sqrt_s: float  # slow bias drift (random walk)
    mag_noise_gauss: float
    mag_hard_iron_gauss: tuple[float, float, float]
    baro_noise_m: float
    sonar_noise_m: float
    sonar_min_m: float = 0.02  # HC-SR04 range limits
    sonar_max_m: float = 4.0
    sonar_max_tilt_deg: float = 15.0  # half the HC-SR04's 30 degree measuring cone
    sonar_height_landed_m: float = 0.10  # the sonar sits this far above the ground when landed
    real: RealImu | None = None  # the real profile's effects (None: seed, modern)


@dataclass(frozen=True, kw_only=True)
class RealImu:
    """What the real profile adds; amplitudes at the hover rotor speed. Model and fit:
    docs/SITL.md, "The real profile"; the fitted figures come from
    `python bench/sim_realism.py --fit` on the hover of quadrotor_local.ulg."""

    # (V1) rotor lines: per harmonic h = 1, 2 and body axis x, y, z, the amplitude of one
    # rotor's line before the sensor averages, scaled by (w_i / w_hover)^2
    accel_line_mps2: tuple[tuple[float, float, float], ...]
    gyro_line_rad_s: tuple[tuple[float, float, float], ...]
    # (V2) broadband vibration: white, standard deviation per sample at hover, ~ mean w^2
    accel_broadband_mps2: tuple[float, float, float]
    gyro_broadband_rad_s: tuple[float, float, float]
    # (N) the white noise and V2 are per sample at this IMU rate (the log's); at another
    # rate they scale by sqrt(rate / reference_hz), as averaging a flat spectrum does
    reference_hz: float
    # drawn per vehicle from the seed (sim/realism.py), uniform in these ranges
    gyro_turn_on_bias_deg_s: tuple[float, float]  # |bias| per axis, random sign
    accel_bias_max_mps2: float  # per axis, +-
    misalignment_max_deg: float  # IMU mounting: a rotation about a random axis
    hard_iron_max_gauss: float  # per axis, +-
    # (M1) |field per amp of the motors' current|, log-uniform, random direction; the
    # current ~ w^3
    mag_motor_gauss_per_a: tuple[float, float]
    # (C1) range limits: readings saturate here (ICM-42688-P at +-16 g, +-2000 deg/s)
    accel_range_mps2: float
    gyro_range_rad_s: float
    # (S1) start-up: the motors idle on the ground until the flight stack first arms, at
    # this fraction of the hover rotor speed, and the airframe rocks on its legs (a damped
    # oscillator driven by white noise)
    idle_rotor_fraction: float
    rock_rate_rad_s: float  # standard deviation of the rocking rate per tilt axis at hover
    rock_hz: float
    rock_damping: float


SEED_IMU = ImuProfile(
    name="seed",
    # (19.4): tilt-angle variances 2.710e-4 and 1.980e-4 rad^2 at rest; g * sigma_angle
    # gives the specific-force noise of the two horizontal axes, z taken as their mean.
    accel_noise_mps2=(9.81 * math.sqrt(2.710e-4), 9.81 * math.sqrt(1.980e-4), 0.15),
    # ADXL345 zero-g offset class (the report's (19.1) is in raw counts of another scale)
    accel_bias_mps2=(0.20, -0.15, 0.30),
    # 6.4: with the motors on, vibration dominates the accelerometer noise
    accel_vibration_mps2=1.4,
    # (19.5): gyro variances 1.264e-6, 2.221e-6, 0.757e-6 (rad/s)^2
    gyro_noise_rad_s=(math.sqrt(1.264e-6), math.sqrt(2.221e-6), math.sqrt(0.757e-6)),
    # (19.2): -34.163, 20.156, -88.66 LSB at 14.375 LSB per deg/s
    gyro_bias_rad_s=(_lsb_to_rad_s(-34.163), _lsb_to_rad_s(20.156), _lsb_to_rad_s(-88.66)),
    gyro_bias_walk_rad_s_sqrt_s=2e-5,
    mag_noise_gauss=0.004,  # HMC5883L, about 2 mG resolution at 1.3 Ga range
    mag_hard_iron_gauss=(0.06, -0.04, 0.09),
    baro_noise_m=0.5,
    sonar_noise_m=0.01,
)

MODERN_IMU = ImuProfile(
    name="modern",
    accel_noise_mps2=(0.012, 0.012, 0.015),  # 70 ug/sqrt(Hz) over a 125 Hz band
    accel_bias_mps2=(0.04, -0.03, 0.05),
    accel_vibration_mps2=0.45,  # soft-mounted flight controller
    gyro_noise_rad_s=(5.5e-4, 5.5e-4, 5.5e-4),  # 2.8 mdps/sqrt(Hz) over 125 Hz
    gyro_bias_rad_s=(math.radians(0.3), math.radians(-0.2), math.radians(0.25)),
    gyro_bias_walk_rad_s_sqrt_s=5e-6,
    mag_noise_gauss=0.002,
    mag_hard_iron_gauss=(0.02, -0.015, 0.03),
    baro_noise_m=0.1,
    sonar_noise_m=0.005,
)


@dataclass(frozen=True, kw_only=True)
class GpsProfile:
    name: str
    rate_hz: float
    # per-axis white noise (north, east, down) and a time-correlated (first-order
    # Gauss-Markov) component; the fix error is their sum
    pos_white_m: tuple[float, float, float]
    pos_corr_m: tuple[float, float, float]
    pos_corr_tau_s: float
    vel_noise_mps: tuple[float, float, float]
    satellites: int
    # the real profile (zero/None: seed, modern): fixes report the state of delay_s ago,
    # delay_s drawn per vehicle uniform in delay_range_s, and the sky's conditions change:
    # a factor c (log c a Gauss-Markov process) scales the errors and the accuracies reported
    delay_range_s: tuple[float, float] | None = None
    conditions_sigma: float = 0.0  # standard deviation of log c
    conditions_tau_s: float = 60.0


SEED_GPS = GpsProfile(
    name="seed",
    rate_hz=1.0,  # PMB-648
    # (23.1), (23.2): position variance 132.58 m^2 (north) and 159.48 m^2 (east),
    # velocity 0.0301 and 0.0617 (m/s)^2, treated as white as the report's filter
    # design does; vertical taken 1.5 times the horizontal, as receivers specify.
    pos_white_m=(math.sqrt(132.58), math.sqrt(159.48), 1.5 * math.sqrt(146.0)),
    pos_corr_m=(0.0, 0.0, 0.0),
    pos_corr_tau_s=1.0,
    vel_noise_mps=(math.sqrt(0.0301), math.sqrt(0.0617), 0.25),
    satellites=7,
)

MODERN_GPS = GpsProfile(
    name="modern",
    rate_hz=10.0,
    # about 1.5 m horizontal (1-sigma, both axes together): 0.7 m correlated over 20 s
    # plus 0.8 m white per axis; vertical about twice that
    pos_white_m=(0.8, 0.8, 1.5),
    pos_corr_m=(0.7, 0.7, 1.5),
    pos_corr_tau_s=20.0,
    vel_noise_mps=(0.05, 0.05, 0.08),
    satellites=16,
)

REAL_IMU = ImuProfile(
    name="real",
    # white noise: the standard deviations of quadrotor_local.ulg's quiet start (0.6-4.8 s:
    # armed, outputs at their minimum, no throttle; the log has no disarmed rest),
    # sensor_combined at 222 Hz (bench/sim_realism.py --fit), rounded
    accel_noise_mps2=(0.016, 0.018, 0.018),
    accel_bias_mps2=(0.0, 0.0, 0.0),  # drawn per vehicle (RealImu)
    accel_vibration_mps2=0.0,  # replaced by RealImu's lines and broadband
    gyro_noise_rad_s=(math.radians(0.16), math.radians(0.20), math.radians(0.19)),
    gyro_bias_rad_s=(0.0, 0.0, 0.0),  # drawn per vehicle (RealImu)
    # bias random walk: 0.1 deg/s of wander over 100 s, more than a filter can ignore
    gyro_bias_walk_rad_s_sqrt_s=math.radians(0.01),
    mag_noise_gauss=0.002,
    mag_hard_iron_gauss=(0.0, 0.0, 0.0),  # drawn per vehicle (RealImu)
    baro_noise_m=0.1,
    sonar_noise_m=0.005,
    real=RealImu(
        # fitted by bench/sim_realism.py --fit to the log's hover (docs/SITL.md)
        accel_line_mps2=((0.35, 0.34, 0.36), (0.93, 0.36, 1.53)),
        gyro_line_rad_s=((0.0033, 0.0058, 0.0021), (0.0053, 0.0058, 0.0026)),
        accel_broadband_mps2=(0.142, 0.167, 0.190),
        gyro_broadband_rad_s=(0.0017, 0.0030, 0.0),
        reference_hz=222.4,
        gyro_turn_on_bias_deg_s=(1.0, 5.0),
        accel_bias_max_mps2=0.15,
        misalignment_max_deg=1.0,
        hard_iron_max_gauss=0.15,
        # 0.5-4.5 mG/A: from a compass well away from the power leads (3 % of the field
        # at full throttle) to the compass PX4 flew with in quadrotor_local.ulg (4.5 mG/A,
        # bench/sim_realism.py), which at our full-throttle 32.6 A is 0.147 gauss, 30 % of
        # the field at Cork: ArduPilot's limit of an acceptable compassmot interference.
        # At 20 A of hover current: 0.01-0.09 gauss
        mag_motor_gauss_per_a=(0.0005, 0.0045),
        accel_range_mps2=16.0 * 9.80665,
        gyro_range_rad_s=math.radians(2000.0),
        # PX4's armed idle, PWM_MAIN_MIN 1100 us on a 1000-2000 us ESC: 10 % throttle,
        # where its hover is at 55-70 % (the log's 1554-1698 us), and an ESC's speed is
        # about proportional to its throttle: 0.10 / 0.66 of the hover speed. (Not the
        # report's w = K_w D at its 0.9 ms minimum: 53 % of hover, 28 % of the weight.)
        idle_rotor_fraction=0.15,
        rock_rate_rad_s=math.radians(0.2),
        rock_hz=3.0,
        rock_damping=0.2,
    ),
)

REAL_GPS = GpsProfile(
    name="real",
    rate_hz=10.0,
    # the modern receiver's errors, scaled by the conditions factor c (mean about 1.1)
    pos_white_m=(0.8, 0.8, 1.5),
    pos_corr_m=(0.7, 0.7, 1.5),
    pos_corr_tau_s=20.0,
    # velocity: 0.1 m/s per horizontal axis (u-blox M8/M9 datasheets: 0.05 m/s in open
    # sky; a vehicle with vibration and multipath does worse), 0.15 m/s down
    vel_noise_mps=(0.10, 0.10, 0.15),
    satellites=14,
    delay_range_s=(0.10, 0.20),
    conditions_sigma=0.3,
    conditions_tau_s=60.0,
)

IMU_PROFILES = {p.name: p for p in (SEED_IMU, MODERN_IMU, REAL_IMU)}
GPS_PROFILES = {p.name: p for p in (SEED_GPS, MODERN_GPS, REAL_GPS)}


class NoiseBank:
    """Standard normal draws from a seeded generator, taken in blocks for speed.

    Each sensor owns one bank (spawned from the run's seed), so adding a sensor or
    changing one sensor's rate does not change the noise of the others.
    """

    def __init__(self, rng: np.random.Generator, block: int = 8192) -> None:
        self._rng = rng
        self._block = block
        self._buf: list[float] = []
        self._i = 0

    def take(self, n: int) -> list[float]:
        if self._i + n > len(self._buf):
            self._buf = self._rng.standard_normal(self._block).tolist()
            self._i = 0
        out = self._buf[self._i : self._i + n]
        self._i += n
        return out
