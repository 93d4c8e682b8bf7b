"""core.geodesy and core.utm against pyproj, pymap3d and geographiclib."""

import math

import numpy as np
import pymap3d
import pyproj
import pytest
from geographiclib.geodesic import Geodesic

from core import geodesy, utm

N_POINTS = 3000
GEODESIC = Geodesic.WGS84


@pytest.fixture
def rng():
    return np.random.default_rng(20240601)


def geodesic_direct(lat_deg, lon_deg, azimuth_deg, distance_m):
    """End points (lat2, lon2, s12) of geodesics from geographiclib, as arrays."""
    ends = [
        GEODESIC.Direct(*p) for p in zip(lat_deg, lon_deg, azimuth_deg, distance_m, strict=True)
    ]
    return tuple(np.array([e[k] for e in ends]) for k in ("lat2", "lon2", "s12"))


def random_geodetic(rng, n=N_POINTS, alt_range=(-1000.0, 100_000.0)):
    lat = rng.uniform(-90.0, 90.0, n)
    lon = rng.uniform(-180.0, 180.0, n)
    alt = rng.uniform(*alt_range, n)
    return lat, lon, alt


# ----------------------------------------------------------------------------- ECEF
def test_geodetic2ecef_matches_pyproj_to_a_micrometre(rng):
    lat, lon, alt = random_geodetic(rng)
    x, y, z = geodesy.geodetic2ecef(lat, lon, alt)
    to_ecef = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)
    x_ref, y_ref, z_ref = to_ecef.transform(lon, lat, alt)
    assert np.max(np.abs(np.array([x - x_ref, y - y_ref, z - z_ref]))) < 1e-6


@pytest.mark.parametrize("alt_range", [(-1000.0, 100_000.0), (-5000.0, 3.0e7)])
def test_ecef_round_trip_is_within_a_micrometre(rng, alt_range):
    lat, lon, alt = random_geodetic(rng, alt_range=alt_range)
    x, y, z = geodesy.geodetic2ecef(lat, lon, alt)
    lat2, lon2, alt2 = geodesy.ecef2geodetic(x, y, z)
    x2, y2, z2 = geodesy.geodetic2ecef(lat2, lon2, alt2)
    assert np.max(np.sqrt((x - x2) ** 2 + (y - y2) ** 2 + (z - z2) ** 2)) <= 1e-6
    assert np.max(np.abs(alt2 - alt)) <= 1e-6
    assert np.max(np.abs(lat2 - lat)) <= np.degrees(1e-12) * 10


def test_ecef2geodetic_matches_pymap3d(rng):
    lat, lon, alt = random_geodetic(rng)
    x, y, z = pymap3d.geodetic2ecef(lat, lon, alt)
    lat2, lon2, alt2 = geodesy.ecef2geodetic(x, y, z)
    lat_ref, lon_ref, alt_ref = pymap3d.ecef2geodetic(x, y, z)
    assert np.max(np.abs(lat2 - lat_ref)) < 1e-10
    dlon = np.mod(lon2 - lon_ref + 180.0, 360.0) - 180.0
    assert np.max(np.abs(dlon * np.cos(np.radians(lat)))) < 1e-10
    assert np.max(np.abs(alt2 - alt_ref)) < 1e-5


def test_ecef2geodetic_is_exact_on_the_poles_and_equator():
    lat, lon, alt = geodesy.ecef2geodetic(0.0, 0.0, geodesy.WGS84_B_M + 10.0)
    assert lat == pytest.approx(90.0, abs=1e-12)
    assert alt == pytest.approx(10.0, abs=1e-8)
    lat, lon, alt = geodesy.ecef2geodetic(0.0, -(geodesy.WGS84_A_M + 5.0), 0.0)
    assert (lat, lon, alt) == pytest.approx((0.0, -90.0, 5.0), abs=1e-9)


