"""WGS-84 geodesy: geodetic, ECEF and local NED frames (report 3.4, 21, 22).

Pure functions named ``source2destination`` in the style of pymap3d. Angles are in
degrees at the API (the names say ``_deg``), lengths in metres. Every function accepts
Python floats or numpy arrays of matching shape; results are tuples of floats for scalar
input and tuples of arrays for array input, in the order the docstring gives
(``geodetic2ned`` returns ``(north_m, east_m, down_m)``, ``ned2geodetic`` returns
``(lat_deg, lon_deg, alt_m)``, and so on).

Bad input raises ``ValueError`` naming the argument and the offending value: a NaN or
infinite coordinate anywhere, a latitude beyond +-90 degrees, a negative speed, an ECEF
point near the Earth's centre.

Accuracy (tests/unit/test_geodesy.py, against pymap3d, pyproj and geographiclib):
- geodetic -> ECEF -> geodetic round trip better than 1e-6 m (about 1e-9 m in practice);
- NED within 100 km of the origin agrees with pymap3d to better than 1 mm;
- ``distance_bearing`` (Vincenty 1975) agrees with geographiclib's geodesic to 1 mm in
  distance and 1e-6 degrees in bearing for points not nearly antipodal; nearly antipodal
  pairs, where Vincenty's iteration fails, raise ValueError;
- the small-angle metres-per-degree formulas (21.9)-(21.11): see
  ``metres_per_degree`` and ``geodetic2ned_small_angle`` for their stated errors.

Transverse Mercator / UTM lives in ``core/utm.py``.
"""

from __future__ import annotations

import math

import numpy as np

# WGS-84 ellipsoid. The report (3.22) gives a and b = 6 356 752.3142 m; WGS-84 defines a
# and the flattening f, from which b = a (1 - f) = 6 356 752.314245 m (the same to 0.05 mm).
WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # e^2, e = sqrt(f (2 - f)) (3.22)

# Points closer than this to the Earth's centre are rejected by ecef2geodetic: the closed
# form is exact outside the evolute of the ellipse (a region about 43 km across around
# the centre); no vehicle of ours is ever 5 000 km underground.
_MIN_ECEF_RADIUS_M = 1.0e6


# --------------------------------------------------------------------------- input checks
def _finite(name: str, value) -> np.ndarray | float:
    """Return ``value`` as a float array (a plain float for a plain number, which keeps
    the scalar calls of the flight loop off numpy's 0-d array path, ~10x faster);
    ValueError if any element is NaN or infinite."""
    if type(value) is float or type(value) is int:
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value}")
        return float(value)
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number or array of numbers, got {value!r}") from exc
    if not np.all(np.isfinite(array)):
        bad = array[~np.isfinite(array)].flat[0]
        raise ValueError(f"{name} must be finite, got {bad}")
    return array


def _latitude(name: str, value) -> np.ndarray | float:
    """Finite latitude in degrees within [-90, 90]."""
    array = _finite(name, value)
    if type(array) is float:
        if abs(array) > 90.0:
            raise ValueError(f"{name} must be within [-90, 90] degrees, got {array}")
        return array
    if np.any(np.abs(array) > 90.0):
        bad = array[np.abs(array) > 90.0].flat[0]
        raise ValueError(f"{name} must be within [-90, 90] degrees, got {bad}")
    return array


def _out(*arrays: np.ndarray) -> tuple:
    """Floats for scalar results, arrays otherwise."""
    return tuple(float(a) if np.ndim(a) == 0 else a for a in arrays)


def _rotation_ecef2ned(lat_rad: np.ndarray, lon_rad: np.ndarray) -> tuple:
    """Rows of the ECEF -> NED rotation (3.23): north, east, down, each (ex, ey, ez)."""
    sin_lat, cos_lat = np.sin(lat_rad), np.cos(lat_rad)
    sin_lon, cos_lon = np.sin(lon_rad), np.cos(lon_rad)
    # (3.23): the report labels the rows "y_n, x_n, z_n"; they are North, East, Down
    # (docs/SEED_NOTES.md).
    north = (-sin_lat * cos_lon, -sin_lat * sin_lon, cos_lat)
    east = (-sin_lon, cos_lon, 0.0 * lat_rad)
    down = (-cos_lat * cos_lon, -cos_lat * sin_lon, -sin_lat)
    return north, east, down


