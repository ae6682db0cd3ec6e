"""`pushbroom ortho`: a frame image of a project folder (adjusted or input EO) and a model file."""

import re

import numpy as np
import pytest
import rasterio

from frame.camera import FrameCamera
from frame.rotation import opk_from_rotation, rotation_matrix
from helpers.umask import UMASKS, mode, process_umask
from pushbroom.cli import main
from pushbroom.dem import DEM, localize_on_dem
from pushbroom.georef import FrameSensor
from pushbroom.ortho import orthorectify

TRUE_EO = (500_900.0, 5_000_600.0, 1500.0, 1.5, -1.0, 20.0)  # x, y, z (m), omega, phi, kappa (deg)
APPROX_EO = (500_904.0, 5_000_597.0, 1502.0, 1.6, -1.1, 20.05)


def _read(path):
    with rasterio.open(path) as ds:
        return ds.read(1), ds.transform, ds.crs


def _project(folder, cam, sensor):
    folder.mkdir()
    (folder / "project.toml").write_text(f"""format = 1
name = "ortho command test"
crs = "local"
[[cameras]]
id = "cam"
type = "frame"
focal_length = {cam.focal_length_mm}
pixel_size = {cam.pixel_size_mm}
width = {cam.width}
height = {cam.height}
""")
    (folder / "images.csv").write_text("image,camera,x,y,z,omega,phi,kappa\n" + "img1,cam," + ",".join(map(str, APPROX_EO)) + "\n")
    pts = np.array([[500_850.0, 5_000_550.0, 300.0], [500_950.0, 5_000_560.0, 310.0], [500_900.0, 5_000_650.0, 305.0],
                    [500_870.0, 5_000_630.0, 300.0]])
    c, r, _ = sensor.project(pts[:, 0], pts[:, 1], pts[:, 2])
    (folder / "ground_points.csv").write_text("point,x,y,z,sigma_x,sigma_y,sigma_z,role\n" + "".join(
        f"p{i},{p[0]},{p[1]},{p[2]},0.02,0.02,0.02,control\n" for i, p in enumerate(pts)))
    (folder / "image_points.csv").write_text("point,image,col,row\n" + "".join(
        f"p{i},img1,{ci:.3f},{ri:.3f}\n" for i, (ci, ri) in enumerate(zip(c, r))))
    (folder / "out").mkdir()
    (folder / "out" / "images.csv").write_text("image,camera,x,y,z,omega,phi,kappa\n" + "img1,cam," + ",".join(map(str, TRUE_EO)) + "\n")


