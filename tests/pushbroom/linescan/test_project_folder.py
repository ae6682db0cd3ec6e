"""The pushbroom project folder: writer -> reader round trip, strict validation, adjust and outputs."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from frame.errors import ProjectFormatError
from pushbroom.cli import main
from pushbroom.linescan.block import LinescanBlock
from pushbroom.project import read_project
from pushbroom.project.linescan_writer import write_linescan_project


@pytest.fixture(scope="module")
def folder(small_sim, tmp_path_factory):
    out = tmp_path_factory.mktemp("ads") / "project"
    write_linescan_project(small_sim.block, out)
    return out


def _copy(folder, tmp_path):
    target = tmp_path / "p"
    shutil.copytree(folder, target)
    return target


def test_written_project_reads_back_to_the_same_block(small_sim, folder):
    block = read_project(folder)
    assert isinstance(block, LinescanBlock)
    original = small_sim.block
    assert list(block.sensors) == ["ads"]
    sensor, ref = block.sensors["ads"], original.sensors["ads"]
    assert sensor.detectors == ref.detectors and sensor.line_period_s == ref.line_period_s
    assert {k: v.x_mm for k, v in sensor.lines.items()} == pytest.approx({k: v.x_mm for k, v in ref.lines.items()})
    np.testing.assert_array_equal(block.images.ids, original.images.ids)
    np.testing.assert_allclose(block.images.time0_s, original.images.time0_s, atol=1e-9)
    for a, b in zip(block.strips, original.strips):
        np.testing.assert_allclose(a.times_s, b.times_s, atol=1e-6)
        np.testing.assert_allclose(a.positions_m, b.positions_m, atol=1e-6)
        np.testing.assert_allclose(a.opk_rad, b.opk_rad, atol=1e-11)
        np.testing.assert_allclose(a.sigma, b.sigma)
    np.testing.assert_allclose(block.observations.col_row, original.observations.col_row, atol=5e-5)
    assert block.trajectory.model == original.trajectory.model



def test_interpolation_order_is_the_lagrange_degree(folder, tmp_path):
    """The file key ``interpolation_order`` is the degree of the Lagrange polynomials (Python:
    ``interpolation_degree``): the strips' samples are interpolated through degree + 1 of them,
    and the written project says the same again."""
    p = _copy(folder, tmp_path)
    _edit(p / "project.toml", "interpolation_order = 3", "interpolation_order = 5")
    block = read_project(p)
    assert block.trajectory.interpolation_degree == 5
    assert {strip.samples.degree for strip in block.strips} == {5}
    strip = block.strips[0]
    t = 0.5 * (strip.times_s[10] + strip.times_s[11])
    window = np.arange(8, 14)  # the 6 samples around t: a quintic through them
    expected = [np.polyval(np.polyfit(strip.times_s[window] - t, strip.positions_m[window, k], 5), 0.0) for k in range(3)]
    np.testing.assert_allclose(strip.samples.pose(np.array([t]))[0][0], expected, atol=1e-6)
    write_linescan_project(block, tmp_path / "again")
    assert "interpolation_order = 5" in (tmp_path / "again" / "project.toml").read_text()

def _edit(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def _error(folder) -> ProjectFormatError:
    with pytest.raises(ProjectFormatError) as info:
        read_project(folder)
    return info.value


@pytest.mark.parametrize("old, new, column, words", [
    ('type = "linescan"', 'type = "frame"', "sensors[0].type", ['"linescan"']),
    ("detectors = 12000", "detectors = 0", "sensors[0].detectors", ["integer >= 1"]),
    ("line_period = 0.00125", "line_period = -1.0", "sensors[0].line_period", ["positive"]),
    ('model = "gnss_imu"', 'model = "spline"', "trajectory.model", ['"orientation_fixes"', '"spline"']),
    ("position_degree = 1", "position_degree = -2", "trajectory.position_degree", ["integer >= -1"]),
    ("boresight = true", "boresight = 1", "trajectory.boresight", ["true or false"]),
    ("[trajectory]", "[trajectory]\nfix_intervall = 2.0", "trajectory.fix_intervall", ["fix_interval"]),
    ('crs = "local"', 'crs = "EPSG:999999"', "crs", ['"local"', "EPSG:999999"]),
])
def test_bad_toml_is_refused_with_the_key(folder, tmp_path, old, new, column, words):
    p = _copy(folder, tmp_path)
    _edit(p / "project.toml", old, new)
    error = _error(p)
    assert error.column == column, str(error)
    assert error.path.endswith("project.toml")
    for w in words:
        assert w in str(error), str(error)


def test_map_crs_is_read_into_a_cartesian_frame(folder, tmp_path):
    """Map coordinates are never treated as Cartesian along a trajectory: they go to the ENU frame."""
    local = read_project(folder)
    p = _copy(folder, tmp_path)
    _edit(p / "project.toml", 'crs = "local"', 'crs = "EPSG:32632"')
    block = read_project(p)
    assert block.computation_frame is not None and block.computation_frame.kind == "enu"
    for a, b in zip(local.strips, block.strips):
        # The file's UTM positions come back from the ENU frame; the ENU positions are not the file's.
        np.testing.assert_allclose(block.computation_frame.from_frame(b.positions_m), a.positions_m, atol=1e-6)
        assert np.abs(b.positions_m - a.positions_m).max() > 1.0
    np.testing.assert_allclose(block.computation_frame.from_frame(block.ground_points.xyz), local.ground_points.xyz,
                               atol=1e-6)


def test_unknown_sensor_and_line_in_strips_csv(folder, tmp_path):
    p = _copy(folder, tmp_path)
    _edit(p / "strips.csv", "S1_N02,S1,ads,N02", "S1_N02,S1,ads,N03")
    error = _error(p)
    assert error.path.endswith("strips.csv") and error.line == 3 and error.column == "line"
    assert "'N03'" in str(error) and "'N02'" in str(error)
    p = _copy(folder, tmp_path / "b")
    _edit(p / "strips.csv", "S1_N02,S1,ads", "S1_N02,S1,adx")
    error = _error(p)
    assert error.line == 3 and error.column == "sensor"


def test_trajectory_times_must_increase(folder, tmp_path):
    p = _copy(folder, tmp_path)
    lines = (p / "trajectory.csv").read_text().splitlines(keepends=True)
    lines[5], lines[6] = lines[6], lines[5]
    (p / "trajectory.csv").write_text("".join(lines))
    error = _error(p)
    assert error.path.endswith("trajectory.csv") and error.line == 7 and error.column == "time"
    assert "increase strictly" in str(error)


def test_zero_sample_sigma_is_refused(folder, tmp_path):
    p = _copy(folder, tmp_path)
    lines = (p / "trajectory.csv").read_text().splitlines(keepends=True)
    cells = lines[1].split(",")
    cells[8] = "0"
    lines[1] = ",".join(cells)
    (p / "trajectory.csv").write_text("".join(lines))
    error = _error(p)
    assert error.line == 2 and error.column == "sigma_x" and "cannot be fixed" in str(error)


def test_image_point_outside_the_detectors_or_the_trajectory(folder, tmp_path):
    p = _copy(folder, tmp_path)
    lines = (p / "image_points.csv").read_text().splitlines(keepends=True)
    cells = lines[3].split(",")
    cells[2] = "12000.0"
    lines[3] = ",".join(cells)
    (p / "image_points.csv").write_text("".join(lines))
    error = _error(p)
    assert error.path.endswith("image_points.csv") and error.line == 4 and error.column == "col"
    p = _copy(folder, tmp_path / "b")
    _edit(p / "strips.csv", "S1_F27,S1,ads,F27,", "S1_F27,S1,ads,F27,1")  # time0 far before the samples
    error = _error(p)
    assert error.column == "row" and "trajectory samples" in str(error)


def test_image_of_an_unknown_image(folder, tmp_path):
    p = _copy(folder, tmp_path)
    lines = (p / "image_points.csv").read_text().splitlines(keepends=True)
    cells = lines[1].split(",")
    cells[1] = "S9_F27"
    lines[1] = ",".join(cells)
    (p / "image_points.csv").write_text("".join(lines))
    error = _error(p)
    assert error.line == 2 and error.column == "image" and "strips.csv" in str(error)


def test_adjust_command_writes_every_output(small_sim, folder, tmp_path, capsys):
    p = _copy(folder, tmp_path)
    assert main(["adjust", str(p)]) == 0
    out = p / "out"
    for name in ("report.json", "report.txt", "report.html", "images.csv", "trajectory.csv", "points.csv",
                 "residuals.csv", "cameras.toml"):
        assert (out / name).exists(), name
    report = json.loads((out / "report.json").read_text())
    # the required keys and the statistics keys beside them (project-format.md)
    assert set(report) == {"format", "converged", "iterations", "seconds", "sigma0", "redundancy", "counts",
                           "image_residuals", "control", "check", "blunders", "sigma0_definition", "groups",
                           "variance_components", "control_points", "check_points", "largest_w", "data_snooping"}
    assert report["converged"] and 0.8 < report["sigma0"] < 1.25
    assert report["counts"]["images"] == 6 and report["counts"]["control_points"] == 4
    # The adjusted trajectory at the input times, close to the truth, with sigmas.
    table = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    strip1 = table[table["strip"] == "S1"]
    np.testing.assert_allclose(strip1["time"], small_sim.block.strips[0].times_s, atol=1e-6)
    truth = small_sim.true_trajectories[0]
    error = np.column_stack([strip1["x"], strip1["y"], strip1["z"]]) - truth.positions_m
    assert np.sqrt(np.mean(error**2)) < 0.1
    assert np.all(strip1["sigma_x"] > 0) and np.all(strip1["sigma_kappa"] > 0)
    assert "boresight = [" in (out / "cameras.toml").read_text()
    printed = capsys.readouterr().out
    assert "Boresight misalignment" in printed and "check" in printed


def test_adjust_without_control_and_with_position_corrections_exits_3(folder, tmp_path):
    p = _copy(folder, tmp_path)
    _edit(p / "ground_points.csv", "control", "check")
    text = (p / "ground_points.csv").read_text().replace(",control", ",check")
    (p / "ground_points.csv").write_text(text)
    assert main(["adjust", str(p), "--quiet"]) == 3
    assert not (p / "out").exists()


def test_bad_project_exits_2(folder, tmp_path):
    p = _copy(folder, tmp_path)
    _edit(p / "project.toml", "detectors = 12000", 'detectors = "many"')
    assert main(["adjust", str(p), "--quiet"]) == 2


def test_simulate_ads_and_demo_ads(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", "ads", "--out", str(out), "--strips", "2", "--length", "600", "--tie-spacing", "150",
                 "--check-points", "4"]) == 0
    for name in ("project.toml", "strips.csv", "trajectory.csv", "image_points.csv", "ground_points.csv",
                 "truth/trajectory.csv", "truth/points.csv", "truth/spec.json"):
        assert (out / name).exists(), name
    spec = json.loads((out / "truth" / "spec.json").read_text())
    assert spec["boresight_deg"] == pytest.approx([0.05, -0.04, 0.03])
    assert isinstance(read_project(out), LinescanBlock)
    assert main(["demo", "--ads", "--out", str(tmp_path / "demo")]) == 0
    report = json.loads((tmp_path / "demo" / "project" / "out" / "report.json").read_text())
    assert report["converged"] and report["check"] is not None
    assert report["check"]["rmse"]["x"] < 0.3 * 0.208 and report["check"]["rmse"]["z"] < 0.5 * 0.208


def test_bundled_demo_is_the_simulator_output(tmp_path):
    """pushbroom/data/demo_ads is write_ads_demo's output (so it can be regenerated): same ids and
    texts, numbers equal to the written precision."""
    from importlib import resources

    from pushbroom.simulate import write_ads_demo

    write_ads_demo(tmp_path / "demo")
    bundled = resources.files("pushbroom") / "data" / "demo_ads"
    assert (bundled / "project.toml").read_text() == (tmp_path / "demo" / "project.toml").read_text()
    for name in ("strips.csv", "trajectory.csv", "image_points.csv", "ground_points.csv"):
        a = np.genfromtxt(str(bundled / name), delimiter=",", names=True, dtype=None, encoding="utf-8")
        b = np.genfromtxt(tmp_path / "demo" / name, delimiter=",", names=True, dtype=None, encoding="utf-8")
        assert a.dtype.names == b.dtype.names and len(a) == len(b), name
        for column in a.dtype.names:
            if a[column].dtype.kind in "fi":
                np.testing.assert_allclose(a[column], b[column], rtol=0, atol=2e-4, err_msg=f"{name}:{column}")
            else:
                np.testing.assert_array_equal(a[column], b[column])


def test_mixed_project_with_frame_images(small_sim, folder, tmp_path):
    """[[cameras]] + images.csv beside the strips: one block, frame EO adjusted with the strips."""
    from frame.collinearity import project_to_focal_plane
    from frame.rotation import rotation_matrix

    p = _copy(folder, tmp_path)
    f, pixel, width, height = 100.0, 0.012, 4000, 6000
    (p / "project.toml").write_text((p / "project.toml").read_text() + f"""
