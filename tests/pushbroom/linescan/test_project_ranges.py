"""Issue 11 item 3 and the ranges of the pushbroom keys and columns: a degree of 10**29 or 100000000
took gigabytes (or crashed numpy) in the trajectory model; now the reader refuses it, naming the key,
and ``pushbroom adjust`` exits 2 at once with nothing written."""

from __future__ import annotations

import shutil
import time

import pytest
from helpers.csv_rows import read_rows, write_rows

from frame.errors import ProjectFormatError
from pushbroom.cli import main
from pushbroom.project import read_project
from pushbroom.project.linescan_writer import write_linescan_project


@pytest.fixture(scope="module")
def folder(small_sim, tmp_path_factory):
    out = tmp_path_factory.mktemp("ranges") / "project"
    write_linescan_project(small_sim.block, out)
    return out


def _copy_with(folder, tmp_path, name, old, new):
    target = tmp_path / "p"
    shutil.copytree(folder, target)
    text = (target / name).read_text()
    assert old in text, old
    (target / name).write_text(text.replace(old, new, 1))
    return target


@pytest.mark.parametrize("value", ["100000000000000000000000000000", "100000000"])
def test_a_huge_attitude_degree_is_refused_at_once(folder, tmp_path, capsys, value):
    project = _copy_with(folder, tmp_path, "project.toml", "attitude_degree = -1", f"attitude_degree = {value}")
    start = time.perf_counter()
    assert main(["adjust", str(project), "--quiet"]) == 2
    assert time.perf_counter() - start < 5.0
    err = capsys.readouterr().err
    assert "column 'trajectory.attitude_degree': expected an integer >= -1 and <= 20" in err, err
    assert "Traceback" not in err and not (project / "out").exists()


@pytest.mark.parametrize("name, old, new, line, column, words", [
    ("project.toml", "interpolation_order = 3", "interpolation_order = 21", None, "trajectory.interpolation_order",
     ["<= 20"]),
    ("project.toml", "degree = 2", "degree = 30", None, "trajectory.degree", ["an integer >= 0 and <= 20"]),
    ("project.toml", "detectors = ", "detectors = 2000000 #", None, "sensors[0].detectors", ["<= 1000000"]),
    ("project.toml", "line_period = 0.00125", "line_period = 1e9", None, "sensors[0].line_period", ["<= 3600 (s)"]),
    ("project.toml", "fix_interval = 2.0", "fix_interval = 1e300", None, "trajectory.fix_interval", ["<= 1e6"]),
])
def test_pushbroom_values_out_of_range(folder, tmp_path, name, old, new, line, column, words):
    project = _copy_with(folder, tmp_path, name, old, new)
    with pytest.raises(ProjectFormatError) as info:
        read_project(project)
    error = info.value
    assert error.path.endswith(name) and error.column == column and (line is None or error.line == line), str(error)
    for word in words:
        assert word in str(error), str(error)


@pytest.mark.parametrize("name, column, value, words", [
    ("strips.csv", "time0", "1e11", ["|value| <= 1e10 (s)"]),
    ("strips.csv", "rows", "2000000000", ["a positive integer number of rows from 1 to 1000000000 (or an empty cell)"]),
    ("trajectory.csv", "time", "1e308", ["|value| <= 1e10 (s)"]),
    ("trajectory.csv", "kappa", "-1e300", ["|value| <= 3600 (deg)"]),
    ("trajectory.csv", "z", "٣٠٠", ["ASCII"]),
])
def test_pushbroom_cells_out_of_range(folder, tmp_path, name, column, value, words):
    project = tmp_path / "p"
    shutil.copytree(folder, project)
    header, rows = read_rows(project / name)
    if column not in header:
        header.append(column)
        rows = [r + [""] for r in rows]
    rows[1][header.index(column)] = value
    write_rows(project / name, header, rows)
    with pytest.raises(ProjectFormatError) as info:
        read_project(project)
    error = info.value
    assert error.path.endswith(name) and (error.line, error.column) == (3, column), str(error)
    for word in words:
        assert word in str(error), str(error)