def test_ortho_of_a_project_image_uses_the_adjusted_orientation(scene, tmp_path, capsys):
    # the scene's DEM as a local-frame raster (no CRS), as a project with crs = "local" needs
    with rasterio.open(scene.dem_path) as ds:
        z, t = ds.read(1), ds.transform
    dem_path = tmp_path / "dem_local.tif"
    with rasterio.open(dem_path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1, dtype="float64",
                       transform=t) as ds:
        ds.write(z, 1)
    dem = DEM.from_file(dem_path, crs="local")
    cam = FrameCamera(focal_length_mm=50.0, pixel_size_mm=0.05, width=400, height=300, id="cam")
    truth = FrameSensor(cam, TRUE_EO[:3], rotation_matrix(*np.radians(TRUE_EO[3:])))
    cc, rr = np.meshgrid(np.arange(400.0), np.arange(300.0))
    x, y, _, ok = localize_on_dem(truth, cc, rr, dem)
    assert ok.all()
    src = tmp_path / "img1.tif"
    with rasterio.open(src, "w", driver="GTiff", width=400, height=300, count=1, dtype="float32") as ds:
        ds.write(scene.texture(x, y).astype("float32"), 1)
    project = tmp_path / "project"
    _project(project, cam, truth)

    out = tmp_path / "ortho.tif"
    code = main(["ortho", str(src), "--project", str(project), "--image", "img1", "--dem", str(dem_path),
                 "--resolution", "1.0", "--out", str(out), "--tile", "128", "--quiet"])
    assert code == 0
    said = capsys.readouterr()
    assert said.out == "" and said.err == ""  # --quiet: no progress bar, no messages
    ortho, transform, crs = _read(out)
    assert crs is None
    shifts = scene.placement(ortho, transform, scene.texture)
    assert np.abs(shifts).max() < 0.3, shifts
    # a DEM with a CRS for a local project: its map coordinates are taken as the local frame's, with a note
    code = main(["ortho", str(src), "--project", str(project), "--image", "img1", "--dem", str(scene.dem_path),
                 "--resolution", "1.0", "--out", str(tmp_path / "utm_dem.tif"), "--tile", "128"])
    said = capsys.readouterr()
    assert code == 0 and "DEM's CRS EPSG:32632 is ignored" in said.err
    assert "orthoimage written to" in said.out and "overviews 2" in said.out
    np.testing.assert_array_equal(_read(tmp_path / "utm_dem.tif")[0], ortho)
    # the same raster as the library call with the adjusted EO
    api = orthorectify(truth, src, dem, tmp_path / "api.tif", resolution=1.0, tile=128, progress=False)
    np.testing.assert_array_equal(_read(api.path)[0], ortho)

    # --eo input: the approximate orientation, visibly misplaced
    code = main(["ortho", str(src), "--project", str(project), "--image", "img1", "--dem", str(dem_path),
                 "--resolution", "1.0", "--out", str(tmp_path / "approx.tif"), "--eo", "input", "--quiet"])
    assert code == 0
    ortho2, transform2, _ = _read(tmp_path / "approx.tif")
    assert np.abs(scene.placement(ortho2, transform2, scene.texture)).max() > 2.0

    # bad input: exit code 2 and a message naming what is wrong, nothing written
    code = main(["ortho", str(src), "--project", str(project), "--image", "nope", "--dem", str(dem_path),
                 "--resolution", "1.0", "--out", str(tmp_path / "bad.tif"), "--quiet"])
    assert code == 2 and "'nope'" in capsys.readouterr().err
    assert not (tmp_path / "bad.tif").exists()


def _frame_model_file(scene, path):
    """The scene's frame sensor as a model file (docs/ortho.md)."""
    fr = scene.frame
    cam = fr.camera
    opk = np.degrees(opk_from_rotation(fr.rotation))
    path.write_text(f"""type = "frame"
crs = "EPSG:32632"
[camera]
focal_length = {cam.focal_length_mm}
pixel_size = {cam.pixel_size_mm}
width = {cam.width}
height = {cam.height}
[exterior]
x = {float(fr.position[0])!r}
y = {float(fr.position[1])!r}
z = {float(fr.position[2])!r}
omega = {float(opk[0])!r}
phi = {float(opk[1])!r}
kappa = {float(opk[2])!r}
""")
    return path


def test_ortho_from_a_model_file(scene, tmp_path, capsys):
    model = _frame_model_file(scene, tmp_path / "frame.toml")
    out = tmp_path / "o.tif"
    code = main(["ortho", str(scene.frame_image), "--model", str(model), "--dem", str(scene.dem_path),
                 "--resolution", "1.0", "--out", str(out), "--quiet", "--resampling", "cubic"])
    assert code == 0
    ortho, transform, crs = _read(out)
    assert crs.to_epsg() == 32632
    assert np.abs(scene.placement(ortho, transform, scene.texture)).max() < 0.3
    model.write_text(model.read_text().replace("focal_length", "focal_lenght"))
    assert main(["ortho", str(scene.frame_image), "--model", str(model), "--dem", str(scene.dem_path),
                 "--resolution", "1.0", "--out", str(out), "--quiet"]) == 2
    assert "camera.focal_length" in capsys.readouterr().err


