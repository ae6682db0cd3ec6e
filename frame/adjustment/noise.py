"""Noise models of residual groups: per-row sigmas, or a covariance per observation.

An observation with m residual components has a covariance C (m x m).  Uncorrelated
observations give it as standard deviations sigma (n, m), C = diag(sigma^2); correlated ones as
full blocks (n, m, m) (a control point's 3 x 3 covariance, a GNSS position's).  The solver works
with whitened quantities, for which the weight matrix P = C^-1 is the identity:

    C = L L^T (Cholesky, L lower triangular),   W = L^-1,   P = W^T W,
    r_w = W r,   J_w = W J                      (r^T P r = |r_w|^2,  J^T P J = J_w^T J_w).

A component without an observation has an infinite variance (zero weight, the sigma convention
of the blocks); it must be uncorrelated with the others (zero off-diagonal entries), and its row
of W is zero.  In the Cholesky factorisation its row and column are those of the identity (a
decoupled component stays decoupled), so the factor of the observed part is unchanged.

Everything is vectorised over the observations: one ``numpy.linalg.cholesky`` on the stack of
blocks and a forward substitution over the m rows (never a loop over observations).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["CorrelatedNoise", "correlated_noise", "lower_triangular_inverse", "SYMMETRY_TOLERANCE"]

#: Largest asymmetry |C_ij - C_ji| accepted, relative to sqrt(C_ii C_jj) (roundoff of a covariance
#: computed elsewhere); the block is then symmetrised, (C + C^T) / 2.
SYMMETRY_TOLERANCE = 1e-9


@dataclass
class CorrelatedNoise:
    """The covariance blocks of a group's observations and their whitening.

    Attributes
    ----------
    covariance : ndarray, shape (n, m, m)
        Symmetric; inf on the diagonal of components without an observation.
    sigma : ndarray, shape (n, m)
        sqrt(diag(C)) (inf for components without an observation).
    cholesky : ndarray, shape (n, m, m)
        L with C = L L^T over the observed components, identity rows/columns for the others.
    whitening : ndarray, shape (n, m, m)
        W = L^-1 with zero rows for components without an observation (P = W^T W).
    """

    covariance: np.ndarray
    sigma: np.ndarray
    cholesky: np.ndarray
    whitening: np.ndarray

    @property
    def weight(self) -> np.ndarray:
        """P = W^T W (n, m, m): the weight matrix of every observation."""
        return np.matmul(self.whitening.transpose(0, 2, 1), self.whitening)


def lower_triangular_inverse(lower: np.ndarray) -> np.ndarray:
    """Inverses of stacked lower-triangular matrices (n, m, m) by forward substitution.

    Row i of W = L^-1:  W_i = (e_i - sum_{k<i} L_ik W_k) / L_ii, for all n matrices at once (a
    loop over the m rows only).
    """
    n, m, _ = lower.shape
    out = np.zeros_like(lower)
    for i in range(m):
        row = np.zeros((n, m))
        row[:, i] = 1.0
        if i:
            row -= np.einsum("nk,nkj->nj", lower[:, i, :i], out[:, :i, :])
        out[:, i, :] = row / lower[:, i, i, None]
    return out


def _where(group: str, j: int, labels) -> str:
    """``residual group 'name', observation j (point P7)`` for messages."""
    label = ""
    if isinstance(labels, dict):
        parts = [f"{key} {np.asarray(value)[j]}" for key, value in labels.items() if len(np.asarray(value)) > j]
        label = f" ({', '.join(parts)})" if parts else ""
    return f"residual group {group!r}, observation {j}{label}"


def correlated_noise(covariance, n: int, m: int, group: str, labels=None) -> CorrelatedNoise:
    """Validate covariance blocks and whiten them.

    Parameters
    ----------
    covariance : array_like, shape (n, m, m) or (m, m) (one block for every observation)
        Symmetric positive definite over the observed components; inf on the diagonal of a
        component without an observation, whose off-diagonal entries must then be 0.
    n, m : int
        Observations and residual components per observation.
    group : str
        The group's name, for messages.
    labels : dict or None
        The group's labels (``{"point": ids}``), to name the offending observation.

    Raises
    ------
    InputError
        Wrong shape, nan, an asymmetric block, an unobserved component correlated with another,
        or a block that is not positive definite, naming the group and the observation.
    """
    cov = np.array(np.broadcast_to(np.asarray(covariance, dtype=float), (n, m, m)) if np.ndim(covariance) == 2
                   else np.asarray(covariance, dtype=float), dtype=float)
    if cov.shape != (n, m, m):
        raise InputError(f"residual group {group!r}: expected a covariance of shape ({n}, {m}, {m}) (one {m} x {m} "
                         f"block per observation), found {cov.shape}")
    if n == 0:
        empty = np.zeros((0, m, m))
        return CorrelatedNoise(empty, np.zeros((0, m)), empty.copy(), empty.copy())
    diagonal = np.einsum("nii->ni", cov)
    unobserved = np.isposinf(diagonal)
    off = ~np.eye(m, dtype=bool)
    finite_off = np.where(off, cov, 0.0)

    def refuse(bad, what):
        j = int(np.flatnonzero(bad)[0])
        raise InputError(f"{_where(group, j, labels)}: {what(j)}; found the covariance {np.array2string(cov[j], precision=6)}")

    bad = np.any(np.isnan(cov), axis=(1, 2)) | np.any(np.isinf(finite_off), axis=(1, 2)) | np.any(
        np.isneginf(diagonal), axis=1)
    if bad.any():
        refuse(bad, lambda j: "expected finite covariance entries (inf only on the diagonal, for a component without "
                              "an observation)")
    coupled = (unobserved[:, :, None] | unobserved[:, None, :]) & off & (cov != 0.0)
    bad = np.any(coupled, axis=(1, 2))
    if bad.any():
        refuse(bad, lambda j: "a component without an observation (infinite variance) must be uncorrelated with the "
                              "others (zero off-diagonal entries)")
    # Observed part only: unobserved components become unit, uncorrelated rows and columns.
    observed = ~unobserved
    work = np.where(unobserved[:, :, None] | unobserved[:, None, :], 0.0, cov)
    work[:, np.arange(m), np.arange(m)] = np.where(unobserved, 1.0, diagonal)
    scale = np.sqrt(np.abs(np.einsum("nii->ni", work)))
    asymmetry = np.abs(work - work.transpose(0, 2, 1)) / np.maximum(scale[:, :, None] * scale[:, None, :], 1e-300)
    bad = np.any(asymmetry > SYMMETRY_TOLERANCE, axis=(1, 2))
    if bad.any():
        refuse(bad, lambda j: f"expected a symmetric covariance (|C_ij - C_ji| <= {SYMMETRY_TOLERANCE:g} sqrt(C_ii C_jj))")
    work = 0.5 * (work + work.transpose(0, 2, 1))
    # Positive definite: the smallest eigenvalue of the correlation matrix (scale-free) above
    # roundoff; checked before the factorisation so that the message can name the observation.
    safe = np.where(scale > 0, scale, 1.0)
    correlation = work / (safe[:, :, None] * safe[:, None, :])
    smallest = np.linalg.eigvalsh(correlation)[:, 0]
    bad = ~(np.all(np.einsum("nii->ni", work) > 0, axis=1) & (smallest > 1e-12))
    if bad.any():
        refuse(bad, lambda j: f"expected a positive definite covariance (the smallest eigenvalue of its correlation "
                              f"matrix is {smallest[j]:.3g})")
    lower = np.linalg.cholesky(work)
    whitening = lower_triangular_inverse(lower)
    whitening[unobserved] = 0.0
    sigma = np.where(observed, np.sqrt(np.where(observed, diagonal, 1.0)), np.inf)
    covariance_out = work.copy()
    covariance_out[:, np.arange(m), np.arange(m)] = np.where(unobserved, np.inf, np.einsum("nii->ni", work))
    return CorrelatedNoise(covariance_out, sigma, lower, whitening)
