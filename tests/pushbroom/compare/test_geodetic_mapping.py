"""Block coordinates <-> geodetic for the rpc model; the simulator's extra control points."""

import numpy as np
import pyproj
import pytest

from frame.errors import InputError
from pushbroom.compare.geodetic import DEFAULT_LOCAL_ORIGIN, GeodeticMapping
from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block


class _LocalBlock:
    computation_frame = None


def test_local_block_is_east_north_up_at_the_assumed_origin():
    mapping = GeodeticMapping.for_block(_LocalBlock(), (7.0, 46.0, 500.0))
    lon, lat, h = mapping.to_geodetic(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1000.0], [1000.0, 0.0, 0.0]]))
    np.testing.assert_allclose([lon[0], lat[0], h[0]], [7.0, 46.0, 500.0], atol=1e-9)
    np.testing.assert_allclose([lon[1], lat[1], h[1]], [7.0, 46.0, 1500.0], atol=1e-9)
    assert 0.07 < h[2] - 500.0 < 0.09  # 1 km east along the tangent plane: d^2 / 2R above the ellipsoid
    # From an origin on the ellipsoid: the longitude step of pyproj's 1 km geodesic to the east
    # (chord and arc differ by 1e-9 relative).
    on_ellipsoid = GeodeticMapping.for_block(_LocalBlock(), (7.0, 46.0, 0.0))
    lon_t, _, _ = on_ellipsoid.to_geodetic(np.array([[1000.0, 0.0, 0.0]]))
    lon_east, _, _ = pyproj.Geod(ellps="WGS84").fwd(7.0, 46.0, 90.0, 1000.0)
    assert abs(lon_t[0] - lon_east) < 1e-9
    xyz = np.random.default_rng(0).uniform(-3000, 3000, (50, 3))
    np.testing.assert_allclose(mapping.from_geodetic(*mapping.to_geodetic(xyz)), xyz, atol=1e-7)
    # The ECEF step agrees with pyproj's geodetic -> geocentric conversion.
    ecef = mapping.frame.ecef_from_frame(xyz)
    to_ecef = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)
    np.testing.assert_allclose(np.column_stack(to_ecef.transform(*mapping.to_geodetic(xyz))), ecef, atol=1e-6)


def test_default_origin_and_bad_origins():
    assert "lat 45 deg" in GeodeticMapping.for_block(_LocalBlock()).description
    assert DEFAULT_LOCAL_ORIGIN == (0.0, 45.0, 0.0)
    with pytest.raises(InputError, match="local origin"):
        GeodeticMapping.for_block(_LocalBlock(), (0.0, 95.0, 0.0))
    with pytest.raises(InputError, match="local origin"):
        GeodeticMapping.for_block(_LocalBlock(), (0.0, 45.0))


def test_extra_control_points_leave_the_rest_of_the_simulated_block_unchanged():
    spec = dict(strips=2, length_m=600.0, tie_spacing_m=150.0, check_points=5, gnss_rate_hz=50.0, seed=3)
    base = simulate_ads_block(AdsBlockSpec(**spec))
    more = simulate_ads_block(AdsBlockSpec(control_points=12, **spec))
    role = np.asarray(more.block.ground_points.role)
    assert (role == "control").sum() == 12
    for key, value in base.true_points.items():
        if not key.startswith("C"):
            np.testing.assert_array_equal(more.true_points[key], value)
    xy = np.array([more.true_points[f"C{i}"][:2] for i in range(5, 13)])
    assert np.all((xy[:, 0] > 0) & (xy[:, 0] < 600.0)) and np.all((xy[:, 1] >= 0) & (xy[:, 1] <= 1000.0))
    with pytest.raises(InputError, match="control_points: expected at least 4"):
        simulate_ads_block(AdsBlockSpec(control_points=3, **spec))


def test_map_grid_of_a_projected_crs():
    """for_map_crs: (easting, northing, h) of UTM 32N <-> lon, lat, h, as pyproj converts them."""
    mapping = GeodeticMapping.for_map_crs("EPSG:32632")
    assert "UTM zone 32N" in mapping.description
    rng = np.random.default_rng(1)
    xyz = np.column_stack([rng.uniform(4e5, 6e5, 50), rng.uniform(4.9e6, 5.1e6, 50), rng.uniform(-100, 3000, 50)])
    lon, lat, h = mapping.to_geodetic(xyz)
    lon_p, lat_p = pyproj.Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True).transform(xyz[:, 0], xyz[:, 1])
    np.testing.assert_allclose(lon, lon_p, atol=1e-9)
    np.testing.assert_allclose(lat, lat_p, atol=1e-9)
    np.testing.assert_allclose(h, xyz[:, 2], atol=1e-6)
    np.testing.assert_allclose(mapping.from_geodetic(lon, lat, h), xyz, atol=1e-5)
    with pytest.raises(InputError, match="needs a projected CRS"):
        GeodeticMapping.for_map_crs("EPSG:4326")