# ---------------------------------------------------------------------- geodetic <-> ECEF
def geodetic2ecef(lat_deg, lon_deg, alt_m) -> tuple:
    """Geodetic latitude, longitude (degrees) and ellipsoidal height (m) -> ECEF (x, y, z) m.

    Report (3.22).
    """
    lat = np.radians(_latitude("lat_deg", lat_deg))
    lon = np.radians(_finite("lon_deg", lon_deg))
    alt = _finite("alt_m", alt_m)
    sin_lat = np.sin(lat)
    prime_vertical_m = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * sin_lat**2)  # N (3.22)
    x_m = (prime_vertical_m + alt) * np.cos(lat) * np.cos(lon)  # (3.22)
    y_m = (prime_vertical_m + alt) * np.cos(lat) * np.sin(lon)  # (3.22)
    z_m = (prime_vertical_m * (1.0 - WGS84_E2) + alt) * sin_lat  # (3.22)
    return _out(x_m, y_m, z_m)


def ecef2geodetic(x_m, y_m, z_m) -> tuple:
    """ECEF (x, y, z) m -> geodetic (lat_deg, lon_deg, alt_m): the inverse of (3.22).

    Closed form of Vermeille (2004), "Computing geodetic coordinates from geocentric
    coordinates", J. Geodesy 78: exact (to rounding) for every point outside the small
    evolute region around the Earth's centre. Longitude is in (-180, 180].
    """
    x = _finite("x_m", x_m)
    y = _finite("y_m", y_m)
    z = _finite("z_m", z_m)
    radius = np.sqrt(x * x + y * y + z * z)
    if np.any(radius < _MIN_ECEF_RADIUS_M):
        bad = radius[radius < _MIN_ECEF_RADIUS_M].flat[0] if radius.ndim else float(radius)
        raise ValueError(
            f"ECEF point is {bad} m from the Earth's centre: not a position near the surface"
        )
    e2 = WGS84_E2
    e4 = e2 * e2
    a2 = WGS84_A_M * WGS84_A_M
    rho2 = x * x + y * y
    rho = np.sqrt(rho2)
    p = rho2 / a2
    q = (1.0 - e2) / a2 * z * z
    r = (p + q - e4) / 6.0
    s = e4 * p * q / (4.0 * r**3)
    t = np.cbrt(1.0 + s + np.sqrt(s * (2.0 + s)))
    u = r * (1.0 + t + 1.0 / t)
    v = np.sqrt(u * u + e4 * q)
    w = e2 * (u + v - q) / (2.0 * v)
    k = np.sqrt(u + v + w * w) - w
    d = k * rho / (k + e2)
    hypot_dz = np.sqrt(d * d + z * z)
    lat = 2.0 * np.arctan2(z, d + hypot_dz)
    lon = np.arctan2(y, x)
    alt_m = (k + e2 - 1.0) / k * hypot_dz
    return _out(np.degrees(lat), np.degrees(lon), alt_m)


# --------------------------------------------------------------------------- ECEF <-> NED
def ecef2ned(x_m, y_m, z_m, lat0_deg, lon0_deg, alt0_m) -> tuple:
    """ECEF point (m) -> (north_m, east_m, down_m) about the geodetic origin. Report (3.23)."""
    x0, y0, z0 = geodetic2ecef(lat0_deg, lon0_deg, alt0_m)
    dx = _finite("x_m", x_m) - x0
    dy = _finite("y_m", y_m) - y0
    dz = _finite("z_m", z_m) - z0
    return ecef2ned_velocity(dx, dy, dz, lat0_deg, lon0_deg)


def ned2ecef(north_m, east_m, down_m, lat0_deg, lon0_deg, alt0_m) -> tuple:
    """(north_m, east_m, down_m) about the origin -> ECEF (x, y, z) m: the inverse of (3.23)."""
    dx, dy, dz = ned2ecef_velocity(north_m, east_m, down_m, lat0_deg, lon0_deg)
    x0, y0, z0 = geodetic2ecef(lat0_deg, lon0_deg, alt0_m)
    return _out(np.asarray(dx) + x0, np.asarray(dy) + y0, np.asarray(dz) + z0)


