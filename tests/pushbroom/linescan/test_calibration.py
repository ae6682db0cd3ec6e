"""Self-calibration of line scanners: the calibrated focal plane, its Jacobians, project/localize
with it, and the recovery of a bent CCD line and a focal-length error in a simulated ADS block.

The block (``bent_line_spec()``): the acceptance block with the three lines bent by 0.8, 0.48 and
0.64 px at their ends (Legendre P2) plus S-shapes (P3) of 0.32 px on F27 and B14, and the true
focal length 20 um longer than the nominal one.
"""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest

from frame.collinearity import project_to_focal_plane
from frame.errors import NotSolvableError
from pushbroom.linescan import line_image_model
from pushbroom.linescan.bundle import LINE_GROUP, adjust_linescan_block, build_linescan_bundle
from pushbroom.linescan.calibration import LINE_PARAMETERS, LineCalibration, bending, calibrated_focal_plane
from pushbroom.linescan.sensor import ads_sensor
from pushbroom.simulate.ads_block import AdsBlockSpec, bent_line_spec, simulate_ads_block

CALIBRATION = {"F27": LineCalibration(0.002, -0.003, 40e-6, np.radians(0.01), 0.004, -0.002),
               "N02": LineCalibration(-0.001, 0.001, -25e-6, np.radians(-0.02), -0.003, 0.001),
               "B14": LineCalibration(0.0, 0.002, 10e-6, np.radians(0.005), 0.005, 0.002)}


def _with_calibration(block, free=LINE_PARAMETERS, weighted=None, focal_sigma=np.nan, values=True):
    """Copy of ``block`` whose sensor estimates the line parameters in ``free`` (the rest fixed or weighted)."""
    block = copy.deepcopy(block)
    sensor = block.sensors["ads"]
    weighted = weighted or {}
    sigma = tuple(np.nan if n in free else weighted.get(n, 0.0) for n in LINE_PARAMETERS)
    lines = {k: replace(line, calibration=CALIBRATION[k] if values else line.calibration, calibration_sigma=sigma)
             for k, line in sensor.lines.items()}
    block.sensors["ads"] = replace(sensor, lines=lines, self_calibration=True, focal_length_sigma_mm=focal_sigma)
    return block


# ----------------------------------------------------------------------------------------- formulas


def test_focal_plane_formula_against_geometry():
    """Rotation about the line's centre keeps distances; the Legendre bending is c2 at the ends,
    -c2/2 at the centre, and orthogonal to an offset and a rotation over the detectors."""
    sensor = ads_sensor()
    b = sensor.half_length_mm
    eta = sensor.detector_mm(np.arange(sensor.detectors))
    theta = np.radians(0.3)
    x, y = calibrated_focal_plane(10.0, 0.5, eta, b, [0, 0, 0, theta, 0, 0])
    np.testing.assert_allclose(np.hypot(x - 10.0, y - 0.5), np.abs(eta), atol=1e-12)
    np.testing.assert_allclose(np.arctan2(-(x - 10.0), y - 0.5)[eta > 0], theta, atol=1e-12)
    c2 = 0.005
    along, _ = calibrated_focal_plane(0.0, 0.0, np.array([-b, 0.0, b]), b, [0, 0, 0, 0, c2, 0])
    np.testing.assert_allclose(along, [c2, -c2 / 2, c2], atol=1e-15)
    u = eta / b
    for c in ((1.0, 0.0), (0.0, 1.0)):
        field = bending(u, *c)
        assert abs(np.mean(field)) < 1e-3 and abs(np.mean(field * u)) < 1e-3
    # Offsets and scale.
    x, y = calibrated_focal_plane(10.0, 0.5, eta, b, [0.002, -0.001, 50e-6, 0, 0, 0])
    np.testing.assert_allclose(x, 10.002, atol=1e-15)
    np.testing.assert_allclose(y, 0.5 - 0.001 + (1 + 50e-6) * eta, atol=1e-12)


