"""Sparse Cholesky factorisation of the reduced normal equations, with a pure-scipy fallback.

scipy has no sparse Cholesky.  Three backends:

- ``cholmod`` (optional extra ``fast``, through cvxopt's CHOLMOD interface): supernodal Cholesky
  P S P^T = L L^T with a fill-reducing ordering.  The symbolic analysis (ordering, elimination
  tree, supernodes) depends only on the sparsity pattern, which the reduced normal equations keep
  through all iterations, so it is computed once and every later matrix of the same pattern is
  only refactorised numerically.  Fastest by far on the reduced camera systems of large blocks.
- ``cholespy`` (optional extra ``fast``): CHOLMOD's simplicial Cholesky, ordering and analysis
  redone on every call; refuses matrices that are not positive definite.
- ``scipy`` (always available): SuperLU in symmetric mode (minimum-degree ordering on A^T + A,
  no off-diagonal pivoting), which for a symmetric positive definite matrix is an LDL^T
  factorisation; its pivots are inspected to detect rank defects.

``factorize(S, check_rank=True)`` additionally looks at the pivots for a numerically singular
matrix (a datum defect that roundoff made barely positive) and raises
:class:`frame.errors.NotSolvableError` naming the offending unknowns.
"""

from __future__ import annotations

import threading

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import NotSolvableError

__all__ = ["factorize", "cholesky_factor", "available_backends", "default_backend"]

#: Relative pivot below which a matrix is treated as singular.
RANK_TOLERANCE = 1e-10


def available_backends() -> list:
    """Installed backends, fastest first (``default_backend`` is the first)."""
    out = ["scipy"]
    try:
        import cholespy  # noqa: F401

        out.insert(0, "cholespy")
    except ImportError:
        pass
    try:
        import cvxopt.cholmod  # noqa: F401

        out.insert(0, "cholmod")
    except ImportError:
        pass
    return out


def default_backend() -> str:
    return available_backends()[0]


#: Diagonal shift of the equilibrated matrix while checking the rank (relative to unit pivots).
PIVOT_SHIFT = 1e-13

class _ScipyFactor:
    """LDL^T of the Jacobi-equilibrated matrix E = D^-1/2 A D^-1/2 (D = diag A).

    Equilibration puts every unknown on a unit scale (metres beside radians beside millimetres),
    so each pivot is relative to its own unknown.  A pivot below ``RANK_TOLERANCE`` says the
    matrix is numerically singular.  The pivots after the first small one are divided by
    roundoff and do not count the defect reliably, so the defect is then measured on the
    spectrum: the eigenvectors of E with eigenvalues below the tolerance span its null space,
    and a pivoted QR of that basis picks the unknowns which, fixed or observed, would remove it.
    """

    def __init__(self, matrix: sp.csr_matrix, check_rank: bool, names=None):
        csc = matrix.tocsc()
        diagonal = csc.diagonal()
        if np.any(~(diagonal > 0)):
            raise NotSolvableError(_rank_message(np.flatnonzero(~(diagonal > 0)), names))
        self._scale = 1.0 / np.sqrt(diagonal)
        scaling = sp.diags(self._scale)
        equilibrated = (scaling @ csc @ scaling).tocsc()
        self._equilibrated = None
        if check_rank:
            # A shift far below the tolerance turns an exactly zero pivot (which SuperLU refuses
            # without saying where) into a small one; solve() refines the shift away.
            self._equilibrated = equilibrated
            equilibrated = (equilibrated + PIVOT_SHIFT * sp.identity(csc.shape[0])).tocsc()
        self._lu = _splu(equilibrated)
        if check_rank and np.any(~(np.abs(self._lu.U.diagonal()) > RANK_TOLERANCE)):
            raise NotSolvableError(_rank_message(self._defect_unknowns(), names))

    def _defect_unknowns(self) -> np.ndarray:
        """Unknowns, as many as the rank defect, whose fixing would make the matrix regular."""
        e = self._equilibrated
        n = e.shape[0]
        k = min(8, n - 1)
        while True:
            if n <= 200 or k >= n - 1:
                values, vectors = np.linalg.eigh(e.toarray())
            else:
                # Subspace of the largest eigenvalues of the shifted inverse (the null space of E
                # among them), then Rayleigh-Ritz on E itself: Ritz values bound the eigenvalues
                # from above, so roundoff in the near-singular solves cannot invent a defect.
                inverse = spla.LinearOperator((n, n), matvec=self._lu.solve, dtype=float)
                _, candidates = spla.eigsh(inverse, k=k, which="LM")
                subspace = sla.orth(candidates)
                values, rotation = np.linalg.eigh(subspace.T @ (e @ subspace))
                vectors = subspace @ rotation
            null = values < RANK_TOLERANCE
            if not null.all() or k >= n - 1 or n <= 200:
                break
            k = min(2 * k, n - 1)
        basis = vectors[:, null]
        if basis.shape[1] == 0:  # the pivots were small but the spectrum is not: name the pivots
            bad = np.flatnonzero(~(np.abs(self._lu.U.diagonal()) > RANK_TOLERANCE))
            original = np.empty_like(self._lu.perm_c)
            original[self._lu.perm_c] = np.arange(n)
            return np.sort(original[bad])
        _, _, pivoting = sla.qr(basis.T, mode="economic", pivoting=True)
        return np.sort(pivoting[: basis.shape[1]])

    def solve(self, rhs):
        rhs = np.asarray(rhs, dtype=float)
        scale = self._scale if rhs.ndim == 1 else self._scale[:, None]
        b = scale * rhs
        y = self._lu.solve(b)
        if self._equilibrated is not None:  # one refinement step removes the effect of the shift
            y += self._lu.solve(b - self._equilibrated @ y)
        return scale * y