def ecef2ned_velocity(vx_mps, vy_mps, vz_mps, lat_deg, lon_deg) -> tuple:
    """Rotate an ECEF vector (e.g. a velocity, m/s) into NED at (lat, lon). Report (3.25).

    Returns (north, east, down). Works for any vector, so ecef2ned uses it for the
    displacement from the origin.
    """
    vx = _finite("vx_mps", vx_mps)
    vy = _finite("vy_mps", vy_mps)
    vz = _finite("vz_mps", vz_mps)
    lat = np.radians(_latitude("lat_deg", lat_deg))
    lon = np.radians(_finite("lon_deg", lon_deg))
    rows = _rotation_ecef2ned(lat, lon)
    north, east, down = (r[0] * vx + r[1] * vy + r[2] * vz for r in rows)  # (3.25)
    return _out(north, east, down)


def ned2ecef_velocity(north_mps, east_mps, down_mps, lat_deg, lon_deg) -> tuple:
    """Rotate a NED vector at (lat, lon) into ECEF (the transpose of (3.25)). Returns (x, y, z)."""
    vn = _finite("north_mps", north_mps)
    ve = _finite("east_mps", east_mps)
    vd = _finite("down_mps", down_mps)
    lat = np.radians(_latitude("lat_deg", lat_deg))
    lon = np.radians(_finite("lon_deg", lon_deg))
    north, east, down = _rotation_ecef2ned(lat, lon)
    vx = north[0] * vn + east[0] * ve + down[0] * vd
    vy = north[1] * vn + east[1] * ve + down[1] * vd
    vz = north[2] * vn + east[2] * ve + down[2] * vd
    return _out(vx, vy, vz)


# ----------------------------------------------------------------------- geodetic <-> NED
def geodetic2ned(lat_deg, lon_deg, alt_m, lat0_deg, lon0_deg, alt0_m) -> tuple:
    """Geodetic point -> (north_m, east_m, down_m) about the geodetic origin (3.22, 3.23)."""
    x, y, z = geodetic2ecef(lat_deg, lon_deg, alt_m)
    return ecef2ned(x, y, z, lat0_deg, lon0_deg, alt0_m)


def ned2geodetic(north_m, east_m, down_m, lat0_deg, lon0_deg, alt0_m) -> tuple:
    """(north_m, east_m, down_m) about the origin -> geodetic (lat_deg, lon_deg, alt_m)."""
    x, y, z = ned2ecef(north_m, east_m, down_m, lat0_deg, lon0_deg, alt0_m)
    return ecef2geodetic(x, y, z)


# ------------------------------------------------------------- GPS speed/course <-> NED
def speed_course2ned(speed_mps, course_deg, down_mps=0.0) -> tuple:
    """GPS ground speed and course over ground -> NED velocity (north, east, down) m/s.

    Course is measured clockwise from true north. Report (3.26) loses the signs of the
    components (it takes square roots); fixed as docs/SEED_NOTES.md says:
    v_N = speed cos(course), v_E = speed sin(course).
    """
    speed = _finite("speed_mps", speed_mps)
    if np.any(speed < 0.0):
        bad = np.asarray(speed)[np.asarray(speed) < 0.0].flat[0]
        raise ValueError(f"speed_mps must be >= 0, got {bad}")
    course = np.radians(_finite("course_deg", course_deg))
    down = _finite("down_mps", down_mps)
    north = speed * np.cos(course)  # (3.26) fixed
    east = speed * np.sin(course)  # (3.26) fixed
    return _out(north, east, down + 0.0 * north)


def ned2speed_course(north_mps, east_mps) -> tuple:
    """Horizontal NED velocity -> (speed_mps, course_deg in [0, 360)). Report (3.24).

    (3.24) writes arctan2(x/y); course over ground is atan2(v_E, v_N), clockwise from north.
    """
    vn = _finite("north_mps", north_mps)
    ve = _finite("east_mps", east_mps)
    speed = np.hypot(vn, ve)  # (3.24)
    course = np.mod(np.degrees(np.arctan2(ve, vn)), 360.0)  # (3.24) fixed
    return _out(speed, course)


