"""The simulator's own WGS-84 conversion from true NED to latitude, longitude, altitude.

Deliberately separate from `core/geodesy.py`: the simulator is the independent
check on the companion, so the two must not share code. Tested against pyproj/pymap3d.
"""

from __future__ import annotations

import math

A_M = 6378137.0  # WGS-84 semi-major axis (3.22)
F = 1.0 / 298.257223563  # WGS-84 flattening
E2 = F * (2.0 - F)  # first eccentricity squared


def _check_lat_lon(lat_deg: float, lon_deg: float) -> None:
    if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)) or abs(lat_deg) > 90.0:
        raise ValueError(f"invalid latitude/longitude: {lat_deg}, {lon_deg}")


def geodetic_to_ecef(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    """(3.22): N = a / sqrt(1 - e^2 sin^2 phi), x = (N + h) cos phi cos lambda, ..."""
    _check_lat_lon(lat_deg, lon_deg)
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    sin_lat = math.sin(lat)
    n_m = A_M / math.sqrt(1.0 - E2 * sin_lat * sin_lat)
    return (
        (n_m + alt_m) * math.cos(lat) * math.cos(lon),
        (n_m + alt_m) * math.cos(lat) * math.sin(lon),
        (n_m * (1.0 - E2) + alt_m) * sin_lat,
    )


def ecef_to_geodetic(x_m: float, y_m: float, z_m: float) -> tuple[float, float, float]:
    """Inverse of (3.22) by fixed-point iteration on latitude, to 1e-14 rad."""
    lon = math.atan2(y_m, x_m)
    p = math.hypot(x_m, y_m)
    lat = math.atan2(z_m, p * (1.0 - E2))
    for _ in range(20):
        sin_lat = math.sin(lat)
        n_m = A_M / math.sqrt(1.0 - E2 * sin_lat * sin_lat)
        # tan(lat) = (z + e^2 N sin(lat)) / p, iterated
        new_lat = math.atan2(z_m + E2 * n_m * sin_lat, p)
        done = abs(new_lat - lat) < 1e-14
        lat = new_lat
        if done:
            break
    sin_lat = math.sin(lat)
    n_m = A_M / math.sqrt(1.0 - E2 * sin_lat * sin_lat)
    # stable at every latitude (no division by cos or sin of the latitude)
    alt = p * math.cos(lat) + (z_m + E2 * n_m * sin_lat) * sin_lat - n_m
    return math.degrees(lat), math.degrees(lon), alt


class NedOrigin:
    """A fixed local NED frame about a geodetic origin (home)."""

    def __init__(self, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        self.lat_deg, self.lon_deg, self.alt_m = lat_deg, lon_deg, alt_m
        self._ecef0 = geodetic_to_ecef(lat_deg, lon_deg, alt_m)
        lat, lon = math.radians(lat_deg), math.radians(lon_deg)
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        # (3.23), rows North, East, Down (docs/SEED_NOTES.md: the report labels them y, x, z)
        self._r = (
            (-sl * co, -sl * so, cl),
            (-so, co, 0.0),
            (-cl * co, -cl * so, -sl),
        )

    def ned_to_geodetic(self, n_m: float, e_m: float, d_m: float) -> tuple[float, float, float]:
        r = self._r
        x0, y0, z0 = self._ecef0
        # ECEF offset = R^T [n, e, d]
        dx = r[0][0] * n_m + r[1][0] * e_m + r[2][0] * d_m
        dy = r[0][1] * n_m + r[1][1] * e_m + r[2][1] * d_m
        dz = r[0][2] * n_m + r[1][2] * e_m + r[2][2] * d_m
        return ecef_to_geodetic(x0 + dx, y0 + dy, z0 + dz)

    def geodetic_to_ned(self, lat_deg: float, lon_deg: float, alt_m: float):
        x, y, z = geodetic_to_ecef(lat_deg, lon_deg, alt_m)
        x0, y0, z0 = self._ecef0
        d = (x - x0, y - y0, z - z0)
        return tuple(sum(ri * di for ri, di in zip(row, d, strict=True)) for row in self._r)