def test_detector_inversion_and_file_units():
    sensor = ads_sensor().with_calibration(62.5, CALIBRATION)
    col = np.linspace(-0.5, sensor.detectors - 0.5, 1001)
    for line_id in sensor.lines:
        xy = sensor.focal_plane(line_id, col)
        np.testing.assert_allclose(sensor.y_mm_to_col(line_id, xy[:, 1]), col, atol=1e-9)
        np.testing.assert_allclose(sensor.x_of_y_mm(line_id, xy[:, 1]), xy[:, 0], atol=1e-13)
    cal = CALIBRATION["F27"]
    file_values = cal.to_file_units()
    assert file_values["scale"] == pytest.approx(40.0) and file_values["rotation"] == pytest.approx(0.01)
    assert LineCalibration.from_file_units(file_values) == pytest.approx(cal)


# ---------------------------------------------------------------------------------------- Jacobians


def _fd_check(problem, group, steps, rtol=2e-6):
    values = [problem.parameter_sets[n].values[i] for n, i in zip(group.parameter_sets, group.indices)]
    _, jacobians = group.kind.evaluate(values, group.data)
    for i, step in enumerate(steps):
        columns = []
        for k in range(values[i].shape[1]):
            plus = [v.copy() for v in values]
            minus = [v.copy() for v in values]
            plus[i][:, k] += step
            minus[i][:, k] -= step
            columns.append((group.kind.evaluate(plus, group.data)[0] - group.kind.evaluate(minus, group.data)[0]) / (2 * step))
        fd = np.stack(columns, axis=2)
        entry = np.abs(fd).max(axis=0, keepdims=True)
        scale = np.maximum(entry, 1e-3 * entry.max(axis=2, keepdims=True))
        error = np.abs(jacobians[i] - fd) / np.where(scale > 0, scale, 1.0)
        assert error.max() < rtol, f"{group.name} input {group.parameter_sets[i]}: relative error {error.max():.2e}"
        assert np.abs(jacobians[i]).max() > 0, group.parameter_sets[i]
    return values


@pytest.mark.parametrize("model", ["gnss_imu", "polynomial", "orientation_fixes"])
def test_calibrated_kind_jacobians_match_finite_differences(small_sim, rng, model):
    block = _with_calibration(small_sim.block, weighted={})
    block.trajectory.model = model
    bundle = build_linescan_bundle(block)
    problem = bundle.problem
    for name, pset in problem.parameter_sets.items():
        if name not in ("points", "line_calibration"):
            pset.values = pset.values + rng.normal(scale=1e-3, size=pset.values.shape) * pset.free
    group = problem.group(LINE_GROUP)
    assert group.parameter_sets[-3:] == ["line_calibration", "sensor_calibration", "points"]
    steps = [1e-3 if n == "points" else 1e-5 if n in ("line_calibration", "sensor_calibration") else 1e-4
             for n in group.parameter_sets]
    _fd_check(problem, group, steps)


def test_calibration_observation_groups_jacobians(small_sim):
    block = _with_calibration(small_sim.block, free=("c2", "c3"), weighted={"dx": 0.002, "scale": 2e-5},
                              focal_sigma=0.05)
    problem = build_linescan_bundle(block).problem
    for name in ("line_calibration_observations", "sensor_calibration_observations"):
        _fd_check(problem, problem.group(name), [1e-6])


def test_symbolic_residual_equals_numeric_focal_plane(small_sim, rng):
    """The residual kind's calibrated focal plane is the one of LineSensor.focal_plane (project/localize)."""
    block = _with_calibration(small_sim.block)
    bundle = build_linescan_bundle(block)
    problem = bundle.problem
    problem.parameter_sets["sensor_calibration"].values[:] = 0.013
    group = problem.group(LINE_GROUP)
    values = [problem.parameter_sets[n].values[i] for n, i in zip(group.parameter_sets, group.indices)]
    residual, _ = group.kind.evaluate(values, group.data)
    sensor = block.sensors["ads"].with_calibration(62.5 + 0.013, CALIBRATION)
    obs = bundle.line_obs
    xyz = problem.parameter_sets["points"].values[obs["point"]]
    col = block.observations.col_row[obs["kept"], 0]
    lines = block.images.line_ids[obs["image"]]
    expected = np.empty_like(residual)
    for s in np.unique(obs["strip"]):
        for line_id in sensor.lines:
            sel = (obs["strip"] == s) & (lines == line_id)
            position, rotation = bundle.model.pose(int(s), obs["time"][sel])
            predicted = project_to_focal_plane(xyz[sel], position, rotation, sensor.focal_length_mm).xy_mm
            expected[sel] = predicted - sensor.focal_plane(line_id, col[sel])
    np.testing.assert_allclose(residual, expected, atol=1e-10)


