"""The RPC model and its readers against GDAL (rasterio's RPC transformer and GDAL's own readers)."""

import shutil
import warnings

import numpy as np
import pytest
import rasterio
from rasterio.transform import RPCTransformer

from pushbroom.rpc import RPC
from pushbroom.rpc.model import GDAL_PIXEL_SHIFT

#: Every RPC file of the data folder that must be read (rpc_unsupported.xml must be refused).
RPC_FILES = [
    "20191015_073816_ssc1d3_0011_basic_l1a_panchromatic_dn_RPC.TXT",
    "20200413_151408_ssc4d2_0011_basic_panchromatic_dn.rpc",
    "20200413_151408_ssc4d2_0011_basic_panchromatic_dn.rpc_adj",
    "20200413_151442_ssc4d2_0011_basic_panchromatic_dn.rpc",
    "20200413_151442_ssc4d2_0011_basic_panchromatic_dn.rpc_adj",
    "RGB.byte.rpc.vrt",
    "gdal_rpc_vrt_RPC.txt",
    "input_pair_img_01_RPC.json",
    "input_pair_img_02_RPC.json",
    "rpc_IKONOS.txt",
    "rpc_PLANET_L1A.txt",
    "rpc_PLANET_L1B.txt",
    "rpc_PLEIADES.xml",
    "rpc_SPOT6.xml",
    "rpc_WV2.xml",
]

#: GDAL's inverse stops at 0.1 px by default; ask it for a tight solution to compare with.
GDAL_OPTIONS = {"RPC_PIXEL_ERROR_THRESHOLD": 1e-6, "RPC_MAX_ITERATIONS": 100}


def image_grid(rpc, n=9, heights=5):
    """Image points over the image (or its RPC domain) at heights inside the height domain."""
    width = rpc.width if rpc.width else rpc.samp_off + rpc.samp_scale
    height = rpc.height if rpc.height else rpc.line_off + rpc.line_scale
    col0 = max(0.0, rpc.samp_off - rpc.samp_scale)
    row0 = max(0.0, rpc.line_off - rpc.line_scale)
    h_low = max(rpc.height_off - rpc.height_scale, -100.0)
    h_high = min(rpc.height_off + rpc.height_scale, 4000.0)
    col, row, h = np.meshgrid(
        np.linspace(col0, width - 1, n), np.linspace(row0, height - 1, n), np.linspace(h_low, h_high, heights)
    )
    return col.ravel(), row.ravel(), h.ravel()


def gdal_localize(rpc, col, row, h):
    with RPCTransformer(rpc.to_rasterio(), **GDAL_OPTIONS) as transformer:
        lon, lat = transformer.xy(row + GDAL_PIXEL_SHIFT, col + GDAL_PIXEL_SHIFT, h, offset="ul")
    return np.asarray(lon, dtype=float), np.asarray(lat, dtype=float)


def gdal_project(rpc, lon, lat, h):
    with RPCTransformer(rpc.to_rasterio()) as transformer:
        row, col = transformer.rowcol(lon, lat, h, op=lambda v: v)
    return np.asarray(col, dtype=float) - GDAL_PIXEL_SHIFT, np.asarray(row, dtype=float) - GDAL_PIXEL_SHIFT


@pytest.mark.parametrize("name", RPC_FILES)
def test_projection_and_localization_agree_with_gdal(rpc_data, name):
    rpc = RPC.from_file(rpc_data / name)
    col, row, h = image_grid(rpc)
    lon, lat = gdal_localize(rpc, col, row, h)
    assert np.all(np.isfinite(lon)), "GDAL localised every grid point"
    # Projection: the same ground points through both implementations.
    ours = np.stack(rpc.project(lon, lat, h))
    theirs = np.stack(gdal_project(rpc, lon, lat, h))
    assert np.max(np.abs(ours - theirs)) < 1e-6
    # Localization: our Newton against GDAL's iteration, compared in pixels.
    result = rpc.localize(col, row, h)
    assert result.converged.all()
    jacobian = rpc.project_jacobian(lon, lat, h)[..., :2]
    pixel_difference = np.einsum("nij,nj->ni", jacobian, np.stack([result.lon - lon, result.lat - lat], -1))
    assert np.max(np.abs(pixel_difference)) < 0.05
    back = np.stack(rpc.project(result.lon, result.lat, h))
    assert np.max(np.abs(back - np.stack([col, row]))) < 1e-6


@pytest.mark.parametrize(
    "name",
    [
        "rpc_IKONOS.txt",
        "rpc_PLANET_L1A.txt",
        "20200413_151408_ssc4d2_0011_basic_panchromatic_dn.rpc",
        "20191015_073816_ssc1d3_0011_basic_l1a_panchromatic_dn_RPC.TXT",
    ],
)
def test_ikonos_text_reader_equals_gdal_side_file_reader(rpc_data, tmp_path, name):
    """GDAL reads <image>_RPC.TXT beside a raster: its coefficients equal our reader's."""
    image = tmp_path / "image.tif"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with rasterio.open(image, "w", driver="GTiff", width=4, height=4, count=1, dtype="uint8"):
            pass
    shutil.copy(rpc_data / name, tmp_path / "image_RPC.TXT")
    with rasterio.open(image) as dataset:
        assert dataset.rpcs is not None
        gdal = RPC.from_gdal(dataset.rpcs.to_gdal())
    assert gdal == RPC.from_file(rpc_data / name)


