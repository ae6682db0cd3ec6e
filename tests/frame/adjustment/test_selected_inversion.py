"""Selected inversion (Takahashi's recurrence on the factor's pattern) against numpy.linalg.inv."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from frame.adjustment.linear_solvers import available_backends, cholesky_factor
from frame.adjustment.normal_equations import Linearization, NormalEquationStructure, ReducedSystem
from frame.adjustment.selected_inversion import SelectedInverse, closed_pattern, selected_inverse, supernodes
from frame.errors import NotSolvableError

from .conftest import SMALL_BLOCK


def _block_spd(side, k, seed):
    """A sparse symmetric positive definite matrix of k x k blocks on a side x side grid of nodes.

    Each node is coupled to its neighbours within one step (diagonals too), like the images of a
    block with forward and side overlap: the shape of a reduced camera system.
    """
    rng = np.random.default_rng(seed)
    i, j = np.divmod(np.arange(side * side), side)
    near = (np.abs(i[:, None] - i[None, :]) <= 1) & (np.abs(j[:, None] - j[None, :]) <= 1)
    blocks = sp.kron(sp.csr_matrix(near.astype(float)), np.ones((k, k)), format="csr")
    values = sp.csr_matrix((rng.standard_normal(blocks.nnz), blocks.indices, blocks.indptr), shape=blocks.shape)
    a = values @ values.T + 0.5 * sp.identity(blocks.shape[0])
    a.data[np.abs(a.data) < 1e-300] = 0.0
    return a.tocsr()


@pytest.mark.parametrize("backend", available_backends())
@pytest.mark.parametrize("seed", [0, 1])
def test_entries_on_and_off_the_pattern_equal_the_dense_inverse(backend, seed):
    a = _block_spd(9, 6, seed)
    inverse = np.linalg.inv(a.toarray())
    z = selected_inverse(a, backend)
    coo = a.tocoo()
    scale = np.abs(inverse).max()
    np.testing.assert_allclose(z.entries(coo.row, coo.col), inverse[coo.row, coo.col], rtol=1e-10, atol=1e-12 * scale)
    np.testing.assert_allclose(z.diagonal(), np.diag(inverse), rtol=1e-10)
    rng = np.random.default_rng(seed)
    rows, cols = rng.integers(0, a.shape[0], (2, 3000))  # many outside the pattern: solved for
    np.testing.assert_allclose(z.entries(rows, cols), inverse[rows, cols], rtol=1e-9, atol=1e-12 * scale)
    assert z.entries(rows[:20].reshape(4, 5), cols[:20].reshape(4, 5)).shape == (4, 5)
    # The recurrence holds about the factor's entries, never n^2.
    lower, _ = cholesky_factor(a, backend)
    assert z.nnz < 2.0 * lower.nnz < a.shape[0] ** 2 / 2


def test_a_factor_with_dropped_entries_is_closed_again():
    """Entries cancelled to zero and left out by a backend are restored as explicit zeros."""
    a = _block_spd(6, 3, 5)
    lower, permutation = cholesky_factor(a, "scipy")
    lower = lower.tocsc()
    lower.sort_indices()
    column = np.repeat(np.arange(lower.shape[0]), np.diff(lower.indptr))
    below = np.flatnonzero(lower.indices > column)
    dropped = lower.copy()
    dropped.data[below[::5]] = 0.0  # as if they had cancelled (the product L L^T changes, Z does too)
    dropped.eliminate_zeros()
    closed = closed_pattern(dropped)
    assert closed is not dropped and closed.nnz > dropped.nnz
    assert closed_pattern(closed) is closed  # closed now
    l_dense = dropped.toarray()
    reference = np.linalg.inv(l_dense @ l_dense.T)
    z = SelectedInverse(dropped, np.arange(a.shape[0]))
    rows, cols = np.nonzero(np.tril(np.ones(a.shape)))
    np.testing.assert_allclose(z.entries(rows, cols), reference[rows, cols], rtol=1e-9,
                               atol=1e-12 * np.abs(reference).max())


def test_supernodes_group_columns_of_one_structure():
    # A dense 4 x 4 block then a diagonal: one supernode of 4 columns, then single columns.
    dense = np.tril(np.ones((4, 4)))
    lower = sp.csc_matrix(np.block([[dense, np.zeros((4, 3))], [np.zeros((3, 4)), np.eye(3)]]))
    np.testing.assert_array_equal(supernodes(lower), [0, 4, 5, 6, 7])


def test_the_reduced_system_of_a_block_with_fixed_coordinates(simulated, dense):
    """Unit rows of fixed coordinates and the reduced camera system of a real block."""
    from frame.bundle import build_bundle

    problem = dense.fix_some_coordinates(build_bundle(simulated(**SMALL_BLOCK)[1]).problem)
    structure = NormalEquationStructure(problem)
    S = ReducedSystem(structure, Linearization(structure)).reduce(0.0)[0]
    inverse = np.linalg.inv(S.toarray())
    for backend in available_backends():
        z = selected_inverse(S, backend)
        coo = S.tocoo()
        np.testing.assert_allclose(z.entries(coo.row, coo.col), inverse[coo.row, coo.col], rtol=1e-9,
                                   atol=1e-10 * np.abs(inverse).max())


@pytest.mark.parametrize("backend", available_backends())
def test_a_matrix_that_is_not_positive_definite_is_refused(backend):
    a = sp.csr_matrix(np.array([[1.0, 2.0], [2.0, 1.0]]))
    with pytest.raises(NotSolvableError, match="not positive definite"):
        cholesky_factor(a, backend)