# --------------------------------------------------------------------------------- project, localize


def test_project_and_localize_use_the_calibrated_focal_plane(small_sim):
    sensor = small_sim.block.sensors["ads"].with_calibration(62.52, CALIBRATION)
    trajectory = small_sim.true_trajectories[0]
    rng = np.random.default_rng(5)
    xyz = np.column_stack([rng.uniform(100, 500, 3000), rng.uniform(-1100, 1100, 3000), rng.uniform(280, 320, 3000)])
    time0 = float(small_sim.block.images.time0_s[0])
    for line_id in sensor.lines:
        image = line_image_model(sensor, line_id, time0, trajectory)
        res = image.project(xyz)
        assert res.ok.mean() > 0.95
        ok = res.ok
        # Independent check: the collinearity at the returned time hits the calibrated detector.
        position, rotation = trajectory.pose(res.time_s[ok])
        predicted = project_to_focal_plane(xyz[ok], position, rotation, 62.52).xy_mm
        detector = sensor.focal_plane(line_id, res.col[ok])
        row_motion = 0.0065  # mm of along-track image motion per row, about one pixel
        assert np.abs(predicted - detector).max() < 1e-6 * row_motion
        back = image.localize(res.col[ok], res.row[ok], xyz[ok, 2])
        np.testing.assert_allclose(back.xyz, xyz[ok], atol=1e-5)
        # The calibration matters: the nominal sensor images the points elsewhere (up to pixels).
        nominal = line_image_model(small_sim.block.sensors["ads"], line_id, time0, trajectory).project(xyz[ok])
        assert np.nanmax(np.abs(nominal.row - res.row[ok])) > 0.5


# ----------------------------------------------------------------------------------- datum and input


def test_focal_length_with_every_dx_and_scale_free_is_refused(small_sim):
    block = _with_calibration(small_sim.block, free=("dx", "scale", "c2"), values=False)
    with pytest.raises(NotSolvableError, match="focal length"):
        adjust_linescan_block(block)


# ------------------------------------------------------------------------------ the simulated block

WEIGHTED = {"dx": 0.002, "dy": 0.002, "scale": 20e-6, "rotation": np.radians(0.002)}


@pytest.fixture(scope="module")
def bent():
    return simulate_ads_block(bent_line_spec())


@pytest.fixture(scope="module")
def reference():
    """The same block (same seed) without calibration errors."""
    return simulate_ads_block(AdsBlockSpec())


def _gsd_rmse(result, sim):
    return np.array([result.check["rmse"][a] for a in "xyz"]) / sim.gsd_m


def _calibrated(sim, position_degree=1):
    block = _with_calibration(sim.block, free=("c2", "c3"), weighted=WEIGHTED, values=False)
    block.trajectory.position_degree = position_degree
    return adjust_linescan_block(block)


@pytest.fixture(scope="module")
def calibrated(bent):
    return _calibrated(bent)


def test_bent_lines_and_focal_length_are_recovered_within_three_sigma(bent, calibrated):
    res = calibrated
    assert res.converged and 0.9 < res.sigma0 < 1.1
    true = bent.true_sensor
    for (sensor_id, line_id), (cal, sigma) in res.line_calibration.items():
        truth = true.lines[line_id].calibration.as_array()
        estimate = cal.as_array()
        assert np.all(sigma[4:] < 0.4 * 0.0065), sigma  # bending sigmas well below half a pixel
        normalised = (estimate - truth) / np.where(sigma > 0, sigma, np.inf)
        assert np.all(np.abs(normalised) < 3.0), (line_id, normalised)
    focal, focal_sigma = res.focal_length["ads"]
    assert abs(focal - true.focal_length_mm) < 3.0 * focal_sigma
    assert focal_sigma < 0.01


