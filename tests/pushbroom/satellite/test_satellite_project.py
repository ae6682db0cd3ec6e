"""Satellite and RPC images in a project folder (docs/project-format.md, "Satellite and RPC blocks"):
read alone or beside frame and pushbroom images, their models loaded at the door, and refused
with file, line and column (or key) when anything is wrong."""

import shutil

import numpy as np
import pytest
from helpers.csv_rows import read_rows, write_rows
from helpers.satellite_project import DIMAP_POINTS, RPC_POINTS, RPC_SENSOR, SATELLITE_SENSOR, satellite_rpc
from helpers.satellite_project import write_satellite_project as write_project

from frame.block import FrameBlock
from frame.errors import InputError, ProjectFormatError
from pushbroom.cli import main
from pushbroom.geodesy.crs import ComputationFrame, parse_crs
from pushbroom.linescan.block import LinescanBlock
from pushbroom.project import read_project
from pushbroom.project.linescan_writer import write_linescan_project
from pushbroom.rpc import RPC
from pushbroom.satellite.block import SatelliteImages, SatelliteSensorSpec
from pushbroom.satellite.dimap import DimapMetadata
from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block

from .test_dimap import write_dimap

TOML = RPC_SENSOR + SATELLITE_SENSOR
POINTS = RPC_POINTS + DIMAP_POINTS


def write_satellite_project(folder):
    """Two RPC images (JSON with the image size, RPB without) and one DIMAP image, EPSG:4979."""
    return write_project(folder, write_dimap)


@pytest.fixture
def project(tmp_path):
    return write_satellite_project(tmp_path / "sat")


def _error(folder) -> ProjectFormatError:
    with pytest.raises(ProjectFormatError) as info:
        read_project(folder)
    return info.value


def _edit(path, old, new):
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


def test_satellite_images_alone_are_a_frame_block_with_a_satellite_part(project):
    block = read_project(project)
    assert isinstance(block, FrameBlock) and not block.cameras and len(block.images) == 0
    assert len(block.observations) == 0
    sat = block.satellite
    assert isinstance(sat, SatelliteImages)
    assert sat.sensors == {
        "pleiades": SatelliteSensorSpec("pleiades", "rpc", "affine"),
        "spot": SatelliteSensorSpec("spot", "satellite", "attitude", refraction=False)}
    assert list(sat.images.ids) == ["a", "b", "c"] and len(sat.images) == 3
    assert list(sat.images.sensor_ids) == ["pleiades", "pleiades", "spot"]
    assert sat.images.model_paths == [(project / "models" / n).resolve() for n in ("a.json", "b.RPB", "c.xml")]
    a, b, c = sat.images.models
    assert isinstance(a, RPC) and (a.width, a.height) == (1000, 800)
    assert isinstance(b, RPC) and b.width is None and b.samp_off == 4000.0
    assert isinstance(c, DimapMetadata) and (c.n_rows, c.n_cols) == (3000, 2000)
    # the models are the files' content: the RPC projects its own offsets to its image centre
    np.testing.assert_allclose(a.project(20.0, 10.0, 100.0), (500.0, 400.0))
    # every image point of a satellite image, in file order
    obs = sat.observations
    assert list(obs.point_ids) == ["g1", "g1", "g1", "t1", "t1"] and list(obs.image_ids) == ["a", "b", "c", "a", "c"]
    np.testing.assert_array_equal(obs.col_row[1], [5000.0, 3.0])  # an RPC without a size: no upper bound
    np.testing.assert_array_equal(obs.sigma_px, 0.5)
    # ground points in the ENU frame at the block centre, back to the user's longitude, latitude, height
    assert block.computation_frame.kind == "enu"
    np.testing.assert_allclose(block.computation_frame.from_frame(block.ground_points.xyz),
                               [[20.01, 10.02, 120.0], [20.03, 10.01, 150.0]], atol=1e-9)


