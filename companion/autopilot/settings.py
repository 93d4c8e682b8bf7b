"""The parameters in the units the autopilot computes in, converted here and nowhere else.

The parameters keep ArduCopter's names and units on the wire (`state.PARAMS`: cm, cm/s,
mGauss); the autopilot flies in metres, m/s and gauss. Parameters already in SI units
(FENCE_RADIUS m, FENCE_ALT_MAX m, FS_GCS_TIMEOUT s, DISARM_DELAY s, Q_TKOFF_ALT m) and
the switches are read as they are.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

M_PER_CM = 0.01
GAUSS_PER_MGAUSS = 0.001


@dataclass(frozen=True, kw_only=True)
class Settings:
    speed_mps: float  # WPNAV_SPEED
    wp_radius_m: float  # WPNAV_RADIUS
    climb_mps: float  # WPNAV_SPEED_UP
    land_speed_mps: float  # LAND_SPEED
    rtl_alt_m: float  # RTL_ALT
    mag_offset_gauss: tuple[float, float, float]  # COMPASS_OFS_X, _Y, _Z

    @classmethod
    def of(cls, p: Mapping[str, float]) -> Settings:
        return cls(
            speed_mps=p["WPNAV_SPEED"] * M_PER_CM,
            wp_radius_m=p["WPNAV_RADIUS"] * M_PER_CM,
            climb_mps=p["WPNAV_SPEED_UP"] * M_PER_CM,
            land_speed_mps=p["LAND_SPEED"] * M_PER_CM,
            rtl_alt_m=p["RTL_ALT"] * M_PER_CM,
            mag_offset_gauss=tuple(p[f"COMPASS_OFS_{axis}"] * GAUSS_PER_MGAUSS for axis in "XYZ"),
        )
