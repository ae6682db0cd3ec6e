"""PAT-B files: records written here from the documented layout read back, the orientation matrix
against a hand computation, a project through the three files and back, and the refusals."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from frame.errors import ProjectFormatError
from frame.rotation import rotation_matrix
from pushbroom.cli import main
from pushbroom.exchange.patb import (orientations_text, read_control_points, read_image_coordinates,
                                     read_orientations)
from pushbroom.project import read_project
from pushbroom.simulate.frame_block import FrameBlockSpec, simulate_frame_block


def test_image_coordinates_as_written(tmp_path):
    path = tmp_path / "block.im"
    path.write_text("  1001  120.000\n  101  -10.5  20.25\n  102 0.0 -1.0 extra\n-99\n\n"
                    "  1002\n 101 11.0 -12.0\n-99\n-99\n")
    photos = read_image_coordinates(path)
    assert photos.ids.tolist() == ["1001", "1002"] and photos.header_lines.tolist() == [1, 6]
    np.testing.assert_array_equal(photos.camera_constant_mm[:1], [120.0])
    assert np.isnan(photos.camera_constant_mm[1])
    assert photos.point_ids.tolist() == ["101", "102", "101"] and photos.photo.tolist() == [0, 0, 1]
    np.testing.assert_array_equal(photos.xy_mm, [[-10.5, 20.25], [0.0, -1.0], [11.0, -12.0]])
    assert photos.lines.tolist() == [2, 3, 7]


def test_orientation_records_and_the_matrix_convention(tmp_path):
    """kappa = 90 deg: M = M_kappa = [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], so A = M^T rotates the image x axis
    onto object Y: a11 a12 a13 = 0 -1 0, a21 a22 a23 = 1 0 0, a31 a32 a33 = 0 0 1."""
    path = tmp_path / "block.ori"
    path.write_text(f"{'7':>16}{'':16}{1000.5:16.5f}{2000.25:16.5f}{1500.0:16.5f}\n"
                    + "".join(f"{v:16.12f}" for v in (0, -1, 0, 1, 0)) + "\n"
                    + "".join(f"{v:16.12f}" for v in (0, 0, 0, 1)) + "\n-99\n")
    ids, centre, opk, lines = read_orientations(path)
    assert ids.tolist() == ["7"] and lines.tolist() == [1]
    np.testing.assert_array_equal(centre, [[1000.5, 2000.25, 1500.0]])
    np.testing.assert_allclose(np.degrees(opk[0]), [0.0, 0.0, 90.0], atol=1e-12)
    ids, _, opk, _ = read_orientations(path, matrix="image_from_object")
    np.testing.assert_allclose(np.degrees(opk[0]), [0.0, 0.0, -90.0], atol=1e-12)
    # writing: the same records
    text = orientations_text(["7"], centre, np.radians([[0.0, 0.0, 90.0]]))
    assert text.splitlines()[0] == path.read_text().splitlines()[0]
    np.testing.assert_allclose([float(t) for t in text.split()[4:]], [0, -1, 0, 1, 0, 0, 0, 0, 1], atol=1e-12)


def test_orientation_of_a_general_rotation_is_the_transpose(tmp_path):
    opk = np.radians([[2.5, -1.25, 33.0]])
    m = rotation_matrix(*opk[0])
    path = tmp_path / "a.ori"
    path.write_text(orientations_text(["p"], np.array([[1.0, 2.0, 3.0]]), opk))
    a = np.array([float(t) for t in path.read_text().split()[4:]]).reshape(3, 3)
    np.testing.assert_allclose(a, m.T, atol=1e-12)
    np.testing.assert_allclose(read_orientations(path)[2], opk, atol=1e-11)


def test_a_camera_name_in_the_photo_header_is_not_a_camera_constant(tmp_path):
    path = tmp_path / "b.im"
    path.write_text("P1060498 H_8.07_6.0525\n1006 -1.9 1.8\n-99\n")
    photos = read_image_coordinates(path)
    assert photos.ids.tolist() == ["P1060498"] and np.isnan(photos.camera_constant_mm[0])


@pytest.mark.parametrize("name,text,where", [
    ("a.im", "1\n101 1.0 2.0\n", ("line 2", "-99")),
    ("a.im", "1\n101 1.0\n-99\n", ("line 2", "point x y")),
    ("a.im", "1\n101 1.0 x\n-99\n", ("line 2", "'y'")),
    ("a.im", "1\n-99\n1\n-99\n", ("line 3", "again")),
    ("a.con", "101 1 2\n", ("line 1", "point X Y Z")),
    ("a.ori", "1 0 0 0\n" + "1 0 0 0 1\n", ("line 1", "three records")),
    ("a.ori", "1 0 0 0\n\n1 0 0 0 2\n0 0 0 1\n", ("line 3", "rotation")),
])
def test_refusals_name_file_line_and_field(tmp_path, name, text, where):
    path = tmp_path / name
    path.write_text(text)
    reader = {".im": read_image_coordinates, ".con": read_control_points, ".ori": read_orientations}[path.suffix]
    with pytest.raises(ProjectFormatError) as error:
        reader(path)
    assert str(path) in str(error.value)
    for part in where:
        assert part in str(error.value), str(error.value)


def test_project_through_patb_and_back(tmp_path):
    project = tmp_path / "project"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=4, points_per_image=40, control_points=5,
                                        check_points=2, principal_point_mm=(0.012, -0.024), seed=6), project)
    assert main(["convert", str(project), str(tmp_path / "patb"), "--to-format", "patb"]) == 0
    target = tmp_path / "back"
    target.mkdir()
    shutil.copy(project / "project.toml", target)
    assert main(["convert", str(tmp_path / "patb"), str(target), "--control-sigma", "0.02,0.03"]) == 0
    a, b = read_project(project), read_project(target)
    assert a.images.ids.tolist() == b.images.ids.tolist()
    np.testing.assert_allclose(b.images.position, a.images.position, rtol=0, atol=6e-6)  # F16.5
    np.testing.assert_allclose(b.images.opk_rad, a.images.opk_rad, rtol=0, atol=1e-11)  # F16.12
    order_a = np.lexsort((a.observations.point_ids, a.observations.image_ids))
    order_b = np.lexsort((b.observations.point_ids, b.observations.image_ids))
    assert (a.observations.point_ids[order_a] == b.observations.point_ids[order_b]).all()
    # 1e-6 mm written: 1e-4 px at 12 um pixels (the principal point is added back exactly)
    np.testing.assert_allclose(b.observations.col_row[order_b], a.observations.col_row[order_a], rtol=0, atol=1e-4)
    control = a.ground_points.role == "control"
    assert b.ground_points.ids.tolist() == a.ground_points.ids[control].tolist()
    np.testing.assert_allclose(b.ground_points.xyz, a.ground_points.xyz[control], rtol=0, atol=1e-6)
    np.testing.assert_array_equal(b.ground_points.sigma, np.tile([0.02, 0.02, 0.03], (int(control.sum()), 1)))


def test_patb_into_a_new_folder_needs_cameras(tmp_path, capsys):
    (tmp_path / "a.im").write_text("1 120\n101 1.0 2.0\n-99\n")
    assert main(["convert", str(tmp_path / "a.im"), str(tmp_path / "new")]) == 2
    assert "--cameras" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
    (tmp_path / "cameras.toml").write_text('[[cameras]]\nid = "c"\ntype = "frame"\nfocal_length = 120.0\n'
                                           "pixel_size = 0.01\nwidth = 1000\nheight = 800\n")
    assert main(["convert", str(tmp_path / "a.im"), str(tmp_path / "new"), "--cameras", str(tmp_path / "cameras.toml")]) == 0
    rows = (tmp_path / "new" / "image_points.csv").read_text().splitlines()
    assert rows[1] == f"101,1,{1.0 / 0.01 + 499.5!r},{399.5 - 2.0 / 0.01!r}"
    assert 'id = "c"' in (tmp_path / "new" / "project.toml").read_text()
    assert math.isclose(float(rows[1].split(",")[2]), 599.5)
