"""``pushbroom rpc refine`` (issue 13, item 3): residuals before and after, radial and per axis,
check points, leave-one-out, ERR_BIAS / ERR_RAND of the fit, the refined RPC on a copy of the image;
``rpc convert`` keeping the size and the satellite; the point commands' shared files."""

import re
import warnings

import numpy as np
import pytest
import rasterio
from pyproj import Geod

from helpers.csv_rows import float_columns, read_rows, write_rows
from helpers.synthetic_rpc import gdal_text, plane_rpc
from pushbroom.cli import main
from pushbroom.rpc import RPC

pytestmark = pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")

SHIFT = np.array([2.0, -1.0])  # px, the bias of the measurements
#: Measurement errors (px) of the control points: mean (0.05, -0.05), so the fit has residuals
NOISE = np.array([[0.3, -0.1], [-0.2, 0.2], [0.1, 0.3], [-0.4, -0.1], [0.25, -0.35], [0.25, -0.25]])


def _plane_pixels(lon, lat):
    """The plane RPC (helpers.synthetic_rpc.plane_rpc): col = 500 + 500 L, row = 500 - 500 P."""
    return 500 + 500 * (np.asarray(lon) - 10.0) / 0.01, 500 - 500 * (np.asarray(lat) - 45.0) / 0.01


def _points(path, lon, lat, errors, extra=None):
    col, row = _plane_pixels(lon, lat)
    measured = np.stack([col, row], 1) + SHIFT + errors
    header = ["point", "lon", "lat", "h", "col", "row"] + (["note"] if extra else [])
    rows = [[f"p{i}", repr(lon[i]), repr(lat[i]), "100.0", repr(float(measured[i, 0])), repr(float(measured[i, 1]))]
            + ([extra] if extra else []) for i in range(len(lon))]
    write_rows(path, header, rows)
    return measured - np.stack([col, row], 1)  # what the original RPC's residuals are, with the sign flipped


@pytest.fixture
def plane_model(tmp_path):
    path = tmp_path / "plane_rpc.txt"
    path.write_text(gdal_text(plane_rpc()))
    return path


@pytest.fixture
def control(tmp_path):
    lon = (10.0 + 0.004 * np.array([-1.0, 1.0, 1.0, -1.0, 0.0, 0.5])).tolist()
    lat = (45.0 + 0.004 * np.array([-1.0, -1.0, 1.0, 1.0, 0.0, -0.5])).tolist()
    path = tmp_path / "control.csv"
    differences = _points(path, lon, lat, NOISE, extra="kept, quoted")
    return path, differences


def _table(out: str) -> dict:
    """{label: (n, rms_col, rms_row, rms_radial, max_radial)} of the residual table printed by refine."""
    rows = {}
    for line in out.splitlines():
        match = re.match(r"  (control before|control after|check before|check after|leave-one-out)\s+(\d+)"
                         r"\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)", line)
        if match:
            rows[match.group(1)] = (int(match.group(2)), *map(float, match.group(3, 4, 5, 6)))
    return rows


def _expected(v):
    v = np.asarray(v, dtype=float)
    rms = np.sqrt(np.mean(v**2, axis=0))
    return (len(v), rms[0], rms[1], np.sqrt(np.sum(rms**2)), np.max(np.hypot(v[:, 0], v[:, 1])))


def test_refine_prints_labelled_residuals_before_after_and_of_check_points(tmp_path, capsys, plane_model, control):
    control_csv, differences = control
    check_csv = tmp_path / "check.csv"
    check_differences = _points(check_csv, [10.002, 9.997], [45.003, 44.998], np.zeros((2, 2)))
    out = tmp_path / "refined.rpb"
    assert main(["rpc", "refine", str(plane_model), str(control_csv), str(out), "--model", "shift",
                 "--check", str(check_csv)]) == 0
    captured = capsys.readouterr()
    assert "predicted - measured: RMS per axis, radial RMS and largest radial" in captured.out
    assert "rms_col    rms_row  rms_radial  max_radial" in captured.out
    table = _table(captured.out)
    # The shift estimate of equal weights is the mean difference; the residuals are what is left.
    mean = differences.mean(axis=0)
    np.testing.assert_allclose(table["control before"], _expected(-differences), atol=6e-5)
    np.testing.assert_allclose(table["control after"], _expected(mean - differences), atol=6e-5)
    np.testing.assert_allclose(table["check before"], _expected(-check_differences), atol=6e-5)
    np.testing.assert_allclose(table["check after"], _expected(mean - check_differences), atol=6e-5)
    assert table["check before"][3] == pytest.approx(np.hypot(2.0, 1.0), abs=1e-4)  # radial, not per coordinate
    assert f"a0 = {mean[0]:.4f}" in captured.out and f"b0 = {mean[1]:.4f}" in captured.out
    assert "columns not used: note" in captured.err
    refined = RPC.from_file(out)
    np.testing.assert_allclose(np.stack(refined.project(10.0, 45.0, 100.0)), np.array([500.0, 500.0]) + mean,
                               atol=1e-9)


