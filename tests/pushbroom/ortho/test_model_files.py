"""Sensor model files of the line scanner, RPC, DLT and affine models (pushbroom.georef.model_file),
and `pushbroom ortho --rpc` with the RPC in the image's own tags."""

import shutil

import numpy as np
import pytest
import rasterio

from frame.collinearity import image_ray
from frame.errors import ProjectFormatError
from frame.rotation import opk_from_rotation, rotation_matrix
from pushbroom.cli import main
from pushbroom.empirical import AffineModel, DLTModel
from pushbroom.georef.adapters import EmpiricalSensor, LineScanSensor, RPCSensor
from pushbroom.georef.model_file import MODEL_LOADERS, load_sensor_model
from pushbroom.georef.model_loaders import empirical_model_toml
from pushbroom.rpc.writers import write_geotiff

from .conftest import frame_control


def _trajectory_csv(path, samples, strip=None):
    opk = np.degrees(np.array([opk_from_rotation(m) for m in samples.rotations]))
    head = ("strip," if strip else "") + "time,x,y,z,omega,phi,kappa\n"
    path.write_text(head + "".join((f"{strip}," if strip else "") + ",".join(repr(float(v)) for v in (t, *p, *a)) + "\n"
                                   for t, p, a in zip(samples.times_s, samples.positions_m, opk)))


def _linescan_toml(sensor, extra=""):
    s, line = sensor.sensor, sensor.sensor.line(sensor.line_id)
    return f"""type = "linescan"
crs = "EPSG:32632"
trajectory = "traj.csv"
time0 = 0.0
rows = {sensor.height}
{extra}
[sensor]
focal_length = {s.focal_length_mm}
pixel_size = {s.pixel_size_mm}
detectors = {s.detectors}
line_period = {s.line_period_s}
[line]
id = "{line.id}"
x = {line.x_mm}
"""


def _points(scene, n=200, seed=5):
    rng = np.random.default_rng(seed)
    return (scene.E0 + rng.uniform(600, 1100, n), scene.N0 + rng.uniform(300, 900, n), rng.uniform(250, 400, n))


def test_every_model_type_is_registered():
    assert {"frame", "linescan", "rpc", "dlt", "affine", "satellite"} <= set(MODEL_LOADERS)


def test_linescan_model_file_reproduces_the_strip(scene, tmp_path):
    _trajectory_csv(tmp_path / "traj.csv", scene.pushbroom.trajectory, strip="S1")
    path = tmp_path / "strip.toml"
    path.write_text(_linescan_toml(scene.pushbroom, 'strip = "S1"'))
    loaded = load_sensor_model(path)
    assert isinstance(loaded, LineScanSensor) and loaded.crs.to_epsg() == 32632
    assert (loaded.width, loaded.height) == (500, 600)
    x, y, z = _points(scene)
    c0, r0, ok0 = scene.pushbroom.project(x, y, z)
    c1, r1, ok1 = loaded.project(x, y, z)
    assert ok0.sum() > 100 and np.array_equal(ok0, ok1)
    # omega, phi, kappa printed with 17 digits: the same EO to 1e-9 px
    np.testing.assert_allclose(c1[ok0], c0[ok0], atol=1e-6)
    np.testing.assert_allclose(r1[ok0], r0[ok0], atol=1e-6)


def test_linescan_boresight_is_on_the_left_of_the_attitude(scene, tmp_path):
    _trajectory_csv(tmp_path / "traj.csv", scene.pushbroom.trajectory)
    path = tmp_path / "strip.toml"
    path.write_text(_linescan_toml(scene.pushbroom, "boresight = [0.1, -0.05, 0.02]"))
    loaded = load_sensor_model(path)
    col, row = np.array([10.0, 250.0, 480.0]), np.array([5.0, 300.0, 590.0])
    origin, d = loaded.line_of_sight(col, row)
    _, m_imu = scene.pushbroom.trajectory.pose(row * 0.02)
    m = rotation_matrix(*np.radians([0.1, -0.05, 0.02])) @ m_imu
    xy = np.column_stack([np.full(3, 15.0), (col - 249.5) * 0.04])
    expected = np.stack([image_ray(xy[i:i + 1], m[i], 40.0)[0] for i in range(3)])
    np.testing.assert_allclose(d, expected, atol=1e-12)


