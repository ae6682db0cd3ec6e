"""Satellite and RPC images in the block adjustment (pushbroom.satellite.adjustment).

The observation equations are checked against finite differences and against the models they
stand for (the line-sensor model's ground-to-image search, the corrected RPC); simulated blocks
with known biases check that the adjustment recovers them (issue acceptance: an RPC block's
biases to 0.05 px, a rigorous block's attitude biases within 3 posterior sigmas).
"""

from __future__ import annotations

import numpy as np
import pytest

from frame.bundle import BundleOptions, solve_block
from frame.components import assemble
from frame.block import GroundPointTable, ImageObservationTable
from helpers.kind_jacobians import assert_jacobians_match
from pushbroom.rpc.correction import apply_correction
from pushbroom.satellite.adjustment import RPC_GROUP, SATELLITE_GROUP, SATELLITE_SET, SatelliteImagesComponent
from pushbroom.satellite.block import SatelliteImages, SatelliteImageTable, SatelliteSensorSpec
from pushbroom.simulate.satellite_block import SatelliteBlockSpec, simulate_satellite_block


def satellite_images(sim, correction=None):
    """The SatelliteImages of a simulated block (the reader's data structure)."""
    spec = sim.spec
    obs = sim.observations
    observations = ImageObservationTable(
        point_ids=np.array([o[0] for o in obs]), image_ids=np.array([o[1] for o in obs]),
        col_row=np.array([[o[2], o[3]] for o in obs]), sigma_px=np.full(len(obs), np.nan))
    sensor = SatelliteSensorSpec("sensor", spec.kind, correction or spec.correction)
    images = SatelliteImageTable(np.array(sim.image_ids), np.array(["sensor"] * len(sim.image_ids)),
                                 [None] * len(sim.image_ids), list(sim.models))
    return SatelliteImages({"sensor": sensor}, images, observations)


def ground_points(sim, control, sigma_m=0.05):
    control = list(control)
    return GroundPointTable(ids=sim.point_ids[control], xyz=sim.ground_xyz[control],
                            sigma=np.full((len(control), 3), sigma_m), role=np.array(["control"] * len(control)))


def adjust(sim, control, correction=None, control_sigma_m=0.01):
    """Assemble, solve (with the components' refresh) and collect the satellite results."""
    component = SatelliteImagesComponent(satellite_images(sim, correction), sim.frame, sim.spec.noise_px)
    assembly = assemble(ground_points(sim, control, control_sigma_m), [component])
    problem = assembly.problem
    solution = solve_block(problem, BundleOptions(), assembly.image_group_indices(), [component])
    return assembly, solution.summary, solution.sigma0, component.results(
        problem, solution.structure, solution.q, solution.sigma0, solution.lin, solution.statistics)


@pytest.fixture(scope="module")
def rpc_block():
    # image noise 0.05 px; control points known to 1 cm (1/80 of the 0.8 m pixel)
    return simulate_satellite_block(SatelliteBlockSpec(kind="rpc", correction="shift", grid=7, noise_px=0.05, seed=2))


@pytest.fixture(scope="module")
def rigorous_block():
    return simulate_satellite_block(SatelliteBlockSpec(kind="satellite", correction="attitude", grid=7, seed=3))


CORNERS = (0, 6, 42, 48)  # the corners of the 7 x 7 grid of ground points