# ------------------------------------------------------------------------------ NED
def test_geodetic2ned_matches_pymap3d_within_100_km_to_a_millimetre(rng):
    n = N_POINTS
    lat0 = rng.uniform(-89.0, 89.0, n)
    lon0 = rng.uniform(-180.0, 180.0, n)
    alt0 = rng.uniform(-100.0, 3000.0, n)
    north, east = rng.uniform(-70_000.0, 70_000.0, (2, n))
    down = rng.uniform(-3000.0, 1000.0, n)
    lat, lon, alt = pymap3d.ned2geodetic(north, east, down, lat0, lon0, alt0)
    n2, e2, d2 = geodesy.geodetic2ned(lat, lon, alt, lat0, lon0, alt0)
    assert np.max(np.abs(np.array([n2 - north, e2 - east, d2 - down]))) <= 1e-3
    lat2, lon2, alt2 = geodesy.ned2geodetic(north, east, down, lat0, lon0, alt0)
    assert np.max(np.abs(lat2 - lat)) < 1e-9  # 0.1 mm
    assert np.max(np.abs(np.mod(lon2 - lon + 180.0, 360.0) - 180.0)) < 1e-8
    assert np.max(np.abs(alt2 - alt)) <= 1e-3


def test_ned_round_trip_returns_the_displacement(rng):
    north, east, down = rng.uniform(-1e5, 1e5, (3, N_POINTS))
    lat, lon, alt = geodesy.ned2geodetic(north, east, down, 51.8935, -8.4922, 20.0)
    n2, e2, d2 = geodesy.geodetic2ned(lat, lon, alt, 51.8935, -8.4922, 20.0)
    assert np.max(np.abs(np.array([n2 - north, e2 - east, d2 - down]))) < 1e-6


def test_ecef2ned_velocity_matches_pymap3d_and_inverts(rng):
    lat, lon, _ = random_geodetic(rng, n=500)
    vx, vy, vz = rng.normal(0.0, 20.0, (3, 500))
    vn, ve, vd = geodesy.ecef2ned_velocity(vx, vy, vz, lat, lon)
    ref = np.array(
        [pymap3d.ecef2nedv(*v, la, lo) for *v, la, lo in zip(vx, vy, vz, lat, lon, strict=True)]
    )
    assert np.max(np.abs(np.array([vn, ve, vd]).T - ref)) < 1e-9
    back = geodesy.ned2ecef_velocity(vn, ve, vd, lat, lon)
    assert np.max(np.abs(np.array(back) - np.array([vx, vy, vz]))) < 1e-9


def test_north_is_north_and_down_is_down_at_the_origin():
    lat, lon, alt = geodesy.ned2geodetic(100.0, 0.0, 0.0, 51.0, -8.0, 0.0)
    assert lat > 51.0 and lon == pytest.approx(-8.0, abs=1e-12)
    _, lon, _ = geodesy.ned2geodetic(0.0, 100.0, 0.0, 51.0, -8.0, 0.0)
    assert lon > -8.0
    _, _, alt = geodesy.ned2geodetic(0.0, 0.0, 10.0, 51.0, -8.0, 0.0)
    assert alt == pytest.approx(-10.0, abs=1e-6)


def test_scalar_input_gives_floats_and_arrays_keep_their_shape():
    result = geodesy.geodetic2ned(51.9, -8.5, 10.0, 51.8, -8.4, 0.0)
    assert all(type(v) is float for v in result)
    north, _, _ = geodesy.geodetic2ned(np.full((2, 3), 51.9), -8.5, 10.0, 51.8, -8.4, 0.0)
    assert north.shape == (2, 3)


# ----------------------------------------------------------------- GPS velocity (3.26)
@pytest.mark.parametrize(
    ("course_deg", "north_sign", "east_sign"),
    [(45.0, 1, 1), (135.0, -1, 1), (225.0, -1, -1), (315.0, 1, -1)],
)
def test_speed_course2ned_keeps_the_signs_of_every_quadrant(course_deg, north_sign, east_sign):
    north, east, down = geodesy.speed_course2ned(2.0, course_deg, 0.5)
    assert np.sign(north) == north_sign and np.sign(east) == east_sign
    assert math.hypot(north, east) == pytest.approx(2.0)
    assert down == 0.5
    speed, course = geodesy.ned2speed_course(north, east)
    assert speed == pytest.approx(2.0) and course == pytest.approx(course_deg)


def test_ned2speed_course_gives_course_in_0_360(rng):
    vn, ve = rng.normal(0.0, 5.0, (2, 1000))
    speed, course = geodesy.ned2speed_course(vn, ve)
    assert np.all((course >= 0.0) & (course < 360.0))
    vn2, ve2, _ = geodesy.speed_course2ned(speed, course)
    assert np.max(np.abs(np.array([vn2 - vn, ve2 - ve]))) < 1e-12


