"""Tangent Jacobians of every residual kind against central finite differences on the manifold.

The core differentiates each residual with respect to a tangent increment d at d = 0 of
plus(x, d).  The reference here is the numeric residual evaluated at manifold.plus(x, +-h e_k)
(the exact update the solver applies):  J[:, k] ~ (r(plus(x, h e_k)) - r(plus(x, -h e_k))) / 2h.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from frame.adjustment.manifolds import Euclidean, PositionRotation
from frame.adjustment.priors import euclidean_prior_kind, pose_prior_kind
from frame.bundle_residuals import frame_collinearity_kind
from frame.rotation import rotation_from_rotvec, rotation_matrix
from helpers.kind_jacobians import assert_jacobians_match

#: Finite-difference steps per kind of tangent coordinate.
H_POSITION_M = 1e-3
H_ROTATION_RAD = 1e-5
H_INTERIOR_MM = 1e-4


def random_frame_configuration(rng, n):
    """Camera ~1000 m above its points, omega and phi up to 10 deg, any kappa, f 50-150 mm.

    Points are back-projected from image coordinates within +-70 mm, so every one lies in front
    of the camera inside a realistic field of view.
    """
    position = np.column_stack(
        [rng.uniform(-5e3, 5e3, n), rng.uniform(-5e3, 5e3, n), rng.uniform(900.0, 1200.0, n)]
    )
    opk = np.column_stack(
        [np.radians(rng.uniform(-10, 10, n)), np.radians(rng.uniform(-10, 10, n)), rng.uniform(-np.pi, np.pi, n)]
    )
    pose = PositionRotation.from_opk(position, opk)
    interior = np.column_stack([rng.uniform(50, 150, n), rng.uniform(-0.2, 0.2, n), rng.uniform(-0.2, 0.2, n)])
    xy = rng.uniform(-70, 70, (n, 2))
    m = pose[:, 3:12].reshape(-1, 3, 3)
    ray_image = np.column_stack([xy - interior[:, 1:3], -interior[:, 0]])
    ray_object = np.einsum("nji,nj->ni", m, ray_image)  # M^T ray
    depth = rng.uniform(900.0, 1100.0, n) + position[:, 2] - 1000.0  # ground height about 0 +- 100 m
    point = position + ray_object * (-depth / ray_object[:, 2])[:, None]
    measured = xy + rng.normal(scale=0.01, size=(n, 2))
    return pose, interior, point, measured


def test_frame_collinearity_jacobians(rng):
    kind = frame_collinearity_kind()
    pose, interior, point, measured = random_frame_configuration(rng, 200)
    assert np.all(np.abs(point[:, 2]) < 400)  # the camera is about 1000 m above its points
    steps = [
        [H_POSITION_M] * 3 + [H_ROTATION_RAD] * 3,
        [H_INTERIOR_MM] * 3,
        [H_POSITION_M] * 3,
    ]
    assert_jacobians_match(kind, [pose, interior, point], measured, steps)


def test_frame_collinearity_residual_is_predicted_minus_measured(rng):
    """r = (x0 - f U/W, y0 - f V/W) - measured, with (U, V, W) = M (X - X_c)."""
    kind = frame_collinearity_kind()
    pose, interior, point, measured = random_frame_configuration(rng, 20)
    residual, _ = kind.evaluate([pose, interior, point], measured)
    m = pose[:, 3:12].reshape(-1, 3, 3)
    uvw = np.einsum("nij,nj->ni", m, point - pose[:, 0:3])
    predicted = interior[:, 1:3] - interior[:, :1] * uvw[:, 0:2] / uvw[:, 2:3]
    np.testing.assert_allclose(residual, predicted - measured, rtol=0, atol=1e-9)
    assert np.all(uvw[:, 2] < 0)  # in front of the camera (looking along -z)


def _pose_prior_case(rng, n, kappa):
    position = rng.uniform(-1e3, 1e3, (n, 3)) + [0, 0, 1000.0]
    opk = np.column_stack([np.radians(rng.uniform(-10, 10, n)), np.radians(rng.uniform(-10, 10, n)), kappa])
    observed_position = position + rng.normal(scale=0.05, size=(n, 3))
    observed_opk = opk + np.radians(rng.normal(scale=0.01, size=(n, 3)))
    return PositionRotation.from_opk(position, opk), np.hstack([observed_position, observed_opk])


@pytest.mark.parametrize("where", ["any_kappa", "kappa_near_plus_180", "kappa_near_minus_180"])
def test_pose_prior_jacobians(rng, where):
    n = 100
    kind = pose_prior_kind()
    if where == "any_kappa":
        pose, data = _pose_prior_case(rng, n, rng.uniform(-np.pi, np.pi, n))
    else:
        sign = 1.0 if where == "kappa_near_plus_180" else -1.0
        # kappa within 0.05 deg of +-180 deg: steps of the finite differences cross the wrap.
        pose, data = _pose_prior_case(rng, n, sign * (np.pi - np.radians(rng.uniform(1e-4, 0.05, n))))
    steps = [[H_POSITION_M] * 3 + [H_ROTATION_RAD] * 3]
    assert_jacobians_match(kind, [pose], data, steps)


def test_pose_prior_wraps_observed_angles_across_180_degrees(rng):
    """Stored kappa just below +180 deg, observed kappa just above -180 deg: a small residual."""
    n = 50
    kappa = np.pi - np.radians(rng.uniform(0.001, 0.1, n))
    pose, data = _pose_prior_case(rng, n, kappa)
    data[: n // 2, 5] = -np.pi + np.radians(rng.uniform(0.001, 0.1, n // 2))  # across the wrap
    data[n // 2 :, 5] = np.pi - np.radians(0.2)  # same side, for contrast
    residual, jacobians = pose_prior_kind().evaluate([pose], data)
    # kappa - kappa_obs wrapped to (-pi, pi]: never the 359.8 deg of the unwrapped difference.
    expected = np.angle(np.exp(1j * (kappa - data[:, 5])))
    np.testing.assert_allclose(residual[:, 5], expected, rtol=0, atol=1e-12)
    assert np.all(np.abs(residual[:, 5]) < np.radians(0.21))
    steps = [[H_POSITION_M] * 3 + [H_ROTATION_RAD] * 3]
    assert_jacobians_match(pose_prior_kind(), [pose], data, steps)
    # Position rows: identity on the position increment, nothing on the rotation.
    np.testing.assert_allclose(jacobians[0][:, 0:3, 0:3], np.broadcast_to(np.eye(3), (n, 3, 3)), atol=1e-15)
    np.testing.assert_array_equal(jacobians[0][:, 0:3, 3:6], 0.0)
    np.testing.assert_array_equal(jacobians[0][:, 3:6, 0:3], 0.0)


def test_pose_prior_residual_at_the_observed_values_is_zero(rng):
    n = 30
    pose, data = _pose_prior_case(rng, n, rng.uniform(-np.pi, np.pi, n))
    position, opk = PositionRotation.to_opk(pose)
    residual, _ = pose_prior_kind().evaluate([pose], np.hstack([position, opk]))
    np.testing.assert_allclose(residual, 0.0, atol=1e-12)
    # and r = x - x_obs for a known offset
    shifted = np.hstack([position - [0.1, -0.2, 0.3], opk - np.radians([0.01, 0.02, -0.03])])
    residual, _ = pose_prior_kind().evaluate([pose], shifted)
    np.testing.assert_allclose(residual, np.tile([0.1, -0.2, 0.3, *np.radians([0.01, 0.02, -0.03])], (n, 1)), atol=1e-10)


def test_euclidean_prior_jacobian_and_residual(rng):
    kind = euclidean_prior_kind(3)
    x = rng.uniform(-1e3, 1e3, (40, 3))
    observed = x + rng.normal(size=(40, 3))
    residual, jacobians = kind.evaluate([x], observed)
    np.testing.assert_allclose(residual, x - observed, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(jacobians[0], np.broadcast_to(np.eye(3), (40, 3, 3)))
    assert_jacobians_match(kind, [x], observed, [[1e-3] * 3])


# --- the manifold of the exterior orientation ------------------------------------------------


def _random_poses(rng, n):
    position = rng.uniform(-1e4, 1e4, (n, 3))
    opk = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-np.pi, np.pi, n)])
    return position, opk


def test_pose_plus_is_the_left_rotation_vector_update(rng):
    n = 100
    x = PositionRotation.from_opk(*_random_poses(rng, n))
    d = np.hstack([rng.normal(scale=10.0, size=(n, 3)), rng.normal(scale=0.5, size=(n, 3))])
    out = PositionRotation().plus(x, d)
    np.testing.assert_allclose(out[:, 0:3], x[:, 0:3] + d[:, 0:3], rtol=0, atol=1e-12)
    m = x[:, 3:12].reshape(-1, 3, 3)
    expected = rotation_from_rotvec(d[:, 3:6]) @ m
    np.testing.assert_allclose(out[:, 3:12].reshape(-1, 3, 3), expected, rtol=0, atol=1e-14)
    # Independent: scipy's rotation vector exponential.
    np.testing.assert_allclose(
        out[:, 3:12].reshape(-1, 3, 3), Rotation.from_rotvec(d[:, 3:6]).as_matrix() @ m, rtol=0, atol=1e-13
    )
    # Still a rotation, and the input is untouched.
    r = out[:, 3:12].reshape(-1, 3, 3)
    np.testing.assert_allclose(r @ r.transpose(0, 2, 1), np.broadcast_to(np.eye(3), r.shape), atol=1e-13)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-13)
    assert not np.shares_memory(out, x)


def test_symbolic_and_numeric_plus_agree_to_first_order(rng):
    """plus_sx (differentiated by the core) and plus (applied by the solver) are the same update."""
    manifold = PositionRotation()
    xs, ds = ca.SX.sym("x", 12), ca.SX.sym("d", 6)
    plus_sx = ca.Function("plus", [xs, ds], [manifold.plus_sx(xs, ds)])
    derivative_sx = ca.Function("dplus", [xs], [ca.substitute(ca.jacobian(manifold.plus_sx(xs, ds), ds), ds, ca.DM.zeros(6))])
    x = PositionRotation.from_opk(*_random_poses(rng, 10))
    for row in x:
        np.testing.assert_allclose(np.asarray(plus_sx(row, np.zeros(6))).ravel(), row, atol=1e-15)
        symbolic = np.asarray(derivative_sx(row))
        numeric = np.empty((12, 6))
        for k in range(6):
            d = np.zeros((1, 6))
            h = H_POSITION_M if k < 3 else H_ROTATION_RAD
            d[0, k] = h
            numeric[:, k] = (manifold.plus(row[None], d) - manifold.plus(row[None], -d))[0] / (2 * h)
        np.testing.assert_allclose(symbolic, numeric, rtol=0, atol=1e-9)


def test_from_opk_and_to_opk_round_trip(rng):
    n = 500
    position, opk = _random_poses(rng, n)
    ambient = PositionRotation.from_opk(position, opk)
    assert ambient.shape == (n, 12)
    np.testing.assert_array_equal(ambient[:, 0:3], position)
    np.testing.assert_allclose(ambient[:, 3:12].reshape(-1, 3, 3), rotation_matrix(*opk.T), atol=0)
    # Independent convention check: M = (R_x(omega) R_y(phi) R_z(kappa))^T.
    np.testing.assert_allclose(
        ambient[:, 3:12].reshape(-1, 3, 3), Rotation.from_euler("XYZ", opk).as_matrix().transpose(0, 2, 1), atol=1e-14
    )
    back_position, back_opk = PositionRotation.to_opk(ambient)
    np.testing.assert_array_equal(back_position, position)
    np.testing.assert_allclose(np.angle(np.exp(1j * (back_opk - opk))), 0.0, atol=1e-12)
    # and from any rotation: ambient -> opk -> ambient
    m = Rotation.random(n, random_state=7).as_matrix()
    ambient = np.hstack([position, m.reshape(-1, 9)])
    again = PositionRotation.from_opk(*PositionRotation.to_opk(ambient))
    np.testing.assert_allclose(again, ambient, rtol=0, atol=1e-12)
    # a single pose as flat arrays
    assert PositionRotation.from_opk([1.0, 2.0, 3.0], [0.1, 0.2, 0.3]).shape == (1, 12)


def test_euclidean_plus():
    x = np.arange(6.0).reshape(2, 3)
    np.testing.assert_array_equal(Euclidean(3).plus(x, np.ones((2, 3))), x + 1)
