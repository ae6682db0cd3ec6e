"""localize_on_dem with every sensor adapter: the line scanner of a strip (rays), RPC and DLT
(height iteration) on analytic DEMs, and the WorldView rigorous model (geocentric rays with
atmospheric refraction) on a synthetic DEM, checked by projecting the hits back."""

import numpy as np
import pytest
from affine import Affine
from pyproj import Transformer

from frame.camera import FrameCamera
from helpers.shared_data import shared_data
from frame.rotation import rotation_matrix
from pushbroom.dem import DEM, localize_on_dem
from pushbroom.empirical import DLTModel
from pushbroom.georef import FrameSensor
from pushbroom.georef.adapters import EmpiricalSensor, LineScanSensor, RPCSensor, SatelliteSensor
from pushbroom.linescan import CcdLine, LineSensor, SampledTrajectory
from pushbroom.rpc import fit_rpc

RES = 5.0


def _dem(height_fn, x0=0.0, y0=2000.0, n=400, crs=None):
    xc = x0 + RES * (np.arange(n) + 0.5)
    yc = y0 - RES * (np.arange(n) + 0.5)
    return DEM.from_array(height_fn(xc[None, :], yc[:, None]), Affine(RES, 0, x0, 0, -RES, y0), crs=crs)


def _strip(crs=None):
    t = np.arange(0.0, 20.01, 0.5)
    pos = np.column_stack([600.0 + 70.0 * t, np.full(t.size, 1000.0), 2500.0 + 2.0 * np.sin(t)])
    opk = np.column_stack([0.01 * np.sin(t / 3), np.full(t.size, -0.02), np.full(t.size, 0.05)])
    sensor = LineSensor("s", 60.0, 0.01, 2000, 0.01, [CcdLine("B", -10.0)])
    return LineScanSensor(sensor, "B", 0.5, SampledTrajectory.from_opk(t, pos, opk), 1800, crs=crs)


def test_strip_rays_on_a_plane_meet_localize_at_the_plane_height():
    dem = _dem(lambda x, y: np.full(np.broadcast(x, y).shape, 240.0))
    strip = _strip()
    rng = np.random.default_rng(0)
    col, row = rng.uniform(0, 1999, 500), rng.uniform(0, 1799, 500)
    x, y, h, ok = localize_on_dem(strip, col, row, dem)
    xp, yp, okp = strip.localize(col, row, 240.0)
    assert ok.all() and okp.all()
    np.testing.assert_allclose(np.column_stack([x, y, h]), np.column_stack([xp, yp, np.full(500, 240.0)]), atol=1e-3)
    # and the hits project back to their pixels
    c, r, st = strip.project(x, y, h)
    assert st.all() and np.abs(c - col).max() < 1e-5 and np.abs(r - row).max() < 1e-5


def test_strip_rays_on_sloped_terrain_project_back():
    dem = _dem(lambda x, y: 300.0 + 80.0 * np.sin(x / 170.0) * np.cos(y / 210.0))
    strip = _strip()
    cc, rr = np.meshgrid(np.linspace(0, 1999, 30), np.linspace(0, 1799, 30))
    x, y, h, ok = localize_on_dem(strip, cc, rr, dem)
    assert ok.all() and x.shape == (30, 30)
    np.testing.assert_allclose(h, dem.heights(x, y), atol=1e-6)
    c, r, st = strip.project(x, y, h)
    assert st.all() and np.abs(c - cc).max() < 1e-4 and np.abs(r - rr).max() < 1e-4


