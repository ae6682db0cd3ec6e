"""``pushbroom rpc fit MODEL OUT``: RPCs fitted to rigorous models, checked against those models
on independent points, read back by GDAL, and the refusals with their exit codes."""

import json
import shutil
from importlib import resources

import numpy as np
import pytest
import rasterio
from pyproj import Transformer
from rasterio.transform import RPCTransformer

from frame.rotation import opk_from_rotation
from helpers.rasters import blank_geotiff
from helpers.shared_data import shared_data
from pushbroom.cli import main
from pushbroom.georef.adapters import BodyGeodeticSensor, SatelliteSensor
from pushbroom.georef.adapters.linescan import strip_image_from_project
from pushbroom.linescan import CcdLine, LineSensor, SampledTrajectory
from pushbroom.rpc import RPC
from pushbroom.rpc.model import GDAL_PIXEL_SHIFT

pytestmark = pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")


def _report(out):
    return json.loads((out.parent / (out.name + ".fit.json")).read_text())


def _random_image_points(sensor, heights, n, seed):
    """Pixels at random over the image and heights, localised by the rigorous model itself."""
    rng = np.random.default_rng(seed)
    col = rng.uniform(0, sensor.width - 1, n)
    row = rng.uniform(0, sensor.height - 1, n)
    h = rng.uniform(*heights, n)
    lon, lat, ok = sensor.localize(col, row, h)
    return lon[ok], lat[ok], h[ok], col[ok], row[ok]


def _random_ground_errors(sensor, rpc, heights, n, seed):
    """|RPC - model| (px) at random ground points of the image's footprint, projected by the
    rigorous model's ground-to-image search (not its inverse)."""
    lon, lat, h, _, _ = _random_image_points(sensor, heights, n, seed)
    rng = np.random.default_rng(seed + 1)
    h = rng.uniform(*heights, len(lon))  # other heights than those localised at: new ground points
    col, row, ok = sensor.project(lon, lat, h)
    inside = ok & (col >= 0) & (col <= sensor.width - 1) & (row >= 0) & (row <= sensor.height - 1)
    c, r = rpc.project(lon[inside], lat[inside], h[inside])
    return np.hypot(c - col[inside], r - row[inside])


def _gdal_projection(rpcs, lon, lat, h):
    with RPCTransformer(rpcs) as transformer:
        row, col = transformer.rowcol(lon, lat, h, op=lambda v: v)
    return np.asarray(col, float) - GDAL_PIXEL_SHIFT, np.asarray(row, float) - GDAL_PIXEL_SHIFT


@pytest.fixture(scope="module")
def worldview():
    path = shared_data("worldview", "WV01_2012_full_metadata.xml")
    return path, SatelliteSensor.from_metadata(path)


def test_worldview_rpc_against_the_rigorous_model_and_gdal(worldview, tmp_path, capsys):
    path, sensor = worldview
    out = tmp_path / "scene.RPB"
    assert main(["rpc", "fit", str(path), str(out), "--format", "rpb"]) == 0
    printed = capsys.readouterr().out
    assert "check grid 30x30x13" in printed and "from the height range of the RPC in" in printed
    report = _report(out)
    vendor = RPC.from_file(path)  # the file's own RPC gives the default heights
    assert report["heights_m"] == [vendor.height_off - vendor.height_scale, vendor.height_off + vendor.height_scale]
    assert report["corrections"] == {"aberration": True, "light_time": True, "refraction": True}
    assert report["ground"]["crs"] == "EPSG:4979" and report["within_tolerance"] is True
    assert report["check_grid"]["points"] == 30 * 30 * 13 and report["check_grid"]["max_px"] < 0.1
    rpc = RPC.from_file(out)
    assert (sensor.width, sensor.height) == (report["width"], report["height"])  # an RPB holds no size
    # Independent points: random ground points projected by the rigorous search, and random pixels
    # localised by the rigorous model.
    errors = _random_ground_errors(sensor, rpc, report["heights_m"], 3000, seed=11)
    assert len(errors) > 2500
    assert errors.max() < 0.1 and np.sqrt(np.mean(errors**2)) < 0.05
    lon, lat, h, col, row = _random_image_points(sensor, report["heights_m"], 3000, seed=12)
    c, r = rpc.project(lon, lat, h)
    assert np.hypot(c - col, r - row).max() < 0.1
    # GDAL reads scene.RPB beside scene.tif to the same model and projects as we do.
    blank_geotiff(tmp_path / "scene.tif")
    with rasterio.open(tmp_path / "scene.tif") as dataset:
        assert dataset.rpcs is not None
        gdal = RPC.from_gdal(dataset.rpcs.to_gdal())
        np.testing.assert_allclose(np.stack(_gdal_projection(dataset.rpcs, lon[:200], lat[:200], h[:200])),
                                   np.stack([c[:200], r[:200]]), atol=1e-6)
    assert gdal == rpc