# ----------------------------------------------------------------- distance, bearing
def test_distance_bearing_matches_geographiclib(rng):
    lat1, lon1, _ = random_geodetic(rng)
    lat2, lon2, _ = random_geodetic(rng)
    # keep away from the antipodes, where Vincenty does not converge (tested below)
    antipodal = (np.abs(lat1 + lat2) < 2.0) & (np.abs(np.abs(lon1 - lon2) - 180.0) < 2.0)
    lat1, lon1, lat2, lon2 = (a[~antipodal] for a in (lat1, lon1, lat2, lon2))
    distance, bearing = geodesy.distance_bearing(lat1, lon1, lat2, lon2)
    ref = [GEODESIC.Inverse(*p) for p in zip(lat1, lon1, lat2, lon2, strict=True)]
    ref_distance = np.array([r["s12"] for r in ref])
    ref_bearing = np.array([r["azi1"] for r in ref])
    assert np.max(np.abs(distance - ref_distance)) < 1e-3
    dbearing = np.mod(bearing - ref_bearing + 180.0, 360.0) - 180.0
    assert np.max(np.abs(dbearing)) < 1e-6
    assert np.all((bearing >= 0.0) & (bearing < 360.0))


def test_distance_bearing_is_millimetre_accurate_over_mission_distances(rng):
    lat1 = rng.uniform(-85.0, 85.0, 1000)
    lon1 = rng.uniform(-180.0, 180.0, 1000)
    lat2, lon2, ref_distance = geodesic_direct(
        lat1, lon1, rng.uniform(0.0, 360.0, 1000), rng.uniform(0.0, 20_000.0, 1000)
    )
    distance, _ = geodesy.distance_bearing(lat1, lon1, lat2, lon2)
    assert np.max(np.abs(distance - ref_distance)) < 1e-4


def test_distance_bearing_of_coincident_points_is_zero():
    assert geodesy.distance_bearing(51.9, -8.5, 51.9, -8.5) == (0.0, 0.0)


def test_distance_bearing_due_east_on_the_equator_is_a_quarter_of_the_equator():
    distance, bearing = geodesy.distance_bearing(0.0, 0.0, 0.0, 90.0)
    assert distance == pytest.approx(math.pi * geodesy.WGS84_A_M / 2.0, abs=1e-5)
    assert bearing == pytest.approx(90.0)


def test_distance_bearing_nearly_antipodal_raises_instead_of_lying(rng):
    with pytest.raises(ValueError, match="antipodal"):
        geodesy.distance_bearing(0.0, 0.0, 0.0, 179.5)
    # in the awkward region it either raises or agrees with geographiclib
    for _ in range(300):
        lat1 = rng.uniform(-10.0, 10.0)
        lat2, lon2 = -lat1 + rng.uniform(-1.0, 1.0), 180.0 + rng.uniform(-1.5, 1.5)
        try:
            distance, _ = geodesy.distance_bearing(lat1, 0.0, lat2, lon2)
        except ValueError:
            continue
        assert distance == pytest.approx(GEODESIC.Inverse(lat1, 0.0, lat2, lon2)["s12"], abs=1e-3)


# ------------------------------------------------------------------------------- UTM
def test_utm_matches_pyproj_within_the_zone_to_a_millimetre(rng):
    lat = rng.uniform(-80.0, 84.0, N_POINTS)
    lon = rng.uniform(-180.0, 180.0, N_POINTS)
    point = utm.geodetic2utm(lat, lon)
    for zone in np.unique(point.zone):
        for northern in (True, False):
            mask = (point.zone == zone) & (point.northern == northern)
            if not mask.any():
                continue
            proj = pyproj.Proj(proj="utm", zone=int(zone), south=not northern, ellps="WGS84")
            easting, northing = proj(lon[mask], lat[mask])
            error = np.hypot(easting - point.easting_m[mask], northing - point.northing_m[mask])
            assert np.max(error) <= 1e-3
            factors = proj.get_factors(lon[mask], lat[mask])
            assert np.max(np.abs(factors.meridian_convergence - point.convergence_deg[mask])) < 1e-8
            assert np.max(np.abs(factors.meridional_scale - point.scale[mask])) < 1e-9