[[cameras]]
id = "dmc"
type = "frame"
focal_length = {f}
pixel_size = {pixel}
width = {width}
height = {height}
""")
    positions = np.array([[200.0, 0.0, 1300.0], [400.0, 0.0, 1300.0]])
    opk = np.radians([[0.2, -0.1, 0.0], [-0.1, 0.3, 0.5]])
    rows = ["image,camera,x,y,z,omega,phi,kappa\n"]
    for k in range(2):
        approx = positions[k] + 1.0
        rows.append(f"frame{k},dmc,{approx[0]},{approx[1]},{approx[2]},"
                    + ",".join(f"{v:.6f}" for v in np.degrees(opk[k]) + 0.05) + "\n")
    (p / "images.csv").write_text("".join(rows))
    ids = np.array(list(small_sim.true_points))
    xyz = np.array([small_sim.true_points[q] for q in ids])
    rng = np.random.default_rng(8)
    extra = []
    for k in range(2):
        m = rotation_matrix(*opk[k])
        proj = project_to_focal_plane(xyz, positions[k], m, f)
        col = proj.xy_mm[:, 0] / pixel + (width - 1) / 2 + rng.normal(0, 0.3, len(xyz))
        row = (height - 1) / 2 - proj.xy_mm[:, 1] / pixel + rng.normal(0, 0.3, len(xyz))
        inside = (col > 0) & (col < width - 1) & (row > 0) & (row < height - 1)
        extra += [f"{q},frame{k},{c:.4f},{r:.4f},\n" for q, c, r in zip(ids[inside], col[inside], row[inside])]
    with open(p / "image_points.csv", "a") as fh:
        fh.write("".join(extra))
    block = read_project(p)
    assert block.frame is not None and len(block.frame.images) == 2
    assert main(["adjust", str(p), "--quiet"]) == 0
    images = np.genfromtxt(p / "out" / "images.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    adjusted = np.column_stack([images["x"], images["y"], images["z"]])
    sigma = np.column_stack([images["sigma_x"], images["sigma_y"], images["sigma_z"]])
    assert np.all(np.abs(adjusted - positions) < 4 * sigma), (adjusted - positions) / sigma
    report = json.loads((p / "out" / "report.json").read_text())
    assert report["counts"]["images"] == 8 and report["converged"]


def test_line_times_csv(small_sim, folder, tmp_path):
    """line_times.csv: a table equal to the constant period changes nothing; a wrong row 0 is refused."""
    p = _copy(folder, tmp_path)
    time0 = small_sim.block.strips[0].images["S1_N02"][1]
    (p / "line_times.csv").write_text(f"image,row,time\nS1_N02,0,{time0:.9f}\nS1_N02,20000,{time0 + 25.0:.9f}\n")
    block = read_project(p)
    assert "S1_N02" in block.images.time_tables
    from pushbroom.linescan.bundle import adjust_linescan_block

    with_table = adjust_linescan_block(block)
    without = adjust_linescan_block(read_project(folder))
    np.testing.assert_allclose(with_table.points_xyz, without.points_xyz, atol=1e-6)
    (p / "line_times.csv").write_text(f"image,row,time\nS1_N02,0,{time0 + 1.0:.9f}\nS1_N02,20000,{time0 + 26.0:.9f}\n")
    error = _error(p)
    assert error.path.endswith("line_times.csv") and error.line == 2 and error.column == "time"
    (p / "line_times.csv").write_text(f"image,row,time\nS1_N02,0,{time0:.9f}\nS1_N02,0,{time0 + 1.0:.9f}\n")
    error = _error(p)
    assert error.line == 3 and error.column == "row" and "increase strictly" in str(error)


def test_a_strip_block_whose_observations_all_drop_out_exits_3(folder, tmp_path, capsys):
    """Issue 11, item 1 for line images: one line image of one strip left, nothing controlled."""
    p = _copy(folder, tmp_path)
    strips = (p / "strips.csv").read_text().splitlines()
    (p / "strips.csv").write_text("\n".join(strips[:2]) + "\n")
    image, strip = strips[1].split(",")[:2]
    points = (p / "image_points.csv").read_text().splitlines()
    (p / "image_points.csv").write_text("\n".join([points[0]] + [r for r in points[1:] if r.split(",")[1] == image]) + "\n")
    samples = (p / "trajectory.csv").read_text().splitlines()
    (p / "trajectory.csv").write_text("\n".join(r for r in samples if r.startswith(("strip,", "#")) or r.split(",")[0] == strip) + "\n")
    (p / "ground_points.csv").write_text((p / "ground_points.csv").read_text().replace(",control", ",check"))
    assert main(["adjust", str(p)]) == 3  # not quiet: the progress line names the line images
    err = capsys.readouterr().err
    assert "no image observation can be used" in err and "line images" in err
    assert not (p / "out").exists()


def test_snooping_drops_a_strip_point_that_loses_its_last_rays(folder, tmp_path, capsys):
    """Issue 11, item 13 for line images: a tie point of two rays, one of them 20 px off."""
    p = _copy(folder, tmp_path)
    _edit(p / "project.toml", "snooping = false", "snooping = true")
    lines = (p / "image_points.csv").read_text().splitlines()
    tie = next(r.split(",")[0] for r in lines[1:] if r.split(",")[0] not in (p / "ground_points.csv").read_text())
    rows = [i for i, r in enumerate(lines) if r.split(",")[0] == tie]
    assert len(rows) >= 2
    blunder = lines[rows[0]].split(",")
    blunder[2] = f"{float(blunder[2]) + 20.0:.4f}"
    lines[rows[0]] = ",".join(blunder)
    kept = [r for i, r in enumerate(lines) if i not in rows[2:]]  # two rays left, one of them wrong
    (p / "image_points.csv").write_text("\n".join(kept) + "\n")
    assert main(["adjust", str(p)]) == 0
    report = json.loads((p / "out" / "report.json").read_text())
    assert [item["point"] for item in report["excluded_points"]] == [tie]
    assert "data snooping removed its observation" in report["excluded_points"][0]["reason"]
    assert tie in {b["point"] for b in report["blunders"]}
    assert f"\n{tie}," not in (p / "out" / "points.csv").read_text()
    assert f"{tie}: data snooping removed" in capsys.readouterr().out


def test_written_project_toml_escapes_what_toml_must_escape(small_sim, tmp_path):
    """project.toml is written through tomli-w: a name with quotes, a backslash and a new line (which
    the former hand writer put between bare quotes, giving invalid TOML) reads back unchanged."""
    from dataclasses import replace

    name = 'ADS "north" \\ block\nsecond line'
    write_linescan_project(replace(small_sim.block, name=name), tmp_path / "p")
    assert read_project(tmp_path / "p").name == name


def test_strip_report_formatters_take_inf_and_nan(small_sim):
    """Issue 11, item 2, for the line-scanner result files."""
    from pushbroom.linescan.bundle import adjust_linescan_block
    from pushbroom.project.linescan_outputs import linescan_result_files

    result = adjust_linescan_block(small_sim.block)
    result.check = {"rmse": {"x": np.inf, "y": 0.1, "z": np.nan}, "max_abs": {"x": 2e300, "y": 0.2, "z": np.nan}}
    result.sigma0 = np.inf
    files = linescan_result_files(result)
    report = json.loads(files["report.json"], parse_constant=lambda token: pytest.fail(f"{token} in report.json"))
    assert report["check"]["rmse"] == {"x": None, "y": 0.1, "z": None} and report["sigma0"] is None
    row = next(line for line in files["report.txt"].splitlines() if line.strip().startswith("check"))
    assert row.split() == ["check", "n/a", "0.1000", "n/a", "2.00e+300", "0.2000", "n/a"]
    assert "sigma0 = n/a" in files["report.txt"]