@pytest.mark.parametrize("fmt, name", [("txt", "scene_RPC.TXT"), ("tif", "scene.tif"), ("json", "scene.json")])
def test_other_formats_are_read_back_by_gdal(worldview, tmp_path, fmt, name):
    path, _ = worldview
    out = tmp_path / name
    assert main(["rpc", "fit", str(path), str(out), "--grid", "9", "9", "5", "--check-grid", "10", "10", "5"]) == 0
    assert _report(out)["rpc"] == {"file": name, "format": fmt}
    rpc = RPC.from_file(out)
    if fmt == "txt":  # GDAL's side-car file of scene.tif
        blank_geotiff(tmp_path / "scene.tif")
    if fmt in ("txt", "tif"):
        with rasterio.open(tmp_path / "scene.tif") as dataset:
            assert RPC.from_gdal(dataset.rpcs.to_gdal()) == rpc


def test_switching_the_corrections_off_moves_the_rpc(worldview, tmp_path):
    """Without aberration and refraction the rigorous model is some 20 px off the vendor RPC
    (docs/satellite.md); the RPC fitted to it says the same."""
    path, _ = worldview
    out = tmp_path / "plain.rpb"
    assert main(["rpc", "fit", str(path), str(out), "--no-aberration", "--no-refraction", "--no-light-time"]) == 0
    assert _report(out)["corrections"] == {"aberration": False, "light_time": False, "refraction": False}
    plain, vendor = RPC.from_file(out), RPC.from_file(path)
    lon, lat = vendor.lon_off, vendor.lat_off
    shift = np.hypot(*(np.array(plain.project(lon, lat, 0.0)) - np.array(vendor.project(lon, lat, 0.0))))
    assert 10.0 < shift < 40.0


def test_ctx_isd_in_mars_own_geodetic_coordinates(tmp_path, capsys):
    """The real MRO CTX image: lon, lat, h of Mars's ellipsoid; its attitude carries motion a cubic
    cannot follow (about half a pixel), so the default tolerance of 0.5 px is exceeded: exit 1,
    files written."""
    path = shared_data("usgscsm", "ctxLineScan.json")
    out = tmp_path / "ctx.rpb"
    assert main(["rpc", "fit", str(path), str(out)]) == 1
    captured = capsys.readouterr()
    assert "Mars's own geodetic coordinates" in captured.out and "follows the model to" in captured.err
    report = _report(out)
    assert report["heights_m"] == [-1000.0, 1000.0] and "reference_height" in report["heights_from"]
    assert report["ground"]["body"] == "Mars" and report["ground"]["crs"] is None
    assert report["ground"]["ellipsoid"] == {"semi_major_m": 3396190.0, "semi_minor_m": 3376200.0}
    assert report["within_tolerance"] is False and 0.5 < report["check_grid"]["max_px"] < 1.0
    from pushbroom.satellite import read_csm_isd

    sensor = BodyGeodeticSensor(read_csm_isd(path).sensor())
    rpc = RPC.from_file(out)
    errors = _random_ground_errors(sensor, rpc, (-1000.0, 1000.0), 3000, seed=3)
    # the report's figures are those of independent points
    assert errors.max() < 1.2 * report["check_grid"]["max_px"]
    assert abs(np.sqrt(np.mean(errors**2)) - report["check_grid"]["rms_px"]) < 0.2 * report["check_grid"]["rms_px"]
    assert main(["rpc", "fit", str(path), str(tmp_path / "ctx2.rpb"), "--max-error-px", "1"]) == 0