def test_leave_one_out_predicts_each_point_by_the_others(tmp_path, capsys, plane_model, control):
    control_csv, differences = control
    assert main(["rpc", "refine", str(plane_model), str(control_csv), str(tmp_path / "r.rpb"), "--model", "shift",
                 "--leave-one-out"]) == 0
    out = capsys.readouterr().out
    n = len(differences)
    # without point i the shift is the mean of the others: e_i = mean_others - d_i = n / (n - 1) (mean - d_i)
    expected = n / (n - 1) * (differences.mean(axis=0) - differences)
    rows = {m.group(1): (float(m.group(2)), float(m.group(3)), float(m.group(4)))
            for m in re.finditer(r"^  (p\d)\s+(\S+)\s+(\S+)\s+(\S+)$", out, flags=re.MULTILINE)}
    assert sorted(rows) == [f"p{i}" for i in range(n)]
    got = np.array([rows[f"p{i}"] for i in range(n)])
    np.testing.assert_allclose(got[:, :2], expected, atol=6e-5)
    np.testing.assert_allclose(got[:, 2], np.hypot(expected[:, 0], expected[:, 1]), atol=6e-5)
    np.testing.assert_allclose(_table(out)["leave-one-out"], _expected(expected), atol=6e-5)


def test_leave_one_out_names_the_points_the_others_cannot_replace(tmp_path, capsys, plane_model, control):
    """An affine correction of 3 points: without one of them the other two cannot determine it."""
    control_csv, _ = control
    header, rows = read_rows(control_csv)
    write_rows(control_csv, header, rows[:3])
    assert main(["rpc", "refine", str(plane_model), str(control_csv), str(tmp_path / "r.rpb"), "--model", "affine",
                 "--leave-one-out"]) == 0
    out = capsys.readouterr().out
    assert "redundancy 0, sigma0 undetermined (no redundancy: the fit is exact)" in out
    assert re.search(r"  control after\s+3  exact: no redundancy, the residuals are 0 by construction", out)
    assert out.count("not determined without it: model 'affine' needs at least 3 image points") == 3
    assert "ERR_RAND unknown (no redundancy)" in out
    assert re.search(r"  leave-one-out\s+0  \(no point predicted\)", out)


def test_err_bias_and_err_rand_follow_from_the_fit_and_the_ground_sample_distance(tmp_path, capsys, plane_model,
                                                                                  control):
    control_csv, differences = control
    out = tmp_path / "refined.rpb"
    assert main(["rpc", "refine", str(plane_model), str(control_csv), str(out), "--model", "shift"]) == 0
    printed = capsys.readouterr().out
    # Independent: the ground size of a pixel by pyproj's geodesic at the image centre (h = 100 m on a
    # 6378 km ellipsoid changes it by 1.6e-5, below the tolerance), the statistics by their definitions.
    geod = Geod(ellps="WGS84")
    east = geod.inv(10.0, 45.0, 10.0 + 2e-5, 45.0)[2]  # one column: 0.01 deg / 500 px of longitude
    north = geod.inv(10.0, 45.0, 10.0, 45.0 + 2e-5)[2]
    g = np.sqrt((east**2 + north**2) / 2.0)
    v = differences - differences.mean(axis=0)
    n = len(v)
    s_rand = np.sqrt(np.sum(v**2) / (2 * n - 2))  # redundancy 2n - 2
    s_bias = s_rand / np.sqrt(n)  # sigma of a mean of n, posterior (sigma0 s_rand / 1 px)
    refined = RPC.from_file(out)
    assert refined.err_rand == pytest.approx(g * s_rand, rel=1e-4)
    assert refined.err_bias == pytest.approx(g * s_bias, rel=1e-4)
    assert f"written with ERR_BIAS {g * s_bias:.3f} m, ERR_RAND {g * s_rand:.3f} m (per horizontal axis" in printed
    assert f"ground sample distance {g:.3f} m" in printed


@pytest.fixture
def scene(tmp_path):
    """A 2-band 16-bit image of 1000 x 1000 pixels carrying the plane RPC in its TIFF tag."""
    path = tmp_path / "scene.tif"
    pixels = (np.arange(2 * 1000 * 1000, dtype="uint32").reshape(2, 1000, 1000) % 65521).astype("uint16")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with rasterio.open(path, "w", driver="GTiff", width=1000, height=1000, count=2, dtype="uint16",
                           tiled=True, compress="deflate", rpcs=plane_rpc().to_rasterio()) as dataset:
            dataset.write(pixels)
    return path, pixels


