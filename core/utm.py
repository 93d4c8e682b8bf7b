"""Transverse Mercator and UTM by Krueger's series to order n^6 (report 21.2, 21.3-21.8).

Follows C. F. F. Karney (2011), "Transverse Mercator with an accuracy of a few
nanometers", J. Geodesy 85: the forward series, its inverse, and the point scale and
meridian convergence of its section 4. The report's (21.3) stops at n^3 and has typing errors
(docs/SEED_NOTES.md): alpha_1 ends + 5/16 n^3 (not 5/(16 n^3)), beta_2 = n^2/48 + n^3/15 (not
1/48 + n^3/48); (21.6) needs cos^2(lambda - lambda_0), not cos^2(lambda). The inverse
solves the conformal latitude for the geodetic one by Newton's method (as Karney
does) rather than by the report's delta series, which is less accurate.

Accuracy: within a UTM zone (|lambda - lambda_0| <= 3 degrees, and further) the series is
good to a few nanometres; tests/unit/test_geodesy.py checks agreement with pyproj (PROJ's
exact algorithm) to 1 mm on thousands of random points, and the round trip.

Angles in degrees at the API. Arrays are accepted everywhere (zone and hemisphere then
per point).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.geodesy import WGS84_A_M, WGS84_E2, WGS84_F, _finite, _latitude

UTM_K0 = 0.9996
UTM_FALSE_EASTING_M = 500_000.0
UTM_FALSE_NORTHING_SOUTH_M = 10_000_000.0
UTM_MIN_LAT_DEG = -80.0
UTM_MAX_LAT_DEG = 84.0

_N = WGS84_F / (2.0 - WGS84_F)  # third flattening n (21.3)
_E = np.sqrt(WGS84_E2)  # eccentricity; note 2 sqrt(n) / (1 + n) = e in (21.4)
# Rectifying radius A (21.3), to n^6 (Karney 2011).
_RECTIFYING_RADIUS_M = WGS84_A_M / (1.0 + _N) * (1.0 + _N**2 / 4.0 + _N**4 / 64.0 + _N**6 / 256.0)


def _series(coefficients: list[list[float]]) -> np.ndarray:
    """Evaluate rows of polynomial coefficients (n^1 .. n^6) at the WGS-84 n."""
    powers = _N ** np.arange(1, 7)
    return np.array([float(np.dot(row, powers)) for row in coefficients])


# alpha_j (forward), Karney (2011); the report's (21.3) to n^3 with its typos fixed.
_ALPHA = _series(
    [
        [1 / 2, -2 / 3, 5 / 16, 41 / 180, -127 / 288, 7891 / 37800],
        [0, 13 / 48, -3 / 5, 557 / 1440, 281 / 630, -1983433 / 1935360],
        [0, 0, 61 / 240, -103 / 140, 15061 / 26880, 167603 / 181440],
        [0, 0, 0, 49561 / 161280, -179 / 168, 6601661 / 7257600],
        [0, 0, 0, 0, 34729 / 80640, -3418889 / 1995840],
        [0, 0, 0, 0, 0, 212378941 / 319334400],
    ]
)
# beta_j (inverse), Karney (2011).
_BETA = _series(
    [
        [1 / 2, -2 / 3, 37 / 96, -1 / 360, -81 / 512, 96199 / 604800],
        [0, 1 / 48, 1 / 15, -437 / 1440, 46 / 105, -1118711 / 3870720],
        [0, 0, 17 / 480, -37 / 840, -209 / 4480, 5569 / 90720],
        [0, 0, 0, 4397 / 161280, -11 / 504, -830251 / 7257600],
        [0, 0, 0, 0, 4583 / 161280, -108847 / 3991680],
        [0, 0, 0, 0, 0, 20648693 / 638668800],
    ]
)
_J2 = 2.0 * np.arange(1, 7)  # 2j, j = 1..6


@dataclass(frozen=True)
class TmPoint:
    """A Transverse Mercator point: easting/northing without false origin offsets.

    ``convergence_deg`` is the meridian convergence gamma, the bearing of grid north
    measured clockwise from true north; ``scale`` the point scale k (k0 on the central
    meridian).
    """

    x_m: float | np.ndarray
    y_m: float | np.ndarray
    convergence_deg: float | np.ndarray
    scale: float | np.ndarray


@dataclass(frozen=True)
class UtmPoint:
    """A UTM point: zone 1..60, hemisphere, easting and northing with false offsets."""

    easting_m: float | np.ndarray
    northing_m: float | np.ndarray
    zone: int | np.ndarray
    northern: bool | np.ndarray
    convergence_deg: float | np.ndarray
    scale: float | np.ndarray


def _out(a):
    return float(a) if np.ndim(a) == 0 else a


def _conformal_tau(tau: np.ndarray) -> np.ndarray:
    """tau' = tan(conformal latitude) from tau = tan(phi): report (21.4), as Karney writes it."""
    sigma = np.sinh(_E * np.arctanh(_E * tau / np.hypot(1.0, tau)))
    return tau * np.hypot(1.0, sigma) - sigma * np.hypot(1.0, tau)


