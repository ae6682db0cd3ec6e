"""``pushbroom georef``: the command line around the satellite models."""

import csv
import re

import numpy as np
import pytest

from pushbroom.cli import main
from pushbroom.geodesy.crs import ComputationFrame
from pushbroom.satellite import read_satellite_metadata

from .test_dimap import write_dimap


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture
def dimap(tmp_path):
    return write_dimap(tmp_path / "DIM_SYNTH.XML")


def test_to_ground_then_to_image_round_trip(tmp_path, dimap):
    pixels = tmp_path / "pixels.csv"
    pixels.write_text("# image points\npoint,col,row,h_ellipsoidal\na,10.5,20.25,0\nb,1500,2900,850.5\n")
    ground = tmp_path / "ground.csv"
    assert main(["georef", str(dimap), "--to-ground", str(pixels), "--crs", "EPSG:32634",
                 "--out", str(ground)]) == 0
    rows = _rows(ground)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    # Independent check: the same localisation through the library, converted by pyproj.
    sensor = read_satellite_metadata(dimap).sensor()
    x = sensor.localize([10.5, 1500.0], [20.25, 2900.0], [0.0, 850.5]).xyz
    utm = ComputationFrame.ecef("EPSG:32634").crs_from_ecef(x)
    got = np.array([[float(r[c]) for c in "xyz"] for r in rows])
    np.testing.assert_allclose(got, utm, atol=1e-3)
    # ... and back to the image.
    points = tmp_path / "points.csv"
    points.write_text("point,x,y,z\n" + "".join(f"{r['point']},{r['x']},{r['y']},{r['z']}\n"
                                                for r in rows))
    image = tmp_path / "image.csv"
    assert main(["georef", str(dimap), "--to-image", str(points), "--crs", "EPSG:32634",
                 "--out", str(image)]) == 0
    back = _rows(image)
    np.testing.assert_allclose([[float(r["col"]), float(r["row"])] for r in back],
                               [[10.5, 20.25], [1500.0, 2900.0]], atol=1e-3)


def test_points_outside_are_reported(tmp_path, dimap, capsys):
    points = tmp_path / "points.csv"
    points.write_text("point,x,y,z\nfar,-100.0,-40.0,0\n")
    assert main(["georef", str(dimap), "--to-image", str(points)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines() == ["point,col,row,status", "far,,,outside_time"]


def test_summary_and_bad_input(tmp_path, dimap, capsys):
    assert main(["georef", str(dimap)]) == 0
    assert "2000 columns x 3000 rows" in capsys.readouterr().out
    bad = tmp_path / "pixels.csv"
    bad.write_text("point,col,row,h\na,1,2,3\n")
    assert main(["georef", str(dimap), "--to-ground", str(bad)]) == 2
    assert "h_ellipsoidal" in capsys.readouterr().err
    other = tmp_path / "other.xml"
    other.write_text("<root/>")
    assert main(["georef", str(other)]) == 2
    assert "Dimap_Document" in capsys.readouterr().err
    assert main(["georef", str(dimap), "--to-image", str(bad), "--crs", "EPSG:0"]) == 2


# The CSV inputs are read by the project schema (pushbroom/project/schema.py).


@pytest.mark.parametrize("option, crs, text, column, expected", [
    ("--to-image", "EPSG:4979", "point,x,y,z\na,21.0,45.0,0\nb,21.0,91.0,0\n", "y",
     "expected a finite number with |value| <= 90 (deg), found '91.0'"),
    ("--to-image", "EPSG:32634", "point,x,y,z\na,500000,5000000,0\nb,1e9,5000000,0\n", "x",
     "expected a finite number with |value| <= 1e8 (m), found '1e9'"),
    ("--to-ground", None, "point,col,row,h_ellipsoidal\na,10,20,0\nb,10,20,1e9\n", "h_ellipsoidal",
     "expected a finite number with |value| <= 1e8 (m), found '1e9'"),
    ("--to-ground", None, "point,col,row,h_ellipsoidal\na,10,20,0\n,10,20,0\n", "point",
     "expected a value, found an empty cell"),
])
def test_georef_refuses_a_bad_cell_naming_file_line_and_column(tmp_path, capsys, dimap, option, crs, text, column,
                                                                expected):
    path = tmp_path / "input.csv"
    path.write_text(text)
    out = tmp_path / "out.csv"
    assert main(["georef", str(dimap), option, str(path), "--out", str(out)] + (["--crs", crs] if crs else [])) == 2
    err = capsys.readouterr().err
    assert f"input.csv, line 3, column '{column}': {expected}" in err, err
    assert "Traceback" not in err and not out.exists()


def test_georef_point_files_keep_further_columns_and_use_the_decimals_of_rpc(tmp_path, capsys, dimap):
    """Issue 13, item 3: the point commands share their files: an optional point column, further
    columns kept after status (renamed input_<name> where the output has the name), one number format."""
    pixels = tmp_path / "pixels.csv"
    pixels.write_text("col,row,h_ellipsoidal,x,remark\n10.5,20.25,0,7,\"first, kept\"\n1500,2900,850.5,8,second\n")
    assert main(["georef", str(dimap), "--to-ground", str(pixels)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "point,x,y,z,status,input_x,remark"
    rows = [line.split(",") for line in lines[1:]]
    assert [r[0] for r in rows] == ["0", "1"] and [r[4] for r in rows] == ["ok", "ok"]
    assert [r[5] for r in rows] == ["7", "8"] and lines[1].endswith(',"first, kept"')
    # degrees with 10 decimals and metres with 4, as rpc localize writes them; pixels with 6 as rpc project
    assert all(re.fullmatch(r"-?\d+\.\d{10}", r[i]) for r in rows for i in (1, 2))
    assert all(re.fullmatch(r"-?\d+\.\d{4}", r[3]) for r in rows)
    ground = tmp_path / "ground.csv"
    ground.write_text("\n".join(lines[:1] + lines[1:]) + "\n")
    assert main(["georef", str(dimap), "--to-image", str(ground)]) == 0
    back = capsys.readouterr().out.splitlines()
    assert back[0] == "point,col,row,status,input_status,input_x,remark"
    assert all(re.fullmatch(r"\d,-?\d+\.\d{6},-?\d+\.\d{6},ok,ok,\d,.*", line) for line in back[1:])
    np.testing.assert_allclose([[float(v) for v in line.split(",")[1:3]] for line in back[1:]],
                               [[10.5, 20.25], [1500.0, 2900.0]], atol=1e-3)