def _strip_project(folder, truth, gnss_offset):
    """A one-strip pushbroom project whose GNSS positions are off by ``gnss_offset`` (m), with
    control points imaged by the true strip (exact image coordinates)."""
    folder.mkdir()
    s, line = truth.sensor, truth.sensor.line(truth.line_id)
    (folder / "project.toml").write_text(f"""format = 1
name = "ortho strip test"
crs = "local"
[adjustment]
snooping = false
[trajectory]
model = "gnss_imu"
position_degree = 0
attitude_degree = -1
boresight = false
interpolation_order = 3
[[sensors]]
id = "{s.id}"
type = "linescan"
focal_length = {s.focal_length_mm}
pixel_size = {s.pixel_size_mm}
detectors = {s.detectors}
line_period = {s.line_period_s}
  [[sensors.lines]]
  id = "{line.id}"
  x = {line.x_mm}
""")
    (folder / "strips.csv").write_text(f"image,strip,sensor,line,time0,rows\nS1_F,S1,{s.id},{line.id},0.0,{truth.height}\n")
    samples = truth.trajectory
    opk = np.degrees(np.array([opk_from_rotation(m) for m in samples.rotations]))
    pos = samples.positions_m + np.asarray(gnss_offset)
    (folder / "trajectory.csv").write_text("strip,time,x,y,z,omega,phi,kappa\n" + "".join(
        "S1," + ",".join(repr(float(v)) for v in (t, *p, *a)) + "\n"
        for t, p, a in zip(samples.times_s, pos, opk)))
    cc, rr = np.meshgrid(np.linspace(20, truth.width - 20, 4), np.linspace(20, truth.height - 20, 4))
    x, y, _ = truth.localize(cc.ravel(), rr.ravel(), 320.0)
    (folder / "ground_points.csv").write_text("point,x,y,z,sigma_x,sigma_y,sigma_z,role\n" + "".join(
        f"c{i},{float(xi)!r},{float(yi)!r},320.0,0.01,0.01,0.01,control\n" for i, (xi, yi) in enumerate(zip(x, y))))
    (folder / "image_points.csv").write_text("point,image,col,row\n" + "".join(
        f"c{i},S1_F,{float(ci)!r},{float(ri)!r}\n" for i, (ci, ri) in enumerate(zip(cc.ravel(), rr.ravel()))))


def test_ortho_of_a_strip_image_of_an_adjusted_pushbroom_project(scene, tmp_path, capsys):
    """`pushbroom adjust` recovers a GNSS offset of (3, -2, 1.5) m from control; `pushbroom ortho
    --project --image` of the strip image then uses out/trajectory.csv and is placed to truth,
    while the input trajectory (--eo input) is visibly off."""
    dem_path = tmp_path / "dem_local.tif"
    with rasterio.open(scene.dem_path) as ds:
        z, t = ds.read(1), ds.transform
    with rasterio.open(dem_path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1, dtype="float64",
                       transform=t) as ds:
        ds.write(z, 1)
    truth = scene.line_scanner(crs="local")
    project = tmp_path / "strip_project"
    _strip_project(project, truth, gnss_offset=(3.0, -2.0, 1.5))
    assert main(["adjust", str(project), "--quiet"]) == 0
    capsys.readouterr()
    src = scene.pushbroom_image  # rendered by the same true strip (numbers of the UTM scene)

    out = tmp_path / "strip_ortho.tif"
    code = main(["ortho", str(src), "--project", str(project), "--image", "S1_F", "--dem", str(dem_path),
                 "--resolution", "1.0", "--out", str(out), "--tile", "128"])
    assert code == 0
    assert "out/trajectory.csv" in capsys.readouterr().err.replace("\\", "/")
    ortho, transform, crs = _read(out)
    assert crs is None
    shifts = scene.placement(ortho, transform, scene.texture)
    assert np.abs(shifts).max() < 0.3, shifts

    code = main(["ortho", str(src), "--project", str(project), "--image", "S1_F", "--dem", str(dem_path),
                 "--resolution", "1.0", "--out", str(tmp_path / "input.tif"), "--eo", "input", "--quiet"])
    assert code == 0
    ortho2, transform2, _ = _read(tmp_path / "input.tif")
    shifts2 = scene.placement(ortho2, transform2, scene.texture)
    # the GNSS offset (3, -2) m moves the content by (-3, +2) px; the 1.5 m height error adds
    # about 1.5 tan(20.6 deg) = 0.56 m along track through the forward-looking line
    assert np.abs(shifts2[:, 0].mean() + 3.56) < 0.3 and np.abs(shifts2[:, 1].mean() - 2.0) < 0.3, shifts2


