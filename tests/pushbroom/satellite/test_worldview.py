"""The WorldView rigorous model against the vendor RPC of the same file (real data)."""

import xml.etree.ElementTree as ET
import numpy as np
import pytest

from frame.errors import ProjectFormatError
from helpers.shared_data import SHARED_DATA, shared_data
from pushbroom.satellite.model import STATUS_OK, STATUS_OUTSIDE, Corrections
from pushbroom.satellite.worldview import read_worldview

WV01 = SHARED_DATA / "worldview" / "WV01_2012_full_metadata.xml"


@pytest.fixture(autouse=True)
def _real_data():
    """Every test of this module reads the real WorldView-1 metadata."""
    shared_data("worldview", "WV01_2012_full_metadata.xml")


class _VendorRpc:
    """Minimal RPC00B evaluator of the file's <RPB> (ground -> image), for comparison only."""

    def __init__(self, path):
        image = ET.parse(path).getroot().find("RPB/IMAGE")
        self.values = {e.tag: e.text for e in image}
        self.coef = {name: np.array(image.find(f"{name}List/{name}").text.split(), float)
                     for name in ("LINENUMCOEF", "LINEDENCOEF", "SAMPNUMCOEF", "SAMPDENCOEF")}

    def __getitem__(self, key):
        return float(self.values[key])

    def project(self, lon, lat, h):
        p = (lat - self["LATOFFSET"]) / self["LATSCALE"]
        l = (lon - self["LONGOFFSET"]) / self["LONGSCALE"]
        z = (np.broadcast_to(h, np.shape(lat)) - self["HEIGHTOFFSET"]) / self["HEIGHTSCALE"]
        t = np.stack([np.ones_like(p), l, p, z, l * p, l * z, p * z, l * l, p * p, z * z,
                      p * l * z, l ** 3, l * p * p, l * z * z, l * l * p, p ** 3, p * z * z,
                      l * l * z, p * p * z, z ** 3])
        c = self.coef
        row = c["LINENUMCOEF"] @ t / (c["LINEDENCOEF"] @ t) * self["LINESCALE"] + self["LINEOFFSET"]
        col = c["SAMPNUMCOEF"] @ t / (c["SAMPDENCOEF"] @ t) * self["SAMPSCALE"] + self["SAMPOFFSET"]
        return col, row

    def rasterio_rpcs(self):
        from rasterio.rpc import RPC
        c = self.coef
        return RPC(height_off=self["HEIGHTOFFSET"], height_scale=self["HEIGHTSCALE"],
                   lat_off=self["LATOFFSET"], lat_scale=self["LATSCALE"],
                   line_den_coeff=list(c["LINEDENCOEF"]), line_num_coeff=list(c["LINENUMCOEF"]),
                   line_off=self["LINEOFFSET"], line_scale=self["LINESCALE"],
                   long_off=self["LONGOFFSET"], long_scale=self["LONGSCALE"],
                   samp_den_coeff=list(c["SAMPDENCOEF"]), samp_num_coeff=list(c["SAMPNUMCOEF"]),
                   samp_off=self["SAMPOFFSET"], samp_scale=self["SAMPSCALE"],
                   err_bias=self["ERRBIAS"], err_rand=self["ERRRAND"])


@pytest.fixture(scope="module")
def metadata():
    return read_worldview(WV01)


@pytest.fixture(scope="module")
def vendor():
    return _VendorRpc(WV01)


def _grid(md, n=15):
    col, row = np.meshgrid(np.linspace(0, md.n_cols - 1, n), np.linspace(0, md.n_rows - 1, n))
    return col.ravel(), row.ravel()


def _offsets_px(sensor, vendor, md):
    """Image offsets (rigorous localisation re-projected by the vendor RPC) over the image."""
    col, row = _grid(md)
    out = []
    for h in (-200.0, 53.0, 600.0):
        lon, lat, status = sensor.localize(col, row, np.full(col.shape, h))
        assert np.all(status == STATUS_OK)
        c, r = vendor.project(lon, lat, h)
        out.append(np.column_stack([c - col, r - row]))
    return np.concatenate(out)