def test_satellite_images_beside_frame_images(project):
    # A frame camera and two images over the same ground: image points go to the table of their image.
    _edit(project / "project.toml", "[[sensors]]", '[[cameras]]\nid = "dmc"\ntype = "frame"\nfocal_length = 120.0\n'
          'pixel_size = 0.012\nwidth = 7680\nheight = 13824\n\n[[sensors]]')
    (project / "images.csv").write_text("image,camera,x,y,z,omega,phi,kappa\n"
                                        "f1,dmc,20.01,10.01,1500.0,0,0,0\nf2,dmc,20.02,10.01,1500.0,0,0,0\n")
    with open(project / "image_points.csv", "a") as fh:
        fh.write("g1,f1,3000.0,4000.0\ng2,f2,7679.5,13823.5\n")
    block = read_project(project)
    assert isinstance(block, FrameBlock) and list(block.cameras) == ["dmc"]
    assert list(block.images.ids) == ["f1", "f2"]
    assert list(block.observations.image_ids) == ["f1", "f2"]
    assert list(block.satellite.observations.image_ids) == ["a", "b", "c", "a", "c"]
    # both in the one computation frame of the block
    np.testing.assert_allclose(block.computation_frame.from_frame(block.images.position)[:, :2],
                               [[20.01, 10.01], [20.02, 10.01]], atol=1e-9)


def test_image_ids_are_unique_across_images_strips_and_satellite_images(project):
    _edit(project / "project.toml", "[[sensors]]", '[[cameras]]\nid = "dmc"\ntype = "frame"\nfocal_length = 120.0\n'
          'pixel_size = 0.012\nwidth = 7680\nheight = 13824\n\n[[sensors]]')
    (project / "images.csv").write_text("image,camera,x,y,z,omega,phi,kappa\nf1,dmc,20.01,10.01,1500,0,0,0\n")
    _edit(project / "satellite_images.csv", "b,pleiades", "f1,pleiades")
    error = _error(project)
    assert error.path.endswith("satellite_images.csv") and error.line == 3 and error.column == "image"
    assert "'f1'" in str(error) and "images.csv" in str(error)


@pytest.fixture(scope="module")
def ads_utm(tmp_path_factory):
    """A small ADS project moved into UTM 32N (a plain shift: enough for the reader)."""
    sim = simulate_ads_block(AdsBlockSpec(strips=2, length_m=600.0, tie_spacing_m=150.0, check_points=4, seed=3))
    folder = tmp_path_factory.mktemp("ads") / "local"
    write_linescan_project(sim.block, folder)
    _edit(folder / "project.toml", 'crs = "local"', 'crs = "EPSG:32632"')
    for name in ("trajectory.csv", "ground_points.csv"):
        header, rows = read_rows(folder / name)
        for r in rows:
            r[header.index("x")] = repr(float(r[header.index("x")]) + 500_000.0)
            r[header.index("y")] = repr(float(r[header.index("y")]) + 1_110_000.0)
        write_rows(folder / name, header, rows)
    return folder


def test_satellite_images_beside_pushbroom_strips(ads_utm, tmp_path):
    folder = tmp_path / "mixed"
    shutil.copytree(ads_utm, folder)
    sat = write_satellite_project(tmp_path / "sat")
    shutil.copytree(sat / "models", folder / "models")
    shutil.copy(sat / "satellite_images.csv", folder)
    (folder / "project.toml").write_text((folder / "project.toml").read_text() + TOML.split("\n", 2)[2])
    strip_image = read_rows(folder / "strips.csv")[1][0][0]
    with open(folder / "image_points.csv", "a") as fh:
        fh.write("t9,a,10.0,10.0,\nt9,c,20.0,20.0,\n")
    block = read_project(folder)
    assert isinstance(block, LinescanBlock) and block.satellite is not None
    assert list(block.satellite.observations.point_ids) == ["t9", "t9"]
    assert "t9" not in set(block.observations.point_ids) and strip_image in set(block.images.ids)
    assert set(block.satellite.sensors) == {"pleiades", "spot"} and list(block.sensors) == ["ads"]
    # an image id of strips.csv again in satellite_images.csv
    _edit(folder / "satellite_images.csv", "a,pleiades", f"{strip_image},pleiades")
    error = _error(folder)
    assert error.path.endswith("satellite_images.csv") and error.line == 2 and "strips.csv" in str(error)


def test_a_satellite_project_needs_a_crs_on_the_earth(project):
    _edit(project / "project.toml", 'crs = "EPSG:4979"', 'crs = "local"')
    error = _error(project)
    assert error.column == "crs" and "geodetic" in str(error) and '"local"' in str(error)


def test_map_projection_object_space_is_refused_for_satellite_images(project):
    _edit(project / "project.toml", 'crs = "EPSG:4979"', 'crs = "EPSG:32632"\n[adjustment]\nobject_space = "map_projection"')
    # UTM coordinates for the ground points, so that the refusal is the object space's
    (project / "ground_points.csv").write_text("point,x,y,z,sigma_x,sigma_y,sigma_z,role\n")
    error = _error(project)
    assert error.column == "adjustment.object_space" and "satellite" in str(error)