def test_calibration_brings_the_check_points_back_to_the_undistorted_level(bent, reference, calibrated):
    undistorted = _gsd_rmse(adjust_linescan_block(reference.block), reference)
    uncalibrated_result = adjust_linescan_block(bent.block)
    uncalibrated = _gsd_rmse(uncalibrated_result, bent)
    with_calibration = _gsd_rmse(calibrated, bent)
    # Without the parameters the bending leaves along-track and height errors and a sigma0 above 1.
    assert uncalibrated_result.sigma0 > 1.15
    assert uncalibrated[0] > 1.3 * undistorted[0] and uncalibrated[2] > 1.05 * undistorted[2]
    assert np.all(with_calibration <= 1.1 * undistorted), (with_calibration, undistorted)
    assert np.sqrt(np.mean(with_calibration**2)) < 0.85 * np.sqrt(np.mean(uncalibrated**2))


def test_focal_length_against_gnss_heights_in_direct_georeferencing(bent):
    """Without position corrections the GNSS heights fix the scale: a 20 um focal-length error is
    then 0.64 m of height (3 GSD); estimated, it goes, and the focal length is sharp (about 1 um)
    but only as true as the GNSS heights: their uncorrected offsets (5-10 cm per strip in the
    simulation) bias it by up to f / H * |dZ_gnss| (3 um per 10 cm), which the bound allows."""
    block = copy.deepcopy(bent.block)
    block.trajectory.position_degree = -1
    uncalibrated = _gsd_rmse(adjust_linescan_block(block), bent)
    res = _calibrated(bent, position_degree=-1)
    calibrated_rmse = _gsd_rmse(res, bent)
    focal, sigma = res.focal_length["ads"]
    assert sigma < 0.002
    gnss_bias = 62.5 / bent.spec.height_m * np.abs(bent.gnss_offset_m[:, 2]).max()
    assert abs(focal - bent.true_sensor.focal_length_mm) < 3.0 * sigma + gnss_bias
    assert uncalibrated[2] > 2.0 and calibrated_rmse[2] < 0.6


def test_analysis_of_the_line_parameters(bent, calibrated):
    (analysis,) = calibrated.self_calibration
    assert analysis["sensor"] == "ads" and analysis["set"] == "linescan"
    by_name = {p["name"]: p for p in analysis["parameters"]}
    assert len(by_name) == 3 * 6 + 1
    for line_id in ("F27", "N02", "B14"):
        for name in ("dx", "dy", "scale", "rotation"):
            assert by_name[f"{line_id}.{name}"]["status"] == "weighted"
        assert by_name[f"{line_id}.c2"]["status"] == "free"
        assert by_name[f"{line_id}.c2"]["significant"] is True  # bent by 0.5-0.8 px
        p = by_name[f"{line_id}.c2"]
        assert p["t"] == pytest.approx(p["value"] / p["sigma"])
    # N02 has no S-shape: its c3 is not significant, and recommended to be fixed.
    assert by_name["N02.c3"]["significant"] is False
    assert "N02.c3" in analysis["not_significant"]
    # Units in files: c2 in mm, scale in ppm, rotation in degrees.
    assert by_name["F27.c2"]["unit"] == "mm" and by_name["F27.scale"]["unit"] == "ppm"
    assert by_name["F27.c2"]["value"] == pytest.approx(calibrated.line_calibration[("ads", "F27")][0].c2_mm)
    # The focal length is nearly the flying height of the strips: flagged.
    flagged = [(c["a"], c["b"]) for c in analysis["correlations"]]
    assert any(a == "focal_length" and "trajectory_correction" in b for a, b in flagged), flagged


# ------------------------------------------------------------------------------------- project folder

PROJECT_CALIBRATION = {"calibration": True, "free": ["focal_length", "c2", "c3"],
                       "calibration_sigma": {"dx": 0.002, "dy": 0.002, "scale": 20, "rotation": 0.002}}


def _edit_toml(path, edit):
    """Parse ``path``, let ``edit(document)`` change it, write it back (the writer's layout is
    tomli-w's, so the tests edit documents, not text)."""
    import tomllib

    import tomli_w

    document = tomllib.loads(path.read_text())
    edit(document)
    path.write_text(tomli_w.dumps(document))


