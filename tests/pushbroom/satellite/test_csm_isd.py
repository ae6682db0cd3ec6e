"""The CSM line-scan ISD reader against usgscsm's own values (real data of ../shared/data/usgscsm)."""

import copy
import json

import numpy as np
import pytest

from frame.errors import ProjectFormatError
from helpers.shared_data import SHARED_DATA, shared_data
from pushbroom.cli import main
from pushbroom.linesensor import BEHIND, OK, OUTSIDE_DETECTOR, OUTSIDE_TIME
from pushbroom.satellite import read_csm_isd, read_satellite_metadata

DATA = SHARED_DATA / "usgscsm"
ORBITAL = DATA / "orbitalLineScan.json"
CTX = DATA / "ctxLineScan.json"


@pytest.fixture(autouse=True, scope="module")
def _real_data():
    """Every test of this module reads usgscsm's ISDs (tests/helpers/shared_data.py)."""
    shared_data("usgscsm", "orbitalLineScan.json")
    shared_data("usgscsm", "ctxLineScan.json")


@pytest.fixture(scope="module")
def orbital():
    return read_csm_isd(ORBITAL).sensor()


@pytest.fixture(scope="module")
def ctx():
    return read_csm_isd(CTX).sensor()


def test_orbital_centre_is_usgscsms_value(orbital):
    """imageToGround((line 8.5, sample 8.0), h = 0) of usgscsm's tests, within 1e-6 m (usgscsm: 1e-9)."""
    ground = orbital.localize([8.0 - 0.5], [8.5 - 0.5], 0.0)
    assert ground.status.tolist() == [OK]
    np.testing.assert_allclose(ground.xyz[0], [999999.67004351015, 0.0, -812.35021438796923], atol=1e-9, rtol=0)


def test_orbital_height_100_lies_100_m_above_the_sphere(orbital):
    ground = orbital.localize([7.5], [8.0], 100.0)
    assert np.linalg.norm(ground.xyz[0]) == pytest.approx(1000100.0, abs=1e-6)


@pytest.mark.parametrize("height, tolerance", [(0.0, 0.1), (100.0, 0.1), (4900.0, 0.002)])
def test_every_line_of_the_orbital_image_round_trips(orbital, height, tolerance):
    """Lines 0.5 .. 15.5 at sample 8, the first and the last included (usgscsm's tolerances; here 1e-9)."""
    lines = np.arange(0.5, 16.0, 1.0)
    ground = orbital.localize(np.full(16, 7.5), lines - 0.5, height)
    assert np.all(ground.status == OK)
    back = orbital.project(ground.xyz)
    assert np.all(back.status == OK)
    assert np.abs(back.row - (lines - 0.5)).max() < min(tolerance, 1e-9)
    assert np.abs(back.col - 7.5).max() < min(tolerance, 1e-9)


def test_orbital_failures_get_their_status(orbital):
    """Columns -30.5 and 47.5 of the 16-pixel detector, a point behind the camera, one far away."""
    inside = orbital.localize([7.5], [8.0], 0.0).xyz[0]
    ends = orbital.localize(np.array([0.0, 15.0]), np.array([8.0, 8.0]), 0.0).xyz
    across = ends[1] - ends[0]
    off = np.vstack([inside - 2.4 * across, inside + 2.7 * across])  # ~ columns -28 and 48
    centre, _ = orbital.trajectory.pose(orbital.datation.time([8.0]))
    points = np.vstack([inside, off, 2 * centre[0] - inside, [-1e6, 0.0, 0.0]])
    res = orbital.project(points)
    assert res.status.tolist() == [OK, OUTSIDE_DETECTOR, OUTSIDE_DETECTOR, BEHIND, OUTSIDE_TIME]
    loc = orbital.localize([-30.5, 47.5, 7.5, 7.5], [8.0, 8.0, -1.0, 16.0], 0.0)
    assert loc.status.tolist() == [OUTSIDE_DETECTOR, OUTSIDE_DETECTOR, OUTSIDE_TIME, OUTSIDE_TIME]


def test_ctx_round_trips_on_a_21_by_21_grid_within_a_micro_pixel(ctx):
    col, row = np.meshgrid(np.linspace(0, ctx.n_cols - 1, 21), np.linspace(0, ctx.n_rows - 1, 21))
    col, row = col.ravel(), row.ravel()
    for height in (-2000.0, 0.0, 3000.0):
        ground = ctx.localize(col, row, height)
        assert np.all(ground.status == OK)
        back = ctx.project(ground.xyz)
        assert np.all(back.status == OK)  # every ok is checked right below
        assert np.abs(back.col - col).max() < 1e-6
        assert np.abs(back.row - row).max() < 1e-6