def test_automatic_regularisation_avoids_the_poles_of_fixed_ones():
    """On CTX a fixed lambda of 1e-10 puts a pole of the denominator near the image (hundreds of px
    between the nodes); the automatic choice is within 10 % of the best candidate at random points."""
    from pushbroom.rpc.fit import REGULARISATION_CANDIDATES, fit_rpc_to_sensor
    from pushbroom.satellite import read_csm_isd

    sensor = BodyGeodeticSensor(read_csm_isd(shared_data("usgscsm", "ctxLineScan.json")).sensor())
    heights = (-1000.0, 1000.0)
    lon, lat, h, col, row = _random_image_points(sensor, heights, 4000, seed=8)

    def worst(rpc):
        c, r = rpc.project(lon, lat, h)
        return np.hypot(c - col, r - row).max()

    fixed = {lam: worst(fit_rpc_to_sensor(sensor, heights, regularisation=lam)[0]) for lam in REGULARISATION_CANDIDATES}
    rpc, report = fit_rpc_to_sensor(sensor, heights)
    assert report.regularisation in REGULARISATION_CANDIDATES
    assert max(fixed.values()) > 20.0 * min(fixed.values())  # the choice matters
    assert worst(rpc) <= 1.1 * min(fixed.values())


def test_simulated_satellite_to_a_millionth_of_a_pixel():
    """A simulated strip (no attitude noise): the cubic follows it to 1e-5 px, at random ground
    points projected by the rigorous search."""
    from pushbroom.rpc.fit import fit_rpc_to_sensor
    from pushbroom.simulate.orbit import OrbitSpec, simulated_satellite

    sensor = SatelliteSensor(simulated_satellite(OrbitSpec(roll_deg=15.0, inclination_deg=90.0)))
    rpc, report = fit_rpc_to_sensor(sensor, (-100.0, 2500.0))
    assert report.max_error_px < 1e-5 and report.n_check == 30 * 30 * 13
    errors = _random_ground_errors(sensor, rpc, (-100.0, 2500.0), 3000, seed=4)
    assert len(errors) > 2500 and errors.max() < 1e-5


def test_orbital_isd_of_a_sphere(tmp_path):
    """usgscsm's synthetic 16 x 16 px camera over a 1000 km sphere: the body's geodetic coordinates."""
    path = shared_data("usgscsm", "orbitalLineScan.json")
    out = tmp_path / "orbital.json"
    assert main(["rpc", "fit", str(path), str(out)]) == 0
    report = _report(out)
    assert report["ground"]["ellipsoid"] == {"semi_major_m": 1e6, "semi_minor_m": 1e6}
    assert report["check_grid"]["max_px"] < 0.01
    from pushbroom.satellite import read_csm_isd

    sensor = BodyGeodeticSensor(read_csm_isd(path).sensor())
    errors = _random_ground_errors(sensor, RPC.from_file(out), (-1000.0, 1000.0), 2000, seed=6)
    assert errors.max() < 0.01


@pytest.fixture
def ads_demo(tmp_path):
    folder = tmp_path / "ads"
    with resources.as_file(resources.files("pushbroom") / "data" / "demo_ads") as source:
        shutil.copytree(source, folder, ignore=shutil.ignore_patterns("out", "truth"))
    return folder


