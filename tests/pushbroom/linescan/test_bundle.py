"""Block adjustment of simulated ADS blocks: accuracy against the truth, statistics, datum, mixing.

The acceptance block (``AdsBlockSpec()``): 3 strips x 3 lines, 2000 m above ground, GSD 0.208 m,
0.3 px image noise, 4 corner control points, GNSS/IMU with 5-10 cm offsets and drifts per strip,
a (0.05, -0.04, 0.03) deg boresight error and 200 Hz attitude noise.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from frame.block import FrameBlock, FrameCameraSpec, GroundPointTable, ImageObservationTable, ImageTable
from frame.collinearity import project_to_focal_plane
from frame.errors import NotSolvableError
from frame.rotation import opk_from_rotation, rotation_matrix
from pushbroom.linescan.bundle import adjust_linescan_block
from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block


@pytest.fixture(scope="module")
def acceptance():
    return simulate_ads_block(AdsBlockSpec())


@pytest.fixture(scope="module")
def acceptance_result(acceptance):
    return adjust_linescan_block(acceptance.block)


def _truth_errors(sim, result, indices):
    ids = result.bundle.point_ids[indices]
    truth = np.array([sim.true_points[p] for p in ids])
    return (result.points_xyz[indices] - truth) / sim.gsd_m


def test_gnss_imu_block_meets_the_accuracy_targets(acceptance, acceptance_result):
    res = acceptance_result
    g = acceptance.gsd_m
    assert 0.19 < g < 0.22
    assert res.converged
    assert 0.9 <= res.sigma0 <= 1.1
    rmse = {k: v / g for k, v in res.check["rmse"].items()}
    assert rmse["x"] <= 0.3 and rmse["y"] <= 0.3 and rmse["z"] <= 0.5, rmse
    # The boresight is recovered to a few thousandths of a degree (a 0.05 deg error is 8 GSD).
    np.testing.assert_allclose(np.degrees(res.boresight_rad[0]), np.degrees(acceptance.true_boresight_rad), atol=0.004)
    # The posterior sigmas describe the true errors of the tie points (chi-square sense); the
    # 200 Hz attitude noise is not in the model, so the true errors may exceed them somewhat.
    tie = np.flatnonzero(res.bundle.point_role == "tie")
    e = _truth_errors(acceptance, res, tie) * g
    normalised = np.mean((e / res.points_sigma[tie]) ** 2, axis=0)
    assert np.all((normalised > 0.5) & (normalised < 2.0)), normalised


def test_adjusted_trajectory_is_written_at_the_input_times_and_is_close_to_the_truth(acceptance, acceptance_result):
    res = acceptance_result
    for strip, traj, truth in zip(acceptance.block.strips, res.trajectories, acceptance.true_trajectories):
        np.testing.assert_array_equal(traj["times"], strip.times_s)
        position_error = traj["position"] - truth.positions_m
        # GNSS offsets and drifts of 5-10 cm are removed down to a few centimetres.
        assert np.sqrt(np.mean(position_error**2)) < 0.05
        true_opk = np.stack(opk_from_rotation(truth.rotations), axis=1)
        d = np.arctan2(np.sin(traj["opk_rad"] - true_opk), np.cos(traj["opk_rad"] - true_opk))
        assert np.degrees(np.abs(d)).max() < 0.005
        sigma = traj["sigma"]
        assert np.all(np.isfinite(sigma)) and np.all(sigma[:, 0:3] > 0.001) and np.all(sigma[:, 0:3] < 0.2)


def test_direct_georeferencing_with_the_boresight_from_tie_points_alone(acceptance):
    block = copy.deepcopy(acceptance.block)
    block.ground_points.role[:] = "check"  # no control at all
    block.trajectory.position_degree = -1
    res = adjust_linescan_block(block)
    g = acceptance.gsd_m
    assert res.converged
    assert res.check["rmse"]["x"] / g <= 1.0 and res.check["rmse"]["y"] / g <= 1.0
    np.testing.assert_allclose(np.degrees(res.boresight_rad[0]), np.degrees(acceptance.true_boresight_rad), atol=0.006)


def test_without_boresight_estimation_direct_georeferencing_is_far_off(acceptance):
    """The reference for the test above: the 0.05 deg misalignment (8 GSD on the ground) flips sign
    between strips flown in opposite directions, so it shows as image residuals of pixels."""
    block = copy.deepcopy(acceptance.block)
    block.ground_points.role[:] = "check"
    block.trajectory.position_degree = -1
    block.trajectory.boresight = False
    res = adjust_linescan_block(block)
    assert res.sigma0 > 5.0
    assert res.image_residuals["rmse_px"] > 1.0


def test_position_corrections_without_control_are_refused(small_sim):
    block = copy.deepcopy(small_sim.block)
    block.ground_points.role[:] = "check"
    with pytest.raises(NotSolvableError, match="3 control points"):
        adjust_linescan_block(block)


def test_orientation_fixes_model(acceptance):
    block = copy.deepcopy(acceptance.block)
    block.trajectory.model = "orientation_fixes"
    res = adjust_linescan_block(block)
    g = acceptance.gsd_m
    assert res.converged and 0.85 <= res.sigma0 <= 1.1
    assert res.check["rmse"]["x"] / g <= 0.3 and res.check["rmse"]["y"] / g <= 0.3 and res.check["rmse"]["z"] / g <= 0.6
    np.testing.assert_allclose(np.degrees(res.boresight_rad[0]), np.degrees(acceptance.true_boresight_rad), atol=0.004)


def test_polynomial_model_cannot_follow_turbulence_that_gnss_imu_follows():
    """A cubic per EO element against the simulated wander (periods of 6-15 s): the samples are
    weighted observations of it, and the misfit shows; the gnss_imu model on the same samples fits."""
    spec = AdsBlockSpec(strips=2, length_m=800.0, tie_spacing_m=150.0, check_points=8, boresight_deg=(0, 0, 0),
                        imu_noise_deg=0.0, model="polynomial", seed=11)
    sim = simulate_ads_block(spec)
    sim.block.trajectory.degree = 3
    res = adjust_linescan_block(sim.block)
    assert res.converged
    assert res.sigma0 > 3.0

    block = copy.deepcopy(sim.block)
    block.trajectory.model = "gnss_imu"
    block.trajectory.boresight = False
    assert adjust_linescan_block(block).sigma0 < 1.2


def test_data_snooping_finds_a_blunder(small_sim):
    block = copy.deepcopy(small_sim.block)
    counts = np.unique(block.observations.point_ids, return_counts=True)
    target = counts[0][np.argmax(counts[1])]
    k = int(np.flatnonzero(block.observations.point_ids == target)[0])
    block.observations.col_row[k] += [6.0, -5.0]
    block.settings.snooping = True
    res = adjust_linescan_block(block)
    assert len(res.blunders) >= 1
    assert res.blunders[0]["point"] == str(target)
    assert res.blunders[0]["image"] == str(block.observations.image_ids[k])
    assert 0.85 < res.sigma0 < 1.2


def test_robust_option_downweights_a_blunder(small_sim):
    block = copy.deepcopy(small_sim.block)
    block.observations.col_row[0] += [8.0, 8.0]
    block.settings.robust = "huber"
    res = adjust_linescan_block(block)
    assert res.converged
    clean = adjust_linescan_block(small_sim.block)
    d = np.abs(res.points_xyz - clean.points_xyz).max()
    assert d < 0.1


def test_mixed_block_of_strips_and_frame_images(small_sim):
    """Two frame images over the strips, sharing tie points: one problem, both kinds of image."""
    block = copy.deepcopy(small_sim.block)
    f, pixel, width, height = 100.0, 0.012, 4000, 6000
    camera = FrameCameraSpec("dmc", f, pixel, width, height)
    positions = np.array([[200.0, 0.0, 1300.0], [400.0, 0.0, 1300.0]])
    opk = np.radians([[0.2, -0.1, 0.0], [-0.1, 0.3, 0.5]])
    rotations = rotation_matrix(opk[:, 0], opk[:, 1], opk[:, 2])
    ids = np.array(list(small_sim.true_points))
    xyz = np.array([small_sim.true_points[p] for p in ids])
    rng = np.random.default_rng(5)
    point_ids, image_ids, col_row = [], [], []
    for k in range(2):
        proj = project_to_focal_plane(xyz, positions[k], rotations[k], f)
        col = proj.xy_mm[:, 0] / pixel + (width - 1) / 2
        row = (height - 1) / 2 - proj.xy_mm[:, 1] / pixel
        inside = (col > 0) & (col < width - 1) & (row > 0) & (row < height - 1)
        point_ids += list(ids[inside])
        image_ids += [f"frame{k}"] * int(inside.sum())
        col_row.append(np.stack([col[inside], row[inside]], 1) + rng.normal(0, 0.3, (int(inside.sum()), 2)))
    images = ImageTable(np.array(["frame0", "frame1"]), np.array(["dmc", "dmc"]), positions + 1.0, opk + 0.001,
                        np.full((2, 3), np.nan), np.full((2, 3), np.nan))
    block.frame = FrameBlock("frames", "local", {"dmc": camera}, images,
                             GroundPointTable(np.zeros(0, str), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, str)),
                             ImageObservationTable(np.array(point_ids), np.array(image_ids), np.vstack(col_row),
                                                   np.full(len(point_ids), np.nan)), default_image_sigma_px=0.3)
    res = adjust_linescan_block(block)
    assert res.converged and 0.85 < res.sigma0 < 1.2
    # The frame EO (started 1 m and 0.06 deg off) lands on the truth within 4 posterior sigmas.
    error = np.hstack([res.eo_position - positions, res.eo_opk_rad - opk])
    assert np.all(np.abs(error) < 4 * res.eo_sigma), error / res.eo_sigma
    assert res.frame_residuals_px is not None and np.sqrt(np.mean(res.frame_residuals_px**2)) < 0.5
    assert np.all(res.eo_sigma[:, 0:3] > 0)


def test_the_result_does_not_depend_on_the_starting_points(acceptance, acceptance_result, monkeypatch):
    """Along-track sigmas (rows -> mm by the image motion) are taken at the adjusted points.

    Starting the tie points from 5 Gauss-Newton intersection steps instead of the linear
    solution must give the same adjustment; the weights in the solved problem are those of the
    adjusted points.
    """
    import frame.components as components
    from pushbroom.linescan.bundle import image_motion_rate

    plain = components.intersect_points
    monkeypatch.setattr(components, "intersect_points", lambda *a, **k: plain(*a, **{**k, "iterations": 5}))
    other = adjust_linescan_block(acceptance.block)
    assert other.summary.final_cost == pytest.approx(acceptance_result.summary.final_cost, rel=1e-8)
    np.testing.assert_allclose(other.points_xyz, acceptance_result.points_xyz, rtol=0, atol=1e-6)  # metres

    b = other.bundle
    obs = b.line_obs
    rate = image_motion_rate(b.model, obs["strip"], obs["time"], obs["half_period"], obs["focal"],
                             b.problem.parameter_sets["points"].values[obs["point"]])
    sigma_x = b.problem.group("linescan_image_points").sigma[:, 0]
    np.testing.assert_allclose(sigma_x, obs["sigma_px"] * np.abs(rate), rtol=1e-5)


def test_variance_components_of_a_line_block_keep_their_factors_through_the_refresh(small_sim):
    """The along-track sigmas are refreshed at the adjusted points by rescaling: the estimated factor stays."""
    from dataclasses import replace

    from frame.bundle import BundleOptions
    from pushbroom.linescan.bundle import image_motion_rate

    block = copy.deepcopy(small_sim.block)
    res = adjust_linescan_block(block, replace(BundleOptions.from_settings(block.settings), variance_components=True))
    estimate = res.statistics.variance_components
    assert estimate.converged
    labels = [label for label in estimate.labels if label.startswith("line image points, sensor ")]
    assert len(labels) == 1
    factor = estimate.as_dict()[labels[0]]
    assert 0.5 < factor < 2.0  # the image sigma of the simulation is the given one
    b = res.bundle
    obs = b.line_obs
    rate = image_motion_rate(b.model, obs["strip"], obs["time"], obs["half_period"], obs["focal"],
                             b.problem.parameter_sets["points"].values[obs["point"]])
    sigma = b.problem.group("linescan_image_points").sigma
    np.testing.assert_allclose(sigma[:, 0], np.sqrt(factor) * obs["sigma_px"] * np.abs(rate), rtol=1e-5)
    np.testing.assert_allclose(sigma[:, 1], np.sqrt(factor) * obs["sigma_px"] * obs["pixel"], rtol=1e-12)
