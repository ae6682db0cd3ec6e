"""Omega-phi-kappa text files: the layouts of the field (header, CRS line, delimiters, angle units, extra
columns), into images.csv and back, and the refusals with file, line and column."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from frame.errors import InputError, ProjectFormatError
from pushbroom.cli import main
from pushbroom.exchange import ConvertOptions, convert, write_conversion
from pushbroom.exchange.opk_text import OpkLayout, opk_text, read_opk
from pushbroom.project import read_project
from pushbroom.simulate.frame_block import FrameBlockSpec, simulate_frame_block


@pytest.fixture(scope="module")
def block(tmp_path_factory):
    folder = tmp_path_factory.mktemp("opk") / "block"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=4, points_per_image=40, control_points=5,
                                        check_points=2, seed=4), folder)
    return folder


def test_header_crs_line_tabs_and_a_rotation_matrix_beyond_the_columns(tmp_path):
    path = tmp_path / "cameras.txt"
    path.write_text("# Cameras (2)\n# Coordinate system: WGS 84 / UTM zone 32N (EPSG:32632)\n"
                    "#PhotoID\tX\tY\tZ\tOmega\tPhi\tKappa\tr11\tr12\n"
                    "IMG_1.JPG\t500100.5\t5400200.25\t850.0\t1.5\t-2.25\t90.0\t0.1\t0.2\n"
                    "IMG_2.JPG\t500150.5\t5400200.75\t851.0\t-0.5\t0.25\t-179.5\t0.3\t0.4\n")
    opk = read_opk(path, OpkLayout())
    assert opk.crs == "EPSG:32632" and opk.ids.tolist() == ["IMG_1.JPG", "IMG_2.JPG"]
    np.testing.assert_array_equal(opk.position, [[500100.5, 5400200.25, 850.0], [500150.5, 5400200.75, 851.0]])
    np.testing.assert_allclose(np.degrees(opk.opk_rad), [[1.5, -2.25, 90.0], [-0.5, 0.25, -179.5]], rtol=1e-15)
    assert np.all(np.isnan(opk.sigma))


def test_header_line_without_comment_mark_commas_gon_and_skip(tmp_path):
    path = tmp_path / "export.csv"
    path.write_text("name,quality,X,Y,Z,omega,phi,kappa,sx,sy,sz\n"
                    "a,good,10,20,30,100,0,-50,0.05,0.05,0.1\n")
    layout = OpkLayout(columns=("image", "skip", "x", "y", "z", "omega", "phi", "kappa", "sigma_x", "sigma_y",
                                "sigma_z"), angle_unit="gon")
    opk = read_opk(path, layout, imu_sigma_deg=0.01)
    np.testing.assert_allclose(opk.opk_rad[0], [math.pi / 2, 0.0, -math.pi / 4], rtol=1e-15)
    np.testing.assert_allclose(opk.sigma[0], [0.05, 0.05, 0.1, *np.radians([0.01] * 3)], rtol=1e-15)


@pytest.mark.parametrize("text,layout,where", [
    ("a 1 2 3 4 5\n", OpkLayout(), ("line 1", "7 fields")),
    ("a 1 2 3 4 x 6\nb 1 2 3 4 5 6\n", OpkLayout(), ("line 1", "'phi'")),
    ("# h\na 1 2 3 4 5 6\nb 1 2 nan 4 5 6\n", OpkLayout(), ("line 3", "'z'")),
    ("a 1 2 3 4 5 4000\n", OpkLayout(), ("line 1", "'kappa'")),
    ("a 1 2 3 4 5 70\n", OpkLayout(angle_unit="rad"), ("line 1", "'kappa'")),
])
def test_refusals_name_file_line_and_column(tmp_path, text, layout, where):
    path = tmp_path / "c.opk"
    path.write_text(text)
    with pytest.raises(ProjectFormatError) as error:
        read_opk(path, layout)
    assert str(path) in str(error.value)
    for part in where:
        assert part in str(error.value), str(error.value)


@pytest.mark.parametrize("columns", [("image", "x", "y", "z", "omega", "phi"), ("image", "x", "x", "y", "z", "omega",
                                                                                  "phi", "kappa"),
                                     ("image", "x", "y", "z", "omega", "phi", "kappa", "speed")])
def test_layouts_are_checked(columns):
    with pytest.raises(InputError):
        OpkLayout(columns=columns)


def test_project_to_opk_and_back_is_the_same_images_csv(block, tmp_path):
    for delimiter, unit in (("auto", "deg"), ("tab", "rad"), ("comma", "gon"), ("semicolon", "deg")):
        layout = OpkLayout(columns=("image", "camera", "x", "y", "z", "omega", "phi", "kappa", "sigma_x", "sigma_y",
                                    "sigma_z", "sigma_omega", "sigma_phi", "sigma_kappa"), delimiter=delimiter,
                           angle_unit=unit)
        write_conversion(convert(block, tmp_path / f"{delimiter}.opk", options=ConvertOptions(layout=layout)))
        target = tmp_path / f"project_{delimiter}"
        shutil.copytree(block, target)
        (target / "images.csv").unlink()
        write_conversion(convert(tmp_path / f"{delimiter}.opk", target, options=ConvertOptions(layout=layout)))
        a, b = read_project(block).images, read_project(target).images
        assert a.ids.tolist() == b.ids.tolist() and a.camera_ids.tolist() == b.camera_ids.tolist()
        np.testing.assert_allclose(b.position, a.position, rtol=0, atol=1e-9)
        np.testing.assert_allclose(b.opk_rad, a.opk_rad, rtol=0, atol=1e-14)
        np.testing.assert_allclose(b.position_sigma, a.position_sigma, rtol=1e-14)
        np.testing.assert_allclose(b.opk_sigma_rad, a.opk_sigma_rad, rtol=1e-14)


def test_command_line_opk_into_a_project_and_its_refusals(block, tmp_path, capsys):
    text = opk_text(np.array(["s01_01"]), np.array(["dmc"]), np.array([[1.0, 2.0, 3.0]]), np.zeros((1, 3)), None,
                    OpkLayout(), crs="EPSG:32632")
    path = tmp_path / "one.opk"
    path.write_text(text)
    target = tmp_path / "project"
    shutil.copytree(block, target)
    # the file names EPSG:32632, the project is local: refused, nothing written
    before = (target / "images.csv").read_text()
    assert main(["convert", str(path), str(target), "--overwrite"]) == 2
    assert "EPSG:32632" in capsys.readouterr().err
    assert (target / "images.csv").read_text() == before
    path.write_text(text.replace("crs EPSG:32632", "no crs"))
    assert main(["convert", str(path), str(target)]) == 2  # images.csv exists: --overwrite needed
    assert "--overwrite" in capsys.readouterr().err
    assert main(["convert", str(path), str(target), "--overwrite", "--gnss-sigma", "0.05"]) == 0
    images = (target / "images.csv").read_text().splitlines()
    assert images[0].startswith("image,camera,x,y,z,omega,phi,kappa,sigma_x") and images[1].startswith("s01_01,dmc,1.0")
    assert main(["convert", str(path), str(target), "--overwrite", "--camera", "nikon"]) == 2
    assert "--camera" in capsys.readouterr().err