def _splu(csc):
    try:
        return spla.splu(csc, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise NotSolvableError(f"the reduced normal equations are singular ({exc})") from exc


class _CholespyFactor:
    def __init__(self, matrix: sp.csr_matrix, check_rank: bool, names=None):
        from cholespy import CholeskySolverD, MatrixType

        matrix = matrix.tocsr()
        matrix.sort_indices()
        self.n = matrix.shape[0]
        try:
            self._solver = CholeskySolverD(
                self.n, matrix.indptr.astype(np.int32), matrix.indices.astype(np.int32), matrix.data, MatrixType.CSR
            )
        except ValueError as exc:
            if check_rank:  # name the unknowns the observations leave free
                _ScipyFactor(matrix, True, names)
            raise NotSolvableError(f"the reduced normal equations are not positive definite ({exc})") from exc
        if check_rank:
            # CHOLMOD does not expose its pivots here: confirm regularity with the scipy backend.
            _ScipyFactor(matrix, True, names)

    def solve(self, rhs):
        rhs = np.ascontiguousarray(rhs, dtype=float)
        out = np.zeros_like(rhs)
        self._solver.solve(rhs, out)
        return out


class _CholmodPattern:
    """The symbolic analysis of one sparsity pattern, with the lower triangle as a CHOLMOD matrix.

    ``upper`` selects the CSR entries on and above the diagonal: for a symmetric matrix the CSR
    rows of the upper triangle are the CSC columns of the lower one, in the same (sorted) order,
    so the values of every further matrix are copied over without a sort.
    """

    def __init__(self, matrix: sp.csr_matrix):
        import cvxopt
        from cvxopt import cholmod

        n = matrix.shape[0]
        self.indptr = matrix.indptr.copy()
        self.indices = matrix.indices.copy()
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(matrix.indptr))
        self.upper = self.indices >= rows
        # Lower triangle, column-major: column = CSR row, row = CSR column.
        self.spmatrix = cvxopt.spmatrix(
            cvxopt.matrix(np.ascontiguousarray(matrix.data[self.upper], dtype=float)),
            cvxopt.matrix(self.indices[self.upper].astype(np.int64)),
            cvxopt.matrix(rows[self.upper]),
            (n, n),
        )
        self.n = n
        self.symbolic = cholmod.symbolic(self.spmatrix, uplo="L")
        self.owner = None  # the factor whose values the symbolic object holds now
        self.permutation = None
        self.lock = threading.Lock()

    def same_pattern(self, matrix: sp.csr_matrix) -> bool:
        return (
            matrix.shape[0] == self.n
            and np.array_equal(matrix.indptr, self.indptr)
            and np.array_equal(matrix.indices, self.indices)
        )


_cholmod_cache: list = []  # the most recent pattern (one entry: the iterations of one problem)
_cholmod_lock = threading.Lock()