def test_rpc_and_dlt_height_iteration_on_terrain():
    """The height iteration of models without rays gives points on the DEM seen at the pixel."""
    crs = "EPSG:32632"
    e0, n0 = 500_000.0, 5_000_000.0
    dem = _dem(lambda x, y: 300.0 + 50.0 * np.sin((x - e0) / 170.0) * np.cos((y - n0) / 210.0), e0, n0 + 2000, crs=crs)
    cam = FrameCamera(focal_length_mm=50.0, pixel_size_mm=0.05, width=600, height=500)
    frame = FrameSensor(cam, [e0 + 1000, n0 + 1000, 2000.0], rotation_matrix(0.02, -0.03, 0.3), crs=crs)
    cc, rr = np.meshgrid(np.linspace(0, 599, 6), np.linspace(0, 499, 6))
    ground = np.vstack([np.column_stack([*frame.localize(cc.ravel(), rr.ravel(), h)[:2], np.full(36, h)])
                        for h in (200.0, 300.0, 400.0)])
    image = np.tile(np.column_stack([cc.ravel(), rr.ravel()]), (3, 1))
    dlt = EmpiricalSensor(DLTModel.fit(ground, image, sigma_px=0.1), 600, 500, crs=crs)

    to_utm = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    to_geo = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)

    def project(lon, lat, h):
        c, r, ok = frame.project(*to_utm.transform(lon, lat), h)
        return np.where(ok, c, np.nan), np.where(ok, r, np.nan)

    lon, lat = to_geo.transform(ground[:, 0], ground[:, 1])
    rpc = RPCSensor(fit_rpc(project, (lon.min(), lon.max(), lat.min(), lat.max(), 200.0, 400.0))[0], 600, 500)
    rng = np.random.default_rng(1)
    col, row = rng.uniform(0, 599, 300), rng.uniform(0, 499, 300)
    x0, y0, h0, ok0 = localize_on_dem(frame, col, row, dem)  # the rays: reference
    for sensor in (dlt, rpc):
        x, y, h, ok = localize_on_dem(sensor, col, row, dem)
        assert ok.all()
        if sensor is rpc:
            x, y = to_utm.transform(x, y)
        assert np.abs(x - x0).max() < 0.01 and np.abs(y - y0).max() < 0.01 and np.abs(h - h0).max() < 0.01


@pytest.fixture(scope="module")
def worldview():
    return SatelliteSensor.from_metadata(shared_data("worldview", "WV01_2012_full_metadata.xml"))


def _utm_dem_under(sensor, col, row, crs="EPSG:32644", half=1000.0):
    lon, lat, _ = sensor.localize(col, row, 100.0)
    x0, y0 = np.round(Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform(lon, lat))
    n = int(2 * half / 2.0)
    xc = x0 - half + 2.0 * (np.arange(n) + 0.5)
    yc = y0 + half - 2.0 * (np.arange(n) + 0.5)
    z = 100 + 60 * np.sin((xc[None] - x0) / 150) * np.cos((yc[:, None] - y0) / 190)
    return DEM.from_array(z, Affine(2.0, 0, x0 - half, 0, -2.0, y0 + half), crs=crs), (x0, y0)


def test_worldview_rays_with_refraction_on_a_dem(worldview):
    """Geocentric rays of the rigorous model meet a UTM DEM at points that project back to their
    pixel to 1e-6 px: the refraction shift is iterated (without it the row is 2 px off); the
    height iteration through localize() agrees to 1 cm."""
    assert worldview.crs.to_epsg() == 4979 and worldview.cartesian_crs.to_epsg() == 4978
    dem, _ = _utm_dem_under(worldview, 17000.0, 12000.0)
    cc, rr = np.meshgrid(np.linspace(16900, 17100, 12), np.linspace(11900, 12100, 12))
    lon, lat, h, ok = localize_on_dem(worldview, cc, rr, dem)
    assert ok.all()
    x, y = Transformer.from_crs("EPSG:4326", "EPSG:32644", always_xy=True).transform(lon, lat)
    np.testing.assert_allclose(h, dem.heights(x, y), atol=1e-6)
    col, row, st = worldview.project(lon, lat, h)
    assert st.all() and np.abs(col - cc).max() < 1e-6 and np.abs(row - rr).max() < 1e-6
    _, _, _, _ = straight = localize_on_dem(worldview, cc[:2, :2], rr[:2, :2], dem, ray_shift_passes=0)
    c2, r2, _ = worldview.project(*straight[:3])
    assert np.abs(r2 - rr[:2, :2]).max() > 0.5  # the shift matters at this viewing angle

    class HeightsOnly:
        crs, width, height = worldview.crs, worldview.width, worldview.height
        project, localize = worldview.project, worldview.localize

    lon2, lat2, h2, ok2 = localize_on_dem(HeightsOnly(), cc, rr, dem)
    assert ok2.all()
    x2, y2 = Transformer.from_crs("EPSG:4326", "EPSG:32644", always_xy=True).transform(lon2, lat2)
    assert np.abs(x2 - x).max() < 0.01 and np.abs(y2 - y).max() < 0.01 and np.abs(h2 - h).max() < 0.01