def test_reader_reads_the_geometry(metadata):
    md = metadata
    assert (md.n_rows, md.n_cols, md.satellite) == (23969, 35180, "WV01")
    assert md.line_rate_hz == 24000.0
    assert md.ephemeris.times_s.shape == (761,) and md.attitude.times_s.shape == (761,)
    # EPH starts at 05:33:35.330080, FIRSTLINETIME 05:33:43.088646: 7.758566 s earlier.
    assert md.ephemeris.times_s[0] == pytest.approx(-7.758566, abs=1e-9)
    assert np.diff(md.ephemeris.times_s) == pytest.approx(0.02)
    assert md.detector.principal_distance_mm == 7949.165
    # Look vector of column 0: (DETORIGINX, DETORIGINY, PD).
    assert md.detector.look_camera(np.array([0.0, 10.0]))[1] == pytest.approx(
        [0.05372, 140.7119300000001 - 0.08, 7949.165])


def test_vendor_rpc_helper_matches_rasterio(vendor):
    """The test's RPC evaluator agrees with GDAL's RPC transformer (pixel = col + 0.5)."""
    from rasterio.transform import RPCTransformer
    lon = np.array([80.95, 81.0, 81.05])
    lat = np.array([26.75, 26.8, 26.83])
    h = np.array([0.0, 53.0, 300.0])
    col, row = vendor.project(lon, lat, h)
    with RPCTransformer(vendor.rasterio_rpcs()) as transformer:
        r_gdal, c_gdal = transformer.rowcol(lon, lat, zs=h, op=lambda v: v)
    np.testing.assert_allclose(np.asarray(c_gdal) - 0.5, col, atol=1e-6)
    np.testing.assert_allclose(np.asarray(r_gdal) - 0.5, row, atol=1e-6)


def test_rigorous_model_agrees_with_vendor_rpc(metadata, vendor):
    d = _offsets_px(metadata.sensor(), vendor, metadata)
    distance = np.hypot(d[:, 0], d[:, 1])
    print(f"rigorous vs RPC: mean {distance.mean():.3f} px, std {distance.std():.3f} px, "
          f"max {distance.max():.3f} px; col {d[:, 0].mean():+.3f}, row {d[:, 1].mean():+.3f}")
    assert distance.mean() < 0.3
    assert distance.std() < 0.2


def test_each_correction_matters(metadata, vendor):
    """Without aberration and refraction the model is ~20 px off; each correction's effect."""
    md = metadata
    full = np.hypot(*_offsets_px(md.sensor(), vendor, md).T).mean()
    none = np.hypot(*_offsets_px(md.sensor(Corrections(False, False)), vendor, md).T).mean()
    no_aberration = np.hypot(*_offsets_px(md.sensor(Corrections(False, True)), vendor, md).T)
    no_refraction = np.hypot(*_offsets_px(md.sensor(Corrections(True, False)), vendor, md).T)
    print(f"mean |offset| px: full {full:.3f}, none {none:.3f}, "
          f"no aberration {no_aberration.mean():.3f}, no refraction {no_refraction.mean():.3f}")
    assert 15.0 < none < 30.0
    # Velocity aberration: |v|/c = 2.5e-5 rad over a ~600 km slant range, ~15 m = ~25 px.
    assert 18.0 < no_aberration.mean() < 30.0
    # Refraction at 22 deg off-nadir: ~1 m on the ground, 1-4 px.
    assert 1.0 < no_refraction.mean() < 4.0
    assert full < no_refraction.mean() / 5


def test_project_inverts_localize(metadata):
    sensor = metadata.sensor()
    col, row = _grid(metadata, 9)
    h = np.linspace(-300, 2000, col.size)
    lon, lat, status = sensor.localize(col, row, h)
    assert np.all(status == STATUS_OK)
    col2, row2, status2 = sensor.project(lon, lat, h)
    assert np.all(status2 == STATUS_OK)
    np.testing.assert_allclose(col2, col, atol=1e-5)
    np.testing.assert_allclose(row2, row, atol=1e-5)