@pytest.mark.parametrize("old, new, column, words", [
    ('correction = "affine"', 'correction = "attitude"', "sensors[0].correction", ['"shift_drift"', '"attitude"']),
    ('correction = "affine"', 'correction = "affine"\naberration = true', "sensors[0].aberration",
     ['type = "satellite"', 'type = "rpc"']),
    ('correction = "affine"', 'correction = "affine"\ncolour = 1', "sensors[0].colour", ["unknown key", "correction"]),
    ("refraction = false", "refraction = 0", "sensors[1].refraction", ["true or false"]),
    ('type = "satellite"', 'type = "rigorous"', "sensors[1].type", ['"satellite"', '"rigorous"']),
    ('id = "spot"', 'id = "pleiades"', "sensors[1].id", ["each sensor id once", "sensors[0].id"]),
])
def test_bad_satellite_sensors_name_the_key(project, old, new, column, words):
    _edit(project / "project.toml", old, new)
    error = _error(project)
    assert error.path.endswith("project.toml") and error.column == column, str(error)
    for word in words:
        assert word in str(error), str(error)


@pytest.mark.parametrize("old, new, line, column, words", [
    ("b,pleiades", "b,ads", 3, "sensor", ["'pleiades', 'spot'", "found 'ads'"]),
    ("models/b.RPB", "models/nope.RPB", 3, "model", ["relative to the project folder", "'models/nope.RPB'"]),
    ("models/b.RPB", "models", 3, "model", ["a directory"]),
    ("c,spot,models/c.xml", "c,spot,models/a.json", 4, "model", ["satellite metadata", "a.json"]),
    ("a,pleiades,models/a.json", "a,pleiades,models/c.xml", 2, "model", ["an RPC file", "c.xml"]),
    ("b,pleiades", "a,pleiades", 3, "image", ["each image id once", "first on line 2"]),
])
def test_bad_satellite_images_name_the_line_and_column(project, old, new, line, column, words):
    _edit(project / "satellite_images.csv", old, new)
    error = _error(project)
    assert error.path.endswith("satellite_images.csv") and error.line == line and error.column == column, str(error)
    for word in words:
        assert word in str(error), str(error)


def test_a_broken_model_file_is_refused_naming_it(project):
    (project / "models" / "b.RPB").write_text("lineOffset = 12;\nsampOffset = abc;\n")
    error = _error(project)
    assert error.line == 3 and error.column == "model" and "b.RPB" in str(error)
    write_dimap(project / "models" / "c.xml", drop="Ephemeris")
    (project / "models" / "b.RPB").unlink()
    satellite_rpc().to_rpb(project / "models" / "b.RPB")
    error = _error(project)
    assert error.line == 4 and error.column == "model" and "c.xml" in str(error) and "Ephemeris" in str(error)


@pytest.mark.parametrize("old, new, column", [
    ("g1,c,10.0,20.0", "g1,c,2000.0,20.0", "col"),     # the DIMAP image has 2000 columns
    ("t1,c,1999.5,2999.5", "t1,c,1999.5,3000", "row"),  # and 3000 rows
    ("t1,a,999.5,799.5", "t1,a,999.5,800", "row"),      # the JSON RPC gives 1000 x 800
    ("g1,b,5000.0,3.0", "g1,b,5000.0,-3.0", "row"),     # no size in an RPB: only the lower bound
])
def test_image_points_outside_a_satellite_image_are_refused(project, old, new, column):
    _edit(project / "image_points.csv", old, new)
    error = _error(project)
    assert error.path.endswith("image_points.csv") and error.column == column and "satellite image" in str(error)
    assert error.line == next(i for i, text in enumerate(POINTS.splitlines(), 1) if text.startswith(old))


def test_satellite_parts_without_their_sensors_are_refused(project):
    (project / "project.toml").write_text('format = 1\ncrs = "EPSG:4979"\n')
    error = _error(project)
    assert error.column == "sensors" and '"rpc" or "satellite"' in str(error) and "satellite_images.csv" in str(error)
    (project / "project.toml").write_text(TOML)
    (project / "satellite_images.csv").unlink()
    error = _error(project)
    assert error.path.endswith("satellite_images.csv") and "found none" in str(error)


def test_unknown_image_lists_every_image_table(project):
    _edit(project / "image_points.csv", "g1,b,", "g1,zz,")
    error = _error(project)
    assert error.line == 3 and error.column == "image" and "satellite_images.csv" in str(error) and "'zz'" in str(error)