def test_rpc_model_file_and_empirical_model_files(scene, smooth_strip, tmp_path):
    _, _, rpc, _ = smooth_strip
    rpc.to_rpb(tmp_path / "strip.RPB")
    (tmp_path / "rpc.toml").write_text('type = "rpc"\nfile = "strip.RPB"\nwidth = 500\nheight = 600\n')
    loaded = load_sensor_model(tmp_path / "rpc.toml")
    assert isinstance(loaded, RPCSensor) and (loaded.width, loaded.height) == (500, 600)
    lon = np.linspace(rpc.lon_off - 0.5 * rpc.lon_scale, rpc.lon_off + 0.5 * rpc.lon_scale, 7)
    lat = np.full(7, rpc.lat_off)
    c0, r0 = rpc.project(lon, lat, 300.0)
    c1, r1, ok = loaded.project(lon, lat, 300.0)
    assert ok.all()
    np.testing.assert_allclose(c1, c0, atol=1e-9)
    np.testing.assert_allclose(r1, r0, atol=1e-9)

    ground, image = frame_control(scene.frame)
    for cls, kind in ((DLTModel, "dlt"), (AffineModel, "affine")):
        model = cls.fit(ground, image, sigma_px=0.5)
        path = tmp_path / f"{kind}.toml"
        path.write_text(empirical_model_toml(model, 600, 500, crs="EPSG:32632"))
        sensor = load_sensor_model(path)
        assert isinstance(sensor, EmpiricalSensor) and sensor.crs.to_epsg() == 32632 and sensor.width == 600
        x, y, z = _points(scene)
        expected = model.project(np.column_stack([x, y, z])).col_row
        col, row, ok = sensor.project(x, y, z)
        assert ok.all()
        np.testing.assert_allclose(np.column_stack([col, row]), expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("text,column", [
    ('type = "rpc"\nfile = "missing.RPB"\n', "file"),
    ('type = "rpc"\nfile = "strip.RPB"\nwidth = 0\n', "width"),
    ('type = "dlt"\nwidth = 5\nheight = 5\ncoefficients = [1.0, 2.0]\n', "coefficients"),
    ('type = "linescan"\ntrajectory = "traj.csv"\n', "sensor"),
    ('type = "satellite"\nmetadata = "none.XML"\n', "metadata"),
    ('type = "rpc"\nfile = "strip.RPB"\ncolour = 1\n', "colour"),
])
def test_bad_model_files_name_the_key(tmp_path, text, column):
    (tmp_path / "strip.RPB").write_text("not an rpb")
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(ProjectFormatError) as info:
        load_sensor_model(path)
    assert str(path) in str(info.value) and column in str(info.value)


def test_ortho_command_with_the_images_own_rpc(scene, smooth_strip, tmp_path, capsys):
    _, image, rpc, _ = smooth_strip
    src = write_geotiff(rpc, tmp_path / "with_rpc.tif", image=image)  # a copy of the image with its RPC
    out = tmp_path / "o.tif"
    code = main(["ortho", str(src), "--rpc", "--dem", str(scene.dem_path), "--crs", "EPSG:32632",
                 "--resolution", "1.0", "--out", str(out), "--tile", "128", "--quiet"])
    assert code == 0, capsys.readouterr().err
    with rasterio.open(out) as ds:
        ortho, transform = ds.read(1), ds.transform
    assert np.abs(scene.placement(ortho, transform, scene.texture)).max() < 0.3
    # an orientation source is required, and only one
    assert main(["ortho", str(src), "--rpc", "--model", "m.toml", "--dem", str(scene.dem_path), "--resolution", "1",
                 "--out", str(out), "--quiet"]) == 2
    assert "exactly one of" in capsys.readouterr().err
