"""Sensor models and their two profiles.

"seed" reproduces the report's hardware and the figures it measured (ADXL345, ITG-3200,
HMC5883L, HC-SR04, PMB-648; 19.2, 19.4, 19.5, 23.1, 23.2). "modern" is a documented
present-day set (an ICM-42688-class IMU, a BMM150-class magnetometer, a BMP388-class
barometer and a u-blox M8/M9-class GNSS receiver).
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

IMU_PROFILES = {p.name: p for p in (SEED_IMU, MODERN_IMU)}
GPS_PROFILES = {p.name: p for p in (SEED_GPS, MODERN_GPS)}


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