# ------------------------------------------------------------------ distance and bearing
def distance_bearing(lat1_deg, lon1_deg, lat2_deg, lon2_deg) -> tuple:
    """Geodesic distance (m) and initial bearing (degrees in [0, 360)) from point 1 to 2.

    Vincenty's (1975) inverse formula on the WGS-84 ellipsoid, iterated until the
    longitude on the auxiliary sphere changes by less than 1e-12 rad. Agrees with
    geographiclib (Karney's exact geodesic) to about 0.1 mm in distance and 1e-6 degrees in
    bearing wherever it converges. Raises ValueError for nearly antipodal points (within
    about half a degree of antipodal), where it does not: a mission check has no business
    there. For coincident points the distance is 0 and the bearing 0.
    """
    lat1 = np.radians(_latitude("lat1_deg", lat1_deg))
    lat2 = np.radians(_latitude("lat2_deg", lat2_deg))
    lon1 = np.radians(_finite("lon1_deg", lon1_deg))
    lon2 = np.radians(_finite("lon2_deg", lon2_deg))
    lat1, lat2, lon1, lon2 = np.broadcast_arrays(lat1, lat2, lon1, lon2)
    f = WGS84_F
    lon_diff = np.angle(np.exp(1j * (lon2 - lon1)))  # L, wrapped to (-pi, pi]
    # reduced latitudes, written with atan2 so that the poles are exact
    u1 = np.arctan2((1.0 - f) * np.sin(lat1), np.cos(lat1))
    u2 = np.arctan2((1.0 - f) * np.sin(lat2), np.cos(lat2))
    sin_u1, cos_u1 = np.sin(u1), np.cos(u1)
    sin_u2, cos_u2 = np.sin(u2), np.cos(u2)

    lam = lon_diff.copy()
    converged = np.zeros(lam.shape, dtype=bool)
    for _ in range(200):
        sin_lam, cos_lam = np.sin(lam), np.cos(lam)
        sin_sigma = np.hypot(cos_u2 * sin_lam, cos_u1 * sin_u2 - sin_u1 * cos_u2 * cos_lam)
        cos_sigma = sin_u1 * sin_u2 + cos_u1 * cos_u2 * cos_lam
        sigma = np.arctan2(sin_sigma, cos_sigma)
        coincident = sin_sigma == 0.0
        safe_sin_sigma = np.where(coincident, 1.0, sin_sigma)
        sin_alpha = np.where(coincident, 0.0, cos_u1 * cos_u2 * sin_lam / safe_sin_sigma)
        cos2_alpha = 1.0 - sin_alpha**2
        safe_cos2_alpha = np.where(cos2_alpha == 0.0, 1.0, cos2_alpha)
        # on an equatorial line cos^2(alpha) = 0 and cos(2 sigma_m) is taken as 0
        cos_2sigma_m = np.where(
            cos2_alpha == 0.0, 0.0, cos_sigma - 2.0 * sin_u1 * sin_u2 / safe_cos2_alpha
        )
        c = f / 16.0 * cos2_alpha * (4.0 + f * (4.0 - 3.0 * cos2_alpha))
        lam_new = lon_diff + (1.0 - c) * f * sin_alpha * (
            sigma + c * sin_sigma * (cos_2sigma_m + c * cos_sigma * (2.0 * cos_2sigma_m**2 - 1.0))
        )
        converged = np.abs(lam_new - lam) < 1e-12
        lam = lam_new
        if np.all(converged):
            break
    if not np.all(converged) or np.any(np.abs(lam) > np.pi):
        index = np.flatnonzero(~converged | (np.abs(lam) > np.pi))[0]
        raise ValueError(
            "distance_bearing: nearly antipodal points, Vincenty's formula does not converge: "
            f"({np.degrees(lat1.flat[index])}, {np.degrees(lon1.flat[index])}) to "
            f"({np.degrees(lat2.flat[index])}, {np.degrees(lon2.flat[index])})"
        )
    b = WGS84_B_M
    u_sq = cos2_alpha * (WGS84_A_M**2 - b**2) / b**2
    big_a = 1.0 + u_sq / 16384.0 * (4096.0 + u_sq * (-768.0 + u_sq * (320.0 - 175.0 * u_sq)))
    big_b = u_sq / 1024.0 * (256.0 + u_sq * (-128.0 + u_sq * (74.0 - 47.0 * u_sq)))
    delta_sigma = (
        big_b
        * sin_sigma
        * (
            cos_2sigma_m
            + big_b
            / 4.0
            * (
                cos_sigma * (2.0 * cos_2sigma_m**2 - 1.0)
                - big_b
                / 6.0
                * cos_2sigma_m
                * (4.0 * sin_sigma**2 - 3.0)
                * (4.0 * cos_2sigma_m**2 - 3.0)
            )
        )
    )
    distance_m = b * big_a * (sigma - delta_sigma)
    sin_lam, cos_lam = np.sin(lam), np.cos(lam)
    azimuth = np.arctan2(cos_u2 * sin_lam, cos_u1 * sin_u2 - sin_u1 * cos_u2 * cos_lam)
    bearing_deg = np.where(coincident, 0.0, np.mod(np.degrees(azimuth), 360.0))
    # mod can round a tiny negative angle up to exactly 360
    bearing_deg = np.where(bearing_deg >= 360.0, 0.0, bearing_deg)
    return _out(distance_m, bearing_deg)