def test_vrt_read_through_gdal_and_published_rasterio_value(rpc_data):
    rpc = RPC.from_file(rpc_data / "RGB.byte.rpc.vrt")
    assert (rpc.width, rpc.height) == (791, 718)
    # rasterio's documented xy(rpcs, 0, 0) at the pixel centre, z = 0 (GDAL default precision 0.1 px).
    lon, lat, converged = rpc.localize(0.0, 0.0, 0.0)
    assert converged
    jacobian = rpc.project_jacobian(lon, lat, 0.0)[:, :2]
    difference_px = jacobian @ np.array([lon + 123.47959047080701, lat - 49.52794990575094])
    assert np.max(np.abs(difference_px)) < 0.1


def test_gdal_autotest_quickbird_values(rpc_data):
    """GDAL autotest: pixel 20.5 / line 10.5 (corner-based) is our (20, 10)."""
    rpc = RPC.from_file(rpc_data / "gdal_rpc_vrt_RPC.txt")
    for h, lon_ref, lat_ref in ((0.0, 125.64830100509131, 39.869433991997553), (30.0, 125.64828521533849, 39.869345204440144)):
        lon, lat, converged = rpc.localize(20.0, 10.0, h)
        assert converged
        jacobian = rpc.project_jacobian(lon, lat, h)[:, :2]
        # GDAL's published numbers come from its default 0.1 px stopping rule.
        assert np.max(np.abs(jacobian @ np.array([lon - lon_ref, lat - lat_ref]))) < 0.1


def test_skysat_l1a_and_l1b_project_equally(rpc_data):
    l1a = RPC.from_file(rpc_data / "rpc_PLANET_L1A.txt")
    l1b = RPC.from_file(rpc_data / "rpc_PLANET_L1B.txt")
    col, row, h = image_grid(l1a)
    lon, lat, converged = l1a.localize(col, row, h)
    assert converged.all()
    col_a, row_a = l1a.project(lon, lat, h)
    col_b, row_b = l1b.project(lon, lat, h)
    # Same ground model, different image sizes: the normalised image coordinates are equal,
    # so the images are related by the scaling of their offsets and scales.
    assert l1a.samp_scale != l1b.samp_scale
    np.testing.assert_allclose((col_a - l1a.samp_off) / l1a.samp_scale, (col_b - l1b.samp_off) / l1b.samp_scale, atol=1e-12)
    np.testing.assert_allclose((row_a - l1a.line_off) / l1a.line_scale, (row_b - l1b.line_off) / l1b.line_scale, atol=1e-12)


def test_skysat_l1a_corner_localization(rpc_data):
    rpc = RPC.from_file(rpc_data / "20191015_073816_ssc1d3_0011_basic_l1a_panchromatic_dn_RPC.TXT")
    lon, lat, converged = rpc.localize(0.0, 0.0, 90.0)
    assert converged
    assert abs(lon - 49.64978690740091) < 1e-7 and abs(lat - 25.93421129751984) < 1e-7
    # At 70 m the same corner is localised too (the model is regular there: the residual
    # reaches 1e-8 px and GDAL finds the same point); see docs/rpc.md.
    lon70, lat70, converged70 = rpc.localize(0.0, 0.0, 70.0)
    assert converged70
    gdal_lon, gdal_lat = gdal_localize(rpc, np.array([0.0]), np.array([0.0]), np.array([70.0]))
    assert abs(lon70 - gdal_lon[0]) < 1e-9 and abs(lat70 - gdal_lat[0]) < 1e-9


def test_non_convergence_is_reported_per_point(rpc_data):
    rpc = RPC.from_file(rpc_data / "20191015_073816_ssc1d3_0011_basic_l1a_panchromatic_dn_RPC.TXT")
    col = np.array([0.0, 1e12, 500.0])
    row = np.array([0.0, 1e12, 300.0])
    result = rpc.localize(col, row, 90.0)
    assert result.converged.tolist() == [True, False, True]
    assert np.isnan(result.lon[1]) and np.isnan(result.lat[1])
    assert abs(result.lon[0] - 49.64978690740091) < 1e-7
    # A budget of one iteration is not enough anywhere: reported, not raised.
    assert not rpc.localize(col, row, 90.0, max_iterations=1).converged.any()


