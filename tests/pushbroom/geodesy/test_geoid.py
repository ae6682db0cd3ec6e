"""Orthometric heights of a compound CRS through a geoid grid (a synthetic grid written here).

PROJ's EGM96 transformation (EPSG:32632+5773 -> WGS 84) uses the grid ``us_nga_egm96_15.tif``.
The test writes a small GeoTIFF of that name with a known planar undulation
N = 40 + 2 (lon - 10) + 3 (lat - 45) m (bilinear interpolation reproduces it exactly) into a
temporary folder, puts it on PROJ's search path, and checks the library's heights against that
formula and against pyproj itself; afterwards the folder is removed from the search path and the
refusal without a grid is back.
"""

import shutil
import warnings

import numpy as np
import pyproj
import pytest
import rasterio
from helpers.csv_rows import read_rows as _read
from helpers.csv_rows import write_rows as _write
from rasterio.transform import Affine

from frame.errors import InputError
from pushbroom.cli import main
from pushbroom.geodesy.crs import (
    ComputationFrame,
    ecef_from_geodetic,
    geodetic_from_ecef,
    parse_crs,
)
from pushbroom.project import read_project
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block

GRID = "us_nga_egm96_15.tif"
COMPOUND = "EPSG:32632+5773"
ORIGIN = (10.4, 45.7, 0.0)


def undulation(lon, lat):
    return 40.0 + 2.0 * (np.asarray(lon) - 10.0) + 3.0 * (np.asarray(lat) - 45.0)


def _grid_installed_elsewhere():
    crs = parse_crs(COMPOUND)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # pyproj warns about the missing grid
        group = pyproj.transformer.TransformerGroup(crs, crs.geodetic_crs.to_3d())
    return group.best_available


@pytest.fixture
def synthetic_geoid(tmp_path):
    if _grid_installed_elsewhere():
        pytest.skip(f"PROJ already finds a real {GRID}: the synthetic grid would not be used")
    step = 0.25
    lons = np.arange(8.0, 13.0 + 1e-9, step)
    lats = np.arange(44.0, 48.0 + 1e-9, step)[::-1]          # rows from north to south
    lon, lat = np.meshgrid(lons, lats)
    folder = tmp_path / "proj_grids"
    folder.mkdir()
    # Grid nodes at whole multiples of the step: the pixel areas start half a step outside.
    with rasterio.open(folder / GRID, "w", driver="GTiff", height=lon.shape[0], width=lon.shape[1], count=1,
                       dtype="float32", crs="EPSG:4326",
                       transform=Affine(step, 0.0, lons[0] - step / 2, 0.0, -step, lats[0] + step / 2)) as ds:
        ds.write(undulation(lon, lat).astype(np.float32), 1)
    old = pyproj.datadir.get_data_dir()
    pyproj.datadir.append_data_dir(str(folder))
    try:
        yield old
    finally:
        pyproj.datadir.set_data_dir(old)


def _utm(lon, lat):
    return pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True).transform(lon, lat)


def test_orthometric_heights_become_ellipsoidal(synthetic_geoid):
    frame = ComputationFrame.ecef(COMPOUND)
    assert frame.height_kind == "orthometric"
    rng = np.random.default_rng(2)
    lon, lat = rng.uniform(9.0, 12.0, 200), rng.uniform(45.0, 47.0, 200)
    height = rng.uniform(-100.0, 4000.0, 200)                           # orthometric H
    e, n = _utm(lon, lat)
    coords = np.column_stack([e, n, height])
    ecef = frame.ecef_from_crs(coords)
    expected = ecef_from_geodetic(lon, lat, height + undulation(lon, lat))   # h = H + N
    print(f"geoid: max ECEF difference against h = H + N: {np.abs(ecef - expected).max() * 1000:.4f} mm")
    assert np.abs(ecef - expected).max() < 1e-3
    # pyproj's own compound -> WGS 84 3D transformation agrees.
    lon_p, lat_p, h_p = pyproj.Transformer.from_crs(COMPOUND, "EPSG:4979", always_xy=True).transform(e, n, height)
    _, _, h = geodetic_from_ecef(ecef)
    np.testing.assert_allclose(h, h_p, atol=1e-6)
    # And back: ENU frame -> orthometric heights.
    enu = ComputationFrame.enu_at(COMPOUND, 10.5, 46.0, 500.0)
    np.testing.assert_allclose(enu.from_frame(enu.to_frame(coords)), coords, atol=1e-6)


