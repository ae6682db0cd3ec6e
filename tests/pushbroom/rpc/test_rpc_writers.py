"""Written RPB and GeoTIFF files are read back by GDAL to the same model and projections."""

import warnings

import numpy as np
import pytest
import rasterio
from rasterio.transform import RPCTransformer

from helpers.rasters import blank_geotiff
from pushbroom.rpc import RPC

pytestmark = pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")

NAMES = ["rpc_PLEIADES.xml", "rpc_WV2.xml", "rpc_IKONOS.txt", "gdal_rpc_vrt_RPC.txt", "input_pair_img_01_RPC.json"]


def ground_points(rpc):
    rng = np.random.default_rng(7)
    col = rng.uniform(0, 2 * rpc.samp_off, 50)
    row = rng.uniform(0, 2 * rpc.line_off, 50)
    h = rng.uniform(rpc.height_off - 0.5 * abs(rpc.height_scale), rpc.height_off + 0.5 * abs(rpc.height_scale), 50)
    lon, lat, converged = rpc.localize(col, row, h)
    assert converged.all()
    return lon, lat, h


def gdal_projection(rpcs, lon, lat, h):
    with RPCTransformer(rpcs) as transformer:
        row, col = transformer.rowcol(lon, lat, h, op=lambda v: v)
    return np.stack([np.asarray(col, float), np.asarray(row, float)]) - 0.5


@pytest.mark.parametrize("name", NAMES)
def test_rpb_read_back_by_gdal(rpc_data, tmp_path, name):
    rpc = RPC.from_file(rpc_data / name)
    image = blank_geotiff(tmp_path / "scene.tif")
    rpc.to_rpb(tmp_path / "scene.RPB")
    with rasterio.open(image) as dataset:
        assert dataset.rpcs is not None, "GDAL found the RPB beside the raster"
        gdal = RPC.from_gdal(dataset.rpcs.to_gdal())
        rpcs = dataset.rpcs
    assert gdal == rpc
    lon, lat, h = ground_points(rpc)
    np.testing.assert_array_equal(gdal_projection(rpcs, lon, lat, h), gdal_projection(rpc.to_rasterio(), lon, lat, h))
    # And our own RPB reader reads it back too.
    assert RPC.from_file(tmp_path / "scene.RPB") == rpc


@pytest.mark.parametrize("name", NAMES)
def test_rpc_txt_read_back_by_gdal(rpc_data, tmp_path, name):
    """GDAL reads <image>_RPC.TXT beside <image>.tif (when the raster has no RPC of its own)."""
    from pushbroom.rpc.writers import write_rpc_txt

    rpc = RPC.from_file(rpc_data / name)
    image = blank_geotiff(tmp_path / "scene.tif")
    write_rpc_txt(rpc, tmp_path / "scene_RPC.TXT")
    with rasterio.open(image) as dataset:
        assert dataset.rpcs is not None, "GDAL found the _RPC.TXT beside the raster"
        assert RPC.from_gdal(dataset.rpcs.to_gdal()) == rpc
        lon, lat, h = ground_points(rpc)
        np.testing.assert_array_equal(gdal_projection(dataset.rpcs, lon, lat, h),
                                      gdal_projection(rpc.to_rasterio(), lon, lat, h))
    assert RPC.from_file(tmp_path / "scene_RPC.TXT") == rpc


@pytest.mark.parametrize("name", NAMES)
def test_geotiff_read_back_by_gdal(rpc_data, tmp_path, name):
    rpc = RPC.from_file(rpc_data / name)
    path = rpc.to_geotiff(tmp_path / "carrier.tif", width=500, height=400)
    assert path.stat().st_size < 100_000
    with rasterio.open(path) as dataset:
        assert (dataset.width, dataset.height) == (500, 400)
        rpcs = dataset.rpcs
    gdal = RPC.from_gdal(rpcs.to_gdal())
    # GDAL turns the TIFF tag's doubles into 15-digit metadata text: equal to 1e-14 relative.
    assert_same_model(gdal, rpc, rtol=1e-14)
    lon, lat, h = ground_points(rpc)
    difference = gdal_projection(rpcs, lon, lat, h) - gdal_projection(rpc.to_rasterio(), lon, lat, h)
    assert np.max(np.abs(difference)) < 1e-6
    assert_same_model(RPC.from_file(path), rpc, rtol=1e-14)


def assert_same_model(a, b, rtol):
    for name in ("line_num", "line_den", "samp_num", "samp_den"):
        scale = np.max(np.abs(getattr(b, name)))
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=rtol * scale)
    for name in ("line_off", "samp_off", "lat_off", "lon_off", "height_off",
                 "line_scale", "samp_scale", "lat_scale", "lon_scale", "height_scale"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=rtol)


def test_geotiff_update_keeps_pixels(rpc_data, tmp_path):
    rpc = RPC.from_file(rpc_data / "rpc_IKONOS.txt")
    path = tmp_path / "image.tif"
    pixels = np.arange(48, dtype="uint8").reshape(1, 6, 8)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with rasterio.open(path, "w", driver="GTiff", width=8, height=6, count=1, dtype="uint8") as dataset:
            dataset.write(pixels)
    rpc.to_geotiff(path)
    with rasterio.open(path) as dataset:
        np.testing.assert_array_equal(dataset.read(), pixels)
        assert_same_model(RPC.from_gdal(dataset.rpcs.to_gdal()), rpc, rtol=1e-14)
