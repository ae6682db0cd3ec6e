"""The BAL camera residual kind: values against an independent projection, Jacobians against
finite differences, and the pose mapping BAL <-> exterior orientation."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from frame.adjustment.manifolds import Euclidean, PositionRotation
from frame.bal import bal_projection_kind, simulate_bal
from frame.bal.problem import bal_from_pose, pose_from_bal


def _independent_projection(camera, point):
    """BAL formula with scipy's rotation vector: P = R X + t, p = -P[:2]/P[2], f r(p) p."""
    P = Rotation.from_rotvec(camera[0:3]).apply(point) + camera[3:6]
    p = -P[:2] / P[2]
    p2 = p @ p
    return camera[6] * (1 + camera[7] * p2 + camera[8] * p2 * p2) * p


def _inputs(seed=5):
    truth, _ = simulate_bal(n_cameras=4, n_points=6, seed=seed)
    rng = np.random.default_rng(seed)
    cameras = truth.cameras.copy()
    cameras[:, 7:9] = [0.3, -0.1] + 0.05 * rng.standard_normal((len(cameras), 2))
    pose = pose_from_bal(cameras)[truth.camera_index]
    intrinsics = cameras[truth.camera_index, 6:9]
    points = truth.points[truth.point_index]
    return cameras, truth, pose, intrinsics, points


def test_residual_matches_independent_projection():
    cameras, truth, pose, intrinsics, points = _inputs()
    kind = bal_projection_kind()
    measured = np.random.default_rng(1).normal(0, 50, (len(points), 2))
    residual, _ = kind.evaluate([pose, intrinsics, points], measured)
    expected = np.array(
        [_independent_projection(cameras[c], truth.points[p]) for c, p in zip(truth.camera_index, truth.point_index)]
    ) - measured
    np.testing.assert_allclose(residual, expected, rtol=1e-12, atol=1e-9)


def test_pose_mapping_round_trip():
    cameras, *_ = _inputs()
    pose = pose_from_bal(cameras)
    np.testing.assert_allclose(bal_from_pose(pose, cameras[:, 6:9]), cameras, atol=1e-12)
    # X_c = -R^T t is the perspective centre: it projects to P = 0.
    rotation = Rotation.from_rotvec(cameras[:, 0:3])
    np.testing.assert_allclose(rotation.apply(pose[:, 0:3]) + cameras[:, 3:6], 0.0, atol=1e-12)


def test_jacobians_against_finite_differences():
    _, _, pose, intrinsics, points = _inputs(seed=9)
    kind = bal_projection_kind()
    data = np.zeros((len(points), 2))
    values = [pose, intrinsics, points]
    _, jacobians = kind.evaluate(values, data)
    manifolds = [PositionRotation(), Euclidean(3), Euclidean(3)]
    for position, manifold in enumerate(manifolds):
        for k in range(manifold.tangent_dim):
            step = np.zeros((len(points), manifold.tangent_dim))
            h = 1e-6 * (1.0 if position != 1 or k == 0 else 1e-2)
            step[:, k] = h
            plus = [v.copy() for v in values]
            minus = [v.copy() for v in values]
            plus[position] = manifold.plus(values[position], step)
            minus[position] = manifold.plus(values[position], -step)
            numeric = (kind.evaluate(plus, data)[0] - kind.evaluate(minus, data)[0]) / (2 * h)
            scale = np.max(np.abs(numeric)) + 1.0
            np.testing.assert_allclose(jacobians[position][:, :, k], numeric, atol=1e-6 * scale)