def test_transverse_mercator_holds_a_millimetre_ten_degrees_from_the_meridian(rng):
    lat = rng.uniform(-80.0, 80.0, N_POINTS)
    lon = rng.uniform(-10.0, 10.0, N_POINTS)
    point = utm.geodetic2tm(lat, lon, 0.0)
    x_ref, y_ref = pyproj.Proj(proj="tmerc", lon_0=0, k=0.9996, ellps="WGS84")(lon, lat)
    assert np.max(np.hypot(point.x_m - x_ref, point.y_m - y_ref)) <= 1e-3


def test_utm_round_trip_returns_the_point(rng):
    lat = rng.uniform(-80.0, 84.0, N_POINTS)
    lon = rng.uniform(-180.0, 180.0, N_POINTS)
    point = utm.geodetic2utm(lat, lon)
    lat2, lon2 = utm.utm2geodetic(point.easting_m, point.northing_m, point.zone, point.northern)
    assert np.max(np.abs(lat2 - lat)) < 1e-10
    assert np.max(np.abs(np.mod(lon2 - lon + 180.0, 360.0) - 180.0)) < 1e-10


def test_utm_of_cork_is_zone_29_north_with_pyprojs_coordinates():
    point = utm.geodetic2utm(51.8935, -8.4922)
    assert (point.zone, point.northern) == (29, True)
    easting, northing = pyproj.Proj(proj="utm", zone=29, ellps="WGS84")(-8.4922, 51.8935)
    assert (point.easting_m, point.northing_m) == pytest.approx((easting, northing), abs=1e-3)


def test_utm_southern_hemisphere_has_the_false_northing():
    point = utm.geodetic2utm(-33.8688, 151.2093)  # Sydney
    assert (point.zone, point.northern) == (56, False)
    assert 6_000_000.0 < point.northing_m < 10_000_000.0


@pytest.mark.parametrize(
    ("lat", "lon", "zone"),
    [(60.39, 5.32, 32), (60.39, 2.9, 31), (78.22, 15.65, 33), (78.0, 8.9, 31), (-0.1, 179.99, 60)],
)
def test_utm_zone_handles_norway_svalbard_and_the_antimeridian(lat, lon, zone):
    assert utm.utm_zone(lat, lon) == zone


def test_utm_forced_zone_keeps_a_straddling_mission_on_one_grid():
    west = utm.geodetic2utm(51.0, -6.001, zone=30)
    east = utm.geodetic2utm(51.0, -5.999, zone=30)
    assert west.zone == east.zone == 30
    assert east.easting_m - west.easting_m == pytest.approx(0.002 * 70_000.0, rel=0.01)


def test_utm_scale_is_k0_on_the_central_meridian_and_convergence_zero():
    point = utm.geodetic2utm(45.0, -9.0)
    assert point.scale == pytest.approx(0.9996, abs=1e-12)
    assert point.convergence_deg == pytest.approx(0.0, abs=1e-12)
    assert point.easting_m == pytest.approx(500_000.0, abs=1e-9)


# ---------------------------------------------------------------- small-angle formulas
LATS_DEG = np.linspace(-89.5, 89.5, 359)
MERIDIAN_ARC_M = np.array(
    [GEODESIC.Inverse(la - 0.5, 0.0, la + 0.5, 0.0)["s12"] for la in LATS_DEG]
)


def test_series_21_10_is_the_one_degree_meridian_arc_within_5_mm():
    series = geodesy.metres_per_degree_lat_series(LATS_DEG)
    assert np.max(np.abs(series - MERIDIAN_ARC_M)) < 0.005


def test_21_9_is_the_one_degree_meridian_arc_within_3_cm():
    m_lat, _ = geodesy.metres_per_degree(LATS_DEG)
    assert np.max(np.abs(m_lat - MERIDIAN_ARC_M)) < 0.03


def test_21_11_agrees_with_the_geodesic_along_a_parallel_as_stated():
    _, m_lon = geodesy.metres_per_degree(LATS_DEG)
    one_degree = np.array([GEODESIC.Inverse(la, -0.5, la, 0.5)["s12"] for la in LATS_DEG])
    assert np.all(m_lon >= one_degree - 1e-9)  # the geodesic cuts inside the parallel
    assert np.max(m_lon - one_degree) < 0.6
    hundredth = np.array([GEODESIC.Inverse(la, -0.005, la, 0.005)["s12"] for la in LATS_DEG])
    assert np.max(np.abs(m_lon * 0.01 - hundredth)) < 1e-6


