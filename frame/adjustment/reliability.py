"""Reliability: redundancy numbers, Baarda's w-test, data snooping.

For uncorrelated observations with weights P (here whitened, P = I) the cofactor matrix of the
residuals is Q_vv = P^-1 - A Q_xx A^T and the redundancy number of observation i is

    r_i = (Q_vv P)_ii = 1 - (A Q_xx A^T P)_ii,        0 <= r_i <= 1,  sum_i r_i = redundancy.

Baarda's w-test statistic of observation i (a priori sigma0 = 1) is

    w_i = v_i / (sigma_i sqrt(r_i)),

normally distributed under the null hypothesis; |w_i| > 3.29 (alpha0 = 0.1 %) flags a blunder.
Data snooping removes the observation with the largest |w| above the critical value, re-adjusts,
and repeats until none is left (one observation at a time, as Baarda prescribes).

Correlated components (a covariance block C = L L^T per observation, whitened by W = L^-1,
P = W^T W): with the whitened Jacobian rows J_w = W A of an observation and their projection
H = J_w Q_xx J_w^T (m x m), the same definitions hold in the original components,

    R = Q_vv P = I - A Q_xx A^T P = I - L H W,           r_i = R_ii,
    w_i = (P v)_i / (sigma0 sqrt((P Q_vv P)_ii)),        P Q_vv P = W^T (I - H) W,

which is Baarda's w-test of a blunder in component i alone (the alternative hypothesis c = e_i,
w = c^T P v / sqrt(c^T P Q_vv P c)) and, for a diagonal C, the formulas above.  The sum of the
r_i of all observations is still the redundancy, but with correlations a single r_i may leave
[0, 1] (R is idempotent, not symmetric), so correlated groups are not clipped.  Uncorrelated
groups take the diagonal path, unchanged.
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .covariance import Cofactors
from .normal_equations import Linearization, NormalEquationStructure

__all__ = ["redundancy_numbers", "w_statistics", "observation_tests"]

#: Redundancy below which an observation is not controlled and its w-test is not defined (nan).
MIN_REDUNDANCY = 1e-6


def redundancy_numbers(structure: NormalEquationStructure, lin: Linearization, q: Cofactors, group_index: int):
    """Redundancy numbers (n, m) of every residual component of one group (0 for inactive ones).

    Uncorrelated components: 1 - diag(J_o Q J_o^T) per observation o with the whitened
    J_o = [J_r(o) | J_e(o)] and the full cofactor blocks (reduced-reduced from Q_rr,
    reduced-point from Q_re, point-point from Q_pp).  Correlated ones: diag(I - L H W) (module
    docstring).
    """
    return observation_tests(structure, lin, q, group_index)[0]


def observation_tests(structure: NormalEquationStructure, lin: Linearization, q: Cofactors, group_index: int,
                      sigma0_apriori: float = 1.0):
    """Redundancy numbers and Baarda's w of every residual component of one group, each (n, m).

    For uncorrelated groups exactly :func:`redundancy_numbers` and :func:`w_statistics`; for
    groups with covariance blocks the generalisation of the module docstring.  Inactive
    observations and components without an observation get r = 0 and w = nan.
    """
    st = structure
    group = st.problem.residual_groups[group_index]
    n, m = lin.residuals[group_index].shape
    weight_rows = np.isfinite(group.sigma) & group.active[:, None]
    raw = lin.raw_residuals[group_index]
    jac = lin.jacobians[group_index]
    if group.noise is None:
        if kernels.available():
            projected = _projected_compiled(st, q, group_index, jac, (n, m))
        else:
            projected = _projected_numpy(st, q, group_index, jac, (n, m))
        # Whitened rows of inactive (or zero-weight) observations have zero Jacobians: r = 1 there by
        # this formula, but they take no part, so report 0.
        r = np.clip(np.where(weight_rows, 1.0 - projected, 0.0), 0.0, 1.0)
        return r, w_statistics(raw, group.sigma, r, sigma0_apriori)
    h = _projected_numpy(st, q, group_index, jac, (n, m), blocks=True)
    noise = group.noise
    # R = I - L H W; the whitened rows of inactive observations are zero, so H is too.
    r = 1.0 - np.einsum("nij,njk,nki->ni", noise.cholesky, h, noise.whitening)
    r = np.where(weight_rows, r, 0.0)
    whitened = np.einsum("nij,nj->ni", noise.whitening, raw)
    pv = np.einsum("nji,nj->ni", noise.whitening, whitened)  # P v = W^T W v
    residual_weight = np.eye(m)[None] - h
    pqp = np.einsum("nki,nkl,nli->ni", noise.whitening, residual_weight, noise.whitening)  # diag(W^T (I - H) W)
    p_diag = np.einsum("nki,nki->ni", noise.whitening, noise.whitening)  # diag(P)
    controlled = weight_rows & (pqp > MIN_REDUNDANCY * p_diag)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = pv / (sigma0_apriori * np.sqrt(pqp))
    return r, np.where(controlled, w, np.nan)


def _projected_compiled(st, q, group_index, jac, shape):
    """diag(J_o Q J_o^T) per observation row with the compiled quadratic-form kernel.

    The cofactor blocks are read in place (dense Q_rr, stacked Q_pp and Q_re); the two cross
    orderings of a pair of blocks are equal (Q symmetric), so each pair is taken once, doubled.
    """
    group = st.problem.residual_groups[group_index]
    reduced, pe, e = st.group_layout[group_index]
    projected = np.zeros(shape)
    n_r = st.n_reduced
    for ia, (pa, sa) in enumerate(reduced):
        for pb, sb in reduced[ia:]:
            base = st.node_offsets(sa, group.indices[pa]) * n_r + st.node_offsets(sb, group.indices[pb])
            kernels.quadratic_rows(jac[pa], jac[pb], q.reduced, base, n_r, projected, 1.0 if pa == pb else 2.0)
    if pe is not None:
        je = jac[pe]
        d = je.shape[2]
        kernels.quadratic_rows(je, je, q.eliminated_blocks[e], group.indices[pe] * (d * d), d, projected)
        for pa, sa in reduced:
            k = jac[pa].shape[2]
            incidence = st.incidence_of[(group_index, pa)]
            kernels.quadratic_rows(jac[pa], je, q.cross_incidence[e][sa], incidence * (k * d), d, projected, 2.0)
    return projected


def _projected_numpy(st, q, group_index, jac, shape, blocks: bool = False):
    """J_o Q J_o^T per observation with gathered blocks and einsum (no compiler).

    Its diagonal (n, m), or with ``blocks`` the whole (n, m, m) blocks (correlated components).
    """
    group = st.problem.residual_groups[group_index]
    reduced, pe, e = st.group_layout[group_index]
    n, m = shape
    spec = "nmi,nij,nlj->nml" if blocks else "nmi,nij,nmj->nm"
    projected = np.zeros((n, m, m) if blocks else (n, m))
    for pa, sa in reduced:
        for pb, sb in reduced:
            block = q.reduced_block(sa, group.indices[pa], sb, group.indices[pb])
            projected += np.einsum(spec, jac[pa], block, jac[pb])
    if pe is not None:
        je = jac[pe]
        projected += np.einsum(spec, je, q.eliminated_blocks[e][group.indices[pe]], je)
        for pa, sa in reduced:
            cross = q.cross_incidence[e][sa][st.incidence_of[(group_index, pa)]]
            part = np.einsum(spec, jac[pa], cross, je)
            # The two orderings J_a Q_ae J_e^T and J_e Q_ea J_a^T: equal on the diagonal, each
            # other's transpose as blocks.
            projected += part + part.transpose(0, 2, 1) if blocks else 2.0 * part
    return projected


def w_statistics(residual: np.ndarray, sigma: np.ndarray, redundancy: np.ndarray, sigma0_apriori: float = 1.0):
    """Baarda's w = v / (sigma0 sigma sqrt(r)) of uncorrelated components; nan where r is (numerically) zero.

    For a group with covariance blocks use :func:`observation_tests`.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        w = residual / (sigma0_apriori * sigma * np.sqrt(redundancy))
    return np.where(redundancy > MIN_REDUNDANCY, w, np.nan)