def test_ortho_of_a_strip_image_of_a_utm_project_in_its_enu_frame(scene, tmp_path, capsys):
    """A pushbroom project in UTM 32N is adjusted in an ENU frame at its centre; the strip image's
    orthoimage in UTM uses that rigorous frame (no map-as-Cartesian approximation): the truth is a
    strip flown in an ENU frame, its samples written in UTM (map attitudes) for the project."""
    from pyproj import Transformer

    from pushbroom.geodesy.attitude import map_opk_from_enu_opk
    from pushbroom.geodesy.crs import ComputationFrame
    from pushbroom.georef.adapters import InFrameSensor

    lon0, lat0 = Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True).transform(scene.E0 + 800,
                                                                                          scene.N0 + 800)
    enu = ComputationFrame.enu_at("EPSG:32632", lon0, lat0, 0.0)
    inner = scene.line_scanner(position0=(-500.0, -300.0, 1500.0), rows=300, crs="local")
    truth = InFrameSensor(inner, enu)
    cc, rr = np.meshgrid(np.arange(inner.width, dtype=float), np.arange(inner.height, dtype=float))
    lon, lat, _, ok = localize_on_dem(truth, cc, rr, scene.dem)
    assert ok.all()
    to_utm = Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True)
    src = tmp_path / "strip_utm.tif"
    with rasterio.open(src, "w", driver="GTiff", width=inner.width, height=inner.height, count=1,
                       dtype="float32") as ds:
        ds.write(scene.texture(*to_utm.transform(lon, lat)).astype("float32"), 1)

    samples = inner.trajectory
    position_utm = enu.from_frame(samples.positions_m)
    opk_map = map_opk_from_enu_opk(enu, position_utm, np.array([opk_from_rotation(m) for m in samples.rotations]))
    project = tmp_path / "utm_project"
    _strip_project(project, inner, gnss_offset=(3.0, -2.0, 1.5))
    toml = (project / "project.toml").read_text().replace('crs = "local"', 'crs = "EPSG:32632"')
    (project / "project.toml").write_text(toml)
    pos = position_utm + np.array([3.0, -2.0, 1.5])
    (project / "trajectory.csv").write_text("strip,time,x,y,z,omega,phi,kappa\n" + "".join(
        "S1," + ",".join(repr(float(v)) for v in (t, *p, *np.degrees(a))) + "\n"
        for t, p, a in zip(samples.times_s, pos, opk_map)))
    # control: pixels localized on the DEM by the truth, in UTM with ellipsoidal heights
    pc, pr = np.meshgrid(np.linspace(20, 480, 4), np.linspace(20, 280, 4))
    clon, clat, ch, cok = localize_on_dem(truth, pc.ravel(), pr.ravel(), scene.dem)
    cx, cy = to_utm.transform(clon, clat)
    (project / "ground_points.csv").write_text("point,x,y,z,sigma_x,sigma_y,sigma_z,role\n" + "".join(
        f"c{i},{float(x)!r},{float(y)!r},{float(h)!r},0.01,0.01,0.01,control\n"
        for i, (x, y, h) in enumerate(zip(cx, cy, ch))))
    (project / "image_points.csv").write_text("point,image,col,row\n" + "".join(
        f"c{i},S1_F,{float(c)!r},{float(r)!r}\n" for i, (c, r) in enumerate(zip(pc.ravel(), pr.ravel()))))
    assert main(["adjust", str(project), "--quiet"]) == 0, capsys.readouterr().err

    for eo, expect in (("auto", (0.0, 0.0)), ("input", (-3.56, 2.0))):
        out = tmp_path / f"utm_{eo}.tif"
        code = main(["ortho", str(src), "--project", str(project), "--image", "S1_F", "--eo", eo, "--dem",
                     str(scene.dem_path), "--crs", "EPSG:32632", "--resolution", "1.0", "--out", str(out),
                     "--tile", "128", "--quiet"])
        assert code == 0, capsys.readouterr().err
        ortho, transform, crs = _read(out)
        assert crs.to_epsg() == 32632
        shifts = scene.placement(ortho, transform, scene.texture)
        assert len(shifts) >= 7
        np.testing.assert_allclose(shifts.mean(axis=0), expect, atol=0.3)
        if eo == "auto":
            assert np.abs(shifts).max() < 0.3, shifts