@pytest.fixture(scope="module")
def bent_folder(bent, tmp_path_factory):
    from pushbroom.simulate.ads_block import write_ads_project

    out = tmp_path_factory.mktemp("bent") / "project"
    write_ads_project(bent, out)
    _edit_toml(out / "project.toml", lambda d: d["sensors"][0].update(PROJECT_CALIBRATION))
    return out


def test_project_keys_and_the_written_truth(bent, bent_folder):
    import json

    from pushbroom.project import read_project

    sensor = read_project(bent_folder).sensors["ads"]
    assert sensor.self_calibration and np.isnan(sensor.focal_length_sigma_mm)
    expected = np.array([0.002, 0.002, 20e-6, np.radians(0.002), np.nan, np.nan])
    for line in sensor.lines.values():
        np.testing.assert_allclose(line.calibration_sigma, expected, rtol=1e-12)
    truth = json.loads((bent_folder / "truth" / "calibration.json").read_text())
    assert truth["focal_length_mm"] == pytest.approx(62.52)
    assert truth["lines"]["F27"]["c2"] == pytest.approx(bent.true_sensor.lines["F27"].calibration.c2_mm)


def _drop(table, key):
    del table[key]


def _rename(table, old, new):
    table[new] = table.pop(old)


@pytest.mark.parametrize("edit, column, message", [
    (lambda d: _drop(d["sensors"][0], "calibration"), "sensors[0].free", "calibration = true"),
    (lambda d: d["sensors"][0].update(free=["c4"]), "sensors[0].free", '"c2"'),
    (lambda d: d["sensors"][0]["calibration_sigma"].update(scale=-1), "sensors[0].calibration_sigma.scale",
     "sigma >= 0"),
    (lambda d: _rename(d["sensors"][0]["calibration_sigma"], "rotation", "rotaton"),
     "sensors[0].calibration_sigma.rotaton", "rotation (deg)"),
])
def test_bad_calibration_keys_are_refused_with_the_key(bent_folder, tmp_path, edit, column, message):
    import shutil

    from frame.errors import ProjectFormatError
    from pushbroom.project import read_project

    folder = tmp_path / "p"
    shutil.copytree(bent_folder, folder)
    _edit_toml(folder / "project.toml", edit)
    with pytest.raises(ProjectFormatError) as info:
        read_project(folder)
    assert column in str(info.value) and message in str(info.value)


def test_line_tables_override_the_sensor_and_the_writer_round_trips(bent_folder, tmp_path):
    import shutil

    from pushbroom.project import read_project
    from pushbroom.project.linescan_writer import write_linescan_project

    folder = tmp_path / "p"
    shutil.copytree(bent_folder, folder)

    def edit(document):
        n02 = next(line for line in document["sensors"][0]["lines"] if line["id"] == "N02")
        n02.update(free=["dx"], calibration_values={"c2": -0.003, "rotation": 0.01}, calibration_sigma={"dy": 0})

    _edit_toml(folder / "project.toml", edit)
    block = read_project(folder)
    n02 = block.sensors["ads"].lines["N02"]
    assert np.isnan(n02.calibration_sigma[0]) and n02.calibration_sigma[1] == 0.0
    assert n02.calibration.c2_mm == -0.003 and n02.calibration.rotation_rad == pytest.approx(np.radians(0.01))
    assert block.sensors["ads"].lines["F27"].calibration_sigma[0] == 0.002
    write_linescan_project(block, tmp_path / "again")
    again = read_project(tmp_path / "again")
    for line_id, line in block.sensors["ads"].lines.items():
        other = again.sensors["ads"].lines[line_id]
        assert other.calibration == pytest.approx(line.calibration)
        np.testing.assert_allclose(other.calibration_sigma, line.calibration_sigma)
    assert again.sensors["ads"].self_calibration and np.isnan(again.sensors["ads"].focal_length_sigma_mm)


