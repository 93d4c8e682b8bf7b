"""Environment of the simulated vehicle: wind with gusts, Earth's magnetic field, air.

Wind: a steady wind plus gusts from a first-order Gauss-Markov process per axis, the
first-order form of the Dryden turbulence model: gust' = -gust / tau + sigma sqrt(2 / tau)
white noise, discretised exactly over each step. Off by default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, kw_only=True)
class WindConfig:
    steady_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_sigma_mps: float = 0.0  # standard deviation of the gusts per horizontal axis
    gust_tau_s: float = 2.0  # correlation time (Dryden: length scale / airspeed)

    @classmethod
    def parse(cls, spec: str) -> WindConfig:
        """'N,E[,D][:SIGMA[:TAU]]' in m/s, e.g. '5,0' or '3,4:1.5'."""
        try:
            parts = spec.split(":")
            steady = [float(v) for v in parts[0].split(",")]
            if len(steady) == 2:
                steady.append(0.0)
            if len(steady) != 3:
                raise ValueError
            sigma = float(parts[1]) if len(parts) > 1 else 0.0
            tau = float(parts[2]) if len(parts) > 2 else 2.0
        except ValueError:
            raise ValueError(f"wind spec {spec!r}: expected N,E[,D][:SIGMA[:TAU]] in m/s") from None
        if not all(math.isfinite(v) for v in [*steady, sigma, tau]) or sigma < 0 or tau <= 0:
            raise ValueError(f"wind spec {spec!r}: values must be finite, sigma >= 0, tau > 0")
        return cls(steady_ned_mps=tuple(steady), gust_sigma_mps=sigma, gust_tau_s=tau)


class Wind:
    def __init__(self, config: WindConfig, rng: np.random.Generator, dt_s: float) -> None:
        self.config = config
        self._rng = rng
        self._a = math.exp(-dt_s / config.gust_tau_s)
        self._b = config.gust_sigma_mps * math.sqrt(1.0 - self._a * self._a)
        self.gust_ned_mps = [0.0, 0.0, 0.0]
        self.extra_ned_mps = (0.0, 0.0, 0.0)  # a scripted gust (fault switch)

    def step(self) -> tuple[float, float, float]:
        if self._b > 0.0:
            n = self._rng.standard_normal(3)
            g = self.gust_ned_mps
            # vertical gusts at half the horizontal intensity
            g[0] = self._a * g[0] + self._b * n[0]
            g[1] = self._a * g[1] + self._b * n[1]
            g[2] = self._a * g[2] + 0.5 * self._b * n[2]
        s, g, x = self.config.steady_ned_mps, self.gust_ned_mps, self.extra_ned_mps
        return (s[0] + g[0] + x[0], s[1] + g[1] + x[1], s[2] + g[2] + x[2])


@dataclass(frozen=True, kw_only=True)
class MagneticField:
    """Earth's field at home. Defaults: approximately the World Magnetic Model for
    University College Cork in 2026 (total 48.6 uT, inclination 66.6 deg, declination
    -2.6 deg, i.e. west). Configurable for other places."""

    total_gauss: float = 0.486
    inclination_deg: float = 66.6
    declination_deg: float = -2.6

    @property
    def ned_gauss(self) -> tuple[float, float, float]:
        inc, dec = math.radians(self.inclination_deg), math.radians(self.declination_deg)
        h = self.total_gauss * math.cos(inc)
        return (h * math.cos(dec), h * math.sin(dec), self.total_gauss * math.sin(inc))


def isa_pressure_hpa(alt_msl_m: float) -> float:
    """International Standard Atmosphere pressure in the troposphere."""
    return 1013.25 * (1.0 - 2.25577e-5 * alt_msl_m) ** 5.25588


def isa_temperature_c(alt_msl_m: float) -> float:
    return 15.0 - 0.0065 * alt_msl_m
