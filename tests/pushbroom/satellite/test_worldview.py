"""The WorldView rigorous model against the vendor RPC of the same file (real data)."""

import xml.etree.ElementTree as ET
import numpy as np
import pytest

from frame.errors import ProjectFormatError
from helpers.shared_data import SHARED_DATA, shared_data
from pushbroom.georef.adapters import SatelliteSensor
from pushbroom.linesensor import OK, OUTSIDE_TIME, Corrections
from pushbroom.satellite.worldview import read_worldview

WV01 = SHARED_DATA / "worldview" / "WV01_2012_full_metadata.xml"


@pytest.fixture(autouse=True, scope="module")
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


def _offsets_px(model, vendor, md):
    """Image offsets (rigorous localisation re-projected by the vendor RPC) over the image."""
    sensor = SatelliteSensor(model)
    col, row = _grid(md)
    out = []
    for h in (-200.0, 53.0, 600.0):
        lon, lat, ok = sensor.localize(col, row, np.full(col.shape, h))
        assert np.all(ok)
        c, r = vendor.project(lon, lat, h)
        out.append(np.column_stack([c - col, r - row]))
    return np.concatenate(out)


def test_reader_reads_the_geometry(metadata):
    md = metadata
    assert (md.n_rows, md.n_cols, md.satellite) == (23969, 35180, "WV01")
    assert md.line_rate_hz == 24000.0
    orbit = md.trajectory
    assert orbit.ephemeris_times_s.shape == (761,) and orbit.attitude_times_s.shape == (761,)
    # EPH starts at 05:33:35.330080, FIRSTLINETIME 05:33:43.088646: 7.758566 s earlier.
    assert orbit.ephemeris_times_s[0] == pytest.approx(-7.758566, abs=1e-9)
    assert np.diff(orbit.ephemeris_times_s) == pytest.approx(0.02)
    assert md.detector.principal_distance_mm == 7949.165
    # Look vector of column 10: (DETORIGINX, DETORIGINY - 10 DETPITCH, PD); POLYORDER 0 with ALIST = BLIST = 0.
    assert md.detector.distortion.degree == 0
    assert md.detector.directions(np.array([0.0, 10.0]))[1] == pytest.approx(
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
    assert distance.mean() < 0.1
    assert distance.std() < 0.05


def test_each_correction_matters(metadata, vendor):
    """Without aberration, light time and refraction the model is ~20 px off; each correction's effect."""
    md = metadata

    def mean(**off):
        flags = dict(aberration=True, light_time=True, refraction=True)
        flags.update(off)
        return np.hypot(*_offsets_px(md.sensor(Corrections(**flags)), vendor, md).T).mean()

    full, none = mean(), mean(aberration=False, light_time=False, refraction=False)
    no_aberration, no_light_time, no_refraction = mean(aberration=False), mean(light_time=False), mean(refraction=False)
    print(f"mean |offset| px: full {full:.3f}, none {none:.3f}, no aberration {no_aberration:.3f}, "
          f"no light time {no_light_time:.3f}, no refraction {no_refraction:.3f}")
    assert 15.0 < none < 30.0
    # Velocity aberration: |V|/c = 2.5e-5 rad over a ~600 km slant range, ~15 m = ~25 px.
    assert 18.0 < no_aberration < 30.0
    # Light time: the Earth turns ~1 m under the satellite while the light travels, ~1.4 px.
    assert 1.0 < no_light_time < 2.0
    # Refraction at 22 deg off-nadir: ~1 m on the ground, 1-4 px.
    assert 1.0 < no_refraction < 4.0
    assert full < min(no_light_time, no_refraction) / 10


def test_project_inverts_localize(metadata):
    sensor = metadata.sensor()
    col, row = _grid(metadata, 9)
    h = np.linspace(-300, 2000, col.size)
    ground = sensor.localize(col, row, h)
    assert np.all(ground.status == OK)
    res = sensor.project(ground.xyz)
    assert np.all(res.status == OK)
    np.testing.assert_allclose(res.col, col, atol=1e-6)
    np.testing.assert_allclose(res.row, row, atol=1e-6)


def test_localize_reaches_the_requested_height(metadata):
    from pushbroom.geodesy.crs import geodetic_from_ecef
    ground = metadata.sensor().localize([100.0, 30000.0], [50.0, 20000.0], [0.0, 1500.0])
    assert np.all(ground.status == OK)
    np.testing.assert_allclose(geodetic_from_ecef(ground.xyz)[2], [0.0, 1500.0], atol=1e-4)


def test_points_far_outside_get_a_status(metadata):
    """54 degrees of longitude away, or 2.7 degrees north: not seen during the image's time span."""
    from pushbroom.geodesy.crs import ecef_from_geodetic

    res = metadata.sensor().project(ecef_from_geodetic([81.0, 81.0, 81.0, 0.0], [26.8, 29.5, 0.0, 26.8], 50.0))
    assert res.status.tolist() == [OK, OUTSIDE_TIME, OUTSIDE_TIME, OUTSIDE_TIME]
    assert np.isnan(res.row[1:]).all() and np.isnan(res.col[1:]).all()


def test_corner_coordinates_match_the_imd(metadata):
    """The IMD's corner coordinates (ULLON, ULLAT at ULHAE, ...) are reproduced to 0.3 m."""
    from pyproj import Geod
    root = ET.parse(WV01).getroot().find("IMD/BAND_P")
    g = lambda tag: float(root.find(tag).text)
    sensor = SatelliteSensor(metadata.sensor())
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


def _with_distortion(tmp_path, order, a, b, list_form=True):
    """The shared file with another OPTICAL_DISTORTION section (a copy in tmp_path)."""
    text = WV01.read_text()
    start = text.index("<OPTICAL_DISTORTION>")
    end = text.index("</OPTICAL_DISTORTION>") + len("</OPTICAL_DISTORTION>")
    if list_form:
        lists = ("<ALISTList>" + "".join(f"<ALIST>{v!r}</ALIST>" for v in a) + "</ALISTList>"
                 + "<BLISTList>" + "".join(f"<BLIST>{v!r}</BLIST>" for v in b) + "</BLISTList>")
    else:
        lists = "".join(f"<ALIST>{v!r}</ALIST>" for v in a) + "".join(f"<BLIST>{v!r}</BLIST>" for v in b)
    section = f"<OPTICAL_DISTORTION><POLYORDER>{order}</POLYORDER>{lists}</OPTICAL_DISTORTION>"
    path = tmp_path / "distorted.xml"
    path.write_text(text[:start] + section + text[end:])
    return path


def test_polyorder_minus_one_with_empty_lists_means_no_distortion(tmp_path, metadata):
    """A real variant of the format: POLYORDER -1 and empty ALISTList/BLISTList (no distortion)."""
    md = read_worldview(_with_distortion(tmp_path, -1, [], []))
    assert md.detector.distortion.degree == -1
    col = np.array([0.0, 17000.5, 35179.0])
    np.testing.assert_array_equal(md.detector.directions(col), metadata.detector.directions(col))


def test_distortion_polynomials_against_an_independent_evaluation(tmp_path):
    """POLYORDER 2: dx = a . (1, x, y, x^2, x y, y^2) (mm) at the detector's position, and dy with b."""
    a = [1e-3, 2e-4, -3e-5, 1e-6, -2e-6, 4e-7]
    b = [-2e-3, 1e-5, 5e-5, -3e-7, 6e-7, -1e-6]
    md = read_worldview(_with_distortion(tmp_path, 2, a, b))
    col = np.linspace(0, 35179, 7)
    x = np.full(col.shape, 0.05372)
    y = 140.7119300000001 - col * 0.008
    terms = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=1)
    expected = np.column_stack([x + terms @ a, y + terms @ b, np.full(col.shape, 7949.165)])
    np.testing.assert_allclose(md.detector.directions(col), expected, rtol=1e-14, atol=1e-12)
    # the distortion moves the image: a localised point re-projects onto its own pixel
    sensor = md.sensor()
    ground = sensor.localize(col, np.full(col.shape, 12000.0), 0.0)
    res = sensor.project(ground.xyz)
    assert np.all(res.status == OK)
    np.testing.assert_allclose(res.col, col, atol=1e-6)
    plain = read_worldview(WV01).sensor().project(ground.xyz)
    # dx of 1e-3 .. 4e-3 mm moves the line by an eighth of a pixel and more (8 um pixels)
    assert np.nanmax(np.abs(plain.row - 12000.0)) > 0.5


@pytest.mark.parametrize("order, a, b, match", [
    (1, [0.0, 0.0], [0.0, 0.0, 0.0], "expected 3 ALIST and 3 BLIST"),
    (-1, [1e-3], [], "no distortion coefficients"),
    (-2, [], [], "POLYORDER -1"),
])
def test_inconsistent_distortion_sections_are_refused(tmp_path, order, a, b, match):
    with pytest.raises(ProjectFormatError, match=match) as info:
        read_worldview(_with_distortion(tmp_path, order, a, b))
    assert "OPTICAL_DISTORTION" in str(info.value)
