"""Variance component estimation (``[adjustment] variance_components = true``) on a simulated block.

The block is simulated with image noise 1.0 px and GNSS noise 0.15 m, and its project files are
then given 0.5 px and 0.05 m: the estimated variance factors of the image points and of the GNSS
positions must come out near 4 and 9 (sigma factors 2 and 3, within 10 %), and the points equal
those of the block given the right sigmas (the estimate makes the weights right).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from frame.adjustment.variance_components import MIN_GROUP_REDUNDANCY, scale_observation_group
from frame.bundle import BundleOptions, adjust_block
from frame.errors import InputError, ProjectFormatError
from pushbroom.block_adjustment import adjust_project_block
from pushbroom.project.reader import read_project
from pushbroom.simulate.frame_block import FrameBlockSpec, simulate_frame_block

SPEC = dict(strips=6, images_per_strip=12, points_per_image=50, control_points=8, check_points=5,
            sigma_px=1.0, gnss_sigma_m=0.15)


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """(right, wrong): the simulated project, and a copy whose image and GNSS sigmas are too small, with VCE on."""
    right = tmp_path_factory.mktemp("right")
    simulate_frame_block(FrameBlockSpec(**SPEC), right)
    wrong = tmp_path_factory.mktemp("wrong")
    for path in right.iterdir():
        if path.is_file():
            (wrong / path.name).write_bytes(path.read_bytes())
    toml = (wrong / "project.toml").read_text()
    assert "image_sigma = 1.0" in toml and "[adjustment]\n" in toml
    (wrong / "project.toml").write_text(toml.replace("image_sigma = 1.0", "image_sigma = 0.5")
                                        .replace("[adjustment]\n", "[adjustment]\nvariance_components = true\n"))
    images = (wrong / "images.csv").read_text()
    assert images.count(",0.15,0.15,0.15,") == 72
    (wrong / "images.csv").write_text(images.replace(",0.15,0.15,0.15,", ",0.05,0.05,0.05,"))
    return right, wrong


def test_wrong_a_priori_sigmas_are_recovered_and_give_the_points_of_the_right_ones(folders):
    right_folder, wrong_folder = folders
    block = read_project(wrong_folder)
    assert block.settings.variance_components and block.default_image_sigma_px == 0.5
    result = adjust_project_block(block)
    estimate = result.statistics.variance_components
    assert estimate is not None and estimate.converged
    factors = estimate.as_dict()
    assert np.sqrt(factors["image points, camera dmc"]) == pytest.approx(2.0, rel=0.10)
    assert np.sqrt(factors["GNSS positions"]) == pytest.approx(3.0, rel=0.10)
    assert np.sqrt(factors["IMU attitudes"]) == pytest.approx(1.0, rel=0.25)  # given right
    stats = result.statistics
    assert stats.sigma0 == pytest.approx(1.0, abs=0.01)  # at the estimated weights
    for group in stats.groups:  # the estimated groups: s_k^2 = 1 at the last weights
        if estimate.estimated[estimate.labels.index(group.label)]:
            assert group.variance_component == pytest.approx(1.0, abs=2e-3)
            assert group.variance_factor == pytest.approx(factors[group.label])
    control = stats.group("control points")
    assert control.redundancy < MIN_GROUP_REDUNDANCY and factors["control points"] == 1.0  # too little to estimate

    reference = adjust_project_block(read_project(right_folder))
    assert reference.statistics.variance_components is None
    z = (result.points_xyz - reference.points_xyz) / reference.points_sigma
    assert np.sqrt(np.mean(z**2)) < 0.05 and np.max(np.abs(z)) < 0.25  # fractions of the points' sigmas
    # The estimate does not depend on the given scale of a group: from the right sigmas it finds
    # factors 4 and 9 times smaller, and the same points.
    again = adjust_block(read_project(right_folder), replace(BundleOptions(), variance_components=True))
    ratio = np.array([factors[k] / v for k, v in again.statistics.variance_components.as_dict().items()])
    np.testing.assert_allclose(ratio[:2], [4.0, 9.0], rtol=2e-3)
    z = (again.points_xyz - result.points_xyz) / reference.points_sigma
    assert np.max(np.abs(z)) < 2e-3


def test_the_key_is_a_boolean(folders, tmp_path):
    _, wrong = folders
    for path in wrong.iterdir():
        if path.is_file():
            (tmp_path / path.name).write_bytes(path.read_bytes())
    toml = tmp_path / "project.toml"
    toml.write_text(toml.read_text().replace("variance_components = true", 'variance_components = "yes"'))
    with pytest.raises(ProjectFormatError) as info:
        read_project(tmp_path)
    assert "adjustment.variance_components" in str(info.value) and 'expected true or false, found the string "yes"' in str(info.value)


def test_scaling_a_group_of_covariance_blocks_scales_its_own_components(folders):
    """GNSS positions of correlated pose observations: the position block times f, the attitudes untouched."""
    from frame.bundle import build_bundle

    block = read_project(folders[0])
    n = len(block.images)
    covariance = np.zeros((n, 3, 3)) + np.diag([0.15**2] * 3)
    covariance[:, 0, 1] = covariance[:, 1, 0] = 0.5 * 0.15**2
    block = replace(block, images=replace(block.images, position_covariance=covariance))
    problem = build_bundle(block).problem
    group = problem.group("eo_observations")
    assert group.correlated
    before = group.noise.covariance.copy()
    scale_observation_group(problem, "eo_observations", np.arange(n), (0, 1, 2), 9.0)
    np.testing.assert_allclose(group.noise.covariance[:, :3, :3], 9.0 * before[:, :3, :3], rtol=1e-15)
    np.testing.assert_array_equal(group.noise.covariance[:, 3:, 3:], before[:, 3:, 3:])
    np.testing.assert_allclose(group.sigma[:, :3], 3.0 * np.sqrt(np.einsum("nii->ni", before[:, :3, :3])), rtol=1e-15)


def test_observation_groups_must_not_overlap(folders):
    from frame.adjustment.problem import ObservationGroup, ResidualGroup
    from frame.bundle import build_bundle

    group = build_bundle(read_project(folders[0])).problem.group("eo_observations")
    with pytest.raises(InputError, match="overlaps another"):
        ResidualGroup(group.name, group.kind, group.parameter_sets, group.indices, group.data, group.sigma,
                      observation_groups=[ObservationGroup("a", components=(0, 1, 2)),
                                          ObservationGroup("b", components=(2, 3))])
    partial = ResidualGroup(group.name, group.kind, group.parameter_sets, group.indices, group.data, group.sigma,
                            observation_groups=[ObservationGroup("positions", components=(0, 1, 2))])
    assert [g.label for g in partial.observation_groups] == ["positions", "eo_observations (other)"]
    assert partial.observation_groups[1].components == (3, 4, 5)

