"""Jacobians of every trajectory model's residual kinds against central finite differences.

For each model the image-observation kind is evaluated at perturbed parameter values (all
inputs are Euclidean: plus(x, d) = x + d) and J[:, k] ~ (r(x + h e_k) - r(x - h e_k)) / 2h.
The numeric pose of each model (used by project/localize) is checked against the symbolic one
through the residual: r = collinearity(pose(t), X) - (x_line, y).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from frame.collinearity import project_to_focal_plane
from pushbroom.linescan.bundle import LINE_GROUP, build_linescan_bundle

MODELS = {
    "polynomial": dict(model="polynomial", degree=3),
    "gnss_imu": dict(model="gnss_imu", position_degree=1, attitude_degree=1),
    "gnss_imu_offset": dict(model="gnss_imu", position_degree=0, attitude_degree=-1),
    "orientation_fixes": dict(model="orientation_fixes", fix_interval=1.5, interpolation_degree=3),
}


def _bundle(sim, settings, rng):
    block = copy.deepcopy(sim.block)
    for key, value in settings.items():
        setattr(block.trajectory, key, value)
    bundle = build_linescan_bundle(block)
    # Non-trivial parameter values: every block away from zero (corrections of realistic size).
    for name, pset in bundle.problem.parameter_sets.items():
        if name == "points":
            continue
        scale = 1e-3 if name != "trajectory_polynomial" else 1e-4
        pset.values = pset.values + rng.normal(scale=scale, size=pset.values.shape) * pset.free
    return bundle


def _fd_jacobians(kind, values, data, steps):
    out = []
    for i, step in enumerate(steps):
        columns = []
        for k in range(values[i].shape[1]):
            plus = [v.copy() for v in values]
            minus = [v.copy() for v in values]
            plus[i][:, k] += step
            minus[i][:, k] -= step
            columns.append((kind.evaluate(plus, data)[0] - kind.evaluate(minus, data)[0]) / (2 * step))
        out.append(np.stack(columns, axis=2))
    return out


def _check_group(problem, group, steps, rtol=2e-6):
    values = [problem.parameter_sets[name].values[index] for name, index in zip(group.parameter_sets, group.indices)]
    _, jacobians = group.kind.evaluate(values, group.data)
    reference = _fd_jacobians(group.kind, values, group.data, steps)
    for i, (j, fd) in enumerate(zip(jacobians, reference)):
        entry = np.abs(fd).max(axis=0, keepdims=True)
        row = entry.max(axis=2, keepdims=True)
        scale = np.maximum(entry, 1e-3 * row)
        error = np.abs(j - fd) / np.where(scale > 0, scale, 1.0)
        assert error.max() < rtol, f"{group.name} input {i} ({group.parameter_sets[i]}): relative error {error.max():.2e}"
    return jacobians


def _steps(names):
    step = {"points": 1e-3}
    return [step.get(n, 1e-4) for n in names]


@pytest.mark.parametrize("name", sorted(MODELS))
def test_image_observation_jacobians_match_finite_differences(small_sim, rng, name):
    bundle = _bundle(small_sim, MODELS[name], rng)
    group = bundle.problem.group(LINE_GROUP)
    jacobians = _check_group(bundle.problem, group, _steps(group.parameter_sets))
    # Every trajectory input really enters the residual.
    for i, set_name in enumerate(group.parameter_sets):
        assert np.abs(jacobians[i]).max() > 0, set_name


@pytest.mark.parametrize("name", sorted(MODELS))
def test_numeric_pose_equals_the_symbolic_pose(small_sim, rng, name):
    """The residual of the kind equals the numpy collinearity with model.pose(t) (project/localize)."""
    bundle = _bundle(small_sim, MODELS[name], rng)
    problem = bundle.problem
    group = problem.group(LINE_GROUP)
    values = [problem.parameter_sets[n].values[i] for n, i in zip(group.parameter_sets, group.indices)]
    residual, _ = group.kind.evaluate(values, group.data)
    obs = bundle.line_obs
    xyz = problem.parameter_sets["points"].values[obs["point"]]
    predicted = np.empty((len(xyz), 2))
    for s in np.unique(obs["strip"]):
        sel = obs["strip"] == s
        position, rotation = bundle.model.pose(int(s), obs["time"][sel])
        predicted[sel] = project_to_focal_plane(xyz[sel], position, rotation, 62.5).xy_mm
    measured = group.data[:, -2:]
    np.testing.assert_allclose(residual, predicted - measured, atol=1e-9)


@pytest.mark.parametrize("name", ["polynomial", "orientation_fixes"])
def test_model_observation_groups_jacobians(small_sim, rng, name):
    """GNSS/IMU samples of the polynomial model, fix observations and smoothness constraints."""
    bundle = _bundle(small_sim, MODELS[name], rng)
    groups = [g for g in bundle.problem.residual_groups if g.name in ("trajectory_samples", "fix_smoothness",
                                                                        "fix_observations")]
    assert groups
    for group in groups:
        _check_group(bundle.problem, group, [1e-6] * len(group.parameter_sets))


def test_polynomial_samples_wrap_kappa_across_180_degrees(small_sim, rng):
    """Strip 2 flies towards -X (kappa about 180 deg): its sample residuals stay small, no 2 pi jumps."""
    bundle = _bundle(small_sim, MODELS["polynomial"], rng)
    group = bundle.problem.group("trajectory_samples")
    values = [bundle.problem.parameter_sets[n].values[i] for n, i in zip(group.parameter_sets, group.indices)]
    residual, _ = group.kind.evaluate(values, group.data)
    assert np.abs(residual[:, 3:6]).max() < np.radians(2.0)
    assert np.any(np.abs(group.data[:, 6]) > np.radians(179.0))  # observed kappa near +-180 deg