def test_adjust_command_writes_the_calibration_and_its_analysis(bent, bent_folder, calibrated):
    import json
    import tomllib

    from pushbroom.cli import main

    assert main(["adjust", str(bent_folder), "--quiet"]) == 0
    out = bent_folder / "out"
    report = json.loads((out / "report.json").read_text())
    (analysis,) = report["self_calibration"]
    assert analysis["sensor"] == "ads"
    # The same adjustment as through the API, up to the 0.1 um rounding of the written image points.
    b14, b14_sigma = calibrated.line_calibration[("ads", "B14")]
    assert {p["name"]: p["value"] for p in analysis["parameters"]}["B14.c2"] == pytest.approx(
        b14.c2_mm, abs=0.01 * b14_sigma[4])
    assert "N02.c3" in analysis["not_significant"]
    text = (out / "report.txt").read_text()
    assert "Self-calibration of sensor ads" in text and "NOT significant" in text
    # cameras.toml holds what report.json reports: adjusted f = given f + the correction, line values.
    cameras = tomllib.loads((out / "cameras.toml").read_text())
    sensor = cameras["sensors"][0]
    reported = {p["name"]: p for p in analysis["parameters"]}
    assert sensor["focal_length"] == pytest.approx(62.5 + reported["focal_length"]["value"], abs=1e-6)
    assert sensor["focal_length_sigma"] == pytest.approx(reported["focal_length"]["sigma"], rel=1e-6)
    assert sensor["focal_length_sigma"] == pytest.approx(calibrated.focal_length["ads"][1], rel=0.01)
    line = {t["id"]: t for t in sensor["lines"]}["F27"]
    for name in LINE_PARAMETERS:
        assert line["calibration_values"][name] == pytest.approx(reported[f"F27.{name}"]["value"], rel=1e-6, abs=1e-12)
        assert line["calibration_sigma"][name] == pytest.approx(reported[f"F27.{name}"]["sigma"], rel=1e-6)


def test_project_with_the_adjusted_sensor_reproduces_the_adjustment_residuals(bent, calibrated):
    """result.calibrated_sensors() + the adjusted trajectory in project(): the image residuals again."""
    res = calibrated
    bundle = res.bundle
    sensor = res.calibrated_sensors()["ads"]
    assert sensor.focal_length_mm == res.focal_length["ads"][0]
    obs = bundle.line_obs
    images = bundle.block.images
    measured = bundle.block.observations.col_row[obs["kept"]]
    for k in (0, 4, 8):  # S1_F27, S2_N02, S3_B14
        sel = obs["image"] == k
        strip = int(obs["strip"][sel][0])
        xyz = res.points_xyz[obs["point"][sel]]
        p = line_image_model(sensor, str(images.line_ids[k]), images.timing(k), bundle.model.trajectory(strip)).project(xyz)
        assert p.ok.all()
        v = np.stack([p.col, p.row], axis=1) - measured[sel]
        # Rows agree closely; cols within the image motion across the residual time (v_col of the
        # adjustment is taken at the measured row, project's at the projected one).
        np.testing.assert_allclose(v[:, 1], res.residuals_px[sel, 1], atol=0.01)
        np.testing.assert_allclose(v[:, 0], res.residuals_px[sel, 0], atol=0.08)
        nominal = line_image_model(bundle.block.sensors["ads"], str(images.line_ids[k]), images.timing(k),
                                   bundle.model.trajectory(strip)).project(xyz)
        assert np.sqrt(np.mean((nominal.row - measured[sel, 1]) ** 2)) > np.sqrt(np.mean(v[:, 1] ** 2)) + 0.1


def test_a_known_calibration_is_applied_without_estimating_it(bent, reference, calibrated):
    """The true calibration given as fixed values (no self_calibration): the accuracy of the
    estimated calibration and of the undistorted block (whose image rows, and so the 200 Hz attitude
    noise they sample, differ by the bending: about 0.05 GSD of spread in Z)."""
    block = copy.deepcopy(bent.block)
    block.sensors["ads"] = bent.true_sensor
    res = adjust_linescan_block(block)
    assert res.bundle.problem.group(LINE_GROUP).kind.name.startswith("linescan_collinearity_gnss")
    undistorted = adjust_linescan_block(reference.block)
    assert abs(res.sigma0 - undistorted.sigma0) < 0.02
    np.testing.assert_allclose(_gsd_rmse(res, bent), _gsd_rmse(calibrated, bent), atol=0.02)
    assert np.all(_gsd_rmse(res, bent) <= 1.15 * _gsd_rmse(undistorted, reference))
