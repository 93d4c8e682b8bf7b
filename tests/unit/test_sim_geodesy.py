"""The simulator's own geodesy agrees with pyproj and pymap3d below 1 mm near home."""

from __future__ import annotations

import numpy as np
import pymap3d
import pyproj
import pytest

from sim.geodesy import NedOrigin, ecef_to_geodetic, geodetic_to_ecef

HOME = (51.8935, -8.4920, 20.0)
ECEF = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)


def random_offsets(n=2000, radius_m=50_000.0, seed=3):
    rng = np.random.default_rng(seed)
    r = radius_m * np.sqrt(rng.uniform(0, 1, n))
    a = rng.uniform(0, 2 * np.pi, n)
    return np.c_[r * np.cos(a), r * np.sin(a), rng.uniform(-3000, 50, n)]


def test_geodetic_to_ecef_matches_pyproj_to_a_micrometre():
    rng = np.random.default_rng(1)
    for lat, lon, alt in zip(rng.uniform(-90, 90, 500), rng.uniform(-180, 180, 500),
                             rng.uniform(-100, 10000, 500), strict=True):  # fmt: skip
        ref = ECEF.transform(lon, lat, alt)
        assert np.allclose(geodetic_to_ecef(lat, lon, alt), ref, atol=1e-6, rtol=0)
        back = ecef_to_geodetic(*ref)
        assert back[0] == pytest.approx(lat, abs=1e-11)
        assert back[2] == pytest.approx(alt, abs=1e-6)


def test_ned_to_geodetic_within_50_km_of_home_agrees_with_pymap3d_below_1_mm():
    origin = NedOrigin(*HOME)
    ned = random_offsets()
    lat, lon, alt = pymap3d.ned2geodetic(ned[:, 0], ned[:, 1], ned[:, 2], *HOME)
    for k in range(len(ned)):
        ours = origin.ned_to_geodetic(*ned[k])
        # compare as positions: through pyproj's ECEF, in metres
        a = np.array(ECEF.transform(ours[1], ours[0], ours[2]))
        b = np.array(ECEF.transform(lon[k], lat[k], alt[k]))
        assert np.linalg.norm(a - b) < 1e-3
        assert np.allclose(origin.geodetic_to_ned(*ours), ned[k], atol=1e-3)


def test_bad_latitude_is_a_clear_error():
    with pytest.raises(ValueError, match="latitude"):
        geodetic_to_ecef(91.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="latitude"):
        NedOrigin(float("nan"), 0.0, 0.0)
