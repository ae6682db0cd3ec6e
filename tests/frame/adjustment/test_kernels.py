"""Compiled block kernels against numpy, and the normal equations with and without them."""

from __future__ import annotations

import numpy as np
import pytest

from frame.adjustment import kernels
from frame.adjustment.linear_solvers import factorize
from frame.adjustment.normal_equations import Linearization, NormalEquationStructure, ReducedSystem
from frame.bal import build_bal_problem, simulate_bal

pytestmark = pytest.mark.skipif(not kernels.available(), reason="no C compiler (or PUSHBROOM_NO_CODEGEN set)")

rng = np.random.default_rng(7)


@pytest.mark.parametrize("m, ka, kb", [(2, 6, 6), (2, 6, 3), (3, 3, 1), (1, 5, 2)])
def test_gram_scatter(m, ka, kb):
    A, B = rng.standard_normal((50, m, ka)), rng.standard_normal((50, m, kb))
    index = rng.integers(0, 7, 50)
    out = rng.standard_normal((7, ka, kb))
    expected = out.copy()
    np.add.at(expected, index, -2.0 * np.einsum("nmp,nmq->npq", A, B))
    kernels.gram_scatter(A, B, index, out, sign=-2.0)
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("ka, kb, d", [(6, 6, 3), (6, 3, 3), (3, 3, 2)])
def test_pair_products(ka, kb, d):
    Y, W = rng.standard_normal((20, ka, d)), rng.standard_normal((15, kb, d))
    ia, ib, slot = rng.integers(0, 20, 80), rng.integers(0, 15, 80), rng.integers(0, 9, 80)
    out = np.zeros((9, ka, kb))
    expected = np.zeros_like(out)
    np.add.at(expected, slot, -np.einsum("npd,nqd->npq", Y[ia], W[ib]))
    kernels.pair_products(Y, W, ia, ib, slot, out)
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("transpose", [False, True])
def test_matmul_gather_scatter(transpose):
    A = rng.standard_normal((40, 3, 6) if transpose else (40, 6, 3))
    B = rng.standard_normal((11, 3, 1))
    b_index, out_index = rng.integers(0, 11, 40), rng.integers(0, 5, 40)
    out = np.zeros((5, 6, 1))
    expected = np.zeros_like(out)
    a = A.transpose(0, 2, 1) if transpose else A
    np.add.at(expected, out_index, 0.5 * (a @ B[b_index]))
    kernels.matmul_gather_scatter(A, B, b_index, out, out_index=out_index, sign=0.5, transpose_a=transpose)
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-12)
    direct = np.zeros((40, 6, 1))
    kernels.matmul_gather_scatter(A, B, b_index, direct, transpose_a=transpose)
    np.testing.assert_allclose(direct, a @ B[b_index], rtol=1e-12, atol=1e-12)


def test_scatter_rows_and_shape_check():
    values, index = rng.standard_normal((30, 4)), rng.integers(0, 6, 30)
    out = np.zeros((6, 4))
    kernels.scatter_rows(index, values, out)
    expected = np.zeros((6, 4))
    np.add.at(expected, index, values)
    np.testing.assert_allclose(out, expected, rtol=1e-12)
    with pytest.raises(ValueError, match="C-contiguous float64"):
        kernels.gram_scatter(values[:, None, :], values[:, None, :], index, np.zeros((6, 4, 4), dtype=np.float32))


def test_compiled_and_numpy_paths_agree(monkeypatch):
    """The reduced system and the step with the kernels equal those of the numpy path."""
    _, start = simulate_bal(n_cameras=5, n_points=40, seed=1)
    problem = build_bal_problem(start).problem
    structure = NormalEquationStructure(problem)
    lin = Linearization(structure)

    def run():
        captured = []

        def factor(matrix, check_rank=False):
            captured.append(matrix.toarray())
            return factorize(matrix, backend="scipy")

        dr, (de,), _ = ReducedSystem(structure, lin).solve(1e-3, factor)
        return captured[0], dr, de

    compiled = run()
    monkeypatch.setenv("PUSHBROOM_NO_CODEGEN", "1")
    assert not kernels.available()
    numpy_path = run()
    for a, b in zip(compiled, numpy_path):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-8 * np.max(np.abs(b)))


def test_out_of_range_indices_are_refused_before_writing():
    out = np.zeros((3, 2, 2))
    A = rng.standard_normal((4, 1, 2))
    with pytest.raises(IndexError, match="out of range"):
        kernels.gram_scatter(A, A, np.array([0, 1, 3, 2]), out)
    assert not out.any()
    Y = rng.standard_normal((4, 2, 3))
    with pytest.raises(IndexError):
        kernels.pair_products(Y, Y, np.array([0, 4]), np.array([0, 1]), np.array([0, 1]), out)
    with pytest.raises(IndexError):
        kernels.pair_products(Y, Y, np.array([0, 1]), np.array([0, 1]), np.array([0, -1]), out)
    with pytest.raises(IndexError):
        kernels.matmul_gather_scatter(Y, rng.standard_normal((2, 3, 2)), np.array([0, 1, 2, 0]), np.zeros((4, 2, 2)))
    with pytest.raises(IndexError):
        kernels.scatter_rows(np.array([5]), np.ones((1, 2)), np.zeros((3, 2)))
    assert not out.any()