def _cholmod_pattern(matrix: sp.csr_matrix) -> _CholmodPattern:
    with _cholmod_lock:
        if _cholmod_cache and _cholmod_cache[0].same_pattern(matrix):
            return _cholmod_cache[0]
        pattern = _CholmodPattern(matrix)
        _cholmod_cache[:] = [pattern]
        return pattern


class _CholmodFactor:
    """Supernodal L L^T of one matrix, sharing the symbolic analysis of its pattern.

    The numeric factor lives inside the pattern's symbolic object; when another matrix of the
    same pattern was factorised since, :meth:`solve` refactorises this one first, so every factor
    stays valid for as long as it is held.

    With ``check_rank`` the relative pivots L_kk^2 / S_pk,pk (the pivots of the Jacobi-equilibrated
    matrix in CHOLMOD's order p) are compared with ``RANK_TOLERANCE``; a matrix that is not
    positive definite, or has a small pivot, goes to the scipy backend, which names the unknowns.
    """

    def __init__(self, matrix: sp.csr_matrix, check_rank: bool, names=None):
        matrix = matrix.tocsr()
        if not matrix.has_sorted_indices:
            matrix = matrix.sorted_indices()
        self._pattern = _cholmod_pattern(matrix)
        self._values = np.ascontiguousarray(matrix.data[self._pattern.upper], dtype=float)
        self._delegate = None
        try:
            with self._pattern.lock:
                self._refactor()
        except ArithmeticError as exc:
            if check_rank:  # name the unknowns the observations leave free
                self._delegate = _ScipyFactor(matrix, True, names)
                return
            raise NotSolvableError(f"the reduced normal equations are not positive definite (column {exc})") from exc
        if check_rank:
            pivots = self._relative_pivots(matrix.diagonal())
            if np.any(~(pivots > RANK_TOLERANCE)):
                self._delegate = _ScipyFactor(matrix, True, names)  # raises when it is singular

    def _refactor(self):
        """Numeric factorisation of this matrix into the shared symbolic object (lock held)."""
        import cvxopt
        from cvxopt import cholmod

        pattern = self._pattern
        pattern.spmatrix.V = cvxopt.matrix(self._values)
        pattern.owner = None
        cholmod.numeric(pattern.spmatrix, pattern.symbolic)
        pattern.owner = self

    def _relative_pivots(self, diagonal):
        import cvxopt
        from cvxopt import cholmod

        pattern = self._pattern
        with pattern.lock:
            if pattern.permutation is None:
                # P b for b = (0, 1, ..., n-1): row k of P S P^T is row p[k] of S.
                order = cvxopt.matrix(np.arange(pattern.n, dtype=float))
                cholmod.solve(pattern.symbolic, order, sys=7)
                pattern.permutation = np.rint(np.array(order).ravel()).astype(np.int64)
            l_diagonal = np.array(cholmod.diag(pattern.symbolic)).ravel()
        return l_diagonal**2 / diagonal[pattern.permutation]

    def solve(self, rhs):
        import cvxopt
        from cvxopt import cholmod

        if self._delegate is not None:
            return self._delegate.solve(rhs)
        rhs = np.asarray(rhs, dtype=float)
        b = cvxopt.matrix(np.asfortranarray(rhs.reshape(self._pattern.n, -1)))
        with self._pattern.lock:
            if self._pattern.owner is not self:
                self._refactor()
            cholmod.solve(self._pattern.symbolic, b)
        return np.array(b).reshape(rhs.shape)


def _rank_message(columns, names):
    shown = [names(c) if names is not None else f"unknown {c}" for c in columns[:12]]
    more = "" if len(columns) <= 12 else f" and {len(columns) - 12} more"
    return (
        f"the normal equations are singular: {len(columns)} unknown(s) are not determined by the observations "
        f"(datum defect or singular geometry): {', '.join(shown)}{more}"
    )