def test_strip_sensor_of_a_project_takes_the_adjusted_calibration(scene, tmp_path):
    """out/cameras.toml's focal length and line calibration (self-calibration) go with the adjusted trajectory."""
    from pushbroom.georef.adapters.linescan import strip_image_from_project
    from pushbroom.linescan.calibration import LineCalibration

    truth = scene.line_scanner(crs="local")
    project = tmp_path / "p"
    _strip_project(project, truth, gnss_offset=(0.0, 0.0, 0.0))
    (project / "out").mkdir()
    (project / "out" / "trajectory.csv").write_text((project / "trajectory.csv").read_text())
    (project / "out" / "cameras.toml").write_text("""[[sensors]]
id = "pb"
type = "linescan"
focal_length = 40.02
pixel_size = 0.04
detectors = 500
line_period = 0.02
  [[sensors.lines]]
  id = "F15"
  x = 15.0
  [sensors.lines.calibration_values]
  dx = 0.003
  dy = -0.002
  scale = 150.0
  rotation = 0.01
  c2 = 0.001
  c3 = 0.0
""")
    sensor, used = strip_image_from_project(project, "S1_F")
    values = dict(dx=0.003, dy=-0.002, scale=150.0, rotation=0.01, c2=0.001, c3=0.0)
    expected_sensor = truth.sensor.with_calibration(40.02, {"F15": LineCalibration.from_file_units(values)})
    col = np.array([0.0, 123.4, 499.0])
    np.testing.assert_allclose(sensor.sensor.focal_plane("F15", col), expected_sensor.focal_plane("F15", col),
                               atol=1e-12)
    assert sensor.sensor.focal_length_mm == 40.02 and used.endswith("trajectory.csv")
    assert np.abs(sensor.sensor.focal_plane("F15", col) - truth.sensor.focal_plane("F15", col)).max() > 1e-3
    # rays and project() of the calibrated line agree: a point on the ray of (col, row) projects back there
    rows = np.array([50.0, 300.0, 550.0])
    origin, d = sensor.line_of_sight(col, rows)
    ground = origin + (1200.0 / -d[:, 2])[:, None] * d
    c, r, ok = sensor.project(ground[:, 0], ground[:, 1], ground[:, 2])
    assert ok.all() and np.abs(c - col).max() < 1e-5 and np.abs(r - rows).max() < 1e-5
    # the input orientation keeps the project's sensor
    plain, _ = strip_image_from_project(project, "S1_F", eo="input")
    assert plain.sensor.focal_length_mm == 40.0


# Issue 11, items 6, 7 and 8: rasterio's ValueError for a nodata outside the image type, its
# RasterioIOError for a truncated raster, and a run that did not end for a resolution typed a
# thousand times too fine.  Each is a refusal with exit code 2 that names what is wrong.
def _ortho(scene, source, tmp_path, *options, dem=None):
    out = tmp_path / "refused.tif"
    code = main(["ortho", str(source), "--model", str(_frame_model_file(scene, tmp_path / "frame.toml")),
                 "--dem", str(dem or scene.dem_path), "--out", str(out), "--quiet", *options])
    assert not out.exists() and not (tmp_path / "refused.tif.partial").exists()
    return code


def _uint8_image(scene, path):
    with rasterio.open(scene.frame_image) as ds:
        values = ds.read(1)
    with rasterio.open(path, "w", driver="GTiff", width=values.shape[1], height=values.shape[0], count=1,
                       dtype="uint8") as ds:
        ds.write(np.clip(values, 0, 255).astype("uint8"), 1)
    return path