def test_without_the_grid_the_compound_crs_is_refused_again(synthetic_geoid):
    ComputationFrame.ecef(COMPOUND)           # available through the synthetic grid
    pyproj.datadir.set_data_dir(synthetic_geoid)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        with pytest.raises(InputError, match="geoid"):
            ComputationFrame.ecef(COMPOUND)


def _express(folder, frame, crs, orthometric):
    """Positions and ground points of a local block (ENU at ORIGIN) in UTM, heights h or H = h - N."""
    from pushbroom.geodesy.attitude import map_opk_from_enu_opk

    (folder / "project.toml").write_text((folder / "project.toml").read_text().replace('crs = "local"',
                                                                                     f'crs = "{crs}"'))
    for name in ("images.csv", "ground_points.csv"):
        header, rows = _read(folder / name)
        xyz = np.array([[float(r[header.index(c)]) for c in "xyz"] for r in rows])
        user = frame.from_frame(xyz)
        lon, lat, _ = geodetic_from_ecef(frame.ecef_from_frame(xyz))
        if orthometric:
            user[:, 2] -= undulation(lon, lat)
        if name == "images.csv":
            opk = np.radians([[float(r[header.index(c)]) for c in ("omega", "phi", "kappa")] for r in rows])
            opk_map = np.degrees(map_opk_from_enu_opk(frame, frame.from_frame(xyz), opk))
            for r, a in zip(rows, opk_map):
                for c, v in zip(("omega", "phi", "kappa"), a):
                    r[header.index(c)] = "%.10f" % v
        for r, p in zip(rows, user):
            for c, v in zip("xyz", p):
                r[header.index(c)] = "%.6f" % v
        _write(folder / name, header, rows)


def test_block_with_orthometric_heights_adjusts_like_the_ellipsoidal_block(synthetic_geoid, tmp_path):
    local = tmp_path / "local"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=4, points_per_image=40, control_points=5,
                                        check_points=4, seed=4), local)
    frame = ComputationFrame.enu_at("EPSG:32632", *ORIGIN)
    shutil.copytree(local, tmp_path / "h")
    _express(tmp_path / "h", frame, "EPSG:32632", orthometric=False)
    shutil.copytree(local, tmp_path / "H")
    _express(tmp_path / "H", frame, COMPOUND, orthometric=True)
    block_h, block_big_h = read_project(tmp_path / "h"), read_project(tmp_path / "H")
    assert block_big_h.computation_frame.height_kind == "orthometric"
    np.testing.assert_allclose(block_big_h.computation_frame.ecef_from_frame(block_big_h.ground_points.xyz),
                               block_h.computation_frame.ecef_from_frame(block_h.ground_points.xyz), atol=2e-6)
    for folder in ("h", "H"):
        assert main(["adjust", str(tmp_path / folder), "--quiet"]) == 0
    header, rows = _read(tmp_path / "h" / "out" / "points.csv")
    ellipsoidal = np.array([[float(r[header.index(c)]) for c in "xyz"] for r in rows])
    header, rows = _read(tmp_path / "H" / "out" / "points.csv")
    orthometric = np.array([[float(r[header.index(c)]) for c in "xyz"] for r in rows])
    lon, lat = pyproj.Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True).transform(
        ellipsoidal[:, 0], ellipsoidal[:, 1])
    np.testing.assert_allclose(orthometric[:, :2], ellipsoidal[:, :2], atol=2e-4)
    difference = orthometric[:, 2] - (ellipsoidal[:, 2] - undulation(lon, lat))
    print(f"orthometric block: max height difference against h - N {np.abs(difference).max() * 1000:.3f} mm "
          f"(N = {undulation(lon, lat).min():.2f} .. {undulation(lon, lat).max():.2f} m)")
    assert np.abs(difference).max() < 2e-4