def test_line_image_of_the_ads_demo(ads_demo, tmp_path, capsys):
    """An aircraft's line image: the GNSS/IMU attitude changes within the strip and no cubic follows
    it; exit 1 with the files written, and the report's errors are the RPC's true errors."""
    out = tmp_path / "S1_N02.rpb"
    assert main(["rpc", "fit", str(ads_demo), str(out), "--image", "S1_N02"]) == 1
    assert "cannot follow" in capsys.readouterr().err
    report = _report(out)
    assert report["image"] == "S1_N02" and report["check_grid"]["rms_px"] > 10.0
    assert "east-north-up at lon 0, lat 45 deg" in report["ground"]["mapping"]
    # default heights: the ground points' ellipsoidal heights (pyproj: ENU at the assumed origin)
    z = np.loadtxt(ads_demo / "ground_points.csv", delimiter=",", skiprows=1, usecols=(1, 2, 3))
    east, north, up = z.T
    to_ecef = Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)
    origin = np.array(to_ecef.transform(0.0, 45.0, 0.0))
    s45 = np.sin(np.radians(45.0))  # = cos 45: at lon 0, east = +Y, north = (-s, 0, s), up = (s, 0, s)
    ecef = origin + np.outer(east, [0.0, 1.0, 0.0]) + np.outer(north, [-s45, 0.0, s45]) + np.outer(up, [s45, 0.0, s45])
    _, _, h = Transformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True).transform(*ecef.T)
    margin = max(0.1 * np.ptp(h), 20.0)
    np.testing.assert_allclose(report["heights_m"], [h.min() - margin, h.max() + margin], atol=1e-6)
    # the RPC against the rigorous line image at random pixels, independently of the fit's grids
    from pushbroom.compare.geodetic import GeodeticMapping
    from pushbroom.georef.adapters import GeodeticSensor

    line, _ = strip_image_from_project(ads_demo, "S1_N02")
    sensor = GeodeticSensor(line, GeodeticMapping.for_local())
    lon, lat, hh, col, row = _random_image_points(sensor, report["heights_m"], 3000, seed=9)
    c, r = RPC.from_file(out).project(lon, lat, hh)
    rms = np.sqrt(np.mean(np.hypot(c - col, r - row) ** 2))
    assert abs(rms - report["check_grid"]["rms_px"]) < 0.2 * report["check_grid"]["rms_px"]


def _smooth_line_model_file(folder, crs):
    """A line scanner flown straight at constant attitude (a cubic follows it), as a model file."""
    t = np.arange(0.0, 12.05, 0.1)
    positions = np.column_stack([300.0 + 60.0 * t, np.full(t.shape, 500.0), np.full(t.shape, 1500.0)])
    if crs != "local":
        positions[:, :2] += (500_000.0, 5_000_000.0)
    trajectory = SampledTrajectory.from_opk(t, positions, np.tile([0.01, 0.02, 0.03], (len(t), 1)), degree=3)
    opk = np.degrees([opk_from_rotation(m) for m in trajectory.rotations])
    (folder / "traj.csv").write_text("time,x,y,z,omega,phi,kappa\n" + "".join(
        ",".join(repr(float(v)) for v in (ti, *p, *a)) + "\n" for ti, p, a in zip(t, positions, opk)))
    (folder / "strip.toml").write_text(f"""type = "linescan"
crs = "{crs}"
trajectory = "traj.csv"
time0 = 0.0
rows = 600
[sensor]
focal_length = 40.0
pixel_size = 0.04
detectors = 500
line_period = 0.02
[line]
id = "F15"
x = 15.0
""")
    sensor = LineSensor("pb", focal_length_mm=40.0, pixel_size_mm=0.04, detectors=500, line_period_s=0.02,
                        lines=[CcdLine("F15", 15.0)])
    return folder / "strip.toml", sensor, trajectory


@pytest.mark.parametrize("crs", ["local", "EPSG:32632"])
def test_smooth_line_scanner_model_file(tmp_path, crs):
    """A model file of type linescan in a local frame or a UTM grid: an RPC to 1e-3 px; the map grid
    is converted by pyproj, independently of the fit's own conversion."""
    path, _, _ = _smooth_line_model_file(tmp_path, crs)
    out = tmp_path / "strip.rpb"
    assert main(["rpc", "fit", str(path), str(out), "--heights", "200", "450"]) == 0
    report = _report(out)
    assert report["check_grid"]["max_px"] < 1e-3
    from pushbroom.georef.model_file import load_sensor_model

    line = load_sensor_model(path)
    rng = np.random.default_rng(2)
    col, row, z = rng.uniform(0, 499, 2000), rng.uniform(0, 599, 2000), rng.uniform(200, 450, 2000)
    x, y, ok = line.localize(col, row, z)
    if crs == "local":
        assert "east-north-up at lon 0, lat 45 deg" in report["ground"]["mapping"]
        return
    assert "WGS 84 / UTM zone 32N" in report["ground"]["mapping"]
    lon, lat = Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True).transform(x[ok], y[ok])
    c, r = RPC.from_file(out).project(lon, lat, z[ok])
    assert np.hypot(c - col[ok], r - row[ok]).max() < 1e-3


