"""Refinement of one RPC from control points, its export as RPC00B and the bad-input refusals."""

import numpy as np
import pytest
import rasterio
from rasterio.transform import RPCTransformer

from frame.errors import InputError, NotSolvableError
from pushbroom.rpc import RPC
from pushbroom.rpc.correction import apply_correction, corrected_rpc, image_ground_bounds
from pushbroom.rpc.refine import ControlPoints, refine

TRUE = {
    "shift": np.array([3.2, 0.0, 0.0, -1.7, 0.0, 0.0]),
    "shift_drift": np.array([3.2, 0.0, 1.5, -1.7, 0.0, -0.8]),
    "affine": np.array([3.2, 0.6, 1.5, -1.7, -0.4, -0.8]),
}


def control_points(rpc, correction, n=25, noise_px=0.0, seed=5):
    rng = np.random.default_rng(seed)
    bounds = image_ground_bounds(rpc)
    lon = rng.uniform(bounds[0], bounds[1], n)
    lat = rng.uniform(bounds[2], bounds[3], n)
    h = rng.uniform(bounds[4], bounds[5], n)
    col, row = apply_correction(rpc, correction, lon, lat, h)
    col = col + rng.normal(0, noise_px, n) if noise_px else col
    row = row + rng.normal(0, noise_px, n) if noise_px else row
    return ControlPoints(lon, lat, h, col, row, sigma_px=max(noise_px, 0.1))


def gdal_projection(rpc, lon, lat, h):
    with RPCTransformer(rpc.to_rasterio()) as transformer:
        row, col = transformer.rowcol(lon, lat, h, op=lambda v: v)
    return np.stack([np.asarray(col, float), np.asarray(row, float)]) - 0.5


@pytest.mark.parametrize("model", ["shift", "shift_drift", "affine"])
@pytest.mark.parametrize("name", ["rpc_IKONOS.txt", "rpc_PLEIADES.xml"])
def test_refine_recovers_the_correction_and_gdal_uses_the_export(rpc_data, name, model):
    rpc = RPC.from_file(rpc_data / name)
    truth = TRUE[model]
    control = control_points(rpc, truth)
    result = refine(rpc, control, model=model)
    assert result.converged
    np.testing.assert_allclose(result.correction, truth, atol=1e-6)
    assert result.rmse_px < 1e-6
    # GDAL with the exported RPC00B projects like the corrected model, on independent points.
    check = control_points(rpc, truth, n=200, seed=11)
    expected = np.stack([check.col, check.row])
    got = gdal_projection(result.rpc, check.lon, check.lat, check.h)
    assert np.max(np.abs(got - expected)) < max(1e-6, 2 * result.export_error_px)
    assert np.max(np.abs(got - expected)) < 0.01


def test_refined_geotiff_is_used_by_rasterio(rpc_data, tmp_path):
    rpc = RPC.from_file(rpc_data / "rpc_PLEIADES.xml")
    truth = TRUE["affine"]
    result = refine(rpc, control_points(rpc, truth), model="affine")
    path = result.rpc.to_geotiff(tmp_path / "refined.tif", width=64, height=64)
    check = control_points(rpc, truth, n=100, seed=12)
    with rasterio.open(path) as dataset, RPCTransformer(dataset.rpcs) as transformer:
        row, col = transformer.rowcol(check.lon, check.lat, check.h, op=lambda v: v)
    got = np.stack([np.asarray(col, float), np.asarray(row, float)]) - 0.5
    assert np.max(np.abs(got - np.stack([check.col, check.row]))) < 1e-4


def test_noisy_control_gives_plausible_sigmas(rpc_data):
    rpc = RPC.from_file(rpc_data / "rpc_IKONOS.txt")
    truth = TRUE["affine"]
    result = refine(rpc, control_points(rpc, truth, n=40, noise_px=0.3), model="affine")
    assert 0.6 < result.sigma0 < 1.4
    assert np.all(np.abs(result.correction - truth) < 4 * result.correction_sigma + 1e-12)
    assert np.all(result.correction_sigma > 0)
    # The core's statistics of the refinement: 40 points x 2 coordinates, 6 corrections (the
    # ground points are fixed), so r = 74 and the redundancy numbers sum to it.
    stats = result.statistics
    assert stats.redundancy == 2 * 40 - 6 and stats.sigma0 == result.sigma0
    tests = stats.tests["rpc_image_points"]
    assert tests.redundancy.sum() == pytest.approx(74, rel=1e-9)
    assert np.all(np.isfinite(tests.w)) and np.all(tests.mdb > 0)