def test_unit_matches_reproduced(rpc_data):
    """s2p's 125 matches between two Pleiades crops, predicted from their RPCs at five heights."""
    rpc1 = RPC.from_file(rpc_data / "input_pair_img_01_RPC.json")
    rpc2 = RPC.from_file(rpc_data / "input_pair_img_02_RPC.json")
    matches = np.loadtxt(rpc_data / "unit_matches_from_rpc.txt")
    assert matches.shape == (125, 4)
    heights = np.array([-20.0, 637.5, 1295.0, 1952.5, 2610.0])
    x1 = np.repeat(matches[:, 0:1], 5, axis=1)
    y1 = np.repeat(matches[:, 1:2], 5, axis=1)
    h = np.broadcast_to(heights, x1.shape)
    lon, lat, converged = rpc1.localize(x1, y1, h)
    assert converged.all()
    x2, y2 = rpc2.project(lon, lat, h)
    error = np.hypot(x2 - matches[:, 2:3], y2 - matches[:, 3:4])  # (125, 5)
    best = np.argmin(error, axis=1)
    assert np.bincount(best, minlength=5).tolist() == [25] * 5
    assert np.max(error[np.arange(125), best]) < 0.01


def test_jacobian_against_finite_differences(rpc_data):
    rpc = RPC.from_file(rpc_data / "rpc_PLEIADES.xml")
    col, row, h = image_grid(rpc, n=4, heights=3)
    lon, lat, _ = rpc.localize(col, row, h)
    jacobian = rpc.project_jacobian(lon, lat, h)
    steps = (1e-7, 1e-7, 1e-2)
    for k, step in enumerate(steps):
        args_plus = [lon, lat, h]
        args_minus = [lon, lat, h]
        args_plus = [a + step if i == k else a for i, a in enumerate(args_plus)]
        args_minus = [a - step if i == k else a for i, a in enumerate(args_minus)]
        numeric = (np.stack(rpc.project(*args_plus)) - np.stack(rpc.project(*args_minus))) / (2 * step)
        np.testing.assert_allclose(jacobian[:, :, k].T, numeric, rtol=1e-6, atol=1e-6 * np.abs(numeric).max())


def test_dimap_first_pixel_is_one(rpc_data):
    """DIMAP counts from (1, 1): the image centre of a 40000-pixel-wide image is col 19999.5."""
    rpc = RPC.from_file(rpc_data / "rpc_PLEIADES.xml")
    text = (rpc_data / "rpc_PLEIADES.xml").read_text()
    samp_off_in_file = float(text.split("<SAMP_OFF>")[1].split("<")[0])
    assert rpc.samp_off == samp_off_in_file - 1.0
    assert rpc.width == 40000 and rpc.samp_off == (rpc.width - 1) / 2


def test_digitalglobe_xml_values(rpc_data):
    rpc = RPC.from_file(rpc_data / "rpc_WV2.xml")
    assert (rpc.line_off, rpc.samp_off, rpc.height_scale) == (10108.0, 14104.0, 501.0)
    assert rpc.line_num[0] == 1.594159e-03 and rpc.samp_den[19] == 0.0
    assert (rpc.width, rpc.height) == (28244, 20289)


def test_termwise_polynomials_equal_the_monomial_basis():
    from pushbroom.rpc.model import monomials, polynomial

    rng = np.random.default_rng(9)
    c = rng.normal(size=20)
    L, P, H = rng.uniform(-1.2, 1.2, (3, 50))
    np.testing.assert_allclose(polynomial(c, L, P, H), monomials(L, P, H) @ c, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("name", ["rpc_PLEIADES.xml", "rpc_SPOT6.xml"])
def test_dimap_reader_equals_gdal_pleiades_reader(rpc_data, tmp_path, name):
    """GDAL reads RPC_<id>.XML beside IMG_<id>_R1C1.TIF (with DIM_<id>.XML); it shifts DIMAP's
    first pixel (1, 1) to (0, 0) exactly as our reader does."""
    base = "PHR1A_P_201401010000000_SEN_000000_0001"
    image = tmp_path / f"IMG_{base}_R1C1.TIF"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with rasterio.open(image, "w", driver="GTiff", width=4, height=4, count=1, dtype="uint8"):
            pass
    shutil.copy(rpc_data / name, tmp_path / f"RPC_{base}.XML")
    (tmp_path / f"DIM_{base}.XML").write_text(
        '<?xml version="1.0"?><Dimap_Document><Metadata_Identification>'
        '<METADATA_FORMAT version="2.0">DIMAP</METADATA_FORMAT><METADATA_PROFILE>PHR_SENSOR</METADATA_PROFILE>'
        "</Metadata_Identification></Dimap_Document>"
    )
    with rasterio.open(image) as dataset:
        assert dataset.rpcs is not None
        gdal = RPC.from_gdal(dataset.rpcs.to_gdal())
    assert gdal == RPC.from_file(rpc_data / name)


def test_digitalglobe_xml_reader_equals_gdal_reader(rpc_data, tmp_path):
    """GDAL reads <image>.XML (DigitalGlobe isd) beside the raster."""
    image = tmp_path / "scene.tif"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with rasterio.open(image, "w", driver="GTiff", width=4, height=4, count=1, dtype="uint8"):
            pass
    shutil.copy(rpc_data / "rpc_WV2.xml", tmp_path / "scene.XML")
    with rasterio.open(image) as dataset:
        assert RPC.from_gdal(dataset.rpcs.to_gdal()) == RPC.from_file(rpc_data / "rpc_WV2.xml")