def cholesky_factor(matrix: sp.spmatrix, backend: str | None = None):
    """The explicit sparse Cholesky factor of a symmetric positive definite matrix.

    P A P^T = L L^T with L lower triangular (its diagonal positive) and a fill-reducing
    permutation P, for the selected inversion of :mod:`frame.adjustment.selected_inversion`.

    - ``cholmod``: CHOLMOD's supernodal factor (cvxopt), analysed afresh (extracting the factor
      turns CHOLMOD's object into a symbolic one, so the solver's cached analysis is not used);
    - ``scipy``: SuperLU's LDL^T of the Jacobi-equilibrated matrix D^-1/2 A D^-1/2 in symmetric
      mode (minimum-degree ordering of A + A^T, diagonal pivots), L_A = D_p^1/2 L_E diag(U)^1/2;
    - ``cholespy`` exposes no factor: CHOLMOD's is taken when cvxopt is installed, else SuperLU's.

    Parameters
    ----------
    matrix : scipy.sparse matrix (n, n)
    backend : {"cholmod", "cholespy", "scipy"} or None
        None: the fastest installed.

    Returns
    -------
    (L, p) : scipy.sparse.csc_matrix (n, n), ndarray of int (n,)
        With A[p][:, p] = L L^T.

    Raises
    ------
    NotSolvableError
        The matrix is not positive definite.
    """
    backend = backend or default_backend()
    if backend == "cholespy":
        backend = "cholmod" if "cholmod" in available_backends() else "scipy"
    matrix = sp.csr_matrix(matrix)
    n = matrix.shape[0]
    if n == 0:
        return sp.csc_matrix((0, 0)), np.zeros(0, dtype=np.int64)
    if backend == "cholmod":
        import cvxopt
        from cvxopt import cholmod

        lower = sp.tril(matrix).tocoo()
        spmatrix = cvxopt.spmatrix(cvxopt.matrix(np.ascontiguousarray(lower.data, dtype=float)),
                                   cvxopt.matrix(lower.row.astype(np.int64)), cvxopt.matrix(lower.col.astype(np.int64)),
                                   (n, n))
        symbolic = cholmod.symbolic(spmatrix, uplo="L")
        try:
            cholmod.numeric(spmatrix, symbolic)
        except ArithmeticError as exc:
            raise NotSolvableError(f"the reduced normal equations are not positive definite (column {exc})") from exc
        order = cvxopt.matrix(np.arange(n, dtype=float))
        cholmod.solve(symbolic, order, sys=7)  # P b for b = (0, ..., n-1): p
        permutation = np.rint(np.array(order).ravel()).astype(np.int64)
        factor = cholmod.getfactor(symbolic)
        values = np.array(factor.V).ravel()
        rows, cols = np.array(factor.I).ravel(), np.array(factor.J).ravel()
        return sp.csc_matrix((values, (rows, cols)), shape=(n, n)), permutation
    if backend != "scipy":
        raise ValueError(f"backend must be one of {available_backends()}, found {backend!r}")
    csc = matrix.tocsc()
    diagonal = csc.diagonal()
    if np.any(~(diagonal > 0)):
        raise NotSolvableError("the reduced normal equations are not positive definite (a diagonal entry <= 0)")
    scale = 1.0 / np.sqrt(diagonal)
    equilibrated = (sp.diags(scale) @ csc @ sp.diags(scale)).tocsc()
    lu = _splu(equilibrated)
    pivots = lu.U.diagonal()
    if np.any(~(pivots > 0)):
        raise NotSolvableError("the reduced normal equations are not positive definite (a pivot <= 0)")
    permutation = np.argsort(lu.perm_c)  # SymmetricMode: perm_r == perm_c
    lower = sp.diags(np.sqrt(diagonal[permutation])) @ lu.L.tocsc() @ sp.diags(np.sqrt(pivots))
    return lower.tocsc(), permutation.astype(np.int64)


def factorize(matrix: sp.spmatrix, check_rank: bool = False, backend: str | None = None, names=None):
    """Factorise a symmetric positive definite sparse matrix.

    Parameters
    ----------
    matrix : scipy.sparse matrix, shape (n, n)
    check_rank : bool
        Refuse numerically singular matrices (relative pivot below ``RANK_TOLERANCE``).
    backend : {"cholmod", "cholespy", "scipy"} or None
        None picks the fastest installed one.
    names : callable or None
        ``names(column) -> str`` used in error messages.

    Returns
    -------
    object with ``solve(rhs)`` for rhs of shape (n,) or (n, k).
    """
    backend = backend or default_backend()
    if backend == "cholmod":
        return _CholmodFactor(matrix, check_rank, names)
    if backend == "cholespy":
        return _CholespyFactor(matrix, check_rank, names)
    if backend == "scipy":
        return _ScipyFactor(matrix, check_rank, names)
    raise ValueError(f"backend must be one of {available_backends()}, found {backend!r}")
