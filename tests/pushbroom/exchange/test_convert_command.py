"""``pushbroom convert``: detection of the formats, the exit codes of docs/project-format.md, nothing written
on a refusal, no file replaced without --overwrite."""

from __future__ import annotations

import shutil

import numpy as np

import pytest

from pushbroom.cli import main
from pushbroom.simulate.frame_block import FrameBlockSpec, simulate_frame_block


@pytest.fixture(scope="module")
def block(tmp_path_factory):
    folder = tmp_path_factory.mktemp("convert") / "block"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=4, points_per_image=40, control_points=5,
                                        check_points=2, seed=8), folder)
    return folder


def test_formats_are_detected_both_ways(block, tmp_path, capsys):
    assert main(["convert", str(block), str(tmp_path / "model"), "--to-format", "colmap-binary"]) == 0
    assert "(project)" in capsys.readouterr().out
    assert main(["convert", str(tmp_path / "model"), str(tmp_path / "back"), "--pixel-size", "0.012"]) == 0
    out = capsys.readouterr()
    assert "(colmap-binary)" in out.out and 'crs = "local"' in out.err
    # an existing model is written in its own format
    assert main(["convert", str(block), str(tmp_path / "model"), "--overwrite"]) == 0
    assert "(colmap-binary)" in capsys.readouterr().out
    assert main(["convert", str(block), str(tmp_path / "images.txt")]) == 0  # an OPK file by its name
    assert "(opk)" in capsys.readouterr().out


def test_exit_2_and_nothing_written(block, tmp_path, capsys):
    assert main(["convert", str(tmp_path / "nothing"), str(tmp_path / "out")]) == 2
    assert "FROM" in capsys.readouterr().err
    assert main(["convert", str(block), str(tmp_path / "unknown")]) == 2
    assert "--to-format" in capsys.readouterr().err
    assert main(["convert", str(block), str(tmp_path / "model"), "--to-format", "colmap-text"]) == 0
    before = {p.name: p.read_bytes() for p in (tmp_path / "model").iterdir()}
    assert main(["convert", str(block), str(tmp_path / "model"), "--to-format", "colmap-text"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    (tmp_path / "model" / "points3D.txt").write_text((tmp_path / "model" / "points3D.txt").read_text() + "77 1 2 3\n")
    assert main(["convert", str(tmp_path / "model"), str(tmp_path / "back")]) == 2
    err = capsys.readouterr().err
    assert "points3D.txt, line" in err and "fields" in err
    assert not (tmp_path / "back").exists()
    assert {p.name: p.read_bytes() for p in (tmp_path / "model").iterdir() if p.name != "points3D.txt"} == {
        k: v for k, v in before.items() if k != "points3D.txt"}
    assert main(["convert", str(tmp_path / "model"), str(tmp_path / "back"), "--free", "focal_lenght"]) == 2
    assert "--free" in capsys.readouterr().err and not (tmp_path / "back").exists()
    assert main(["convert", str(block), str(tmp_path / "x"), "--to-format", "colmap-text", "--adjusted"]) == 2
    assert "pushbroom adjust" in capsys.readouterr().err


def test_exit_3_when_the_points_cannot_be_intersected(block, tmp_path, capsys):
    project = tmp_path / "project"
    shutil.copytree(block, project)
    rows = (project / "image_points.csv").read_text().splitlines()
    seen, kept = set(), [rows[0]]
    for row in rows[1:]:  # every point in one image only: nothing to intersect
        point = row.split(",")[0]
        if point not in seen:
            seen.add(point)
            kept.append(row)
    (project / "image_points.csv").write_text("\n".join(kept) + "\n")
    (project / "ground_points.csv").write_text("point,x,y,z,sigma_x,sigma_y,sigma_z,role\n")  # no control either
    assert main(["convert", str(project), str(tmp_path / "model"), "--to-format", "colmap-text"]) == 3
    assert "not solvable" in capsys.readouterr().err
    assert not (tmp_path / "model").exists()


def test_help_lists_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["convert", "--help"])
    text = capsys.readouterr().out
    for option in ("--from-format", "--to-format", "--adjusted", "--overwrite", "--pixel-size", "--ground-points",
                   "--columns", "--delimiter", "--angle-unit", "--camera", "--cameras", "--control-sigma",
                   "--patb-matrix"):
        assert option in text


def test_ground_points_keep_their_correlations(block, tmp_path):
    """--ground-points is read as the project reads it: correlated control stays correlated."""
    from pushbroom.project import read_project

    rows = (block / "ground_points.csv").read_text().splitlines()
    lines = [rows[0] + ",corr_xy"] + [r + (",0.35" if r.endswith("control") else ",") for r in rows[1:]]
    ground = tmp_path / "ground_points.csv"
    ground.write_text("\n".join(lines) + "\n")
    assert main(["convert", str(block), str(tmp_path / "model"), "--to-format", "colmap-text"]) == 0
    assert main(["convert", str(tmp_path / "model"), str(tmp_path / "back"), "--pixel-size", "0.012",
                 "--ground-points", str(ground)]) == 0
    project = tmp_path / "with_correlations"
    shutil.copytree(block, project)
    shutil.copy(ground, project / "ground_points.csv")
    given, back = read_project(project).ground_points, read_project(tmp_path / "back").ground_points
    assert given.covariance is not None and back.covariance is not None
    np.testing.assert_allclose(back.covariance, given.covariance, rtol=1e-15, equal_nan=True)
