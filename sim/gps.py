"""The GPS receiver model: true NED position and velocity -> a fix in lat/lon/alt.

Position error = white noise + a first-order Gauss-Markov (time-correlated) part per
axis, as set by the profile (sim/sensors.py). Velocity error is white. The fix is
converted with the simulator's own geodesy.

The real profile (docs/SITL.md, "The real profile"): (G2) a conditions factor c with
log c a first-order Gauss-Markov process (one step per fix) scales every error, and the
accuracies the receiver reports (eph, epv, speed accuracy) are c times the nominal ones:
they change with the sky as a receiver's do. The delay (G1) is the vehicle's: the fix is
given the state of some time ago (sim/vehicle.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from sim.geodesy import NedOrigin
from sim.sensors import GpsProfile, NoiseBank


@dataclass(frozen=True, slots=True)
class GpsFix:
    time_us: int
    fix_type: int  # 3 = 3D fix, 1 = no fix
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_mps: tuple[float, float, float]
    speed_mps: float
    course_deg: float
    eph_m: float
    epv_m: float
    satellites: int
    speed_acc_mps: float = 0.0  # reported horizontal speed accuracy, 1 sigma


class GpsReceiver:
    def __init__(
        self, profile: GpsProfile, noise: NoiseBank, origin: NedOrigin, *, noise_on: bool = True
    ):
        self.profile = profile
        self._noise = noise
        self._origin = origin
        self._noise_on = noise_on
        self._corr = [0.0, 0.0, 0.0]
        dt = 1.0 / profile.rate_hz
        self._a = math.exp(-dt / profile.pos_corr_tau_s)
        self._b = math.sqrt(1.0 - self._a * self._a)
        g = profile
        self.eph_m = math.hypot(
            math.hypot(g.pos_white_m[0], g.pos_corr_m[0]),
            math.hypot(g.pos_white_m[1], g.pos_corr_m[1]),
        )
        self.epv_m = math.hypot(g.pos_white_m[2], g.pos_corr_m[2])
        self.speed_acc_mps = math.hypot(g.vel_noise_mps[0], g.vel_noise_mps[1])
        self.conditions = 1.0  # c of (G2); stays 1 for the seed and modern receivers
        self._log_c = 0.0
        if g.conditions_sigma > 0.0 and noise_on:
            self._c_a = math.exp(-dt / g.conditions_tau_s)
            self._c_b = g.conditions_sigma * math.sqrt(1.0 - self._c_a * self._c_a)
            self._log_c = g.conditions_sigma * self._noise.take(1)[0]  # stationary start
            self.conditions = math.exp(self._log_c)

    def _advance_conditions(self) -> None:
        g = self.profile
        if g.conditions_sigma > 0.0 and self._noise_on:
            self._log_c = self._c_a * self._log_c + self._c_b * self._noise.take(1)[0]
            self.conditions = math.exp(self._log_c)

    def error_ned_m(self) -> list[float]:
        """Advance the error process by one fix period and return the position error."""
        g = self.profile
        n = self._noise.take(6)
        out = []
        for k in range(3):
            self._corr[k] = self._a * self._corr[k] + g.pos_corr_m[k] * self._b * n[3 + k]
            out.append(self._corr[k] + g.pos_white_m[k] * n[k])
        if self.conditions != 1.0:
            out = [self.conditions * e for e in out]
        return out

    def measure(
        self,
        time_us: int,
        pos_ned_m: Sequence[float],
        vel_ned_mps: Sequence[float],
        *,
        lost: bool = False,
        offset_ned_m: Sequence[float] | None = None,
    ) -> GpsFix:
        g = self.profile
        pos, vel = list(pos_ned_m), list(vel_ned_mps)
        if self._noise_on:
            self._advance_conditions()
            err = self.error_ned_m()
            nv = self._noise.take(3)
            c = self.conditions
            pos = [p + e for p, e in zip(pos, err, strict=True)]
            vel = [v + c * s * n for v, s, n in zip(vel, g.vel_noise_mps, nv, strict=True)]
        if offset_ned_m is not None:
            pos = [p + o for p, o in zip(pos, offset_ned_m, strict=True)]
        lat, lon, alt = self._origin.ned_to_geodetic(*pos)
        # (3.24), signs as docs/SEED_NOTES.md fixes (3.26): course = atan2(v_E, v_N)
        course = math.degrees(math.atan2(vel[1], vel[0])) % 360.0
        return GpsFix(
            time_us=time_us,
            fix_type=1 if lost else 3,
            lat_deg=lat,
            lon_deg=lon,
            alt_msl_m=alt,
            vel_ned_mps=tuple(vel),
            speed_mps=math.hypot(vel[0], vel[1]),
            course_deg=course,
            eph_m=self.conditions * self.eph_m,
            epv_m=self.conditions * self.epv_m,
            satellites=3 if lost else max(5, min(24, round(g.satellites / self.conditions))),
            speed_acc_mps=self.conditions * self.speed_acc_mps,
        )
