"""A frame block given in a map CRS adjusts to the same ground as the same block given locally."""

import json
import shutil

import numpy as np
import pytest
from helpers.csv_rows import read_rows as _read
from helpers.csv_rows import write_rows as _write

from pushbroom.cli import main
from pushbroom.geodesy.attitude import map_opk_from_enu_opk
from pushbroom.geodesy.crs import ComputationFrame
from pushbroom.project import read_project
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block

ORIGIN = (9.2, 46.0, 300.0)     # lon, lat, h of the local frame's origin


def _table(path):
    header, rows = _read(path)
    return {r[0]: dict(zip(header, r)) for r in rows}


@pytest.fixture(scope="module")
def local_block(tmp_path_factory):
    folder = tmp_path_factory.mktemp("crs") / "local"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=5, points_per_image=40,
                                        control_points=5, check_points=4, seed=11), folder)
    assert main(["adjust", str(folder), "--quiet"]) == 0
    return folder


def _map_copy(local, target, crs):
    """The local block expressed in ``crs``: the local frame is ENU at ORIGIN."""
    shutil.copytree(local, target, ignore=shutil.ignore_patterns("out"))
    frame = ComputationFrame.enu_at(crs, *ORIGIN)
    toml = (target / "project.toml").read_text().replace('crs = "local"', f'crs = "{crs}"')
    (target / "project.toml").write_text(toml)
    fmt = "%.12f" if crs == "EPSG:4979" else "%.6f"
    header, rows = _read(target / "images.csv")
    xyz = np.array([[float(r[header.index(c)]) for c in "xyz"] for r in rows])
    opk = np.radians([[float(r[header.index(c)]) for c in ("omega", "phi", "kappa")] for r in rows])
    user = frame.from_frame(xyz)
    opk_map = np.degrees(map_opk_from_enu_opk(frame, user, opk))
    for r, p, a in zip(rows, user, opk_map):
        for c, v in zip("xyz", p):
            r[header.index(c)] = fmt % v if c != "z" else "%.6f" % v
        for c, v in zip(("omega", "phi", "kappa"), a):
            r[header.index(c)] = "%.10f" % v
    _write(target / "images.csv", header, rows)
    header, rows = _read(target / "ground_points.csv")
    xyz = np.array([[float(r[header.index(c)]) for c in "xyz"] for r in rows])
    for r, p in zip(rows, frame.from_frame(xyz)):
        for c, v in zip("xyz", p):
            r[header.index(c)] = fmt % v if c != "z" else "%.6f" % v
    _write(target / "ground_points.csv", header, rows)
    return frame


@pytest.mark.parametrize("crs", ["EPSG:32632", "EPSG:4979", "EPSG:4978"])
def test_map_block_adjusts_to_the_same_ground(local_block, tmp_path, crs):
    frame = _map_copy(local_block, tmp_path / "map", crs)
    block = read_project(tmp_path / "map")
    assert block.computation_frame.kind == "enu"
    assert main(["adjust", str(tmp_path / "map"), "--quiet"]) == 0

    local_points = _table(local_block / "out" / "points.csv")
    map_points = _table(tmp_path / "map" / "out" / "points.csv")
    assert local_points.keys() == map_points.keys()
    ids = sorted(local_points)
    local_xyz = np.array([[float(local_points[i][c]) for c in "xyz"] for i in ids])
    map_xyz = np.array([[float(map_points[i][c]) for c in "xyz"] for i in ids])
    # Compare in metres: both back in the local frame (ENU at ORIGIN).
    difference = frame.to_frame(map_xyz) - local_xyz
    print(f"{crs}: max ground difference {np.abs(difference).max() * 1000:.3f} mm")
    assert np.abs(difference).max() < 1e-3

    local_images = _table(local_block / "out" / "images.csv")
    map_images = _table(tmp_path / "map" / "out" / "images.csv")
    ids = sorted(local_images)
    position = np.array([[float(map_images[i][c]) for c in "xyz"] for i in ids])
    opk_map = np.radians([[float(map_images[i][c]) for c in ("omega", "phi", "kappa")] for i in ids])
    local_position = np.array([[float(local_images[i][c]) for c in "xyz"] for i in ids])
    local_opk = np.radians([[float(local_images[i][c]) for c in ("omega", "phi", "kappa")]
                            for i in ids])
    assert np.abs(frame.to_frame(position) - local_position).max() < 1e-3
    # The written map attitudes are those of the local adjustment, converted (1e-7 rad).
    expected = map_opk_from_enu_opk(frame, position, local_opk)
    np.testing.assert_allclose(opk_map, expected, atol=1e-7)

    report_local = json.loads((local_block / "out" / "report.json").read_text())
    report_map = json.loads((tmp_path / "map" / "out" / "report.json").read_text())
    assert report_map["sigma0"] == pytest.approx(report_local["sigma0"], rel=1e-4)
    for axis in "xyz":
        assert report_map["check"]["rmse"][axis] == pytest.approx(
            report_local["check"]["rmse"][axis], abs=1e-3)


def test_coordinates_outside_the_projection_are_named(local_block, tmp_path):
    _map_copy(local_block, tmp_path / "map", "EPSG:32632")
    path = tmp_path / "map" / "ground_points.csv"
    header, rows = _read(path)
    rows[2][header.index("y")] = "5e7"  # inside the range of coordinates (1e8 m), outside the UTM zone
    _write(path, header, rows)
    from frame.errors import ProjectFormatError
    with pytest.raises(ProjectFormatError, match="outside the domain") as info:
        read_project(tmp_path / "map")
    assert "ground_points.csv" in str(info.value) and rows[2][0] in str(info.value)
