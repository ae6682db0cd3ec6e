"""Orthorectification with vendor models: the WorldView rigorous model (`pushbroom ortho --metadata`,
geocentric rays with refraction and aberration) and the IKONOS RPC (`--rpc FILE`, height
iteration).  Each renders a synthetic texture draped on a synthetic UTM DEM into a window of a
full-size sparse image, which is orthorectified and placed against the texture."""

import numpy as np
import pytest
import rasterio
from affine import Affine
from pyproj import Transformer
from rasterio.windows import Window

from helpers.shared_data import shared_data
from pushbroom.cli import main
from pushbroom.dem import DEM, localize_on_dem
from pushbroom.georef.adapters import RPCSensor, SatelliteSensor
from pushbroom.georef.model_file import load_sensor_model

UTM44 = "EPSG:32644"
C0, R0, HALF = 17000, 12000, 80  # the rendered window: cols, rows C0 +- HALF, R0 +- HALF


@pytest.fixture(scope="module")
def worldview():
    return SatelliteSensor.from_metadata(shared_data("worldview", "WV01_2012_full_metadata.xml"))


def test_worldview_orthoimage_is_placed_within_0_3_px(scene, worldview, tmp_path, capsys):
    metadata = shared_data("worldview", "WV01_2012_full_metadata.xml")
    lon, lat, _ = worldview.localize(float(C0), float(R0), 100.0)
    x0, y0 = np.round(Transformer.from_crs("EPSG:4326", UTM44, always_xy=True).transform(lon, lat))

    def terrain(x, y):
        return 100 + 60 * np.sin((x - x0) / 150) * np.cos((y - y0) / 190)

    def texture(x, y):  # the scene's texture moved under this image
        return scene.texture(np.asarray(x) - x0 + scene.E0 + 1000, np.asarray(y) - y0 + scene.N0 + 800)

    res, n = 1.0, 800
    xc = x0 - 400 + res * (np.arange(n) + 0.5)
    yc = y0 + 400 - res * (np.arange(n) + 0.5)
    dem_path = tmp_path / "dem44.tif"
    with rasterio.open(dem_path, "w", driver="GTiff", width=n, height=n, count=1, dtype="float64", crs=UTM44,
                       transform=Affine(res, 0, x0 - 400, 0, -res, y0 + 400)) as ds:
        ds.write(terrain(xc[None], yc[:, None]), 1)
    dem = DEM.from_file(dem_path)
    cc, rr = np.meshgrid(np.arange(C0 - HALF, C0 + HALF + 1.0), np.arange(R0 - HALF, R0 + HALF + 1.0))
    glon, glat, _, ok = localize_on_dem(worldview, cc, rr, dem)
    assert ok.all()
    gx, gy = Transformer.from_crs("EPSG:4326", UTM44, always_xy=True).transform(glon, glat)
    image = tmp_path / "wv_sparse.tif"
    with rasterio.open(image, "w", driver="GTiff", width=worldview.width, height=worldview.height, count=1,
                       dtype="float32", tiled=True, blockxsize=256, blockysize=256, sparse_ok=True, nodata=-1.0) as ds:
        ds.write(texture(gx, gy).astype(np.float32)[None],
                 window=Window(C0 - HALF, R0 - HALF, 2 * HALF + 1, 2 * HALF + 1))
    assert image.stat().st_size < 5_000_000  # 35180 x 23969 px, nearly all of it unwritten

    # the output inside the rendered window's ground footprint
    inner = (slice(15, -15), slice(15, -15))
    bounds = (np.ceil(gx[inner].min()), np.ceil(gy[inner].min()), np.floor(gx[inner].max()), np.floor(gy[inner].max()))
    model = tmp_path / "wv.toml"
    model.write_text(f'type = "satellite"\nmetadata = "{metadata.resolve().as_posix()}"\n')
    assert isinstance(load_sensor_model(model), SatelliteSensor)
    out = tmp_path / "wv_ortho.tif"
    code = main(["ortho", str(image), "--metadata", str(metadata), "--dem", str(dem_path), "--crs", UTM44,
                 "--bounds", *map(str, bounds), "--resolution", "0.5", "--tile", "64", "--out", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    with rasterio.open(out) as ds:
        ortho, transform = ds.read(1), ds.transform
        assert ds.crs.to_epsg() == 32644
    ortho = np.where(ortho == -1.0, np.nan, ortho)
    assert np.isfinite(ortho).mean() > 0.6
    shifts = scene.placement(ortho, transform, texture)
    assert len(shifts) >= 7 and np.abs(shifts).max() < 0.3, shifts


def test_vendor_rpc_orthoimage_is_placed_within_0_3_px(scene, tmp_path, capsys):
    """The IKONOS RPC (`--rpc FILE`): texture rendered by the RPC's height iteration on a UTM 21S
    DEM into a window of a sparse 12668 x 10248 image, orthorectified through project()."""
    ikonos = shared_data("rpc", "rpc_IKONOS.txt")
    sensor = RPCSensor.from_file(ikonos, width=12668, height=10248)
    utm = "EPSG:32721"
    c0, r0, half = 6000, 5000, 80
    lon, lat, _ = sensor.localize(float(c0), float(r0), 30.0)
    to_utm = Transformer.from_crs("EPSG:4326", utm, always_xy=True)
    x0, y0 = np.round(to_utm.transform(lon, lat))

    def texture(x, y):
        return scene.texture(np.asarray(x) - x0 + scene.E0 + 1000, np.asarray(y) - y0 + scene.N0 + 800)

    n = 600
    xc, yc = x0 - 300 + np.arange(n) + 0.5, y0 + 300 - np.arange(n) - 0.5
    dem_path = tmp_path / "dem21.tif"
    with rasterio.open(dem_path, "w", driver="GTiff", width=n, height=n, count=1, dtype="float64", crs=utm,
                       transform=Affine(1.0, 0, x0 - 300, 0, -1.0, y0 + 300)) as ds:
        ds.write(30 + 40 * np.sin((xc[None] - x0) / 120) * np.cos((yc[:, None] - y0) / 150), 1)
    cc, rr = np.meshgrid(np.arange(c0 - half, c0 + half + 1.0), np.arange(r0 - half, r0 + half + 1.0))
    glon, glat, _, ok = localize_on_dem(sensor, cc, rr, DEM.from_file(dem_path))
    assert ok.all()
    gx, gy = to_utm.transform(glon, glat)
    image = tmp_path / "ikonos_sparse.tif"
    with rasterio.open(image, "w", driver="GTiff", width=sensor.width, height=sensor.height, count=1, dtype="float32",
                       tiled=True, blockxsize=256, blockysize=256, sparse_ok=True, nodata=-1.0) as ds:
        ds.write(texture(gx, gy).astype(np.float32)[None], window=Window(c0 - half, r0 - half, 2 * half + 1, 2 * half + 1))
    inner = (slice(15, -15), slice(15, -15))
    bounds = (np.ceil(gx[inner].min()), np.ceil(gy[inner].min()), np.floor(gx[inner].max()), np.floor(gy[inner].max()))
    out = tmp_path / "ikonos_ortho.tif"
    code = main(["ortho", str(image), "--rpc", str(ikonos), "--dem", str(dem_path), "--crs", utm, "--bounds",
                 *map(str, bounds), "--resolution", "1.0", "--tile", "64", "--out", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    with rasterio.open(out) as ds:
        ortho, transform = ds.read(1), ds.transform
    ortho = np.where(ortho == -1.0, np.nan, ortho)
    shifts = scene.placement(ortho, transform, texture)
    assert len(shifts) >= 7 and np.abs(shifts).max() < 0.3, shifts
