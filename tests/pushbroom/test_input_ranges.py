"""Issue 11, the read side: numbers finite and in range where read, integer keys bounded, a model
file's ``type`` checked, ASCII digits only; each refused at the reader with file, line and column
(or key), and by the command line with exit 2 and nothing written."""

from __future__ import annotations

import pytest

from pushbroom.cli import main
from pushbroom.georef.model_file import load_sensor_model
from pushbroom.project import ProjectFormatError

from .test_project_reader import GROUND_POINTS_CSV, IMAGE_POINTS_CSV, IMAGES_CSV, PROJECT_TOML, check_error, \
    read_error, replace, write_project


def test_a_check_point_at_1e308_is_refused_at_the_reader(tmp_path, capsys):
    """The reproduction of issue 11 item 2: the run crashed after the adjustment; now exit 2 at the door."""
    text = replace(GROUND_POINTS_CSV, "g5,600,500,10,", "g5,600,500,1e308,")
    folder = write_project(tmp_path / "p", ground_points=text)
    check_error(read_error(folder), "ground_points.csv", 6, "z", "|value| <= 1e8 (m)", "found '1e308'")
    assert main(["adjust", str(folder), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "ground_points.csv, line 6, column 'z'" in err and "Traceback" not in err
    assert not (folder / "out").exists()


@pytest.mark.parametrize("file, old, new, line, column, words", [
    ("images.csv", "img2,cam,600,", "img2,cam,2e8,", 4, "x", ["|value| <= 1e8 (m)", "'2e8'"]),
    ("images.csv", "img2,cam,600,0,1000,1.5,", "img2,cam,600,0,1000,4000,", 4, "omega", ["3600 (deg)"]),
    ("images.csv", "90,0.1,0.1,0.2", "90,1e7,0.1,0.2", 3, "sigma_x", ["from 1e-30 to 1e6 m", "'1e7'"]),
    ("images.csv", "90,0.1,0.1,0.2", "90,1e-40,0.1,0.2", 3, "sigma_x", ["from 1e-30 to 1e6 m", "'1e-40'"]),
    ("image_points.csv", "g1,img2,300,400,0.3", "g1,img2,300,400,2e6", 5, "sigma", ["from 1e-30 to 1e6 px"]),
    ("image_points.csv", "g1,img2,300,400,0.3", "g1,img2,1e10,400,0.3", 5, "col", ["|value| <= 1e9 (px)"]),
    ("ground_points.csv", "g5,600,500,10,", "g5,600,500,-1e308,", 6, "z", ["'-1e308'"]),
    ("ground_points.csv", "g5,600,500,10,0.02", "g5,600,500,10,1e300", 6, "sigma_x", ["'1e300'"]),
    # digits other than ASCII (issue 11 item 12): numpy would read them as numbers
    ("images.csv", "img2,cam,600,", "img2,cam,６００,", 4, "x", ["ASCII", "'６００'"]),
    ("ground_points.csv", "g5,600,500,10,", "g5,600,500,١٠,", 6, "z", ["ASCII"]),
    ("image_points.csv", "g2,img2,510,520,1.0", "g2,img2,510,520,１.0", 8, "sigma", ["ASCII"]),
])
def test_csv_numbers_out_of_range_or_not_ascii(tmp_path, file, old, new, line, column, words):
    texts = {"images.csv": IMAGES_CSV, "ground_points.csv": GROUND_POINTS_CSV, "image_points.csv": IMAGE_POINTS_CSV}
    kwargs = {file.removesuffix(".csv"): replace(texts[file], old, new)}
    check_error(read_error(write_project(tmp_path / "p", **kwargs)), file, line, column, *words)


def test_geographic_coordinates_are_longitudes_and_latitudes(tmp_path):
    toml = replace(PROJECT_TOML, 'crs = "local"', 'crs = "EPSG:4979"')
    images = ("image,camera,x,y,z,omega,phi,kappa\nimg1,cam,11.0,46.0,1000,0,0,0\nimg2,cam,11.01,46.0,1000,0,0,0\n"
              "img3,cam,11.02,46.0,1000,0,0,0\n")
    ground = "point,x,y,z,sigma_x,sigma_y,sigma_z,role\ng1,11.0,46.0,10,,,,control\ng2,11.0,95.0,10,,,,check\n"
    error = read_error(write_project(tmp_path / "p", toml=toml, images=images, ground_points=ground))
    check_error(error, "ground_points.csv", 3, "y", "|value| <= 90 (deg)", "'95.0'")
    ground = ground.replace("g2,11.0,95.0", "g2,400.0,46.0")
    error = read_error(write_project(tmp_path / "q", toml=toml, images=images, ground_points=ground))
    check_error(error, "ground_points.csv", 3, "x", "from -180 to 360 (deg)", "'400.0'")


@pytest.mark.parametrize("old, new, key, words", [
    ("max_iterations = 20", "max_iterations = 100000000000000000000000000000", "adjustment.max_iterations",
     ["an integer >= 1 and <= 1000000", "found 100000000000000000000000000000"]),
    ("max_iterations = 20", "max_iterations = 2000000", "adjustment.max_iterations", ["<= 1000000"]),
    ("max_iterations = 20", "snooping_max_removed = 10000000000", "adjustment.snooping_max_removed", ["<= 1000000000"]),
    ("width = 1000", "width = 2000000", "cameras[0].width", ["<= 1000000"]),
    ("focal_length = 100.0", "focal_length = 1e6", "cameras[0].focal_length", ["<= 1e5", "found 1000000.0"]),
    ("image_sigma = 0.7", "image_sigma = 1e-31", "defaults.image_sigma", ["from 1e-30 to 1e6"]),
    ("principal_point = [0.01, -0.02]", "principal_point = [1e308, -0.02]", "cameras[0].principal_point[0]",
     ["|value| <= 1e5"]),
    ('self_calibration = "none"', 'self_calibration = "legendre"\nself_calibration_degree = 100000000',
     "cameras[0].self_calibration_degree", ["an integer >= 2 and <= 10"]),
    ("robust_a = 0.4", "robust_a = 1e300", "adjustment.robust_a", ["<= 1e6"]),
    ("principal_point_sigma = 0.005", "principal_point_sigma = 0.005\n[navigation]\nboresight = [0, 0, 1e9]",
     "navigation.boresight[2]", ["|value| <= 3600 (deg)"]),
])
def test_toml_numbers_and_integers_out_of_range(tmp_path, old, new, key, words):
    error = read_error(write_project(tmp_path / "p", toml=replace(PROJECT_TOML, old, new)))
    check_error(error, "project.toml", None, key, *words)


def test_full_width_digits_in_toml_are_a_syntax_error(tmp_path):
    error = read_error(write_project(tmp_path / "p", toml=replace(PROJECT_TOML, "focal_length = 100.0",
                                                                  "focal_length = １００.0")))
    check_error(error, "project.toml", 19, None, "expected valid TOML")


@pytest.mark.parametrize("value", ["{}", "[]", "3", "true", '"fisheye"'])
def test_a_model_file_type_that_is_no_known_type_names_the_key(tmp_path, value, capsys):
    """Issue 11 item 5: ``type = {}`` was a TypeError (unhashable dict)."""
    path = tmp_path / "m.toml"
    path.write_text(f"type = {value}\n")
    with pytest.raises(ProjectFormatError) as info:
        load_sensor_model(path)
    assert info.value.column == "type" and '"affine" | "dlt" | "frame" | "linescan" | "rpc" | "satellite"' in str(
        info.value)
    image = tmp_path / "i.tif"
    image.write_bytes(b"")
    code = main(["ortho", str(image), "--model", str(path), "--dem", str(image), "--resolution", "1",
                 "--out", str(tmp_path / "o.tif"), "--quiet"])
    assert code == 2 and "Traceback" not in capsys.readouterr().err


def test_model_file_numbers_are_in_range(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text('type = "frame"\n[camera]\nfocal_length = 120.0\npixel_size = 0.012\nwidth = 100\nheight = 100\n'
                    '[exterior]\nx = 0.0\ny = 0.0\nz = 1e308\nomega = 0.0\nphi = 0.0\nkappa = 0.0\n')
    with pytest.raises(ProjectFormatError, match=r"column 'exterior.z': expected a finite number with \|value\| <= "
                                                 r"1e8 \(m\), found 1e\+308"):
        load_sensor_model(path)
    path.write_text(path.read_text().replace("z = 1e308", "z = 1000.0").replace("width = 100", "width = 10000000"))
    with pytest.raises(ProjectFormatError, match="column 'camera.width': expected an integer >= 1 and <= 1000000"):
        load_sensor_model(path)