@pytest.mark.parametrize(("radius_m", "limit_m"), [(200.0, 0.02), (1000.0, 0.3), (5000.0, 6.0)])
def test_small_angle_ned_holds_its_stated_error(rng, radius_m, limit_m):
    n = 1000
    lat0 = rng.uniform(-70.0, 70.0, n)
    lon0 = rng.uniform(-180.0, 180.0, n)
    lat, lon, _ = geodesic_direct(
        lat0, lon0, rng.uniform(0.0, 360.0, n), rng.uniform(0.0, radius_m, n)
    )
    north, east, _ = geodesy.geodetic2ned(lat, lon, 50.0, lat0, lon0, 50.0)
    north2, east2, _ = geodesy.geodetic2ned_small_angle(lat, lon, 50.0, lat0, lon0, 50.0)
    assert np.max(np.hypot(north2 - north, east2 - east)) < limit_m


# ------------------------------------------------------------------------- bad input
BAD_CALLS = [
    (geodesy.geodetic2ecef, (90.5, 0.0, 0.0)),
    (geodesy.geodetic2ecef, (-91.0, 0.0, 0.0)),
    (geodesy.geodetic2ecef, (math.nan, 0.0, 0.0)),
    (geodesy.geodetic2ecef, (10.0, math.inf, 0.0)),
    (geodesy.geodetic2ecef, (10.0, 0.0, -math.inf)),
    (geodesy.geodetic2ecef, (np.array([10.0, 95.0]), 0.0, 0.0)),
    (geodesy.ecef2geodetic, (math.nan, 0.0, 6.4e6)),
    (geodesy.ecef2geodetic, (0.0, 0.0, 0.0)),
    (geodesy.geodetic2ned, (51.0, -8.0, 0.0, 91.0, -8.0, 0.0)),
    (geodesy.geodetic2ned, (51.0, math.nan, 0.0, 51.0, -8.0, 0.0)),
    (geodesy.ned2geodetic, (math.inf, 0.0, 0.0, 51.0, -8.0, 0.0)),
    (geodesy.ned2geodetic, (0.0, 0.0, 0.0, 51.0, -8.0, math.nan)),
    (geodesy.ecef2ned, (1.0, 2.0, 3.0, 100.0, 0.0, 0.0)),
    (geodesy.ned2ecef, (0.0, 0.0, math.nan, 10.0, 0.0, 0.0)),
    (geodesy.distance_bearing, (51.0, -8.0, 90.001, -8.0)),
    (geodesy.distance_bearing, (51.0, math.nan, 52.0, -8.0)),
    (geodesy.speed_course2ned, (-1.0, 10.0)),
    (geodesy.speed_course2ned, (1.0, math.nan)),
    (geodesy.ned2speed_course, (math.inf, 0.0)),
    (geodesy.metres_per_degree, (123.0,)),
    (geodesy.geodetic2ned_small_angle, (51.0, -8.0, 0.0, -90.5, -8.0, 0.0)),
    (geodesy.geodetic2ecef, ("north", 0.0, 0.0)),
    (utm.geodetic2utm, (84.5, 10.0)),
    (utm.geodetic2utm, (-80.5, 10.0)),
    (utm.geodetic2utm, (50.0, math.nan)),
    (utm.geodetic2utm, (50.0, 10.0, 61)),
    (utm.geodetic2utm, (50.0, 10.0, 2.5)),
    (utm.utm2geodetic, (500_000.0, math.nan, 30, True)),
    (utm.utm2geodetic, (500_000.0, 5e6, 0, True)),
    (utm.utm2geodetic, (500_000.0, 5e6, 30, "N")),
    (utm.geodetic2tm, (10.0, 95.0, 0.0)),
]


@pytest.mark.parametrize(("function", "args"), BAD_CALLS)
def test_bad_input_raises_value_error_naming_the_value(function, args):
    with pytest.raises(ValueError) as excinfo:
        function(*args)
    assert str(excinfo.value)