@pytest.mark.parametrize("nodata", ["-5", "256", "1.5", "nan"])
def test_a_nodata_that_does_not_fit_the_image_type_exits_2(scene, tmp_path, capsys, nodata):
    image = _uint8_image(scene, tmp_path / "byte.tif")
    assert _ortho(scene, image, tmp_path, "--resolution", "1.0", "--nodata", nodata) == 2
    err = capsys.readouterr().err
    assert "argument 'nodata' must be a whole number from 0 to 255 for an image of type uint8" in err
    assert "Traceback" not in err


def test_a_nodata_that_fits_is_written(scene, tmp_path):
    image = _uint8_image(scene, tmp_path / "byte.tif")
    out = tmp_path / "byte_ortho.tif"
    assert main(["ortho", str(image), "--model", str(_frame_model_file(scene, tmp_path / "frame.toml")),
                 "--dem", str(scene.dem_path), "--resolution", "2.0", "--nodata", "7", "--out", str(out),
                 "--quiet"]) == 0
    with rasterio.open(out) as ds:
        assert ds.nodata == 7 and ds.dtypes[0] == "uint8"


def _truncated(source, path, fraction):
    data = source.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])
    return path


def test_truncated_rasters_exit_2_naming_the_file(scene, tmp_path, capsys):
    dem = _truncated(scene.dem_path, tmp_path / "dem_cut.tif", 0.2)
    assert _ortho(scene, scene.frame_image, tmp_path, "--resolution", "2.0", dem=dem) == 2
    err = capsys.readouterr().err
    assert f"{dem}: cannot read the DEM (rows" in err and "Traceback" not in err

    source = _truncated(scene.frame_image, tmp_path / "frame_cut.tif", 0.3)
    assert _ortho(scene, source, tmp_path, "--resolution", "2.0") == 2
    err = capsys.readouterr().err
    assert f"{source}: cannot read the source image (rows" in err and "Traceback" not in err

    with rasterio.open(scene.dem_path) as ds:
        profile = dict(driver="GTiff", width=ds.width, height=ds.height, count=1, dtype="float64", crs=ds.crs,
                       transform=ds.transform)
    geoid = tmp_path / "geoid.tif"
    with rasterio.open(geoid, "w", **profile) as ds:
        ds.write(np.full((profile["height"], profile["width"]), 47.0), 1)
    geoid = _truncated(geoid, tmp_path / "geoid_cut.tif", 0.2)
    assert _ortho(scene, scene.frame_image, tmp_path, "--resolution", "2.0", "--geoid", str(geoid)) == 2
    err = capsys.readouterr().err
    assert f"{geoid}: cannot read the geoid undulation raster (rows" in err and "Traceback" not in err


@pytest.mark.parametrize("resolution, size", [("0.001", r"\d+ x \d+ = [0-9.e+]+ pixels"),
                                              ("1e-300", r"\d+ x \d+ = [0-9.]+e\+60\d pixels"), ("1e-310", r"inf x inf = inf pixels")])
def test_an_output_beyond_the_pixel_limit_exits_2_with_its_size(scene, tmp_path, capsys, resolution, size):
    """The frame footprint is some 900 m across: 1 mm pixels would be about 8e11 of them."""
    assert _ortho(scene, scene.frame_image, tmp_path, "--resolution", resolution) == 2
    err = capsys.readouterr().err
    assert re.search(rf"the output would be .*{size}", err), err
    assert "more than the limit of 4e+09 pixels" in err and "--max-pixels" in err


def test_max_pixels_sets_the_limit(scene, tmp_path, capsys):
    assert _ortho(scene, scene.frame_image, tmp_path, "--resolution", "10.0", "--max-pixels", "1000") == 2
    err = capsys.readouterr().err
    match = re.search(r"the output would be (\d+) x (\d+) = (\d+) pixels", err)
    assert match and int(match[1]) * int(match[2]) == int(match[3]) > 1000 and "limit of 1000 pixels" in err
    out = tmp_path / "coarse.tif"
    assert main(["ortho", str(scene.frame_image), "--model", str(tmp_path / "frame.toml"), "--dem",
                 str(scene.dem_path), "--resolution", "10.0", "--max-pixels", "1e4", "--out", str(out), "--quiet"]) == 0
    with rasterio.open(out) as ds:
        assert (ds.width, ds.height) == (int(match[1]), int(match[2]))
    with pytest.raises(SystemExit) as info:
        main(["ortho", str(scene.frame_image), "--model", "m.toml", "--dem", "d.tif", "--resolution", "1",
              "--out", "o.tif", "--max-pixels", "0"])
    assert info.value.code == 2 and "--max-pixels: expected a positive whole number" in capsys.readouterr().err