def test_refusals_exit_2_and_write_nothing(ads_demo, tmp_path, capsys, worldview):
    wv, _ = worldview
    out = tmp_path / "out" / "x.rpb"
    cases = [
        ([str(tmp_path / "missing.xml"), str(out)], "missing.xml: file not found"),
        ([str(wv), str(out), "--heights", "600", "-200"], "h_max > h_min"),
        ([str(wv), str(out), "--heights", "0", "200000"], "RPC00B height offset limit"),
        ([str(wv), str(tmp_path / "out" / "x.png")], "expected .rpb, .json, .txt, .tif or .tiff"),
        ([str(wv), str(out), "--image", "S1_N02"], "--image: applies to a project folder"),
        ([str(ads_demo), str(out)], "needs --image ID"),
        ([str(ads_demo), str(out), "--image", "nope"], "--image: expected an image id"),
        ([str(ads_demo), str(out), "--image", "S1_N02", "--no-refraction"], "--no-refraction: the physical corrections"),
        ([str(ads_demo), str(out), "--image", "S1_N02", "--local-origin", "0,95,0"], "local origin"),
        ([str(wv), str(out), "--max-error-px", "0"], "--max-error-px: expected a positive number"),
    ]
    for arguments, message in cases:
        assert main(["rpc", "fit", *arguments]) == 2, arguments
        assert message in capsys.readouterr().err, message
    path, _, _ = _smooth_line_model_file(tmp_path, "local")
    assert main(["rpc", "fit", str(path), str(out)]) == 2
    assert "--heights HMIN HMAX: required for line-scanner model file strip.toml" in capsys.readouterr().err
    assert main(["rpc", "fit", str(path), str(out), "--heights", "0", "1", "--no-aberration"]) == 2
    assert "a model file states its own corrections" in capsys.readouterr().err
    rpc_model = tmp_path / "rpc.toml"
    shutil.copy(shared_data("rpc", "rpc_IKONOS.txt"), tmp_path / "ikonos.txt")
    rpc_model.write_text('type = "rpc"\nfile = "ikonos.txt"\nwidth = 100\nheight = 100\n')
    assert main(["rpc", "fit", str(rpc_model), str(out)]) == 2
    assert "rpc convert" in capsys.readouterr().err
    assert not out.parent.exists() or not any(out.parent.iterdir())


def test_a_model_that_does_not_see_the_ground_exits_3(ads_demo, tmp_path, capsys):
    """The aircraft flies some 2000 m above the ground: nothing of the image lies at 5000-6000 m."""
    out = tmp_path / "x.rpb"
    assert main(["rpc", "fit", str(ads_demo), str(out), "--image", "S1_N02", "--heights", "5000", "6000"]) == 3
    assert "reach the ground at heights 5000 .. 6000 m" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "x.rpb.fit.json").exists()


def test_satellite_model_file_states_its_corrections_and_heights(worldview, tmp_path):
    """A model file of type satellite: its own corrections (refraction off here) and the default
    heights of the metadata it names; the RPC follows that model, not the one with refraction."""
    path, with_refraction = worldview
    model_file = tmp_path / "wv.toml"
    model_file.write_text(f'type = "satellite"\nmetadata = "{path}"\nrefraction = false\n')
    out = tmp_path / "wv.rpb"
    assert main(["rpc", "fit", str(model_file), str(out), "--grid", "9", "9", "5"]) == 0
    report = _report(out)
    assert report["corrections"] == {"aberration": True, "light_time": True, "refraction": False}
    assert "the height range of the RPC in WV01_2012_full_metadata.xml" in report["heights_from"]
    rpc = RPC.from_file(out)
    without = SatelliteSensor.from_metadata(path, refraction=False)
    assert _random_ground_errors(without, rpc, report["heights_m"], 1000, seed=21).max() < 0.1
    # refraction moves the image by more than a tenth of a pixel off nadir: a different model
    assert _random_ground_errors(with_refraction, rpc, report["heights_m"], 1000, seed=21).max() > 0.1
