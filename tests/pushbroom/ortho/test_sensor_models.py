"""Orthorectification with every sensor model of the library on the synthetic scene (conftest.py):
an RPC fitted to a smooth pushbroom strip and a DLT fitted to the frame camera; each orthoimage
is placed against the truth texture by the least-squares shift of conftest.placement."""

import numpy as np
import pytest
import rasterio
from pyproj import Transformer

from frame.errors import InputError
from helpers.shared_data import optional_shared_data
from pushbroom.dem import localize_on_dem
from pushbroom.empirical import AffineModel, DLTModel
from pushbroom.georef.adapters import EmpiricalSensor, RPCSensor
from pushbroom.ortho import orthorectify

from .conftest import frame_control


def _read(path):
    with rasterio.open(path) as ds:
        return ds.read(1), ds.transform


def test_rpc_fitted_to_a_strip_is_placed_within_0_3_px(scene, smooth_strip, tmp_path):
    strip, image, rpc, report = smooth_strip
    assert report.max_error_px < 1e-3  # the RPC reproduces the strip: the test is of the ortho path
    sensor = RPCSensor(rpc)
    assert sensor.crs.to_epsg() == 4979 and (sensor.width, sensor.height) == (500, 600)
    res = orthorectify(sensor, image, scene.dem, tmp_path / "rpc.tif", crs=scene.crs, resolution=1.0, tile=128,
                       progress=False)
    ortho, transform = _read(res.path)
    shifts = scene.placement(ortho, transform, scene.texture)
    assert len(shifts) >= 7 and np.abs(shifts).max() < 0.3, shifts
    # the same raster as with the rigorous strip model, but for the RPC's sub-millipixel misfit
    ref = orthorectify(strip, image, scene.dem, tmp_path / "strip.tif", crs=scene.crs, resolution=1.0, tile=128,
                       progress=False)
    rigorous, t2 = _read(ref.path)
    assert t2 == transform and rigorous.shape == ortho.shape
    both = np.isfinite(rigorous) & np.isfinite(ortho)
    assert both.mean() > 0.5
    np.testing.assert_allclose(ortho[both], rigorous[both], atol=0.05)  # texture values 0..230


def test_rpc_localize_on_dem_agrees_with_the_strip_rays(scene, smooth_strip):
    """Height iteration of the RPC vs the first ray hit of the rigorous strip: the same ground point."""
    strip, _, rpc, _ = smooth_strip
    rng = np.random.default_rng(3)
    col, row = rng.uniform(0, 499, 300), rng.uniform(0, 599, 300)
    x, y, h, ok = localize_on_dem(strip, col, row, scene.dem)
    lon, lat, h_rpc, ok_rpc = localize_on_dem(RPCSensor(rpc), col, row, scene.dem)
    assert ok.all() and ok_rpc.all()
    ex, ey = Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True).transform(lon, lat)
    assert np.abs(ex - x).max() < 0.01 and np.abs(ey - y).max() < 0.01  # m
    assert np.abs(h_rpc - h).max() < 0.01


def test_dlt_fitted_to_the_frame_camera_is_placed_within_0_3_px(scene, tmp_path):
    """The DLT is the collinearity of a camera without distortion: fitted to the frame image it is exact."""
    ground, image = frame_control(scene.frame)
    dlt = DLTModel.fit(ground, image, sigma_px=0.1)
    assert np.abs(dlt.fit_result.residuals).max() < 1e-4
    sensor = EmpiricalSensor(dlt, scene.frame.width, scene.frame.height, crs=scene.crs)
    res = orthorectify(sensor, scene.frame_image, scene.dem, tmp_path / "dlt.tif", crs=scene.crs, resolution=1.0,
                       tile=128, progress=False)
    ortho, transform = _read(res.path)
    shifts = scene.placement(ortho, transform, scene.texture)
    assert len(shifts) >= 7 and np.abs(shifts).max() < 0.3, shifts
    # localisation on the DEM by the height iteration meets the frame rays' first hits
    rng = np.random.default_rng(4)
    col, row = rng.uniform(0, 599, 200), rng.uniform(0, 499, 200)
    x, y, h, ok = localize_on_dem(scene.frame, col, row, scene.dem)
    x2, y2, h2, ok2 = localize_on_dem(sensor, col, row, scene.dem)
    assert ok.all() and ok2.all()
    assert np.abs(x2 - x).max() < 0.01 and np.abs(y2 - y).max() < 0.01 and np.abs(h2 - h).max() < 0.01


def test_affine_model_through_the_interface(scene):
    """The affine model (a parallel projection) agrees with its own project/localize, shapes kept."""
    ground, image = frame_control(scene.frame)
    affine = AffineModel.fit(ground, image, sigma_px=1.0)
    sensor = EmpiricalSensor(affine, 600, 500, crs=scene.crs)
    x, y, ok = sensor.localize(np.full((3, 4), 100.0), np.full((3, 4), 200.0), np.full((3, 4), 300.0))
    assert x.shape == (3, 4) and ok.all()
    col, row, ok2 = sensor.project(x, y, 300.0)
    np.testing.assert_allclose(col, 100.0, atol=1e-8)
    np.testing.assert_allclose(row, 200.0, atol=1e-8)
    expected = affine.project(np.column_stack([x.ravel(), y.ravel(), np.full(12, 300.0)])).col_row
    np.testing.assert_allclose(np.column_stack([col.ravel(), row.ravel()]), expected, atol=1e-12)


def test_adapters_refuse_bad_arguments(smooth_strip):
    _, _, rpc, _ = smooth_strip
    with pytest.raises(InputError, match="does not state the image width"):
        RPCSensor(rpc.replace(width=None))
    with pytest.raises(InputError, match="'model' must be a fitted DLTModel"):
        EmpiricalSensor(rpc, 10, 10)
    with pytest.raises(InputError, match="'height' must be a positive integer"):
        EmpiricalSensor.__new__(EmpiricalSensor).__init__(DLTModel.__new__(DLTModel), 10, 0)


def test_adapters_survive_pickling_as_dask_sends_them(scene, smooth_strip):
    """The Dask path ships the sensor to the workers by pickle: every adapter projects the same after it."""
    import pickle

    from pushbroom.georef.adapters import SatelliteSensor

    strip, _, rpc, _ = smooth_strip
    ground, image = frame_control(scene.frame)
    sensors = [strip, RPCSensor(rpc), EmpiricalSensor(DLTModel.fit(ground, image), 600, 500, crs=scene.crs)]
    worldview = optional_shared_data("worldview", "WV01_2012_full_metadata.xml")
    if worldview is not None:
        sensors.append(SatelliteSensor.from_metadata(worldview))
    to_geo = Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True)
    x, y, z = scene.E0 + np.linspace(800, 1100, 9), scene.N0 + np.linspace(500, 800, 9), np.full(9, 320.0)
    for sensor in sensors:
        pts = (x, y, z) if sensor.crs.to_epsg() == 32632 else (*to_geo.transform(x, y), z)
        if isinstance(sensor, SatelliteSensor):
            pts = sensor.localize(np.linspace(100, 30000, 9), np.linspace(100, 20000, 9), z)[:2] + (z,)
        before = sensor.project(*pts)
        after = pickle.loads(pickle.dumps(sensor)).project(*pts)
        assert before[2].all(), type(sensor).__name__
        for a, b in zip(before, after):
            np.testing.assert_array_equal(a, b)
