"""The real profile's sensor effects: a vehicle drawn from the seed, rotor vibration,
range limits, compass interference from the motor currents, rocking on the ground.

Models and equation numbers (V1, V2, C1, M1, S1, R1): docs/SITL.md, "The real profile".
Everything here is drawn from generators the vehicle spawns from its seed, so the same
seed gives the same vehicle and the same flight, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim.sensors import NoiseBank, RealImu

# Rotor phase pattern of the lines: with four rotors at one speed the lines add as
# |sum_i exp(j c_i)|^2 = 4 times one rotor's power, what rotors at slightly different
# speeds give on average (incoherent sum), so an open-loop hover is not a special case.
LINE_PHASES = (0.0, 0.0, 0.0, math.pi)
AXIS_PHASES = (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)


@dataclass(frozen=True)
class VehicleDraw:
    """One vehicle's own imperfections (R1), fixed for its life."""

    gyro_bias_rad_s: tuple[float, float, float]
    accel_bias_mps2: tuple[float, float, float]
    misalignment: tuple[tuple[float, float, float], ...]  # rotation body -> sensor axes
    misalignment_deg: float
    hard_iron_gauss: tuple[float, float, float]
    mag_motor_gauss_per_a: tuple[float, float, float]  # (M1) field per amp of motor current


def rotation(axis: Sequence[float], angle_rad: float) -> tuple[tuple[float, float, float], ...]:
    """Rodrigues' rotation matrix about a unit axis."""
    x, y, z = axis
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    t = 1.0 - c
    return (
        (c + x * x * t, x * y * t - z * s, x * z * t + y * s),
        (y * x * t + z * s, c + y * y * t, y * z * t - x * s),
        (z * x * t - y * s, z * y * t + x * s, c + z * z * t),
    )


def _unit(rng: np.random.Generator) -> tuple[float, float, float]:
    v = rng.standard_normal(3)
    return tuple(float(x) for x in v / np.linalg.norm(v))


def draw_vehicle(real: RealImu, rng: np.random.Generator) -> VehicleDraw:
    """(R1) uniform draws within the documented ranges of RealImu (the compass interference
    per amp log-uniform)."""
    lo, hi = real.gyro_turn_on_bias_deg_s
    mag = rng.uniform(lo, hi, 3) * rng.choice([-1.0, 1.0], 3)
    gyro_bias = tuple(math.radians(float(v)) for v in mag)
    accel_bias = tuple(float(v) for v in rng.uniform(-1, 1, 3) * real.accel_bias_max_mps2)
    angle_deg = float(rng.uniform(0.0, real.misalignment_max_deg))
    rot = rotation(_unit(rng), math.radians(angle_deg))
    hard_iron = tuple(float(v) for v in rng.uniform(-1, 1, 3) * real.hard_iron_max_gauss)
    lo, hi = real.mag_motor_gauss_per_a  # log-uniform: a scale spanning a decade
    size = float(lo * (hi / lo) ** rng.uniform(0.0, 1.0))
    motor = tuple(size * v for v in _unit(rng))
    return VehicleDraw(gyro_bias, accel_bias, rot, angle_deg, hard_iron, motor)


def rotate(m: tuple[tuple[float, float, float], ...], v: Sequence[float]) -> list[float]:
    return [m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2] for r in range(3)]


def clip(v: Sequence[float], limit: float) -> tuple[tuple[float, float, float], bool]:
    """(C1) a reading saturates at the sensor's range."""
    out = tuple(min(limit, max(-limit, x)) for x in v)
    return out, any(abs(x) >= limit for x in v)


class Vibration:
    """(V1) lines at h times each rotor's frequency, amplitude ~ (w_i / w_hover)^2, averaged
    over the sample period as the sensor does; (V2) white broadband ~ mean (w_i / w_hover)^2."""

    def __init__(
        self, real: RealImu, noise: NoiseBank, w_hover_rad_s: float, noise_scale: float = 1.0
    ) -> None:
        self.real = real
        self._noise = noise
        self._w_hover = w_hover_rad_s
        self._scale = noise_scale  # (N) sqrt(imu rate / reference_hz)
        n_h = len(real.accel_line_mps2)
        # cos/sin of each line's phase, per harmonic, rotor and axis
        self._cs = [
            [[(math.cos(c + a), math.sin(c + a)) for a in AXIS_PHASES] for c in LINE_PHASES]
            for _ in range(n_h)
        ]

    def sample(
        self, rotor_rad_s: Sequence[float], angle_rad: Sequence[float], sweep_rad: Sequence[float]
    ) -> tuple[list[float], list[float]]:
        """Vibration (accel m/s^2, gyro rad/s) at the end of a sample period over which
        rotor i turned through sweep_rad[i] to angle_rad[i] (since its start)."""
        r = self.real
        acc = [0.0, 0.0, 0.0]
        gyr = [0.0, 0.0, 0.0]
        mean_s2 = 0.0
        for i in range(4):
            s2 = (rotor_rad_s[i] / self._w_hover) ** 2
            mean_s2 += 0.25 * s2
            if s2 == 0.0:
                continue
            end, sweep = angle_rad[i], sweep_rad[i]
            for h in range(len(r.accel_line_mps2)):
                k = h + 1
                hs = k * sweep
                if hs > 1e-9:
                    # mean of sin(k x) and cos(k x) over the swept angle
                    ms = (math.cos(k * end - hs) - math.cos(k * end)) / hs
                    mc = (math.sin(k * end) - math.sin(k * end - hs)) / hs
                else:
                    ms, mc = math.sin(k * end), math.cos(k * end)
                la, lg = r.accel_line_mps2[h], r.gyro_line_rad_s[h]
                for ax in range(3):
                    cos_c, sin_c = self._cs[h][i][ax]
                    v = s2 * (ms * cos_c + mc * sin_c)  # mean of sin(k x + c)
                    acc[ax] += la[ax] * v
                    gyr[ax] += lg[ax] * v
        n = self._noise.take(6)
        ba, bg = r.accel_broadband_mps2, r.gyro_broadband_rad_s
        k = mean_s2 * self._scale
        for ax in range(3):
            acc[ax] += k * ba[ax] * n[ax]
            gyr[ax] += k * bg[ax] * n[3 + ax]
        return acc, gyr


class Rocking:
    """(S1) the airframe on its legs: roll and pitch as damped oscillators driven by white
    noise, the drive ~ mean (w_i / w_hover)^2 (no motion with the motors stopped)."""

    def __init__(self, real: RealImu, rng: np.random.Generator, dt_s: float) -> None:
        self._rng = rng
        self._dt = dt_s
        self._w0 = 2.0 * math.pi * real.rock_hz
        self._zeta = real.rock_damping
        # Steady-state rate variance of x'' + 2 zeta w0 x' + w0^2 x = q n(t) is
        # q^2 / (4 zeta w0): q from the wanted rate standard deviation.
        self._q = real.rock_rate_rad_s * math.sqrt(4.0 * self._zeta * self._w0)
        self.angle_rad = [0.0, 0.0]
        self.rate_rad_s = [0.0, 0.0]

    def step(self, drive: float) -> None:
        n = self._rng.standard_normal(2).tolist()
        dt, w0, z = self._dt, self._w0, self._zeta
        for k in range(2):
            # semi-implicit Euler, stable for w0 dt < 2
            acc = -2.0 * z * w0 * self.rate_rad_s[k] - w0 * w0 * self.angle_rad[k]
            self.rate_rad_s[k] += acc * dt + drive * self._q * math.sqrt(dt) * n[k]
            self.angle_rad[k] += self.rate_rad_s[k] * dt
