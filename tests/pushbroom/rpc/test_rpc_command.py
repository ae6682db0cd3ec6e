"""The ``pushbroom rpc`` command line: project, localize, refine, convert, and its exit codes."""

import json

import numpy as np
import pytest

from helpers.synthetic_rpc import gdal_text, plane_rpc
from helpers.umask import UMASKS, mode, process_umask
from pushbroom.cli import main
from pushbroom.rpc import RPC
from pushbroom.rpc.correction import apply_correction, image_ground_bounds


def test_project_and_localize_round_trip(rpc_data, tmp_path, capsys):
    rpc_file = rpc_data / "rpc_IKONOS.txt"
    rpc = RPC.from_file(rpc_file)
    bounds = image_ground_bounds(rpc)
    lon, lat = np.linspace(bounds[0], bounds[1], 5).tolist(), np.linspace(bounds[2], bounds[3], 5).tolist()
    ground = tmp_path / "ground.csv"
    ground.write_text("point,lon,lat,h\n" + "".join(f"g{i},{lon[i]!r},{lat[i]!r},25.0\n" for i in range(5)))
    assert main(["rpc", "project", str(rpc_file), str(ground), "--out", str(tmp_path / "image.csv")]) == 0
    image = np.genfromtxt(tmp_path / "image.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert list(image["status"]) == ["ok"] * 5
    col, row = (v.tolist() for v in rpc.project(np.array(lon), np.array(lat), 25.0))
    np.testing.assert_allclose(image["col"], col, rtol=0, atol=5e-7)  # written with 6 decimals
    points = tmp_path / "points.csv"
    points.write_text("col,row,h\n" + "".join(f"{c!r},{r!r},25\n" for c, r in zip(col, row)))
    assert main(["rpc", "localize", str(rpc_file), str(points)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == "point,lon,lat,h,status" and len(lines) == 6
    assert all(line.endswith(",25.0000,ok") for line in lines[1:])
    values = np.array([[float(v) for v in line.split(",")[1:3]] for line in lines[1:]])
    np.testing.assert_allclose(values, np.stack([lon, lat], 1), atol=1e-10)  # 10 decimals of a degree


def test_refine_and_convert(rpc_data, tmp_path, capsys):
    rpc_file = rpc_data / "rpc_PLEIADES.xml"
    rpc = RPC.from_file(rpc_file)
    bounds = image_ground_bounds(rpc)
    rng = np.random.default_rng(4)
    lon, lat, h = (rng.uniform(bounds[2 * i], bounds[2 * i + 1], 12).tolist() for i in range(3))
    col, row = (v.tolist() for v in apply_correction(rpc, [2.0, 0, 0, -3.0, 0, 0], lon, lat, h))
    control = tmp_path / "control.csv"
    control.write_text("point,lon,lat,h,col,row\n" + "".join(
        f"c{i},{lon[i]!r},{lat[i]!r},{h[i]!r},{col[i]!r},{row[i]!r}\n" for i in range(12)))
    out = tmp_path / "refined.rpb"
    assert main(["rpc", "refine", str(rpc_file), str(control), str(out), "--model", "shift"]) == 0
    assert "a0 = 2.0000" in capsys.readouterr().out
    refined = RPC.from_file(out)
    np.testing.assert_allclose(np.stack(refined.project(lon, lat, h)), np.stack([col, row]), atol=1e-8)
    assert main(["rpc", "convert", str(out), str(tmp_path / "refined.json")]) == 0
    assert RPC.from_file(tmp_path / "refined.json") == refined
    assert json.loads((tmp_path / "refined.json").read_text())["RPC"]["SAMP_OFF"]


def test_bad_input_exit_codes(rpc_data, tmp_path, capsys):
    assert main(["rpc", "convert", str(rpc_data / "rpc_unsupported.xml"), str(tmp_path / "x.rpb")]) == 2
    assert "root element <VRTDataset>" in capsys.readouterr().err
    assert main(["rpc", "convert", str(rpc_data / "rpc_IKONOS.txt"), str(tmp_path / "x.png")]) == 2
    control = tmp_path / "control.csv"
    control.write_text("lon,lat,h,col,row\n-56.17,-34.90,20,100,100\n-56.16,-34.89,20,200,200\n")
    assert main(["rpc", "refine", str(rpc_data / "rpc_IKONOS.txt"), str(control), str(tmp_path / "r.rpb")]) == 3
    assert "needs at least 3" in capsys.readouterr().err
    assert not (tmp_path / "r.rpb").exists()


def test_convert_with_an_explicit_format(rpc_data, tmp_path):
    """--format overrides the extension: an _RPC.TXT under another name, an RPB named .dat."""
    source = RPC.from_file(rpc_data / "rpc_PLEIADES.xml")
    for fmt in ("txt", "rpb", "json"):
        out = tmp_path / f"model_{fmt}.dat"
        assert main(["rpc", "convert", str(rpc_data / "rpc_PLEIADES.xml"), str(out), "--format", fmt]) == 0
        assert RPC.from_file(out) == source  # the readers recognise the content, not the name
    assert "LINE_NUM_COEFF_20:" in (tmp_path / "model_txt.dat").read_text()
    assert "lineNumCoef = (" in (tmp_path / "model_rpb.dat").read_text()


# Issue 11, item 9: all-zero denominators, 1e308 and 1e-320 went through with exit 0 and inf/NaN
# pixels; `rpc project` had no status column.


def _rows(text):
    lines = text.strip().splitlines()
    return lines[0], [line.split(",") for line in lines[1:]]


@pytest.mark.parametrize("key, value, expected", [
    ("LINE_DEN_COEFF", " ".join(["0"] * 20), "the denominator is identically zero"),
    ("SAMP_NUM_COEFF", "1e308 " + " ".join(["0"] * 19), "magnitude at most 1e+10"),
    ("LAT_OFF", "1e308", "|offset| <= 90"),
    ("HEIGHT_SCALE", "1e-320", "<= |scale| <="),
])
def test_project_and_convert_refuse_a_model_that_cannot_project(tmp_path, capsys, key, value, expected):
    model = tmp_path / "bad_rpc.txt"
    model.write_text(gdal_text(plane_rpc(), **{key: value}))
    ground = tmp_path / "ground.csv"
    ground.write_text("point,lon,lat,h\ng1,10.0,45.0,100.0\n")
    assert main(["rpc", "project", str(model), str(ground), "--out", str(tmp_path / "image.csv")]) == 2
    err = capsys.readouterr().err
    assert f"bad_rpc.txt, column '{key}'" in err and expected in err and "Traceback" not in err
    assert main(["rpc", "convert", str(model), str(tmp_path / "copy.rpb")]) == 2
    assert not (tmp_path / "image.csv").exists() and not (tmp_path / "copy.rpb").exists()


def test_project_writes_a_status_and_never_inf_or_nan(tmp_path, capsys):
    den = np.zeros(20)
    den[0], den[1] = 0.5, 1.0  # D = 0.5 + L: a pole on the meridian lon = lon_off - lon_scale / 2
    model = tmp_path / "pole_rpc.txt"
    model.write_text(gdal_text(plane_rpc(samp_den=den, lon_scale=0.25)))
    ground = tmp_path / "ground.csv"
    ground.write_text("point,lon,lat,h\n"
                      "inside,10.05,45.001,100.0\n"
                      "pole,9.875,45.0,100.0\n"
                      "far_east,13.0,45.0,100.0\n"
                      "far_up,10.0,45.0,9000.0\n")
    assert main(["rpc", "project", str(model), str(ground)]) == 0
    captured = capsys.readouterr()
    header, rows = _rows(captured.out)
    assert header == "point,col,row,status"
    status = {r[0]: r[3] for r in rows}
    assert status == {"inside": "ok", "pole": "not_finite", "far_east": "outside_domain", "far_up": "outside_domain"}
    L, P = 0.2, 0.1
    assert [float(v) for v in rows[0][1:3]] == pytest.approx([500 + 500 * L / (0.5 + L), 500 - 500 * P])
    assert all(r[1] == r[2] == "" for r in rows[1:])
    assert "inf" not in captured.out and "nan" not in captured.out
    assert "3 point(s) without a result (2 outside_domain, 1 not_finite)" in captured.err


def test_localize_writes_a_status_and_exits_1_when_a_point_fails(tmp_path, capsys):
    model = tmp_path / "plane_rpc.txt"
    model.write_text(gdal_text(plane_rpc()))
    pixels = tmp_path / "pixels.csv"
    pixels.write_text("point,col,row,h\na,750.0,250.0,100.0\nhigh,750.0,250.0,1e6\n")
    assert main(["rpc", "localize", str(model), str(pixels)]) == 1
    captured = capsys.readouterr()
    header, rows = _rows(captured.out)
    assert header == "point,lon,lat,h,status"
    assert rows[0] == ["a", "10.0050000000", "45.0050000000", "100.0000", "ok"]
    assert rows[1] == ["high", "", "", "1000000.0000", "outside_domain"]
    assert "1 point(s) without a result (1 outside_domain)" in captured.err


@pytest.mark.parametrize("mask", UMASKS, ids=oct)
def test_written_models_follow_the_umask(tmp_path, mask):
    """Issue 11, item 14, for RPB and JSON text and GeoTIFF carriers."""
    model = tmp_path / "plane_rpc.txt"
    model.write_text(gdal_text(plane_rpc()))
    with process_umask(mask) as expected:
        for name in ("copy.rpb", "copy.json", "copy.tif"):
            assert main(["rpc", "convert", str(model), str(tmp_path / name)]) == 0
    assert {name: mode(tmp_path / name) for name in ("copy.rpb", "copy.json", "copy.tif")} == \
        dict.fromkeys(("copy.rpb", "copy.json", "copy.tif"), expected)


# The CSV inputs are read by the project schema (pushbroom/project/schema.py): the same ranges as a
# project's files, and every refusal names the file, the line and the column.


@pytest.fixture
def plane_model(tmp_path):
    path = tmp_path / "plane_rpc.txt"
    path.write_text(gdal_text(plane_rpc()))
    return path


@pytest.mark.parametrize("command, header, row, column, expected", [
    ("project", "point,lon,lat,h", "b,10.0,95.0,100.0", "lat", "expected a finite number with |value| <= 90 (deg), found '95.0'"),
    ("project", "point,lon,lat,h", "b,10.0,45.0,1e9", "h", "expected a finite number with |value| <= 1e8 (m), found '1e9'"),
    ("project", "lon,lat,h", "10.0,abc,100.0", "lat", "expected a number, found 'abc'"),
    ("localize", "point,col,row,h", "b,1e10,250.0,100.0", "col", "expected a finite number with |value| <= 1e9 (px), found '1e10'"),
    ("localize", "point,col,row,h", "b,750.0,,100.0", "row", "expected a number, found an empty cell"),
])
def test_rpc_project_and_localize_refuse_a_bad_cell_naming_file_line_and_column(
        tmp_path, capsys, plane_model, command, header, row, column, expected):
    points = tmp_path / "points.csv"
    first = "a,10.0,45.0,100.0" if "lon" in header else "a,750.0,250.0,100.0"
    first = first if header.startswith("point") else first[2:]
    points.write_text(f"{header}\n{first}\n{row}\n")
    out = tmp_path / "out.csv"
    assert main(["rpc", command, str(plane_model), str(points), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"points.csv, line 3, column '{column}': {expected}" in err, err
    assert "Traceback" not in err and not out.exists()


def test_rpc_inputs_refuse_missing_and_repeated_columns_and_missing_files(tmp_path, capsys, plane_model):
    points = tmp_path / "points.csv"
    points.write_text("point,lon,latitude,h\na,10.0,45.0,100.0\n")
    assert main(["rpc", "project", str(plane_model), str(points)]) == 2
    assert "points.csv, line 1, column 'lat': missing required column 'lat'" in capsys.readouterr().err
    points.write_text("point,lon,lat,h,lat\na,10.0,45.0,100.0,45.0\n")
    assert main(["rpc", "project", str(plane_model), str(points)]) == 2
    assert "column 'lat': expected each column once, found 'lat' twice" in capsys.readouterr().err
    assert main(["rpc", "localize", str(plane_model), str(tmp_path / "absent.csv")]) == 2
    assert "absent.csv: expected a CSV file, found none" in capsys.readouterr().err


def _control(tmp_path, sigma_column):
    """Four control points of the plane RPC with a shift of (2, -1) px in the measurements."""
    lon = (10.0 + 0.004 * np.array([-1.0, 1.0, 1.0, -1.0])).tolist()
    lat = (45.0 + 0.004 * np.array([-1.0, -1.0, 1.0, 1.0])).tolist()
    col = [500 + 500 * (x - 10.0) / 0.01 + 2.0 for x in lon]
    row = [500 - 500 * (y - 45.0) / 0.01 - 1.0 for y in lat]
    header = "point,lon,lat,h,col,row" + (",sigma" if sigma_column is not None else "")
    rows = [f"c{i},{lon[i]!r},{lat[i]!r},100.0,{col[i]!r},{row[i]!r}" + ("" if sigma_column is None else f",{sigma_column[i]}")
            for i in range(4)]
    path = tmp_path / "control.csv"
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


def test_rpc_refine_takes_sigma_px_for_an_empty_sigma_and_refuses_a_fixed_one(tmp_path, capsys, plane_model):
    """An empty sigma cell is the default --sigma-px (as in image_points.csv); 0 (fixed) is refused."""
    outputs = {}
    for name, sigma in (("none", None), ("empty", ["", "", "", ""]), ("given", ["2", "2", "2", "2"])):
        out = tmp_path / f"{name}.rpb"
        assert main(["rpc", "refine", str(plane_model), str(_control(tmp_path, sigma)), str(out), "--model", "shift",
                     "--sigma-px", "2"]) == 0
        outputs[name] = capsys.readouterr().out
    assert outputs["none"] == outputs["empty"].replace("empty.rpb", "none.rpb") == outputs["given"].replace(
        "given.rpb", "none.rpb")
    assert "a0 = 2.0000 +- " in outputs["none"] and "b0 = -1.0000 +- " in outputs["none"]
    assert main(["rpc", "refine", str(plane_model), str(_control(tmp_path, ["1", "0", "1", "1"])),
                 str(tmp_path / "fixed.rpb")]) == 2
    assert "control.csv, line 3, column 'sigma': expected a positive sigma" in capsys.readouterr().err
    assert not (tmp_path / "fixed.rpb").exists()