def test_a_simulated_rpc_block_recovers_its_biases_to_0_05_px(rpc_block):
    assembly, summary, sigma0, result = adjust(rpc_block, CORNERS)
    assert summary.converged
    assert 0.7 < sigma0 < 1.3  # the image sigma is the simulated noise
    for image, bias in zip(result.images, rpc_block.truth):
        assert image.kind == "rpc" and image.names[0] == "a0"
        np.testing.assert_array_less(np.abs(image.values - bias), 0.05)
        assert np.all(np.abs(image.values - bias)[[0, 3]] < 3 * image.sigma[[0, 3]])
        np.testing.assert_array_equal(image.sigma[[1, 2, 4, 5]], 0.0)  # not estimated by "shift"
        assert image.rpc_error_px == 0.0  # a shift is exact in RPC00B
    # the adjusted tie points within a few decimetres of the truth (0.1 px at 0.8 m GSD)
    points = assembly.problem.parameter_sets["points"]
    index = {p: i for i, p in enumerate(assembly.points.ids)}
    error = points.values[[index[p] for p in rpc_block.point_ids]] - rpc_block.ground_xyz
    assert np.max(np.abs(error[:, :2])) < 0.2 and np.max(np.abs(error[:, 2])) < 0.5


def test_the_refined_rpc_projects_the_adjusted_points_onto_the_measurements(rpc_block):
    assembly, _, _, result = adjust(rpc_block, CORNERS)
    points = assembly.problem.parameter_sets["points"].values
    ecef = points @ rpc_block.frame.frame_from_ecef + rpc_block.frame.origin_ecef_m
    from pushbroom.geodesy.crs import geodetic_from_ecef

    lon, lat, h = geodetic_from_ecef(ecef)
    index = {p: i for i, p in enumerate(assembly.points.ids)}
    for image in result.images:
        rows = [o for o in rpc_block.observations if o[1] == image.id]
        k = [index[o[0]] for o in rows]
        col, row = image.rpc.project(lon[k], lat[k], h[k])
        residual = np.column_stack([col, row]) - np.array([[o[2], o[3]] for o in rows])
        sel = result.image_ids == image.id
        np.testing.assert_allclose(residual, result.residuals_px[sel], atol=1e-6)
        assert np.sqrt(np.mean(residual ** 2)) < 0.1


@pytest.mark.parametrize("correction", ["attitude", "attitude_rate"])
def test_a_simulated_rigorous_block_recovers_its_orbit_corrections_within_3_sigma(correction):
    sim = simulate_satellite_block(SatelliteBlockSpec(kind="satellite", correction=correction, grid=7, seed=5))
    assembly, summary, sigma0, result = adjust(sim, (0, 6, 24, 42, 48))
    assert summary.converged
    assert 0.7 < sigma0 < 1.3
    for image, truth in zip(result.images, sim.truth):
        true = truth.as_vector()
        free = image.free
        assert free.sum() == (3 if correction == "attitude" else 6)
        z = (image.values[free] - true[free]) / image.sigma[free]
        assert np.all(np.abs(z) < 3), f"{image.id}: {z}"
        # roll and pitch biases are well determined; the yaw (about the boresight) of a narrow image is not
        assert np.all(image.sigma[:2] < 1e-6)
        # the exported RPC reproduces the refined rigorous model
        assert image.rpc_error_px < 0.01


def test_rigorous_residuals_are_pixels_of_the_line_sensor_model(rigorous_block):
    """At the true corrections and points the observation equation gives the measured pixel
    minus the line-sensor model's projection: the kind is the model's ground to image."""
    sim = rigorous_block
    component = SatelliteImagesComponent(satellite_images(sim), sim.frame, 0.1)
    assembly = assemble(ground_points(sim, CORNERS), [component])
    problem = assembly.problem
    group = problem.group(SATELLITE_GROUP)
    truth_xyz = sim.ground_xyz[[list(sim.point_ids).index(p) for p in assembly.points.ids]]
    corrections = np.array([t.as_vector() for t in sim.truth])
    problem.parameter_sets["points"].values[:] = truth_xyz
    problem.parameter_sets[SATELLITE_SET].values[:] = corrections
    component.refresh(problem)  # the refraction shift at the true points
    residual, _ = group.kind.evaluate([corrections[group.indices[0]], truth_xyz[group.indices[1]]], group.data,
                                      constants=constant_rows(problem, group))
    ecef = sim.ground_xyz @ sim.frame.frame_from_ecef + sim.frame.origin_ecef_m
    expected = []
    for image_id, model, truth in zip(sim.image_ids, sim.models, sim.truth):
        seen = model.with_trajectory(model.trajectory.with_corrections(truth)).project(ecef)
        lookup = dict(zip(sim.point_ids, np.column_stack([seen.col, seen.row])))
        expected += [lookup[o[0]] - (o[2], o[3]) for o in sim.observations if o[1] == image_id]
    np.testing.assert_allclose(residual, np.array(expected), atol=2e-3)  # to first order in the residual
    assert np.max(np.abs(residual)) > 0.1  # the measurement noise is there


