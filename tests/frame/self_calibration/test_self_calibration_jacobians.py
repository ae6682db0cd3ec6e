"""Jacobians of every additional-parameter set, and of the residual kind with them, against
central finite differences."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from frame.adjustment.manifolds import PositionRotation
from frame.bundle_residuals import frame_collinearity_ap_kind
from frame.self_calibration import FocalPlaneGeometry, model_for

GEOMETRY = FocalPlaneGeometry(46.08, 82.944)
CASES = [("brown", None), ("gruen", None), ("ebner12", None), ("gruen44", None), ("legendre", 2), ("legendre", 4),
         ("fourier", 1), ("fourier", 2)]


def _model_jacobian_function(model):
    xy, interior = ca.SX.sym("xy", 2), ca.SX.sym("i", 3)
    p, g = ca.SX.sym("p", model.n_parameters), ca.SX.sym("g", 2)
    out = model.correction_sx(xy, interior, p, g)
    return ca.Function("j", [xy, interior, p, g], [ca.jacobian(out, ca.vertcat(xy, interior, p))])


@pytest.mark.parametrize("name,degree", CASES)
def test_set_jacobian_matches_finite_differences(name, degree):
    model = model_for(name, degree)
    rng = np.random.default_rng(7)
    jac = _model_jacobian_function(model)
    for _ in range(5):
        xy = rng.uniform([-46, -83], [46, 83])
        interior = np.array([120.0, *rng.uniform(-0.1, 0.1, 2)])
        params = rng.normal(scale=0.01, size=model.n_parameters)
        analytic = np.array(jac(xy, interior, params, GEOMETRY.as_array()))
        x0 = np.concatenate([xy, interior, params])

        def f(v):
            return model.correction(v[:2], v[2:5], v[5:], GEOMETRY)[0]

        fd = np.empty_like(analytic)
        for k in range(len(x0)):
            h = 1e-4 if k < 5 else 1e-3
            e = np.zeros_like(x0)
            e[k] = h
            fd[:, k] = (f(x0 + e) - f(x0 - e)) / (2 * h)
        scale = np.maximum(np.abs(fd).max(axis=0, keepdims=True), 1e-9)
        assert np.max(np.abs(analytic - fd) / scale) < 1e-6
        # The parameters enter linearly: the parameter Jacobian is the basis, f(p) = J_p p.
        np.testing.assert_allclose(analytic[:, 5:] @ params, f(x0), rtol=1e-10, atol=1e-14)


def test_collinearity_kind_with_two_sets_jacobians_and_value():
    """Mixed block (brown camera, ebner12 camera): tangent Jacobians of every input by central
    differences on the manifold, and the residual = x0 - f U/W - dx - x_measured."""
    brown, ebner = model_for("brown"), model_for("ebner12")
    kind = frame_collinearity_ap_kind((brown, ebner), 12)
    rng = np.random.default_rng(3)
    n = 40
    position = np.column_stack([rng.uniform(-500, 500, (n, 2)), rng.uniform(900, 1100, n)])
    opk = np.column_stack([np.radians(rng.uniform(-5, 5, (n, 2))), rng.uniform(-np.pi, np.pi, n)])
    pose = PositionRotation.from_opk(position, opk)
    interior = np.column_stack([rng.uniform(100, 130, n), rng.uniform(-0.1, 0.1, (n, 2))])
    xy = rng.uniform([-40, -80], [40, 80], (n, 2))
    m = pose[:, 3:12].reshape(-1, 3, 3)
    ray = np.einsum("nji,nj->ni", m, np.column_stack([xy - interior[:, 1:], -interior[:, 0]]))
    point = position + ray * (-position[:, 2:3] / ray[:, 2:3])
    selector = np.zeros((n, 2))
    selector[np.arange(n), rng.integers(0, 2, n)] = 1.0
    ap = rng.normal(scale=0.01, size=(n, 12))
    ap[selector[:, 0] == 1, 5:] = 0.0  # brown cameras use 5 of the 12
    measured = xy + rng.normal(scale=0.005, size=(n, 2))
    data = np.hstack([measured, np.tile(GEOMETRY.as_array(), (n, 1)), selector])
    values = [pose, interior, ap, point]
    residual, jacobians = kind.evaluate(values, data)

    uvw = np.einsum("nij,nj->ni", m, point - position)
    predicted = interior[:, 1:] - interior[:, :1] * uvw[:, :2] / uvw[:, 2:]
    correction = np.where(selector[:, :1] == 1,
                          np.vstack([brown.correction(measured[i], interior[i], ap[i, :5], GEOMETRY) for i in range(n)]),
                          np.vstack([ebner.correction(measured[i], interior[i], ap[i], GEOMETRY) for i in range(n)]))
    np.testing.assert_allclose(residual, predicted - correction - measured, atol=1e-9)

    steps = [[1e-3] * 3 + [1e-6] * 3, [1e-4] * 3, [1e-4] * 12, [1e-3] * 3]
    for i, (manifold, step) in enumerate(zip(kind.manifolds, steps)):
        for k in range(manifold.tangent_dim):
            d = np.zeros((n, manifold.tangent_dim))
            d[:, k] = step[k]
            plus, minus = list(values), list(values)
            plus[i] = manifold.plus(values[i], d)
            minus[i] = manifold.plus(values[i], -d)
            fd = (kind.evaluate(plus, data)[0] - kind.evaluate(minus, data)[0]) / (2 * step[k])
            scale = max(np.abs(fd).max(), 1e-9)
            assert np.abs(jacobians[i][:, :, k] - fd).max() / scale < 1e-6, (i, k)
    # Parameters beyond a brown camera's five do not act on it.
    assert np.all(jacobians[2][selector[:, 0] == 1][:, :, 5:] == 0)