def test_exact_exports_are_exact(rpc_data):
    """Shift and scale-only corrections change offsets and scales; equal denominators, numerators."""
    rpc = RPC.from_file(rpc_data / "rpc_IKONOS.txt")
    bounds = image_ground_bounds(rpc)
    lon, lat, h = (np.linspace(bounds[2 * i], bounds[2 * i + 1], 50) for i in range(3))
    for correction in ([1.0, 0.3, 0.0, -2.0, 0.0, 0.7], [1.0, 0.3, 0.9, -2.0, -0.4, 0.7]):
        same_denominator = rpc.replace(samp_den=rpc.line_den)
        exported, error = corrected_rpc(same_denominator, correction)
        assert error == 0.0
        np.testing.assert_allclose(np.stack(exported.project(lon, lat, h)), np.stack(apply_correction(same_denominator, correction, lon, lat, h)), atol=1e-8)


def test_too_few_collinear_and_bad_control_are_refused(rpc_data):
    rpc = RPC.from_file(rpc_data / "rpc_IKONOS.txt")
    control = control_points(rpc, TRUE["affine"], n=10)
    two = ControlPoints(control.lon[:2], control.lat[:2], control.h[:2], control.col[:2], control.row[:2])
    with pytest.raises(NotSolvableError, match="model 'affine' needs at least 3 image points, found 2"):
        refine(rpc, two, model="affine")
    with pytest.raises(NotSolvableError, match="'shift' needs at least 1"):
        refine(rpc, np.zeros((0, 5)), model="shift")
    # Collinear in the image: points along one straight image line.
    t = np.linspace(0, 1, 6)
    col, row = 100 + 5000 * t, 200 + 3000 * t
    lon, lat, _ = rpc.localize(col, row, np.full(6, 30.0))
    with pytest.raises(NotSolvableError, match="not collinear"):
        refine(rpc, ControlPoints(lon, lat, np.full(6, 30.0), col, row), model="affine")
    with pytest.raises(NotSolvableError, match="different rows"):
        refine(rpc, ControlPoints(lon, lat, np.full(6, 30.0), col, np.full(6, 200.0)), model="shift_drift")
    nan_control = np.stack([control.lon, control.lat, control.h, control.col, control.row], 1)
    nan_control[3, 4] = np.nan
    with pytest.raises(InputError, match="row: expected finite numbers"):
        refine(rpc, nan_control)
    with pytest.raises(InputError, match="model: expected one of"):
        refine(rpc, control, model="quadratic")
    with pytest.raises(InputError, match=r"expected an \(n, 5\) array"):
        refine(rpc, np.zeros((4, 3)))


@pytest.mark.parametrize("scene", ["20200413_151408", "20200413_151442"])
def test_affine_correction_explains_a_real_bundle_adjustment(rpc_data, scene):
    """Two SkySat RPCs before and after a tie-point bundle adjustment (a small change of the
    camera attitude, RPCs refitted): in image space the change is an affinity to < 0.1 px
    (Grodecki & Dial), which a shift alone does not capture as well."""
    name = f"{scene}_ssc4d2_0011_basic_panchromatic_dn"
    before = RPC.from_file(rpc_data / f"{name}.rpc")
    after = RPC.from_file(rpc_data / f"{name}.rpc_adj")
    bounds = image_ground_bounds(after)
    rng = np.random.default_rng(0)
    lon, lat = rng.uniform(bounds[0], bounds[1], 300), rng.uniform(bounds[2], bounds[3], 300)
    h = rng.uniform(0.0, 300.0, 300)
    col, row = after.project(lon, lat, h)
    shift = refine(before, ControlPoints(lon, lat, h, col, row), model="shift")
    affine = refine(before, ControlPoints(lon, lat, h, col, row), model="affine")
    assert np.abs(affine.residuals_px).max() < 0.1
    assert affine.rmse_px < 0.5 * shift.rmse_px