@pytest.mark.parametrize("mask", UMASKS, ids=oct)
def test_the_orthoimage_follows_the_umask(scene, tmp_path, mask):
    """Issue 11, item 14, for the GeoTIFF (written as OUT.partial, then renamed)."""
    out = tmp_path / "ortho.tif"
    with process_umask(mask) as expected:
        assert main(["ortho", str(scene.frame_image), "--model", str(_frame_model_file(scene, tmp_path / "f.toml")),
                     "--dem", str(scene.dem_path), "--resolution", "4.0", "--out", str(out), "--quiet"]) == 0
    assert mode(out) == expected


def test_the_adjusted_images_csv_is_read_by_the_schema_naming_file_line_and_column(tmp_path):
    """out/images.csv is read by the project schema: a value out of its range or not a number is
    refused naming the file, the line and the column, whichever image is asked for."""
    from frame.errors import ProjectFormatError
    from pushbroom.commands.ortho import sensor_from_project

    cam = FrameCamera(focal_length_mm=50.0, pixel_size_mm=0.05, width=400, height=300, id="cam")
    project = tmp_path / "project"
    _project(project, cam, FrameSensor(cam, TRUE_EO[:3], rotation_matrix(*np.radians(TRUE_EO[3:]))))
    adjusted = project / "out" / "images.csv"
    good = adjusted.read_text()
    sensor, used = sensor_from_project(project, "img1")
    assert used == str(adjusted)
    np.testing.assert_allclose(sensor.position, TRUE_EO[:3])
    for cell, column, expected in (("4000", "omega", "expected a finite number with |value| <= 3600 (deg), found '4000'"),
                                   ("abc", "omega", "expected a number, found 'abc'")):
        adjusted.write_text(good + "img2,cam,500900.0,5000600.0,1500.0," + cell + ",0,0\n")
        with pytest.raises(ProjectFormatError, match=re.escape(f"line 3, column '{column}': {expected}")) as info:
            sensor_from_project(project, "img1")
        assert info.value.path == str(adjusted)


def test_overviews_and_cloud_optimized_geotiff(scene, tmp_path, capsys):
    """Internal overviews by default (factors 2, 4, ... down to one tile, averaged), none with
    --no-overviews, and a valid Cloud Optimized GeoTIFF with --cog, its full resolution equal to the
    plain GeoTIFF's."""
    model = _frame_model_file(scene, tmp_path / "frame.toml")
    common = [str(scene.frame_image), "--model", str(model), "--dem", str(scene.dem_path), "--resolution", "0.5",
              "--tile", "64", "--quiet"]
    assert main(["ortho", *common, "--out", str(tmp_path / "plain.tif")]) == 0
    assert main(["ortho", *common, "--out", str(tmp_path / "bare.tif"), "--no-overviews"]) == 0
    assert main(["ortho", *common, "--out", str(tmp_path / "cog.tif"), "--cog"]) == 0
    with rasterio.open(tmp_path / "plain.tif") as ds:
        levels, full = ds.overviews(1), ds.read(1)
        assert levels and levels[0] == 2 and max(ds.width, ds.height) / levels[-1] <= 64
        reduced = ds.read(1, out_shape=(ds.height // 2, ds.width // 2))  # from the first overview
        assert np.isfinite(reduced).any()
    with rasterio.open(tmp_path / "bare.tif") as ds:
        assert ds.overviews(1) == []
    with rasterio.open(tmp_path / "cog.tif") as ds:
        assert ds.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        assert ds.overviews(1) and ds.block_shapes[0] == (64, 64)
        np.testing.assert_array_equal(ds.read(1), full)
    assert not list(tmp_path.glob("*.partial*")) and not list(tmp_path.glob("*.cog"))