def test_projection_in_chunks_is_the_projection_at_once():
    strip = _strip()
    rng = np.random.default_rng(2)
    x, y, z = rng.uniform(300, 1500, (3, 37)), rng.uniform(700, 1300, (3, 37)), rng.uniform(200, 400, (3, 37))
    whole = strip.project(x, y, z)
    strip.chunk = 10  # an instance attribute: 12 calls, the last one short
    parts = strip.project(x, y, z)
    assert whole[2].sum() > 50
    for a, b in zip(whole, parts):
        assert a.shape == (3, 37)
        np.testing.assert_array_equal(a, b)


def test_geodetic_view_of_a_local_strip_localizes_at_ellipsoidal_heights():
    """GeodeticSensor: a local strip as east-north-up at an assumed origin; its localize gives the point
    of the pixel's ray at the ellipsoidal height asked for (pyproj's conversion, independently),
    and project takes it back to the pixel."""
    from pushbroom.compare.geodetic import GeodeticMapping
    from pushbroom.georef.adapters import GeodeticSensor

    strip = _strip()
    mapping = GeodeticMapping.for_local((7.0, 46.0, 400.0))
    sensor = GeodeticSensor(strip, mapping)
    assert sensor.crs.to_epsg() == 4979 and (sensor.width, sensor.height) == (2000, 1800)
    rng = np.random.default_rng(3)
    col, row, h = rng.uniform(0, 1999, 300), rng.uniform(0, 1799, 300), rng.uniform(500.0, 800.0, 300)
    lon, lat, ok = sensor.localize(col, row, h)
    assert ok.all()
    xyz = mapping.from_geodetic(lon, lat, h)
    # the point lies on the pixel's ray: the strip projects it back to the pixel
    c, r, st = strip.project(xyz[:, 0], xyz[:, 1], xyz[:, 2])
    assert st.all() and np.abs(c - col).max() < 1e-4 and np.abs(r - row).max() < 1e-4
    # its ellipsoidal height is h (pyproj: ECEF of the ENU point -> geodetic)
    ecef = mapping.frame.ecef_from_frame(xyz)
    _, _, h_pyproj = Transformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True).transform(*ecef.T)
    assert np.abs(h_pyproj - h).max() < 1e-6
    # the plane Z = h is not the ellipsoid height h: up to d^2 / 2R off (d up to 2 km here)
    x_plane, y_plane, _ = strip.localize(col, row, h - 400.0)
    assert np.hypot(x_plane - xyz[:, 0], y_plane - xyz[:, 1]).max() > 0.01
    c, r, st = sensor.project(lon, lat, h)
    assert st.all() and np.abs(c - col).max() < 1e-4
    # a height above the aircraft is not reached: not ok, nan
    lon, lat, ok = sensor.localize(col[:3], row[:3], np.full(3, 5000.0))
    assert not ok.any() and np.isnan(lon).all()


def test_body_geodetic_sensor_of_mars_and_refusals():
    from frame.errors import InputError
    from pushbroom.georef.adapters import BodyGeodeticSensor
    from pushbroom.satellite import read_csm_isd

    model = read_csm_isd(shared_data("usgscsm", "ctxLineScan.json")).sensor()
    sensor = BodyGeodeticSensor(model)
    assert sensor.crs is None and (sensor.width, sensor.height) == (5000, 11264)
    lon, lat, ok = sensor.localize(np.array([2500.0]), np.array([5600.0]), np.array([0.0]))
    assert ok.all() and 76.0 < lon[0] < 78.0 and 17.0 < lat[0] < 19.0
    with pytest.raises(InputError, match="geographic coordinates of EPSG:4979 need the Earth"):
        SatelliteSensor(model)
    with pytest.raises(InputError, match="a local frame without an ellipsoid"):
        BodyGeodeticSensor(_strip().model)