def test_compare_refuses_satellite_blocks_for_now(project, capsys):
    assert main(["compare", str(project), "--control-counts", "1"]) == 2
    assert "satellite blocks are read but not yet compared" in capsys.readouterr().err
    assert not (project / "out").exists()


def test_a_frame_block_without_cameras_needs_satellite_images():
    empty = np.zeros(0, dtype=str)
    tables = (np.zeros((0, 3)),) * 4
    from frame.block import GroundPointTable, ImageObservationTable, ImageTable

    with pytest.raises(InputError, match="at least one camera"):
        FrameBlock("b", "local", {}, ImageTable(empty, empty, *tables), GroundPointTable(empty, *tables[:2], empty),
                   ImageObservationTable(empty, empty, np.zeros((0, 2)), np.zeros(0)))


def test_the_ground_frame_of_a_satellite_block_is_the_frame_readers(project):
    """The ENU frame of a satellite block is the one of any CRS project: origin below the mean
    ECEF position of the ground points (independent check with the geodesy module)."""
    block = read_project(project)
    crs = parse_crs("EPSG:4979")
    ecef = ComputationFrame.ecef(crs).ecef_from_crs(np.array([[20.01, 10.02, 120.0], [20.03, 10.01, 150.0]]))
    centre = block.computation_frame.frame_from_ecef_points(ecef.mean(axis=0)[None])
    np.testing.assert_allclose(centre[0, :2], 0.0, atol=1e-6)


def test_an_rpc_block_written_as_a_project_folder_is_read_and_adjusted(tmp_path, capsys):
    """End to end through the door: a simulated block of three RPC images with image-space biases
    of a few pixels, written as a project folder (RPB files, satellite_images.csv, 4 control
    points), read by the reader and adjusted by ``pushbroom adjust``: the shifts in
    out/satellite_images.csv are the simulated biases within 0.05 px."""
    from helpers.csv_rows import read_rows as rows_of

    from pushbroom.simulate.satellite_block import SatelliteBlockSpec, simulate_satellite_block

    sim = simulate_satellite_block(SatelliteBlockSpec(kind="rpc", correction="shift", noise_px=0.05, seed=4))
    folder = tmp_path / "rpc_block"
    (folder / "models").mkdir(parents=True)
    lines = ["image,sensor,model"]
    for image_id, rpc in zip(sim.image_ids, sim.models):
        rpc.to_rpb(folder / "models" / f"{image_id}.RPB")
        lines.append(f"{image_id},pleiades,models/{image_id}.RPB")
    (folder / "satellite_images.csv").write_text("\n".join(lines) + "\n")
    (folder / "project.toml").write_text('format = 1\ncrs = "EPSG:4979"\n[defaults]\nimage_sigma = 0.05\n'
                                         '[[sensors]]\nid = "pleiades"\ntype = "rpc"\ncorrection = "shift"\n')
    control = [0, 7, 56, 63]  # the corners of the 8 x 8 grid
    (folder / "ground_points.csv").write_text("point,x,y,z,sigma_x,sigma_y,sigma_z,role\n" + "".join(
        f"{sim.point_ids[k]},{sim.geodetic[k, 0]:.10f},{sim.geodetic[k, 1]:.10f},{sim.geodetic[k, 2]:.4f},0.05,0.05,"
        f"0.05,control\n" for k in control))
    (folder / "image_points.csv").write_text("point,image,col,row\n" + "".join(
        f"{p},{i},{c:.6f},{r:.6f}\n" for p, i, c, r in sim.observations))
    block = read_project(folder)
    assert len(block.satellite.images) == 3 and len(block.satellite.observations) == len(sim.observations)
    assert main(["adjust", str(folder), "--quiet"]) == 0, capsys.readouterr().err
    header, rows = rows_of(folder / "out" / "satellite_images.csv")
    estimated = {(r[header.index("image")], r[header.index("parameter")]): float(r[header.index("value")])
                 for r in rows}
    for image_id, bias in zip(sim.image_ids, sim.truth):
        assert abs(estimated[(image_id, "a0")] - bias[0]) < 0.05, (image_id, estimated, bias)
        assert abs(estimated[(image_id, "b0")] - bias[3]) < 0.05, (image_id, estimated, bias)
    assert all((folder / "out" / "models" / f"{image_id}.rpb").is_file() for image_id in sim.image_ids)