@pytest.mark.parametrize("rows, columns", [(True, True), (True, False), (False, True)])
def test_scale_rows_columns(rows, columns):
    J = rng.standard_normal((30, 2, 6))
    row_scale = rng.standard_normal((30, 2)) if rows else None
    index = rng.integers(0, 4, 30)
    column_scale = rng.random((4, 6)) if columns else None
    expected = J.copy()
    if rows:
        expected *= row_scale[:, :, None]
    if columns:
        expected *= column_scale[index][:, None, :]
    kernels.scale_rows_columns(J, row_scale, index, column_scale)
    np.testing.assert_allclose(J, expected, rtol=1e-14, atol=0)
    with pytest.raises(IndexError):
        kernels.scale_rows_columns(J, None, np.full(30, 4), np.ones((4, 6)))
    with pytest.raises(ValueError, match="row_scale"):
        kernels.scale_rows_columns(J, np.ones((30, 3)))


def test_matmul_gather_scatter_overwrite_ignores_the_previous_contents():
    A, B = rng.standard_normal((12, 6, 3)), rng.standard_normal((5, 3, 3))
    b_index = rng.integers(0, 5, 12)
    out = np.full((12, 6, 3), np.nan)  # an uninitialised workspace
    kernels.matmul_gather_scatter(A, B, b_index, out, overwrite=True)
    np.testing.assert_allclose(out, A @ B[b_index], rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="overwrite"):
        kernels.matmul_gather_scatter(A, B, b_index, out, out_index=np.arange(12), overwrite=True)



@pytest.mark.parametrize("with_point", [True, False])
def test_group_normal_equations(with_point):
    """The fused pass equals the separate Gram products of every block (numpy reference)."""
    n, m, dims, d = 60, 2, (6, 3, 6), 3
    r = rng.standard_normal((n, m))
    J = [rng.standard_normal((n, m, k)) for k in dims]
    nodes = [rng.integers(0, 5, n) for _ in dims]
    b = [rng.standard_normal((5, k)) for k in dims]
    pairs_ab = [(0, 0), (0, 1), (2, 0), (1, 1), (2, 2)]
    slots = [rng.integers(0, 4, n) for _ in pairs_ab]
    U = [rng.standard_normal((4, dims[a], dims[b_])) for a, b_ in pairs_ab]
    expected_b = [x.copy() for x in b]
    expected_U = [u.copy() for u in U]
    for (a, b_), slot, u in zip(pairs_ab, slots, expected_U):
        np.add.at(u, slot, np.einsum("nmp,nmq->npq", J[a], J[b_]))
    for j, node, x in zip(J, nodes, expected_b):
        np.add.at(x, node, -np.einsum("nmp,nm->np", j, r))
    point = None
    if with_point:
        je = rng.standard_normal((n, m, d))
        pts = rng.integers(0, 7, n)
        V, b_e = rng.standard_normal((7, d, d)), rng.standard_normal((7, d))
        inc = [rng.integers(0, 9, n) for _ in dims]
        W = [rng.standard_normal((9, k, d)) for k in dims]
        exp_V, exp_be, exp_W = V.copy(), b_e.copy(), [w.copy() for w in W]
        np.add.at(exp_V, pts, np.einsum("nmp,nmq->npq", je, je))
        np.add.at(exp_be, pts, -np.einsum("nmp,nm->np", je, r))
        for j, i, w in zip(J, inc, exp_W):
            np.add.at(w, i, np.einsum("nmp,nmq->npq", j, je))
        point = (je, pts, V, b_e, list(zip(inc, W)))
    kernels.group_normal_equations(r, list(zip(J, nodes, b)), [(a, b_, s, u) for (a, b_), s, u in zip(pairs_ab, slots, U)], point)
    for got, want in zip(b + U, expected_b + expected_U):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    if with_point:
        for got, want in zip([V, b_e, *W], [exp_V, exp_be, *exp_W]):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    before = [x.copy() for x in b]
    bad = [nodes[0].copy(), nodes[1], nodes[2]]
    bad[0][3] = 5  # one past the last node
    with pytest.raises(IndexError):
        kernels.group_normal_equations(r, list(zip(J, bad, b)), [], None)
    for got, want in zip(b, before):
        np.testing.assert_array_equal(got, want)  # nothing written