def _tau_from_conformal(tau_prime: np.ndarray) -> np.ndarray:
    """Invert _conformal_tau by Newton's method as in Karney (2011)."""
    tau = tau_prime / (1.0 - WGS84_E2)  # a start within 1e-3 relative
    for _ in range(8):
        tau_prime_i = _conformal_tau(tau)
        slope = (
            (1.0 - WGS84_E2)
            * np.hypot(1.0, tau_prime_i)
            * np.hypot(1.0, tau)
            / (1.0 + (1.0 - WGS84_E2) * tau * tau)
        )  # d tau' / d tau
        step = (tau_prime - tau_prime_i) / slope
        tau = tau + step
        if np.all(np.abs(step) <= 1e-14 * np.maximum(1.0, np.abs(tau))):
            break
    return tau


def geodetic2tm(lat_deg, lon_deg, lon0_deg, k0: float = UTM_K0) -> TmPoint:
    """Geodetic -> Transverse Mercator about the central meridian ``lon0_deg``.

    x is east of the central meridian, y north of the equator, both scaled by k0 (21.7),
    (21.8); no false easting or northing.
    """
    lat = np.radians(_latitude("lat_deg", lat_deg))
    lon = _finite("lon_deg", lon_deg)
    lon0 = _finite("lon0_deg", lon0_deg)
    if not (np.isfinite(k0) and k0 > 0.0):
        raise ValueError(f"k0 must be a positive scale factor, got {k0}")
    dlon = np.radians(np.mod(lon - lon0 + 180.0, 360.0) - 180.0)  # lambda - lambda_0
    if np.any(np.abs(dlon) >= np.pi / 2.0):
        raise ValueError(
            "geodetic2tm: points 90 degrees or more from the central meridian are outside "
            f"the projection, got lon_deg - lon0_deg = {np.degrees(np.abs(dlon)).max()}"
        )
    tau = np.tan(lat)
    tau_prime = _conformal_tau(tau)  # (21.4)
    cos_dlon, sin_dlon = np.cos(dlon), np.sin(dlon)
    xi_p = np.arctan2(tau_prime, cos_dlon)  # xi' (21.5)
    eta_p = np.arcsinh(sin_dlon / np.hypot(tau_prime, cos_dlon))  # eta' (21.6) fixed
    j2 = _J2.reshape((-1,) + (1,) * np.ndim(xi_p))
    alpha = _ALPHA.reshape(j2.shape)
    sin_xi, cos_xi = np.sin(j2 * xi_p), np.cos(j2 * xi_p)
    sinh_eta, cosh_eta = np.sinh(j2 * eta_p), np.cosh(j2 * eta_p)
    xi = xi_p + np.sum(alpha * sin_xi * cosh_eta, axis=0)  # (21.8) series
    eta = eta_p + np.sum(alpha * cos_xi * sinh_eta, axis=0)  # (21.7) series
    x_m = k0 * _RECTIFYING_RADIUS_M * eta  # (21.7)
    y_m = k0 * _RECTIFYING_RADIUS_M * xi  # (21.8)
    # Point scale and convergence (Karney 2011, section 4): spherical part times series part.
    p_prime = 1.0 + np.sum(j2 * alpha * cos_xi * cosh_eta, axis=0)
    q_prime = np.sum(j2 * alpha * sin_xi * sinh_eta, axis=0)
    gamma_sphere = np.arctan2(tau_prime * sin_dlon, np.hypot(1.0, tau_prime) * cos_dlon)
    gamma = gamma_sphere + np.arctan2(q_prime, p_prime)
    k_sphere = (
        np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
        * np.hypot(1.0, tau)
        / np.hypot(tau_prime, cos_dlon)
    )
    k_ellipse = _RECTIFYING_RADIUS_M / WGS84_A_M * np.hypot(p_prime, q_prime)
    return TmPoint(
        x_m=_out(x_m),
        y_m=_out(y_m),
        convergence_deg=_out(np.degrees(gamma)),
        scale=_out(k0 * k_sphere * k_ellipse),
    )


