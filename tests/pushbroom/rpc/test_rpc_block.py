"""RPC block adjustment of a Pleiades stereo pair with tie and control points (its residual kind:
tests/pushbroom/satellite/test_adjustment.py)."""

import numpy as np
import pytest

from frame.errors import NotSolvableError
from pushbroom.rpc import RPC
from pushbroom.rpc.block import GroundControl, ImagePoints, adjust_rpc_block
from pushbroom.rpc.correction import apply_correction, image_ground_bounds
from pushbroom.rpc.intersection import metres_per_degree

TRUE = [np.array([2.5, 0.4, -0.3, -1.2, 0.2, 0.5]), np.array([-1.5, -0.2, 0.6, 3.0, 0.3, -0.4])]


def stereo_block(rpc_data, model, n_points=60, n_control=5, noise_px=0.05, seed=2):
    rpcs = [RPC.from_file(rpc_data / f"input_pair_img_0{k}_RPC.json") for k in (1, 2)]
    rng = np.random.default_rng(seed)
    bounds = image_ground_bounds(rpcs[0])
    lon = rng.uniform(bounds[0], bounds[1], n_points)
    lat = rng.uniform(bounds[2], bounds[3], n_points)
    h = rng.uniform(0.0, 2500.0, n_points)
    truth = [np.where(_mask(model), t, 0.0) for t in TRUE]
    ids, image, col, row = [], [], [], []
    for k, rpc in enumerate(rpcs):
        c, r = apply_correction(rpc, truth[k], lon, lat, h)
        ids += [f"p{i}" for i in range(n_points)]
        image += [k] * n_points
        col.append(c + rng.normal(0, noise_px, n_points))
        row.append(r + rng.normal(0, noise_px, n_points))
    observations = ImagePoints(ids, image, np.concatenate(col), np.concatenate(row), sigma_px=noise_px)
    control = GroundControl([f"p{i}" for i in range(n_control)], lon[:n_control], lat[:n_control], h[:n_control], sigma_m=0.05)
    return rpcs, observations, control, truth, np.stack([lon, lat, h], 1)


def _mask(model):
    from pushbroom.rpc.correction import correction_mask

    return correction_mask(model)


def ground_error_m(points, truth):
    east, north = metres_per_degree(truth[:, 1], truth[:, 2])
    d = points - truth
    return np.stack([d[:, 0] * east, d[:, 1] * north, d[:, 2]], 1)


@pytest.mark.parametrize("model", ["shift", "affine"])
def test_block_recovers_corrections_and_tie_points(rpc_data, model):
    rpcs, observations, control, truth, ground = stereo_block(rpc_data, model)
    result = adjust_rpc_block(rpcs, observations, control, model=model)
    assert result.converged
    assert 0.6 < result.sigma0 < 1.4
    for k in range(2):
        assert np.all(np.abs(result.corrections[k] - truth[k]) < 4 * result.corrections_sigma[k] + 1e-12)
        assert np.all(np.abs(result.corrections[k] - truth[k]) < 0.3)
    order = np.argsort([int(p[1:]) for p in result.point_ids])
    error = ground_error_m(result.points[order], ground)
    # Pleiades 0.5 m pixels, 0.05 px noise: ground accuracy of a few centimetres to decimetres.
    assert np.sqrt(np.mean(error[:, :2] ** 2)) < 0.1 and np.sqrt(np.mean(error[:, 2] ** 2)) < 0.5
    # The exported RPC00B of each image projects the adjusted ground points like the correction
    # (some points lie a little outside image 2, beyond the export fit's box: 1e-4 px).
    for k in range(2):
        expected = np.stack(apply_correction(rpcs[k], result.corrections[k], *result.points.T))
        got = np.stack(result.rpcs[k].project(*result.points.T))
        assert np.max(np.abs(got - expected)) < 1e-4


def test_schur_complement_equals_full_system(rpc_data):
    rpcs, observations, control, _, _ = stereo_block(rpc_data, "affine", n_points=30)
    reduced = adjust_rpc_block(rpcs, observations, control, model="affine", eliminate_points=True)
    full = adjust_rpc_block(rpcs, observations, control, model="affine", eliminate_points=False)
    np.testing.assert_allclose(reduced.corrections, full.corrections, atol=1e-7)
    np.testing.assert_allclose(reduced.corrections_sigma, full.corrections_sigma, rtol=1e-5)


def test_datum_defect_and_undetermined_points_are_refused(rpc_data):
    rpcs, observations, control, _, _ = stereo_block(rpc_data, "shift")
    with pytest.raises(NotSolvableError, match="datum defect"):
        adjust_rpc_block(rpcs, observations, None, model="shift")
    once = ImagePoints(
        np.r_[observations.point, ["lonely"]], np.r_[observations.image, [0]],
        np.r_[observations.col, [10.0]], np.r_[observations.row, [10.0]], sigma_px=0.05,
    )  # fmt: skip
    with pytest.raises(NotSolvableError, match="lonely"):
        adjust_rpc_block(rpcs, once, control, model="shift")
