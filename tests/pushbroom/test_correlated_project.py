"""The correlation columns of ground_points.csv and images.csv (docs/project-format.md).

``corr_xy, corr_xz, corr_yz`` give the correlations of weighted coordinates; the reader turns them
into the covariances of GroundPointTable and ImageTable (C_ij = rho_ij sigma_i sigma_j), the
adjustment into covariance blocks of the control and GNSS groups.  Bad cells are refused at their
file, line and column (exit code 2 from the command line, nothing written).
"""

from __future__ import annotations

import csv
import shutil

import numpy as np
import pytest

from frame.bundle import adjust_block, build_bundle
from frame.errors import ProjectFormatError
from pushbroom.cli import main
from pushbroom.project.reader import read_project
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    folder = tmp_path_factory.mktemp("correlated") / "block"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=3, points_per_image=16, control_points=5,
                                        check_points=1, seed=5), folder)
    return folder


def _with_columns(path, values: dict):
    """Rewrite a CSV file with extra columns: ``values[column]`` is a list of cells, one per data row."""
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    header, data = rows[0], rows[1:]
    for name, cells in values.items():
        header.append(name)
        for row, cell in zip(data, cells):
            row.append(cell)
    with open(path, "w", newline="") as handle:
        csv.writer(handle).writerows([header, *data])


@pytest.fixture
def project(tmp_path, plain):
    target = tmp_path / "project"
    shutil.copytree(plain, target)
    return target


def _correlate(project, points=("0.3", "-0.2", "0.1"), images=("0.5", "", "-0.25")):
    n_points = len(read_project(project).ground_points)
    n_images = len(read_project(project).images)
    _with_columns(project / "ground_points.csv", {f"corr_{c}": [points[k]] * n_points for k, c in
                                                  enumerate(("xy", "xz", "yz"))})
    _with_columns(project / "images.csv", {f"corr_{c}": [images[k]] * n_images for k, c in
                                           enumerate(("xy", "xz", "yz"))})


def test_correlations_become_covariances_and_covariance_blocks(project):
    _correlate(project)
    block = read_project(project)
    gp, images = block.ground_points, block.images
    rho = np.array([[1.0, 0.3, -0.2], [0.3, 1.0, 0.1], [-0.2, 0.1, 1.0]])
    expected = rho * gp.sigma[:, :, None] * gp.sigma[:, None, :]
    np.testing.assert_allclose(gp.covariance, expected, rtol=1e-15)
    rho = np.array([[1.0, 0.5, 0.0], [0.5, 1.0, -0.25], [0.0, -0.25, 1.0]])
    sigma = images.position_sigma
    np.testing.assert_allclose(images.position_covariance, rho * sigma[:, :, None] * sigma[:, None, :], rtol=1e-15)

    problem = build_bundle(block).problem
    control = problem.group("control_points")
    assert control.correlated and problem.group("eo_observations").correlated
    np.testing.assert_allclose(control.covariance, expected[gp.role == "control"], rtol=1e-15)
    result = adjust_block(block)
    assert result.converged and 0.5 < result.sigma0 < 1.5


def test_the_command_line_adjusts_a_correlated_project(project):
    _correlate(project)
    assert main(["adjust", str(project), "--quiet"]) == 0
    assert (project / "out" / "report.json").exists()


def test_a_project_without_correlations_reads_no_covariance(project):
    _correlate(project, points=("", "0", ""), images=("0", "", ""))
    block = read_project(project)
    assert block.ground_points.covariance is None and block.images.position_covariance is None
    assert not build_bundle(block).problem.group("control_points").correlated


def test_a_correlation_of_a_free_coordinate_is_refused_at_its_cell(project):
    path = project / "ground_points.csv"
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    rows[2][rows[0].index("sigma_z")] = ""  # line 3: z free
    with open(path, "w", newline="") as handle:
        csv.writer(handle).writerows(rows)
    _correlate(project, points=("0.3", "0.2", ""))
    with pytest.raises(ProjectFormatError, match=r"ground_points.csv, line 3, column 'corr_xz': expected an empty cell "
                                                 r"or 0: sigma_z is empty or 0"):
        read_project(project)


@pytest.mark.parametrize("points, column, message", [
    (("0.9", "0.9", "-0.9"), "corr_xy", "expected correlations that give a positive definite covariance"),
    (("1.5", "", ""), "corr_xy", r"expected a finite number with \|value\| <= 1, found .1.5."),
    (("1", "", ""), "corr_xy", "expected correlations that give a positive definite covariance"),
])
def test_inconsistent_correlations_are_refused_with_exit_code_2(project, points, column, message, capsys):
    _correlate(project, points=points)
    with pytest.raises(ProjectFormatError, match=rf"ground_points.csv, line 2, column '{column}': {message}"):
        read_project(project)
    assert main(["adjust", str(project), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "ground_points.csv" in err and not (project / "out").exists()
