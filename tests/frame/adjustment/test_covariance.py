"""Whitening, cofactors and redundancy numbers of the core against dense algebra, compiled and numpy paths.

Reference: the whole whitened Jacobian J of the linearization (conftest.dense_system), Q = N^-1
over the free coordinates, and r_i = 1 - (J Q J^T)_ii for every residual component.
"""

from __future__ import annotations

import numpy as np
import pytest

from frame.adjustment import kernels
from frame.adjustment.covariance import cofactors
from frame.adjustment.linear_solvers import available_backends
from frame.adjustment.normal_equations import Linearization, NormalEquationStructure
from frame.adjustment.reliability import redundancy_numbers

from .test_normal_equations import CASES, _problem

PATHS = [
    pytest.param("compiled", marks=pytest.mark.skipif(not kernels.available(), reason="no C compiler")),
    "numpy",
]


@pytest.mark.parametrize("backend", available_backends())
@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("case", CASES)
def test_cofactors_and_redundancy_numbers_equal_the_dense_inverse(case, path, backend, small_bundle, dense,
                                                                  monkeypatch):
    if path == "numpy":
        monkeypatch.setenv("PUSHBROOM_NO_CODEGEN", "1")
        assert not kernels.available()
    problem = _problem(case, small_bundle, dense)
    structure = NormalEquationStructure(problem)
    lin = Linearization(structure)
    ref = dense.system(structure, lin)
    q_dense = dense.inverse(ref)
    q = cofactors(structure, lin, backend)
    n_r = structure.n_reduced
    scale = np.abs(q_dense).max()
    index = np.arange(n_r)
    np.testing.assert_allclose(q.reduced_submatrix(index), q_dense[:n_r, :n_r], rtol=0, atol=1e-9 * scale)
    for (sa, sb), blocks in q.reduced_slots.items():  # the blocks of S, read by the statistics
        n_b = len(structure.reduced_sets[sb])
        table = structure.slot_tables[(sa, sb)]
        expected = q.reduced_block(sa, table // n_b, sb, table % n_b)
        np.testing.assert_array_equal(blocks, expected)
        ka, kb = blocks.shape[1:]
        rows = structure.node_offsets(sa, table // n_b)[:, None] + np.arange(ka)
        cols = structure.node_offsets(sb, table % n_b)[:, None] + np.arange(kb)
        np.testing.assert_allclose(blocks, q_dense[rows[:, :, None], cols[:, None, :]], rtol=0, atol=1e-9 * scale)
    for e, eliminated in enumerate(structure.eliminated_sets):  # every eliminated set: its blocks and cross terms
        d = eliminated.dim
        point_cols = ref.eliminated_offsets[e] + np.arange(eliminated.size)[:, None] * d + np.arange(d)
        expected_pp = q_dense[point_cols[:, :, None], point_cols[:, None, :]]
        np.testing.assert_allclose(q.eliminated_blocks[e], expected_pp, rtol=0, atol=1e-9 * scale)
        for sa, (points, nodes) in enumerate(eliminated.incidences):
            k = structure.reduced_sets[sa].tangent_dim
            rows = structure.node_offsets(sa, nodes)[:, None] + np.arange(k)
            expected = q_dense[rows[:, :, None], point_cols[points][:, None, :]]
            np.testing.assert_allclose(q.cross_incidence[e][sa], expected, rtol=0, atol=1e-9 * scale)

    projected = np.einsum("ij,jk,ik->i", ref.J, q_dense, ref.J)
    for g, group in enumerate(problem.residual_groups):
        r = redundancy_numbers(structure, lin, q, g)
        expected = np.clip(1.0 - projected[ref.group_rows[g]].reshape(r.shape), 0.0, 1.0)
        expected = np.where(group.active[:, None], expected, 0.0)
        np.testing.assert_allclose(r, expected, rtol=0, atol=1e-9)
    image = [g for g, group in enumerate(problem.residual_groups) if group.name.startswith("image_points")][0]
    r = redundancy_numbers(structure, lin, q, image)
    assert 0.05 < r.mean() < 0.95  # the test looks at non-trivial redundancy numbers


@pytest.mark.skipif(not kernels.available(), reason="no C compiler")
def test_quadratic_rows_and_strided_block_matmul_against_numpy():
    rng = np.random.default_rng(3)
    n, m, ka, kb, N = 25, 2, 6, 3, 20
    A, B = rng.standard_normal((n, m, ka)), rng.standard_normal((n, m, kb))
    Q = rng.standard_normal((N, N))
    a, b = rng.integers(0, N - ka + 1, n), rng.integers(0, N - kb + 1, n)
    out = rng.standard_normal((n, m))
    blocks = Q[(a[:, None] + np.arange(ka))[:, :, None], (b[:, None] + np.arange(kb))[:, None, :]]
    expected = out + 0.5 * np.einsum("nmi,nij,nmj->nm", A, blocks, B)
    kernels.quadratic_rows(A, B, Q, a * N + b, N, out, 0.5)
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-12)
    with pytest.raises(IndexError):
        kernels.quadratic_rows(A, B, Q, np.full(n, N * N - 2), N, out)

    Y = rng.standard_normal((7, kb, 3))
    y_index, out_index = rng.integers(0, 7, n), rng.integers(0, 4, n)
    acc = np.zeros((4, ka, 3))
    expected = np.zeros_like(acc)
    blocks = Q[(a[:, None] + np.arange(ka))[:, :, None], (b[:, None] + np.arange(kb))[:, None, :]]
    np.add.at(expected, out_index, -(blocks @ Y[y_index]))
    kernels.strided_block_matmul(Q, a * N + b, N, ka, Y, y_index, acc, out_index, sign=-1.0)
    np.testing.assert_allclose(acc, expected, rtol=1e-12, atol=1e-12)
    with pytest.raises(IndexError):
        kernels.strided_block_matmul(Q, a * N + b, N, ka, Y, np.full(n, 7), acc, out_index)


@pytest.mark.parametrize("path", ["compiled", "numpy"])
@pytest.mark.parametrize("robust", [False, True])
def test_linearization_whitens_and_masks_the_jacobians(small_bundle, dense, robust, path, monkeypatch):
    """Whitened J = J_raw * sqrt(p) / sigma per row, fixed tangent columns zeroed, inactive rows zero."""
    if path == "numpy":
        monkeypatch.setenv("PUSHBROOM_NO_CODEGEN", "1")
    elif not kernels.available():
        pytest.skip("no C compiler")
    rng = np.random.default_rng(5)
    problem = dense.fix_some_coordinates(small_bundle.problem)
    group_index = [g for g, group in enumerate(problem.residual_groups) if group.name == "image_points"][0]
    problem.residual_groups[group_index].active[[2, 5]] = False
    structure = NormalEquationStructure(problem)
    weights = None
    if robust:
        weights = [None] * len(problem.residual_groups)
        weights[group_index] = rng.uniform(0.2, 1.0, len(problem.residual_groups[group_index]))  # per observation
    lin = Linearization(structure, weights)
    for g, group in enumerate(problem.residual_groups):
        values = [problem.parameter_sets[name].values for name in group.parameter_sets]
        raw, jac = group.kind.evaluate(values, group.data, rows=group.indices)
        scale = group.active[:, None] / group.sigma
        if weights is not None and weights[g] is not None:
            scale = scale * np.sqrt(weights[g])[:, None]
        np.testing.assert_allclose(lin.residuals[g], raw * scale, rtol=1e-14, atol=0)
        for name, index, j, whitened in zip(group.parameter_sets, group.indices, jac, lin.jacobians[g]):
            free = problem.parameter_sets[name].free
            expected = j * scale[:, :, None] * free[index][:, None, :]
            assert whitened.flags.c_contiguous
            np.testing.assert_allclose(whitened, expected, rtol=1e-14, atol=0)
    assert not lin.jacobians[group_index][0][[2, 5]].any()


def test_a_recycled_linearization_equals_a_fresh_one(small_bundle):
    """``recycle=``: the arrays of a dead linearization are overwritten with the new values."""
    problem = small_bundle.problem
    structure = NormalEquationStructure(problem)
    old = Linearization(structure)
    old_jacobians = [list(j) for j in old.jacobians]
    eo = problem.parameter_sets["eo"]
    eo.values = eo.values.copy()
    eo.values[:, 0:3] += 0.05  # move the perspective centres: new residuals and Jacobians
    fresh = Linearization(structure)
    recycled = Linearization(structure, recycle=old)
    for g in range(len(problem.residual_groups)):
        np.testing.assert_array_equal(recycled.residuals[g], fresh.residuals[g])
        for a, b, before in zip(recycled.jacobians[g], fresh.jacobians[g], old_jacobians[g]):
            np.testing.assert_array_equal(a, b)
            if kernels.available():
                assert a is before  # the memory of the old linearization was reused
    again = Linearization(structure, recycle=old)  # handed over once only
    assert all(a is not b for a, b in zip(again.jacobians[0], recycled.jacobians[0]))


def test_a_recycled_reduced_system_equals_a_fresh_one(small_bundle, dense):
    """``recycle=``: the zeroed arrays of a dead system give exactly the normal equations of a new one."""
    from frame.adjustment.linear_solvers import factorize
    from frame.adjustment.normal_equations import ReducedSystem

    problem = dense.fix_some_coordinates(small_bundle.problem)
    structure = NormalEquationStructure(problem)
    old = ReducedSystem(structure, Linearization(structure))
    w_before = old.w_incidence[0][structure.set_index["eo"]]
    problem.parameter_sets["points"].values = problem.parameter_sets["points"].values + 0.3
    lin = Linearization(structure)
    fresh = ReducedSystem(structure, lin)
    recycled = ReducedSystem(structure, lin, recycle=old)
    assert recycled.w_incidence[0][structure.set_index["eo"]] is w_before
    for a, b in zip([*recycled.V, *recycled.b_e, recycled.b_r, *recycled.w_incidence[0]],
                    [*fresh.V, *fresh.b_e, fresh.b_r, *fresh.w_incidence[0]]):
        np.testing.assert_array_equal(a, b)
    solver = lambda m, check_rank=False: factorize(m, backend="scipy")  # noqa: E731
    (dr_a, (de_a,), _), (dr_b, (de_b,), _) = recycled.solve(1e-3, solver), fresh.solve(1e-3, solver)
    for a, b in ((dr_a, dr_b), (de_a, de_b)):
        np.testing.assert_array_equal(a, b)
    assert old.w_incidence is None  # handed over