def test_refine_writes_the_refined_rpc_onto_a_copy_of_the_image(tmp_path, capsys, plane_model, control, scene):
    control_csv, differences = control
    image, pixels = scene
    before = image.read_bytes()
    mean = differences.mean(axis=0)
    for rpc_argument, options in ((image, []), (plane_model, ["--image", str(image)])):
        out = tmp_path / "refined.tif"
        assert main(["rpc", "refine", str(rpc_argument), str(control_csv), str(out), "--model", "shift"]
                    + options) == 0
        captured = capsys.readouterr()
        assert f"written {out} (a copy of {image} with the refined RPC)" in captured.out
        with rasterio.open(out) as dataset:
            np.testing.assert_array_equal(dataset.read(), pixels)
            refined = RPC.from_gdal(dataset.rpcs.to_gdal())
        np.testing.assert_allclose(np.stack(refined.project(10.0, 45.0, 100.0)), np.array([500.0, 500.0]) + mean,
                                   atol=1e-8)
        assert image.read_bytes() == before
    # never the image itself; a text OUT takes no --image; nothing written on refusal
    assert main(["rpc", "refine", str(image), str(control_csv), str(image)]) == 2
    assert "never updated in place" in capsys.readouterr().err
    assert main(["rpc", "refine", str(image), str(control_csv), str(tmp_path / "x.rpb"), "--image", str(image)]) == 2
    assert "--image: a copy of the image is written to a GeoTIFF OUT" in capsys.readouterr().err
    assert image.read_bytes() == before and not (tmp_path / "x.rpb").exists()
    # without a raster a GeoTIFF OUT is a carrier, and stderr says so
    assert main(["rpc", "refine", str(plane_model), str(control_csv), str(tmp_path / "carrier.tif")]) == 0
    assert "carries the RPC without pixels" in capsys.readouterr().err


def test_convert_keeps_the_image_size_and_the_satellite(tmp_path, capsys):
    source = tmp_path / "scene.RPB"
    rpc = plane_rpc(satellite_id="WV02", err_bias=3.0, err_rand=0.5)
    rpc.to_rpb(source)
    assert 'satId = "WV02";' in source.read_text()
    json_file = tmp_path / "scene.json"
    assert main(["rpc", "convert", str(source), str(json_file)]) == 0
    assert main(["rpc", "convert", str(json_file), str(tmp_path / "back.rpb")]) == 0
    back = RPC.from_file(tmp_path / "back.rpb")
    assert back == rpc and back.satellite_id == "WV02" and (back.err_bias, back.err_rand) == (3.0, 0.5)
    sized = tmp_path / "sized.json"
    sized.write_text('{"width": 1000, "height": 800, "RPC": ' + __import__("json").dumps(rpc.to_gdal()) + "}")
    assert main(["rpc", "convert", str(sized), str(tmp_path / "copy.json")]) == 0
    copy = RPC.from_file(tmp_path / "copy.json")
    assert (copy.width, copy.height) == (1000, 800)
    assert main(["rpc", "convert", str(sized), str(tmp_path / "scene_RPC.TXT")]) == 0
    assert RPC.from_file(tmp_path / "scene_RPC.TXT") == rpc


def test_the_control_file_is_projected_as_it_is_and_localize_output_projects_back(tmp_path, capsys, plane_model,
                                                                                 control):
    control_csv, _ = control
    out = tmp_path / "projected.csv"
    assert main(["rpc", "project", str(plane_model), str(control_csv), "--out", str(out)]) == 0
    header, rows = read_rows(out)
    assert header == ["point", "col", "row", "status", "input_col", "input_row", "note"]
    _, given = read_rows(control_csv)
    assert [r[4:6] for r in rows] == [g[4:6] for g in given]  # the measurements, their text unchanged
    assert {r[6] for r in rows} == {"kept, quoted"} and {r[3] for r in rows} == {"ok"}
    lon, lat = float_columns(*read_rows(control_csv), ["lon", "lat"]).T
    np.testing.assert_allclose(float_columns(header, rows, ["col", "row"]), np.stack(_plane_pixels(lon, lat), 1),
                               atol=5e-7)
    assert all(re.fullmatch(r"-?\d+\.\d{6}", r[1]) for r in rows)  # pixels with 6 decimals
    # localize writes lon, lat and h: its output is a ground file that project reads back
    assert main(["rpc", "localize", str(plane_model), str(out), "--out", str(tmp_path / "ground.csv")]) == 2
    assert "missing required column 'h'" in capsys.readouterr().err
    write_rows(tmp_path / "pixels.csv", ["point", "col", "row", "h", "tag"], [["a", "750.0", "250.0", "100", "x"]])
    assert main(["rpc", "localize", str(plane_model), str(tmp_path / "pixels.csv"), "--out",
                 str(tmp_path / "ground.csv")]) == 0
    assert main(["rpc", "project", str(plane_model), str(tmp_path / "ground.csv")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == ["point,col,row,status,input_status,tag", "a,750.000000,250.000000,ok,ok,x"]


@pytest.mark.parametrize("which", ["CONTROL", "--check"])
def test_a_point_file_without_points_is_refused_naming_it(tmp_path, capsys, plane_model, control, which):
    empty = tmp_path / "empty.csv"
    empty.write_text("point,lon,lat,h,col,row\n")
    out = tmp_path / "refined.rpb"
    arguments = [str(empty), str(out)] if which == "CONTROL" else [str(control[0]), str(out), "--check", str(empty)]
    assert main(["rpc", "refine", str(plane_model), *arguments]) == 2
    assert f"empty.csv: expected at least one point below the header, found none ({which})" in capsys.readouterr().err
    assert not out.exists()
