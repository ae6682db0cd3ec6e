"""Empirical models fitted to a vendor RPC over a 2 km window with relief.

The vendor RPC is evaluated by rasterio's RPC transformer (GDAL), independent of this library.
Ground: a 2 km x 2 km window around the RPC's ground offset, in UTM (pyproj), heights over a
relief of 300 m.  Control: 40 random points of a 21 x 21 grid; check: the other 401 grid
points.  Expected: the affine transformation with elevation and the DLT sub-pixel at the check
points, the 2D polynomial clearly worse (it cannot know the relief displacement).
"""

from pathlib import Path

import numpy as np
import pytest

from helpers.shared_data import shared_data
from pushbroom.empirical import AffineModel, DLTModel, Poly2DModel

rasterio_transform = pytest.importorskip("rasterio.transform")
rasterio_rpc = pytest.importorskip("rasterio.rpc")
pyproj = pytest.importorskip("pyproj")


def read_rpc_txt(path: Path):
    """Minimal reader of ``KEY: value`` RPC text files (IKONOS, SkySat) into a rasterio RPC."""
    values = {}
    for line in path.read_text().splitlines():
        if ":" not in line:
            continue
        key, value = line.split(":", 1)
        values[key.strip().upper()] = float(value.split()[0])

    def coefficients(prefix):
        return [values[f"{prefix}_{i}"] for i in range(1, 21)]

    return rasterio_rpc.RPC(
        height_off=values["HEIGHT_OFF"], height_scale=values["HEIGHT_SCALE"],
        lat_off=values["LAT_OFF"], lat_scale=values["LAT_SCALE"],
        long_off=values["LONG_OFF"], long_scale=values["LONG_SCALE"],
        line_off=values["LINE_OFF"], line_scale=values["LINE_SCALE"],
        samp_off=values["SAMP_OFF"], samp_scale=values["SAMP_SCALE"],
        line_num_coeff=coefficients("LINE_NUM_COEFF"), line_den_coeff=coefficients("LINE_DEN_COEFF"),
        samp_num_coeff=coefficients("SAMP_NUM_COEFF"), samp_den_coeff=coefficients("SAMP_DEN_COEFF"),
    )


def window(rpc, heights, n=21, size_m=2000.0):
    """Grid over a size_m window: UTM (E, N, h) and RPC00B image (col, row), (0, 0) = pixel centre."""
    zone = int((rpc.long_off + 180.0) // 6.0) + 1
    epsg = (32600 if rpc.lat_off >= 0 else 32700) + zone
    to_utm = pyproj.Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True)
    e0, n0 = to_utm.transform(rpc.long_off, rpc.lat_off)
    s = np.linspace(-size_m / 2, size_m / 2, n)
    east, north = np.meshgrid(e0 + s, n0 + s)
    east, north = east.ravel(), north.ravel()
    low, high = heights
    # Relief: the full [low, high] range over the window, hills and valleys.
    shape = 0.5 + 0.5 * np.sin(2 * np.pi * (east - e0) / 1700.0) * np.cos(2 * np.pi * (north - n0) / 1300.0)
    h = low + (high - low) * shape
    lon, lat = to_utm.transform(east, north, direction="INVERSE")
    with rasterio_transform.RPCTransformer(rpc) as transformer:
        rows, cols = transformer.rowcol(lon, lat, h, op=lambda v: v)
    # GDAL's pixel/line count from the top-left corner; RPC00B pixel centres are 0.5 less.
    col_row = np.column_stack([np.asarray(cols, float) - 0.5, np.asarray(rows, float) - 0.5])
    return np.column_stack([east, north, h]), col_row, (lon, lat, to_utm)


CASES = {
    # IKONOS (1 m GSD, 2000 x 2000 px window): height range of the RPC -54..110 m; 300 m of
    # relief extends it a little (its height terms are nearly linear).
    "rpc_IKONOS.txt": (-50.0, 250.0),
}


def rmse(v):
    return float(np.sqrt(np.mean(np.sum(v**2, axis=1))))


@pytest.mark.parametrize("name", sorted(CASES))
def test_empirical_models_on_vendor_rpc_window(name):
    path = shared_data("rpc", name)
    rpc = read_rpc_txt(path)
    ground, image, _ = window(rpc, CASES[name])
    rng = np.random.default_rng(5)
    control = rng.choice(len(ground), 40, replace=False)
    check = np.setdiff1d(np.arange(len(ground)), control)

    errors = {}
    for label, cls in (("affine", AffineModel), ("dlt", DLTModel)):
        model = cls.fit(ground[control], image[control], sigma_px=0.5)
        projection = model.project(ground[check])
        assert np.all(projection.status == 0)
        errors[label] = projection.col_row - image[check]
    poly = Poly2DModel.fit(image[control], ground[control, :2], degree=3, sigma_m=0.5)
    projection = poly.project(ground[check])
    assert np.all(projection.status == 0)
    errors["poly2d"] = projection.col_row - image[check]
    summary = {k: (rmse(v), float(np.abs(v).max())) for k, v in errors.items()}
    print(name, {k: f"rmse {a:.3f} px, max {b:.3f} px" for k, (a, b) in summary.items()})

    # 3D affine and DLT: sub-pixel at independent check points.
    for label in ("affine", "dlt"):
        assert summary[label][0] < 0.5, (label, summary[label])
        assert summary[label][1] < 1.0, (label, summary[label])
    # The 2D polynomial cannot model relief displacement: clearly worse.
    assert summary["poly2d"][0] > 3.0
    assert summary["poly2d"][0] > 10 * summary["dlt"][0]


@pytest.mark.parametrize("name", sorted(CASES))
def test_localize_agrees_with_rasterio(name):
    """DLT localize (image + height -> ground) against the RPC's own inverse (rasterio xy)."""
    path = shared_data("rpc", name)
    rpc = read_rpc_txt(path)
    ground, image, (_, _, to_utm) = window(rpc, CASES[name])
    model = DLTModel.fit(ground[::7], image[::7], sigma_px=0.5)
    sample = np.arange(3, len(ground), 11)
    located = model.localize(image[sample], ground[sample, 2])
    assert np.all(located.status == 0)
    with rasterio_transform.RPCTransformer(rpc) as transformer:
        lon, lat = transformer.xy(image[sample, 1], image[sample, 0], ground[sample, 2], offset="center")
    east, north = to_utm.transform(np.asarray(lon), np.asarray(lat))
    reference = np.column_stack([east, north])
    # Ground sample distance ~1 m: sub-pixel image accuracy means well under a metre here.
    assert np.max(np.abs(located.xyz[:, :2] - reference)) < 0.6
    np.testing.assert_allclose(located.xyz[:, 2], ground[sample, 2])