def test_ctx_camera_looks_at_mars_and_its_distortion_matters(ctx):
    """The radial distortion (k0 = -0.0073, k1, k2) moves the swath's ends by several pixels."""
    assert ctx.body.name == "Mars" and ctx.body.ellipsoid.b_m == pytest.approx(3376200.0)
    assert ctx.corrections.any is False
    d = ctx.line_of_sight.directions(np.array([0.0, 2500.0, 4999.0]))
    undistorted = copy.copy(ctx.line_of_sight)
    undistorted.distortion = None
    u = undistorted.directions(np.array([0.0, 2500.0, 4999.0]))
    shift_px = np.abs(d[:, 1] / d[:, 2] - u[:, 1] / u[:, 2]) * ctx.line_of_sight.focal_length_mm * 142.857
    assert shift_px[0] > 5 and shift_px[2] > 5 and shift_px[1] < 0.5


def _write(tmp_path, edit):
    data = json.loads(ORBITAL.read_text())
    edit(data)
    path = tmp_path / "isd.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("edit, match", [
    (lambda d: d.update(name_model="USGS_ASTRO_FRAME_SENSOR_MODEL"), "line-scan ISD"),
    (lambda d: d.pop("line_scan_rate"), "line_scan_rate"),
    (lambda d: d["instrument_position"].update(positions=[[1.0, 2.0]]), "instrument_position.positions"),
    (lambda d: d.update(optical_distortion={"cahvor": {"x": [0.0]}}), "'cahvor' is not supported"),
    (lambda d: d["radii"].update(unit="miles"), "radii.unit"),
    (lambda d: d["instrument_pointing"]["quaternions"][3].__setitem__(0, 7.0), "unit quaternions"),
    (lambda d: d.update(image_lines=0), "image_lines"),
    (lambda d: d["reference_height"].update(unit="ft"), "reference_height.unit"),
    (lambda d: d["reference_height"].update(minheight=50, maxheight=-50), "minheight < maxheight"),
    (lambda d: d["reference_height"].pop("maxheight"), "reference_height.maxheight"),
])
def test_bad_isds_are_refused_naming_the_key(tmp_path, edit, match):
    with pytest.raises(ProjectFormatError, match=match) as info:
        read_csm_isd(_write(tmp_path, edit))
    assert "isd.json" in str(info.value)


def test_reference_heights_in_their_unit(tmp_path):
    assert read_csm_isd(ORBITAL).reference_heights_m == (-1000.0, 1000.0)
    path = _write(tmp_path, lambda d: d["reference_height"].update(unit="km", minheight=-2, maxheight=3.5))
    assert read_csm_isd(path).reference_heights_m == (-2000.0, 3500.0)
    assert read_csm_isd(_write(tmp_path, lambda d: d.pop("reference_height"))).reference_heights_m is None


def test_not_json_is_refused_with_the_line(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"name_model":\n "USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL",\n oops}')
    with pytest.raises(ProjectFormatError, match="line 3"):
        read_satellite_metadata(path)


def test_georef_command_on_an_isd(tmp_path, capsys):
    pixels = tmp_path / "pixels.csv"
    pixels.write_text("point,col,row,h_ellipsoidal\ncentre,7.5,8.0,0\noff,-30.5,8.0,0\n")
    out = tmp_path / "ground.csv"
    assert main(["georef", str(ORBITAL), "--to-ground", str(pixels), "--crs", "body-fixed", "--out", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "point,x,y,z,status"
    x, y, z = (float(v) for v in lines[1].split(",")[1:4])
    assert (x, y, z) == pytest.approx((999999.67004351015, 0.0, -812.35021438796923), abs=1e-4)
    assert lines[2] == "off,,,,outside_detector"
    # body-fixed is the default for a body other than the Earth; back to the image
    points = tmp_path / "points.csv"
    points.write_text(f"point,x,y,z\ncentre,{x},{y},{z}\n")
    assert main(["georef", str(ORBITAL), "--to-image", str(points)]) == 0
    col, row = (float(v) for v in capsys.readouterr().out.splitlines()[1].split(",")[1:3])
    assert (col, row) == pytest.approx((7.5, 8.0), abs=1e-4)


def test_georef_with_an_iau_crs_of_mars(tmp_path, capsys):
    """IAU_2015:49902 (Mars 2015, ocentric, the ISD's ellipsoid): lon/lat/h through pyproj."""
    pixels = tmp_path / "pixels.csv"
    pixels.write_text("point,col,row,h_ellipsoidal\na,2500,5600,0\n")
    assert main(["georef", str(CTX), "--to-ground", str(pixels), "--crs", "IAU_2015:49902"]) == 0
    lon, lat, h = (float(v) for v in capsys.readouterr().out.splitlines()[1].split(",")[1:4])
    body_fixed = read_csm_isd(CTX).sensor().localize([2500.0], [5600.0], 0.0).xyz[0]
    assert lon == pytest.approx(np.degrees(np.arctan2(body_fixed[1], body_fixed[0])), abs=1e-9)
    assert lat == pytest.approx(np.degrees(np.arctan2(body_fixed[2], np.hypot(*body_fixed[:2]))), abs=1e-9)  # ocentric
    assert abs(h) < 1e-3
    # a CRS of another ellipsoid (the Mars sphere) is refused, naming both
    assert main(["georef", str(CTX), "--to-ground", str(pixels), "--crs", "IAU_2015:49900"]) == 2
    assert "3376200.0" in capsys.readouterr().err
