"""Written RPB and GeoTIFF files are read back by GDAL to the same model and projections."""

import warnings

import numpy as np
import pytest
import rasterio
from rasterio.transform import RPCTransformer

from frame.errors import InputError
from helpers.rasters import blank_geotiff
from helpers.synthetic_rpc import plane_rpc
from pushbroom.rpc import RPC
from pushbroom.rpc.writers import rpb_text, rpc_json_text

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


# Issue 13, item 3: write_geotiff updated an existing GeoTIFF in place (the user's image), and
# `rpc refine ... OUT.tif` wrote a blank raster.  Now a copy of the image is written, atomically.


def _image(path, compress="lzw", overviews=False, **profile):
    """A 3-band 16-bit image of 40 x 30 pixels with nodata and its own (plane) RPC, the pixels returned."""
    pixels = (np.arange(3 * 30 * 40, dtype="uint16").reshape(3, 30, 40) * 7) % 4099
    options = dict(driver="GTiff", width=40, height=30, count=3, dtype="uint16", nodata=4098, compress=compress,
                   rpcs=plane_rpc().to_rasterio())
    options.update(profile)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with rasterio.open(path, "w", **options) as dataset:
            dataset.write(pixels.astype(options["dtype"]))
            if overviews:
                dataset.build_overviews([2, 4])
    return pixels.astype(options["dtype"])


def test_geotiff_copy_keeps_the_pixels_and_never_touches_the_image(rpc_data, tmp_path):
    rpc = RPC.from_file(rpc_data / "rpc_IKONOS.txt")
    source = tmp_path / "scene.tif"
    pixels = _image(source, overviews=True)
    before = source.read_bytes()
    out = tmp_path / "refined.tif"
    assert rpc.to_geotiff(out, image=source) == out
    with rasterio.open(out) as dataset:
        np.testing.assert_array_equal(dataset.read(), pixels)
        assert (dataset.count, dataset.dtypes[0], dataset.nodata) == (3, "uint16", 4098)
        assert dataset.compression.value == "LZW" and dataset.overviews(1) == [2, 4]
        assert_same_model(RPC.from_gdal(dataset.rpcs.to_gdal()), rpc, rtol=1e-14)
    assert source.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["refined.tif", "scene.tif"]  # no temporaries left

    # a file written here is replaced; the image itself, or any raster not written here, is refused
    other = plane_rpc(samp_off=20.0, line_off=15.0, samp_scale=20.0, line_scale=15.0)
    other.to_geotiff(out, image=source)
    assert RPC.from_file(out) == other
    for target, image in ((source, source), (source, None), (tmp_path / "scene_copy.tif", None)):
        if target.name == "scene_copy.tif":
            target.write_bytes(before)
        with pytest.raises(InputError, match="never"):
            rpc.to_geotiff(target, image=image)
        assert target.read_bytes() == before


def test_geotiff_copy_of_a_lossy_image_is_lossless_and_checks_the_size(tmp_path):
    source = tmp_path / "scene.tif"
    _image(source, compress="jpeg", count=3, dtype="uint8", nodata=None, photometric="rgb")
    with rasterio.open(source) as dataset:
        decoded = dataset.read()
    out = plane_rpc(width=40, height=30).to_geotiff(tmp_path / "copy.tif", image=source)
    with rasterio.open(out) as dataset:
        assert dataset.compression.value == "DEFLATE"
        np.testing.assert_array_equal(dataset.read(), decoded)
    with pytest.raises(InputError, match="the image is 40 x 30 pixels, the RPC is of an image of 41 x 30"):
        plane_rpc(width=41, height=30).to_geotiff(tmp_path / "wrong.tif", image=source)
    assert not (tmp_path / "wrong.tif").exists()


def test_rpb_json_and_txt_keep_the_satellite_size_and_errors(tmp_path):
    rpc = plane_rpc(width=1000, height=800, satellite_id="WV02", err_bias=1.5, err_rand=0.25)
    rpc.to_rpb(tmp_path / "m.rpb")
    (tmp_path / "m.json").write_text(rpc_json_text(rpc))
    for name in ("m.rpb", "m.json"):
        back = RPC.from_file(tmp_path / name)
        assert back == rpc and back.satellite_id == "WV02" and (back.err_bias, back.err_rand) == (1.5, 0.25)
    assert 'satId = "WV02";' in (tmp_path / "m.rpb").read_text()
    assert (RPC.from_file(tmp_path / "m.json").width, RPC.from_file(tmp_path / "m.json").height) == (1000, 800)
    unknown = plane_rpc()
    assert 'satId = "UNKNOWN";' in rpb_text(unknown) and RPC.from_gdal(unknown.to_gdal()).satellite_id is None
    (tmp_path / "u.rpb").write_text(rpb_text(unknown))
    assert RPC.from_file(tmp_path / "u.rpb").satellite_id is None
