"""The command line contract of docs/project-format.md: outputs, report.json, exit codes, atomic failure."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from helpers.umask import UMASKS, mode, process_umask
from pushbroom.cli import main
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block

OUTPUTS = ["report.json", "report.txt", "images.csv", "trajectory.csv", "points.csv", "residuals.csv", "cameras.toml"]


@pytest.fixture(scope="module")
def block_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli") / "block"
    simulate_frame_block(
        FrameBlockSpec(strips=2, images_per_strip=5, points_per_image=40, control_points=5, check_points=4, seed=3),
        folder,
    )
    return folder


@pytest.fixture
def project(tmp_path, block_folder):
    target = tmp_path / "project"
    shutil.copytree(block_folder, target)
    return target


def test_adjust_writes_every_output_and_report_json_as_specified(project, capsys):
    assert main(["adjust", str(project)]) == 0
    out = project / "out"
    for name in OUTPUTS:
        assert (out / name).is_file(), name
    report = json.loads((out / "report.json").read_text())
    assert list(report) == [
        "format", "converged", "iterations", "seconds", "sigma0", "redundancy", "counts",
        "image_residuals", "control", "check", "blunders",
    ]
    assert list(report["counts"]) == ["images", "points", "image_observations", "control_points", "check_points"]
    assert list(report["image_residuals"]) == ["rmse_px", "max_px"]
    for table in ("control", "check"):
        assert set(report[table]) == {"rmse", "max_abs"}
        assert set(report[table]["rmse"]) == {"x", "y", "z"}
    assert report["format"] == 1 and report["converged"] is True
    assert report["counts"]["images"] == 10 and report["counts"]["control_points"] == 5
    assert 0.8 < report["sigma0"] < 1.2
    assert report["blunders"] == []
    # The person's report is printed and holds the tables.
    printed = capsys.readouterr().out
    assert "RMSE X" in printed and "check" in printed
    points = (out / "points.csv").read_text().splitlines()
    assert points[0] == "point,x,y,z,sigma_x,sigma_y,sigma_z,role"
    images = (out / "images.csv").read_text().splitlines()
    assert images[0].startswith("image,camera,x,y,z,omega,phi,kappa,sigma_x")
    residuals = (out / "residuals.csv").read_text().splitlines()
    assert residuals[0] == "point,image,v_col,v_row"
    assert len(residuals) - 1 == report["counts"]["image_observations"]


def test_quiet_prints_nothing_and_writes_everything(project, capsys):
    assert main(["adjust", str(project), "--out", str(project / "quiet"), "--quiet"]) == 0
    printed = capsys.readouterr()
    assert printed.out == "" and printed.err == ""
    assert (project / "quiet" / "report.json").exists()
    assert main(["adjust", str(project), "--out", str(project / "loud")]) == 0
    printed = capsys.readouterr()
    assert "RMSE" in printed.out and "results written to" in printed.err


def test_report_check_table_matches_the_points_file(project):
    assert main(["adjust", str(project), "--out", str(project / "elsewhere"), "--quiet"]) == 0
    report = json.loads((project / "elsewhere" / "report.json").read_text())
    adjusted = np.genfromtxt(project / "elsewhere" / "points.csv", delimiter=",", names=True, dtype=None, encoding=None)
    given = np.genfromtxt(project / "ground_points.csv", delimiter=",", names=True, dtype=None, encoding=None, comments="#")
    given_xyz = {p: (x, y, z) for p, x, y, z in zip(given["point"], given["x"], given["y"], given["z"])}
    check = [i for i, r in enumerate(adjusted["role"]) if r == "check"]
    d = np.array([[adjusted[a][i] - given_xyz[adjusted["point"][i]][k] for k, a in enumerate("xyz")] for i in check])
    rmse = np.sqrt(np.mean(d**2, axis=0))
    assert np.allclose(rmse, [report["check"]["rmse"][a] for a in "xyz"], atol=2e-4)


def _corrupt(path: Path, line: int, column: str, value: str):
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[line - 1].split(",")
    cells[header.index(column)] = value
    lines[line - 1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(
    "case",
    ["missing_column", "non_numeric", "unknown_image", "duplicate_id", "nan"],
)
def test_bad_input_exit_2_names_file_line_column_and_keeps_outputs(project, capsys, case):
    assert main(["adjust", str(project), "--quiet"]) == 0
    before = {name: (project / "out" / name).read_bytes() for name in OUTPUTS}
    capsys.readouterr()
    if case == "missing_column":
        path = project / "ground_points.csv"
        lines = path.read_text().splitlines()
        header = lines[0].split(",")
        drop = header.index("sigma_z")
        path.write_text("\n".join(",".join(c for k, c in enumerate(l.split(",")) if k != drop) for l in lines) + "\n")
        expected = ["ground_points.csv", "line 1", "sigma_z"]
    elif case == "non_numeric":
        _corrupt(project / "image_points.csv", 5, "col", "12,5a".replace(",", ""))
        expected = ["image_points.csv", "line 5", "'col'", "12.5a" if False else "12"]
    elif case == "unknown_image":
        _corrupt(project / "image_points.csv", 7, "image", "no_such_image")
        expected = ["image_points.csv", "line 7", "image", "no_such_image"]
    elif case == "duplicate_id":
        path = project / "images.csv"
        lines = path.read_text().splitlines()
        first_id = lines[1].split(",")[0]
        _corrupt(path, 3, "image", first_id)
        expected = ["images.csv", "line 3", "image", first_id]
    else:
        _corrupt(project / "images.csv", 4, "z", "nan")
        expected = ["images.csv", "line 4", "'z'", "nan"]
    assert main(["adjust", str(project), "--quiet"]) == 2
    message = capsys.readouterr().err
    for word in expected:
        assert word in message, (word, message)
    after = {name: (project / "out" / name).read_bytes() for name in OUTPUTS}
    assert after == before


def test_not_solvable_exit_3_names_what_is_missing(tmp_path, capsys):
    folder = tmp_path / "nodatum"
    simulate_frame_block(
        FrameBlockSpec(strips=2, images_per_strip=4, points_per_image=30, control_points=0, check_points=3,
                       gnss_imu=False, seed=4),
        folder,
    )
    assert main(["adjust", str(folder), "--quiet"]) == 3
    message = capsys.readouterr().err
    assert "datum" in message and "control points" in message and "GNSS" in message
    assert not (folder / "out").exists()


def test_not_converged_exit_1_still_writes_results(project):
    toml = project / "project.toml"
    text = toml.read_text()
    import re

    toml.write_text(re.sub(r"max_iterations\s*=\s*\d+", "max_iterations = 1", text))
    assert main(["adjust", str(project), "--quiet"]) == 1
    report = json.loads((project / "out" / "report.json").read_text())
    assert report["converged"] is False and report["iterations"] == 1


def test_demo_runs_the_bundled_block(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "demo")]) == 0
    printed = capsys.readouterr().out
    assert "Block adjustment" in printed and "sigma0" in printed
    report = json.loads((tmp_path / "demo" / "project" / "out" / "report.json").read_text())
    assert report["converged"] and 0.85 < report["sigma0"] < 1.15


def test_simulate_frame_then_adjust(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", "frame", "--out", str(out), "--strips", "2", "--images-per-strip", "4",
                 "--points-per-image", "30", "--control-points", "4", "--check-points", "3", "--seed", "9"]) == 0
    for name in ("project.toml", "images.csv", "image_points.csv", "ground_points.csv", "truth/points.csv", "truth/images.csv"):
        assert (out / name).is_file(), name
    assert main(["adjust", str(out), "--quiet"]) == 0


def test_robust_and_snooping_outputs_without_warnings(tmp_path):
    """Observations removed by snooping have no w-test value (nan); writing the blunder list of
    the robust option must neither warn nor lose the finite |w| of the low-weight points."""
    import warnings

    folder = tmp_path / "blunders"
    simulate_frame_block(
        FrameBlockSpec(strips=2, images_per_strip=5, points_per_image=40, control_points=5, check_points=4,
                       blunders=3, seed=3),
        folder,
    )
    toml = folder / "project.toml"
    toml.write_text(toml.read_text().replace('robust = "none"', 'robust = "huber"')
                    .replace("snooping = false", "snooping = true"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        assert main(["adjust", str(folder), "--quiet"]) == 0
    report = json.loads((folder / "out" / "report.json").read_text())
    assert len(report["blunders"]) >= 3
    assert all(np.isfinite(b["w"]) and abs(b["w"]) > 0 for b in report["blunders"])
    rows = (folder / "out" / "residuals.csv").read_text().splitlines()
    assert rows[0] == "point,image,v_col,v_row,w,redundancy,weight"
    removed = [r for r in rows[1:] if r.split(",")[2] == ""]
    assert len(removed) >= 3


def _keep_one_image(folder: Path, images_file: str) -> str:
    """Keep the first image of ``images_file`` and its observations, and make every control point a check point."""
    lines = (folder / images_file).read_text().splitlines()
    header, first = lines[0], next(line for line in lines[1:] if line and not line.startswith("#"))
    (folder / images_file).write_text(f"{header}\n{first}\n")
    image = first.split(",")[0]
    points = (folder / "image_points.csv").read_text().splitlines()
    kept = [line for line in points[1:] if line.split(",")[1] == image]
    (folder / "image_points.csv").write_text("\n".join([points[0], *kept]) + "\n")
    ground = folder / "ground_points.csv"
    ground.write_text(ground.read_text().replace(",control", ",check"))
    return image


def test_a_block_whose_observations_all_drop_out_exits_3_naming_what_is_missing(project, capsys):
    """Issue 11, item 1: one image left, so every point has one ray and none is control."""
    _keep_one_image(project, "images.csv")
    assert main(["adjust", str(project), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "no image observation can be used" in err and "image_points.csv" in err
    assert "seen in at least two images" in err and "Traceback" not in err
    assert not (project / "out").exists()


def test_snooping_drops_a_point_that_loses_its_last_rays_and_the_adjustment_goes_on(tmp_path, capsys):
    """Issue 11, item 13: snooping took the last-but-one ray of a tie point and the run exited 3."""
    folder = tmp_path / "s"
    assert main(["simulate", "frame", "--out", str(folder), "--blunders", "5", "--seed", "7"]) == 0
    toml = folder / "project.toml"
    assert "snooping = false" in toml.read_text()
    toml.write_text(toml.read_text().replace("snooping = false", "snooping = true"))
    assert main(["adjust", str(folder)]) == 0
    printed = capsys.readouterr().out
    report = json.loads((folder / "out" / "report.json").read_text())
    excluded = report["excluded_points"]
    assert excluded, "the reproduction of the issue drops at least one point"
    removed = {(b["point"], b["image"]) for b in report["blunders"]}
    injected = np.genfromtxt(folder / "truth" / "blunders.csv", delimiter=",", names=True, dtype=None, encoding=None)
    assert {(str(p), str(i)) for p, i in zip(injected["point"], injected["image"])} <= removed
    points = (folder / "out" / "points.csv").read_text()
    residuals = [line.split(",") for line in (folder / "out" / "residuals.csv").read_text().splitlines()[1:]]
    observed = {}
    for row in (line.split(",") for line in (folder / "image_points.csv").read_text().splitlines()[1:]):
        observed[row[0]] = observed.get(row[0], 0) + 1
    for item in excluded:
        assert "data snooping removed its observation" in item["reason"]
        assert item["point"] in {p for p, _ in removed}
        assert f"\n{item['point']}," not in points  # no coordinates claimed for it
        rows = [r for r in residuals if r[0] == item["point"]]
        assert len(rows) == observed[item["point"]] and all(r[2] == "" and r[3] == "" for r in rows)
        assert f"{item['point']}: data snooping removed" in printed
    assert report["counts"]["points"] == len(points.splitlines()) - 1
    assert report["counts"]["image_observations"] == sum(1 for r in residuals if r[2] != "")


@pytest.mark.parametrize("mask", UMASKS, ids=oct)
def test_every_output_follows_the_umask(project, mask):
    """Issue 11, item 14: colleagues on a shared server could not read the results (0600)."""
    with process_umask(mask) as expected:
        assert main(["adjust", str(project), "--quiet"]) == 0
    assert {name: mode(project / "out" / name) for name in OUTPUTS} == {name: expected for name in OUTPUTS}