def observation_group(sim, correction, name, seed):
    """The observation group ``name`` of a simulated block, its points moved by a few metres, and
    the rows of its constant sets for every observation."""
    component = SatelliteImagesComponent(satellite_images(sim, correction), sim.frame, 0.1)
    assembly = assemble(ground_points(sim, CORNERS), [component])
    group = assembly.problem.group(name)
    rng = np.random.default_rng(seed)
    points = assembly.problem.parameter_sets["points"].values[group.indices[1]] + rng.normal(0, 3, (len(group.data), 3))
    return group, points, rng, constant_rows(assembly.problem, group)


def constant_rows(problem, group):
    """The rows of a group's constant sets for every observation."""
    return [problem.constant_sets[c].values[index] for c, index in zip(group.constant_sets, group.constant_indices)]


def test_rigorous_kind_jacobians_match_finite_differences(rigorous_block):
    group, points, rng, constants = observation_group(rigorous_block, "attitude_position", SATELLITE_GROUP, 0)
    n = len(group.data)
    corrections = np.column_stack([rng.normal(0, 1e-4, (n, 3)), rng.normal(0, 1e-6, (n, 3)), rng.normal(0, 5, (n, 3))])
    # Steps large enough that the rounding of the Earth-centred coordinates (1e-9 m of 7e6 m) stays
    # far below the differences: 1e-7 rad, 1e-7 rad/s, 1 mm of position offset, 10 cm of ground.
    steps = [[1e-7] * 3 + [1e-7] * 3 + [1e-3] * 3, [1e-1] * 3]
    assert_jacobians_match(group.kind, [corrections, points], group.data, steps, rtol=1e-5, constants=constants)


def test_rpc_kind_is_the_corrected_rpc_of_the_geodetic_point_and_matches_finite_differences(rpc_block):
    sim = rpc_block
    group, points, rng, constants = observation_group(sim, "affine", RPC_GROUP, 1)
    corrections = rng.normal(0, 2.0, (len(group.data), 6))
    # The constant rows of every observation: its image's RPC and the block's computation frame.
    assert group.constant_sets == ["rpc_models", "computation_frame"] and group.data.shape == (len(group.data), 2)
    residual, _ = group.kind.evaluate([corrections, points], group.data, constants=constants)
    from pushbroom.geodesy.crs import geodetic_from_ecef

    lon, lat, h = geodetic_from_ecef(points @ sim.frame.frame_from_ecef + sim.frame.origin_ecef_m)
    observed = group.data[:, 0:2]
    for i, k in enumerate(group.indices[0]):  # the numpy evaluation of the corrected RPC, row by row
        col, row = apply_correction(sim.models[k], corrections[i], lon[i], lat[i], h[i])
        np.testing.assert_allclose(residual[i], np.array([col, row]).ravel() - observed[i], atol=1e-8)
    # 1 m of ground: the RPC's own rounding (1e-9 px of 1500 px) stays below the differences; the
    # weakest entry (d col / d Z of views pitched along the track) still sees it at 1e-6
    assert_jacobians_match(group.kind, [corrections, points], group.data, [[1e-3] * 6, [1.0] * 3], rtol=1e-5,
                           constants=constants)


def test_a_block_without_control_is_singular_and_named(rigorous_block):
    from frame.errors import NotSolvableError

    with pytest.raises(NotSolvableError, match="satellite_corrections"):
        adjust(rigorous_block, ())