# ------------------------------------------------------------ small-angle approximations
def metres_per_degree(lat_deg) -> tuple:
    """Length of one degree of latitude and of longitude at ``lat_deg``: (m_lat, m_lon).

    (21.9) pi a (1 - e^2) / (180 (1 - e^2 sin^2 phi)^(3/2)) (the meridian radius of
    curvature) and (21.11) pi a cos(phi) / (180 sqrt(1 - e^2 sin^2 phi)) (the radius of
    the parallel): the exact local scale of latitude and longitude at the point.
    Stated error against the geodesic (tests/unit/test_geodesy.py): (21.9) differs from the
    meridian arc between phi - 0.5 and phi + 0.5 degrees by under 0.03 m (it is a
    derivative, not an average: ``metres_per_degree_lat_series`` is the better one-degree
    figure); (21.11) is exact along the parallel, and the geodesic across a degree of
    longitude, which cuts inside the parallel, is shorter by under 0.6 m (1.3e-5
    relative), across 0.01 degree by under 1e-6 m.
    """
    lat = np.radians(_latitude("lat_deg", lat_deg))
    w = np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
    m_lat = np.pi * WGS84_A_M * (1.0 - WGS84_E2) / (180.0 * w**3)  # (21.9)
    m_lon = np.pi * WGS84_A_M * np.cos(lat) / (180.0 * w)  # (21.11)
    return _out(m_lat, m_lon)


def metres_per_degree_lat_series(lat_deg):
    """(21.10): 111132.954 - 559.822 cos(2 phi) + 1.175 cos(4 phi) metres per degree.

    The length of the meridian arc between phi - 0.5 and phi + 0.5 degrees. The report
    says "correct to 0.01 m"; against the geodesic it holds to 0.005 m at every latitude
    within +-89.5 degrees (measured in tests/unit/test_geodesy.py).
    """
    lat = np.radians(_latitude("lat_deg", lat_deg))
    value = 111132.954 - 559.822 * np.cos(2.0 * lat) + 1.175 * np.cos(4.0 * lat)  # (21.10)
    return float(value) if np.ndim(value) == 0 else value


def geodetic2ned_small_angle(lat_deg, lon_deg, alt_m, lat0_deg, lon0_deg, alt0_m) -> tuple:
    """Flat-earth (equirectangular) approximation of geodetic2ned with (21.9) and (21.11).

    north = dlat * m_lat(lat0), east = dlon * m_lon(lat0), down = alt0 - alt.
    Cheap, and good near the origin only: the horizontal error grows with the square of
    the distance d from the origin, about d^2 tan(lat0) / R at mid latitudes. Stated error
    (checked in tests/unit/test_geodesy.py against the exact geodetic2ned, |lat0| <= 70 deg):
    under 0.02 m within 200 m, under 0.3 m within 1 km, under 6 m within 5 km. The vertical
    ignores the Earth's curvature (d^2 / 2R, 0.08 m at 1 km): use it for altitude
    differences, not for tangent-plane down.
    """
    lat = _latitude("lat_deg", lat_deg)
    lon = _finite("lon_deg", lon_deg)
    alt = _finite("alt_m", alt_m)
    lat0 = _latitude("lat0_deg", lat0_deg)
    lon0 = _finite("lon0_deg", lon0_deg)
    alt0 = _finite("alt0_m", alt0_m)
    m_lat, m_lon = metres_per_degree(lat0)
    dlon_deg = np.mod(lon - lon0 + 180.0, 360.0) - 180.0
    north = (lat - lat0) * m_lat  # (21.9)
    east = dlon_deg * m_lon  # (21.11)
    down = alt0 - alt
    return _out(north, east, down)