def tm2geodetic(x_m, y_m, lon0_deg, k0: float = UTM_K0) -> tuple:
    """Transverse Mercator (x east, y north, no false offsets) -> (lat_deg, lon_deg)."""
    x = _finite("x_m", x_m)
    y = _finite("y_m", y_m)
    lon0 = _finite("lon0_deg", lon0_deg)
    if not (np.isfinite(k0) and k0 > 0.0):
        raise ValueError(f"k0 must be a positive scale factor, got {k0}")
    xi = y / (k0 * _RECTIFYING_RADIUS_M)
    eta = x / (k0 * _RECTIFYING_RADIUS_M)
    if np.any(np.abs(xi) > np.pi / 2.0 + 0.01):
        raise ValueError(f"tm2geodetic: northing beyond the pole, got y_m = {np.max(np.abs(y))}")
    j2 = _J2.reshape((-1,) + (1,) * np.ndim(xi))
    beta = _BETA.reshape(j2.shape)
    xi_p = xi - np.sum(beta * np.sin(j2 * xi) * np.cosh(j2 * eta), axis=0)  # inverse series
    eta_p = eta - np.sum(beta * np.cos(j2 * xi) * np.sinh(j2 * eta), axis=0)  # inverse series
    tau_prime = np.sin(xi_p) / np.hypot(np.sinh(eta_p), np.cos(xi_p))  # spherical TM inverse
    dlon = np.arctan2(np.sinh(eta_p), np.cos(xi_p))  # spherical TM inverse
    lat = np.arctan(_tau_from_conformal(tau_prime))
    lon = np.mod(lon0 + np.degrees(dlon) + 180.0, 360.0) - 180.0
    return _out(np.degrees(lat)), _out(lon)


def utm_zone(lat_deg, lon_deg) -> int | np.ndarray:
    """UTM zone number 1..60 for a point, with the Norway (32V) and Svalbard exceptions."""
    lat = _latitude("lat_deg", lat_deg)
    lon = np.mod(_finite("lon_deg", lon_deg) + 180.0, 360.0) - 180.0
    zone = np.floor((lon + 180.0) / 6.0).astype(int) + 1
    zone = np.clip(zone, 1, 60)
    norway = (lat >= 56.0) & (lat < 64.0) & (lon >= 3.0) & (lon < 12.0)
    zone = np.where(norway, 32, zone)
    svalbard = (lat >= 72.0) & (lat < 84.0)
    for lon_lo, lon_hi, svalbard_zone in ((0, 9, 31), (9, 21, 33), (21, 33, 35), (33, 42, 37)):
        zone = np.where(svalbard & (lon >= lon_lo) & (lon < lon_hi), svalbard_zone, zone)
    return int(zone) if np.ndim(zone) == 0 else zone


def utm_central_meridian_deg(zone) -> float | np.ndarray:
    """Central meridian of a UTM zone: 6 zone - 183 degrees."""
    zone_array = _check_zone(zone)
    return _out(6.0 * zone_array - 183.0)


def _check_zone(zone) -> np.ndarray:
    zone_array = np.asarray(zone)
    if not np.issubdtype(zone_array.dtype, np.integer) or np.any(
        (zone_array < 1) | (zone_array > 60)
    ):
        raise ValueError(f"UTM zone must be an integer 1..60, got {zone!r}")
    return zone_array


def geodetic2utm(lat_deg, lon_deg, zone=None) -> UtmPoint:
    """Geodetic -> UTM. The zone is chosen from the point unless given (forcing a zone
    keeps a mission that straddles a zone boundary on one grid). The hemisphere follows the
    latitude: south of the equator the northing has a 10 000 km false northing.

    UTM covers latitudes -80 to 84 degrees; beyond them (UPS) raises ValueError.
    """
    lat = _latitude("lat_deg", lat_deg)
    if np.any((lat < UTM_MIN_LAT_DEG) | (lat > UTM_MAX_LAT_DEG)):
        lat = np.asarray(lat)
        bad = lat[(lat < UTM_MIN_LAT_DEG) | (lat > UTM_MAX_LAT_DEG)].flat[0]
        raise ValueError(f"UTM covers latitudes -80..84 degrees, got {bad}")
    zone_array = np.asarray(utm_zone(lat, lon_deg)) if zone is None else _check_zone(zone)
    point = geodetic2tm(lat, lon_deg, 6.0 * zone_array - 183.0, UTM_K0)
    northern = lat >= 0.0
    easting = UTM_FALSE_EASTING_M + np.asarray(point.x_m)
    northing = np.asarray(point.y_m) + np.where(northern, 0.0, UTM_FALSE_NORTHING_SOUTH_M)
    scalar = np.ndim(easting) == 0
    return UtmPoint(
        easting_m=_out(easting),
        northing_m=_out(northing),
        zone=int(zone_array) if scalar else np.broadcast_to(zone_array, easting.shape).copy(),
        northern=bool(northern) if scalar else np.broadcast_to(northern, easting.shape).copy(),
        convergence_deg=point.convergence_deg,
        scale=point.scale,
    )


def utm2geodetic(easting_m, northing_m, zone, northern) -> tuple:
    """UTM (easting, northing with false offsets, zone, hemisphere) -> (lat_deg, lon_deg)."""
    zone_array = _check_zone(zone)
    northern_array = np.asarray(northern)
    if northern_array.dtype != bool:
        raise ValueError(f"northern must be True or False, got {northern!r}")
    x = _finite("easting_m", easting_m) - UTM_FALSE_EASTING_M
    y = _finite("northing_m", northing_m) - np.where(
        northern_array, 0.0, UTM_FALSE_NORTHING_SOUTH_M
    )
    return tm2geodetic(x, y, 6.0 * zone_array - 183.0, UTM_K0)
