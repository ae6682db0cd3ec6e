"""Selected inversion of a sparse Cholesky factor: the entries of A^-1 on the pattern of L.

For a symmetric positive definite A with the factorisation P A P^T = L L^T, the inverse
Z = (L L^T)^-1 = P A^-1 P^T satisfies Z L = L^-T, whose lower triangle is diag(1 / L_jj).  Read
column by column from the last, this is Takahashi's recurrence (Takahashi, Fagan and Chin 1973):

    Z_ij = -(1 / L_jj) sum_{k in struct(j)} Z_ik L_kj          (i in struct(j), i > j)
    Z_jj = 1 / L_jj^2 - (1 / L_jj) sum_{k in struct(j)} Z_jk L_kj

where struct(j) are the rows below the diagonal of column j of L.  Every Z_ik it reads has i
and k in struct(j), and the pattern of a Cholesky factor is closed under this (the rows of a
column are a clique of the filled graph), so the whole recurrence stays on the pattern of L: it
costs about as much as the factorisation and never forms a dense n x n matrix.

It runs by supernodes, groups of consecutive columns J with one row structure R below them
(in bundle adjustment at least the 6 columns of an exterior orientation), on dense blocks:

    Y    = L_RJ L_JJ^-1
    Z_RJ = -Z_RR Y
    Z_JJ = L_JJ^-T L_JJ^-1 - Y^T Z_RJ

with Z_RR gathered from the blocks of the supernodes of R, computed before (they come later
in the elimination order).  Entries of A^-1 outside the pattern are not formed by the
recurrence; :meth:`SelectedInverse.entries` solves for the columns that hold them (one solve
per column, for the few a caller asks for).

The factor comes from the installed backend (:func:`frame.adjustment.linear_solvers.cholesky_factor`):
CHOLMOD's supernodal factor through cvxopt, else SuperLU's LDL^T (scipy), scaled to L L^T.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from threadpoolctl import threadpool_limits

from ..errors import InputError

__all__ = ["SelectedInverse", "selected_inverse", "closed_pattern", "supernodes"]


def closed_pattern(lower: sp.csc_matrix) -> sp.csc_matrix:
    """The pattern of a lower-triangular factor, closed under elimination (explicit zeros added).

    A factor computed by a sparse Cholesky holds its whole symbolic pattern, but a backend may
    leave out entries that cancelled to exactly zero.  The recurrence needs the closed pattern:
    for every column j with first subdiagonal row q, struct(j) minus q is a subset of struct(q).
    Checked in bulk (:func:`_is_closed`); where it fails (rarely), the missing entries are added
    column by column in elimination order, struct(q) |= struct(j) - {q}, which is exactly the
    symbolic factorisation.

    Parameters
    ----------
    lower : scipy.sparse.csc_matrix (n, n)
        Lower triangular with a nonzero diagonal stored in every column.

    Returns
    -------
    scipy.sparse.csc_matrix
        ``lower`` itself (indices sorted) when its pattern is closed, else a copy with explicit
        zeros added.
    """
    n = lower.shape[0]
    lower = lower.tocsc()
    lower.sort_indices()
    indptr, indices = lower.indptr, lower.indices.astype(np.int64)
    if np.any(np.diff(indptr) == 0) or np.any(indices[indptr[:-1]] != np.arange(n)):
        raise InputError("selected inversion: expected a lower-triangular factor with its diagonal in every column")
    if _is_closed(lower):
        return lower
    rows = [indices[indptr[j]:indptr[j + 1]] for j in range(n)]
    for j in range(n):
        if len(rows[j]) > 1:
            q = int(rows[j][1])
            rows[q] = np.union1d(rows[q], rows[j][1:])
    new_indptr = np.concatenate([[0], np.cumsum([len(r) for r in rows])]).astype(np.int64)
    new_indices = np.concatenate(rows)
    out = sp.csc_matrix((np.zeros(len(new_indices)), new_indices, new_indptr), shape=(n, n))
    new_keys = np.repeat(np.arange(n, dtype=np.int64), np.diff(new_indptr)) * n + new_indices
    keys = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr)) * n + indices
    out.data[np.searchsorted(new_keys, keys)] = lower.data
    return out


def _is_closed(lower: sp.csc_matrix) -> bool:
    """True when struct(j) - {q} is a subset of struct(q) for every column j (q its first row below j).

    Inside the supernodes of :func:`supernodes` (a column followed by its parent with one entry
    fewer) the two structures must be equal, which one shifted comparison of the row indices
    checks; the last column of every supernode is looked up in the structure of its parent.
    """
    n = lower.shape[0]
    indptr, indices = lower.indptr.astype(np.int64), lower.indices.astype(np.int64)
    starts = supernodes(lower)
    last = starts[1:] - 1
    chained = np.setdiff1d(np.arange(n), last)
    # Column j (chained) without its diagonal and first row against column j + 1 without its diagonal.
    count = indptr[chained + 1] - indptr[chained] - 2
    a = np.repeat(indptr[chained] + 2, count) + _ranges(count)
    b = np.repeat(indptr[chained + 1] + 1, count) + _ranges(count)
    if not np.array_equal(indices[a], indices[b]):
        return False
    count = indptr[last + 1] - indptr[last] - 2
    has = count > 0
    last, count = last[has], count[has]
    parent = indices[indptr[last] + 1]
    rows = indices[np.repeat(indptr[last] + 2, count) + _ranges(count)]
    keys = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr)) * n + indices
    needed = np.repeat(parent, count) * n + rows
    at = np.minimum(np.searchsorted(keys, needed), max(len(keys) - 1, 0))
    return bool(np.all(keys[at] == needed)) if len(needed) else True


def _ranges(count: np.ndarray) -> np.ndarray:
    """0, 1, ..., count[0] - 1, 0, 1, ..., count[1] - 1, ... (concatenated)."""
    total = int(count.sum())
    return np.arange(total) - np.repeat(np.cumsum(count) - count, count)


def supernodes(lower: sp.csc_matrix) -> np.ndarray:
    """First column of every fundamental supernode of a factor pattern, and n at the end.

    Columns j and j + 1 belong to one supernode when j + 1 is the parent of j and their
    structures agree below j + 1: with a closed pattern, when count(j) = count(j + 1) + 1.
    """
    n = lower.shape[0]
    counts = np.diff(lower.indptr)
    if n == 0:
        return np.zeros(1, dtype=np.int64)
    first_below = lower.indices[np.minimum(lower.indptr[:-1] + 1, max(lower.nnz - 1, 0))]
    chained = (counts[:-1] > 1) & (first_below[:-1] == np.arange(1, n)) & (counts[:-1] == counts[1:] + 1)
    starts = np.flatnonzero(np.concatenate([[True], ~chained]))
    return np.concatenate([starts, [n]]).astype(np.int64)


class SelectedInverse:
    """The entries of A^-1 on the pattern of its Cholesky factor (module docstring).

    Parameters
    ----------
    lower : scipy.sparse.csc_matrix (n, n)
        L with P A P^T = L L^T.
    permutation : ndarray of int (n,)
        p with A[p][:, p] = P A P^T (row k of the factor is row p[k] of A).
    solve : callable or None
        ``solve(rhs) -> A^-1 rhs`` for rhs (n, k): the columns of entries outside the pattern.
        None: triangular solves with ``lower``.

    Attributes
    ----------
    n : int
    nnz : int
        Entries held (the supernodal blocks of L, their diagonal blocks full).
    """

    def __init__(self, lower: sp.csc_matrix, permutation: np.ndarray, solve=None):
        lower = closed_pattern(lower)
        n = lower.shape[0]
        self.n = n
        self.permutation = np.asarray(permutation, dtype=np.int64)
        self.position = np.empty(n, dtype=np.int64)  # position[i]: row of A's unknown i in the factor
        self.position[self.permutation] = np.arange(n)
        self._lower = lower
        self._solve = solve
        starts = supernodes(lower)
        self.first_column = starts[:-1]
        self.width = np.diff(starts)
        n_super = len(self.width)
        self.supernode_of = np.repeat(np.arange(n_super, dtype=np.int64), self.width)
        # Row list of supernode K: the structure of its first column (its own columns, then R).
        self.row_start = lower.indptr[self.first_column].astype(np.int64)
        self.row_stop = lower.indptr[self.first_column + 1].astype(np.int64)
        lengths = self.row_stop - self.row_start
        take = np.repeat(self.row_start, lengths) + _ranges(lengths)
        self.rows = lower.indices[take].astype(np.int64)
        self.list_start = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        self.keys = np.repeat(np.arange(n_super, dtype=np.int64), lengths) * max(n, 1) + self.rows
        self.block_offset = np.concatenate([[0], np.cumsum(lengths * self.width)]).astype(np.int64)
        self.nnz = int(self.block_offset[-1])
        # L into supernodal blocks (rows of the row list, columns of the supernode; C order).
        # Column j of supernode K holds the rows of K's list from position j - first(K) on.
        counts = np.diff(lower.indptr)
        column = np.repeat(np.arange(n, dtype=np.int64), counts)
        k = self.supernode_of[column]
        local_row = (column - self.first_column[k]) + _ranges(counts)
        factor = np.zeros(self.nnz)
        factor[self.block_offset[k] + local_row * self.width[k] + (column - self.first_column[k])] = lower.data
        # One BLAS thread: the blocks of a supernode are small to medium products, and the
        # threads of a multithreaded BLAS spin-wait between them; measured on the 2,000-image
        # block, 0.4 s with one thread against 2.5 - 4.7 s with two on a busy 2-core machine
        # (benchmarks/posterior_precision.py).
        with threadpool_limits(limits=1, user_api="blas"):
            self.values = self._invert(factor)

    def _local_rows(self, supernode, rows):
        """Position of ``rows`` in the row lists of ``supernode`` (-1 where not in the pattern)."""
        key = supernode * max(self.n, 1) + rows
        at = np.searchsorted(self.keys, key)
        found = (at < len(self.keys)) & (self.keys[np.minimum(at, max(len(self.keys) - 1, 0))] == key)
        return np.where(found, at - self.list_start[supernode], -1)

    def _block(self, array, k):
        a, b = self.block_offset[k], self.block_offset[k + 1]
        return array[a:b].reshape(-1, self.width[k])

    def _invert(self, factor):
        """Takahashi's recurrence over the supernodes, last first (module docstring)."""
        z = np.zeros_like(factor)
        rows, list_start, first, width = self.rows, self.list_start, self.first_column, self.width
        for k in range(len(width) - 1, -1, -1):
            w = int(width[k])
            block = self._block(factor, k)
            diagonal = block[:w]
            if np.any(~(np.diag(diagonal) > 0)):
                raise InputError("selected inversion: the factor has a diagonal entry that is not positive")
            l_inv, info = sla.lapack.dtrtri(diagonal, lower=1)  # L_JJ^-1 (one LAPACK call)
            if info != 0:
                raise InputError(f"selected inversion: the diagonal block of supernode {k} is singular")
            out = self._block(z, k)
            below = rows[list_start[k] + w: list_start[k + 1]]
            if len(below) == 0:
                out[:] = l_inv.T @ l_inv
                continue
            y = block[w:] @ l_inv
            z_below = self._gather(z, below)
            z_rj = -(z_below @ y)
            out[w:] = z_rj
            z_jj = l_inv.T @ l_inv - y.T @ z_rj
            out[:w] = 0.5 * (z_jj + z_jj.T)
        return z

    def _gather(self, z, below):
        """Z_RR (r, r) of the rows R = ``below`` (sorted), from the blocks of their supernodes."""
        r = len(below)
        out = np.empty((r, r))
        owner = self.supernode_of[below]
        cuts = np.flatnonzero(np.concatenate([[True], owner[1:] != owner[:-1], [True]]))
        for a, b in zip(cuts[:-1], cuts[1:]):
            k = int(owner[a])
            rows = self.rows[self.list_start[k]: self.list_start[k + 1]]
            local = np.searchsorted(rows, below[a:])
            block = self._block(z, k)[local][:, below[a:b] - self.first_column[k]]
            out[a:, a:b] = block
            out[a:b, a:] = block.T
        return out

    # -- look-up ------------------------------------------------------------------------------
    def entries(self, rows, columns) -> np.ndarray:
        """Entries (A^-1)[rows, columns] (any broadcastable integer arrays, indices of A).

        Entries on the pattern of the factor are read from the recurrence; the others, which
        no statistic of the core asks for, are solved for column by column.
        """
        rows, columns = np.broadcast_arrays(np.asarray(rows, dtype=np.int64), np.asarray(columns, dtype=np.int64))
        shape = rows.shape
        a, b = self.position[rows.ravel()], self.position[columns.ravel()]
        low, high = np.minimum(a, b), np.maximum(a, b)
        k = self.supernode_of[low]
        local = self._local_rows(k, high)
        inside = local >= 0
        out = np.empty(len(a))
        flat = self.block_offset[k] + local * self.width[k] + (low - self.first_column[k])
        out[inside] = self.values[flat[inside]]
        if not inside.all():
            missing = np.flatnonzero(~inside)
            wanted = columns.ravel()[missing]
            unique, which = np.unique(wanted, return_inverse=True)
            solved = self.columns(unique)
            out[missing] = solved[rows.ravel()[missing], which]
        return out.reshape(shape)

    def columns(self, columns) -> np.ndarray:
        """Whole columns (n, len(columns)) of A^-1 by solves (for entries outside the pattern)."""
        columns = np.asarray(columns, dtype=np.int64)
        rhs = np.zeros((self.n, len(columns)))
        rhs[columns, np.arange(len(columns))] = 1.0
        if self._solve is not None:
            return np.asarray(self._solve(rhs)).reshape(self.n, -1)
        import scipy.sparse.linalg as spla

        permuted = rhs[self.permutation]
        lower = self._lower.tocsr()
        y = spla.spsolve_triangular(lower, permuted, lower=True)
        x = spla.spsolve_triangular(lower.T.tocsr(), y, lower=False)
        out = np.empty_like(x)
        out[self.permutation] = x
        return out

    def diagonal(self) -> np.ndarray:
        """diag(A^-1) (n,), every entry on the pattern."""
        i = np.arange(self.n)
        return self.entries(i, i)


def selected_inverse(matrix: sp.spmatrix, backend: str | None = None) -> SelectedInverse:
    """Factorise the symmetric positive definite ``matrix`` and invert it on the pattern of its factor.

    ``backend``: as :func:`frame.adjustment.linear_solvers.cholesky_factor`.
    """
    from .linear_solvers import cholesky_factor

    lower, permutation = cholesky_factor(matrix, backend)
    return SelectedInverse(lower, permutation)
