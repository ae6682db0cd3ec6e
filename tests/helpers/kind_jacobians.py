"""Tangent Jacobians of a residual kind against central finite differences on its manifolds.

The core differentiates each residual with respect to a tangent increment d at d = 0 of
plus(x, d).  The reference here is the numeric residual evaluated at manifold.plus(x, +-h e_k)
(the exact update the solver applies):  J[:, k] ~ (r(plus(x, h e_k)) - r(plus(x, -h e_k))) / 2h.
"""

from __future__ import annotations

import numpy as np


def finite_difference_jacobians(kind, values, data, steps, constants=()):
    """Central differences of the residual on the manifold of every input: [(n, m, k_i)].

    ``constants``: the rows of the kind's constant sets, one per observation (none by default).
    """
    out = []
    for i, (manifold, step) in enumerate(zip(kind.manifolds, steps)):
        n = len(values[i])
        columns = []
        for k in range(manifold.tangent_dim):
            d = np.zeros((n, manifold.tangent_dim))
            d[:, k] = step[k]
            plus = list(values)
            minus = list(values)
            plus[i] = manifold.plus(values[i], d)
            minus[i] = manifold.plus(values[i], -d)
            r_plus, _ = kind.evaluate(plus, data, constants=constants)
            r_minus, _ = kind.evaluate(minus, data, constants=constants)
            columns.append((r_plus - r_minus) / (2.0 * step[k]))
        out.append(np.stack(columns, axis=2))
    return out


def assert_jacobians_match(kind, values, data, steps, rtol=1e-6, constants=()):
    _, jacobians = kind.evaluate(values, data, constants=constants)
    reference = finite_difference_jacobians(kind, values, data, steps, constants)
    assert len(jacobians) == len(kind.manifolds)
    for i, (j, fd) in enumerate(zip(jacobians, reference)):
        assert j.shape == fd.shape == (len(values[0]), kind.n_residual, kind.manifolds[i].tangent_dim)
        # Relative to the magnitude of each Jacobian entry (row, column) over all observations,
        # so that the small position derivatives are not judged against the large angular ones,
        # floored at 1e-3 of the row's largest entry (roundoff of the differences).
        entry = np.abs(fd).max(axis=0, keepdims=True)
        row = entry.max(axis=2, keepdims=True)
        structural_zero = entry == 0.0
        assert not np.all(structural_zero), f"input {i}: the residual does not depend on this input"
        np.testing.assert_allclose(j[np.broadcast_to(structural_zero, j.shape)], 0.0, atol=1e-12)
        scale = np.maximum(entry, 1e-3 * row)
        error = np.abs(j - fd) / np.where(scale > 0, scale, 1.0)
        worst = np.unravel_index(np.argmax(error), error.shape)
        assert error.max() < rtol, f"input {i}: relative error {error.max():.2e} at (obs, row, col) {worst}"