def test_localize_reaches_the_requested_height(metadata):
    from pushbroom.geodesy.crs import geodetic_from_ecef
    x, status = metadata.sensor().localize_ecef([100.0, 30000.0], [50.0, 20000.0], [0.0, 1500.0])
    assert np.all(status == STATUS_OK)
    np.testing.assert_allclose(geodetic_from_ecef(x)[2], [0.0, 1500.0], atol=1e-4)


def test_points_far_outside_get_a_status(metadata):
    sensor = metadata.sensor()
    col, row, status = sensor.project([81.0, 81.0, 60.0], [26.8, 29.5, 26.8], [50.0, 50.0, 50.0])
    assert status[0] == STATUS_OK
    assert status[1] == STATUS_OUTSIDE and status[2] == STATUS_OUTSIDE
    assert np.isnan(row[1:]).all() and np.isnan(col[1:]).all()


def test_corner_coordinates_match_the_imd(metadata):
    """The IMD's corner coordinates (ULLON, ULLAT at ULHAE, ...) are reproduced to 0.3 m."""
    from pyproj import Geod
    root = ET.parse(WV01).getroot().find("IMD/BAND_P")
    g = lambda tag: float(root.find(tag).text)
    sensor = metadata.sensor()
    corners = {"UL": (0, 0), "UR": (35179, 0), "LR": (35179, 23968), "LL": (0, 23968)}
    for corner, (col, row) in corners.items():
        lon, lat, _ = sensor.localize([col], [row], [g(f"{corner}HAE")])
        _, _, distance = Geod(ellps="WGS84").inv(lon[0], lat[0], g(f"{corner}LON"), g(f"{corner}LAT"))
        assert distance < 0.3, corner


def test_missing_section_is_named(tmp_path):
    text = WV01.read_text()
    start, end = text.index("<ATT>"), text.index("</ATT>") + len("</ATT>")
    broken = tmp_path / "broken.xml"
    broken.write_text(text[:start] + text[end:])
    with pytest.raises(ProjectFormatError, match=r"ATT") as info:
        read_worldview(broken)
    assert str(broken) in str(info.value)
    bad = tmp_path / "bad.xml"
    bad.write_text(text.replace("<AVGLINERATE>2.400000000000000e+04", "<AVGLINERATE>fast"))
    with pytest.raises(ProjectFormatError, match=r"AVGLINERATE.*expected a number, found 'fast'"):
        read_worldview(bad)


def test_attitude_bias_refinement_against_the_vendor_rpc(metadata, vendor):
    """Control from the vendor RPC: a 3-angle attitude bias takes the residual offset away."""
    from pushbroom.geodesy.crs import geodetic_from_ecef
    from pushbroom.satellite.refinement import refine_corrections
    sensor = metadata.sensor()
    col, row = _grid(metadata, 9)
    h = np.resize([-100.0, 300.0, 700.0], col.size)
    ground, _ = sensor.localize_ecef(col, row, h)
    lon, lat, _ = geodetic_from_ecef(ground)
    c_rpc, r_rpc = vendor.project(lon, lat, h)
    result = refine_corrections(sensor, c_rpc, r_rpc, ground, free=("attitude_bias",))
    assert result.summary.converged
    c, r, status = result.sensor.project_ecef(ground)
    after = np.hypot(c - c_rpc, r - r_rpc)
    before = np.hypot(col - c_rpc, row - r_rpc)
    print(f"vs RPC before {before.mean():.3f} px, after bias refinement {after.mean():.3f} px "
          f"(bias {result.parameters.attitude_bias_rad * 1e6} microrad)")
    assert np.all(status == STATUS_OK)
    assert after.mean() < 0.08 and after.mean() < before.mean() / 2
    # A sub-microradian bias: the vendor attitude is good, the corrections do the rest.
    assert np.abs(result.parameters.attitude_bias_rad).max() < 1e-6
