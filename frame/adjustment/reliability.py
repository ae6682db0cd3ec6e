"""Reliability: redundancy numbers, Baarda's w-test, minimal detectable blunders, data snooping.

For uncorrelated observations with weights P (here whitened, P = I) the cofactor matrix of the
residuals is Q_vv = P^-1 - A Q_xx A^T and the redundancy number of observation i is

    r_i = (Q_vv P)_ii = 1 - (A Q_xx A^T P)_ii,        0 <= r_i <= 1,  sum_i r_i = redundancy.

Baarda's w-test statistic of observation i (a priori sigma0 = 1) is

    w_i = v_i / (sigma_i sqrt(r_i)),

normally distributed under the null hypothesis; |w_i| > 3.29 (alpha0 = 0.1 %) flags a blunder.
Data snooping removes the observation with the largest |w| above the critical value, re-adjusts,
and repeats until none is left (one observation at a time, as Baarda prescribes).

Internal reliability (Baarda 1968): the smallest blunder the test finds with probability beta0,

    nabla_i = delta0 sigma_i / sqrt(r_i),      delta0 = z(1 - alpha0 / 2) + z(beta0) = 4.13

for alpha0 = 0.1 % and beta0 = 80 %.  External reliability: the effect of such a blunder on the
parameters, nabla x = Q_xx A^T P e_i nabla_i.  Its largest effect on any function of the
parameters, in units of that function's sigma, is

    delta0_bar_i = delta0 sqrt((1 - r_i) / r_i),

and its effect on the block the observation determines (its point) is the vector
nabla x_p = Q_p. A_i^T P_i e_i nabla_i (metres for a point), reported by its length.

Correlated components (a covariance block C = L L^T per observation, whitened by W = L^-1,
P = W^T W): with the whitened Jacobian rows J_w = W A of an observation and their projection
H = J_w Q_xx J_w^T (m x m), the same definitions hold in the original components,

    R = Q_vv P = I - A Q_xx A^T P = I - L H W,           r_i = R_ii,
    w_i = (P v)_i / (sigma0 sqrt((P Q_vv P)_ii)),        P Q_vv P = W^T (I - H) W,
    nabla_i = delta0 / sqrt((P Q_vv P)_ii),              delta0_bar_i = nabla_i sqrt((W^T H W)_ii),

which is Baarda's w-test of a blunder in component i alone (the alternative hypothesis c = e_i,
w = c^T P v / sqrt(c^T P Q_vv P c)) and, for a diagonal C, the formulas above.  The sum of the
r_i of all observations is still the redundancy, but with correlations a single r_i may leave
[0, 1] (R is idempotent, not symmetric), so correlated groups are not clipped.  Uncorrelated
groups take the diagonal path, unchanged.

Robust weights p (one per observation) are part of the final weights: the projections, the
redundancy numbers and the effects on the parameters are those of the reweighted problem; w and
nabla use the a priori sigma (as data snooping does).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.stats import norm

from . import kernels
from .covariance import Cofactors
from .normal_equations import Linearization, NormalEquationStructure

__all__ = ["ObservationTests", "redundancy_numbers", "w_statistics", "observation_tests", "noncentrality",
           "ALPHA0", "BETA0", "DELTA0"]

#: Redundancy below which an observation is not controlled and its w-test is not defined (nan).
MIN_REDUNDANCY = 1e-6
#: Significance level of the w-test of one observation, and the power it must have (Baarda 1968).
ALPHA0, BETA0 = 0.001, 0.80


def noncentrality(alpha0: float = ALPHA0, beta0: float = BETA0) -> float:
    """delta0 = z(1 - alpha0 / 2) + z(beta0): the shift of w that the two-sided test of level alpha0 finds with power beta0."""
    return float(norm.ppf(1.0 - alpha0 / 2.0) + norm.ppf(beta0))


#: 4.13 for alpha0 = 0.1 % and beta0 = 80 %.
DELTA0 = noncentrality()

#: Observations per chunk of the effects on the points (bounds the gathered cofactor blocks).
EFFECT_CHUNK = 200_000


class ObservationTests(NamedTuple):
    """Per residual component of one group, each (n, m); inactive components 0 (r) or nan.

    redundancy : r_i
    w : Baarda's w
    mdb : nabla_i, the minimal detectable blunder (units of the observation)
    external : delta0_bar_i, the largest effect of nabla_i on a function of the parameters (its sigmas)
    point_effect : |nabla x_p|, the shift of the observation's eliminated block (its point) by
        nabla_i (units of the block, m for points); None for a group that touches no eliminated set
    """

    redundancy: np.ndarray
    w: np.ndarray
    mdb: np.ndarray
    external: np.ndarray
    point_effect: np.ndarray | None


def redundancy_numbers(structure: NormalEquationStructure, lin: Linearization, q: Cofactors, group_index: int):
    """Redundancy numbers (n, m) of every residual component of one group (0 for inactive ones).

    Uncorrelated components: 1 - diag(J_o Q J_o^T) per observation o with the whitened
    J_o = [J_r(o) | J_e(o)] and the full cofactor blocks (reduced-reduced from Q_rr,
    reduced-point from Q_re, point-point from Q_pp).  Correlated ones: diag(I - L H W) (module
    docstring).
    """
    return observation_tests(structure, lin, q, group_index, effects=False).redundancy


def observation_tests(structure: NormalEquationStructure, lin: Linearization, q: Cofactors, group_index: int,
                      sigma0_apriori: float = 1.0, weights=None, delta0: float = DELTA0,
                      effects: bool = True) -> ObservationTests:
    """Redundancy numbers, Baarda's w, minimal detectable blunders and their effects for one group.

    For uncorrelated groups r and w are exactly :func:`redundancy_numbers` and
    :func:`w_statistics`; for groups with covariance blocks the generalisation of the module
    docstring.  Inactive observations and components without an observation get r = 0 and nan
    elsewhere.

    Parameters
    ----------
    weights : ndarray (n,) or None
        The group's robust weights in ``lin`` (None: unit), for the effects on the points.
    effects : bool
        Compute mdb, external reliability and the effects on the points (False: r and w only,
        the others nan, as data snooping needs).
    """
    st = structure
    group = st.problem.residual_groups[group_index]
    n, m = lin.residuals[group_index].shape
    weight_rows = np.isfinite(group.sigma) & group.active[:, None]
    raw = lin.raw_residuals[group_index]
    jac = lin.jacobians[group_index]
    nan = np.full((n, m), np.nan)
    if group.noise is None:
        if kernels.available():
            projected = _projected_compiled(st, q, group_index, jac, (n, m))
        else:
            projected = _projected_numpy(st, q, group_index, jac, (n, m))
        # Whitened rows of inactive (or zero-weight) observations have zero Jacobians: r = 1 there by
        # this formula, but they take no part, so report 0.
        r = np.clip(np.where(weight_rows, 1.0 - projected, 0.0), 0.0, 1.0)
        w = w_statistics(raw, group.sigma, r, sigma0_apriori)
        if not effects:
            return ObservationTests(r, w, nan, nan, None)
        controlled = np.isfinite(w)
        with np.errstate(divide="ignore", invalid="ignore"):
            mdb = np.where(controlled, delta0 * sigma0_apriori * group.sigma / np.sqrt(r), np.nan)
            external = np.where(controlled, delta0 * np.sqrt(np.clip(projected, 0.0, None) / r), np.nan)
            # nabla x = Q J_w^T (W e_i) nabla_i, W e_i = sqrt(p) e_i / sigma_i: G e_i sqrt(p) delta0 / sqrt(r_i).
            along = np.where(controlled, delta0 * sigma0_apriori / np.sqrt(r), np.nan)
        whitening = None
    else:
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
            w = np.where(controlled, pv / (sigma0_apriori * np.sqrt(pqp)), np.nan)
            if not effects:
                return ObservationTests(r, w, nan, nan, None)
            mdb = np.where(controlled, delta0 * sigma0_apriori / np.sqrt(pqp), np.nan)
            whw = np.einsum("nki,nkl,nli->ni", noise.whitening, h, noise.whitening)  # diag(W^T H W)
            external = np.where(controlled, mdb / sigma0_apriori * np.sqrt(np.clip(whw, 0.0, None)), np.nan)
        along = mdb
        whitening = noise.whitening
    point_effect = _point_effects(st, q, group_index, jac, along, whitening, weights)
    return ObservationTests(r, w, mdb, external, point_effect)


def _point_effects(st, q, group_index, jac, along, whitening, weights):
    """|nabla x_p| (n, m): the shift of each observation's eliminated block by the blunder ``along`` of one component.

    G = Q_p. J_w^T (d, m) per observation from the cofactors of its block with the reduced nodes
    it touches (Q_re of its incidences) and with itself (Q_pp), formed as G^T = J_w Q_.p by the
    gathering product kernel; then nabla x_p = G (W e_i) nabla_i with the whitening of the
    weights the solution used (sqrt(p) / sigma_i, or sqrt(p) W).
    """
    group = st.problem.residual_groups[group_index]
    reduced, pe, e = st.group_layout[group_index]
    if pe is None:
        return None
    n, m = along.shape
    out = np.full((n, m), np.nan)
    blocks = group.indices[pe]
    compiled = kernels.available()
    for a in range(0, n, EFFECT_CHUNK):
        sl = slice(a, min(a + EFFECT_CHUNK, n))
        # G^T = J_e Q_pp + sum_a J_a Q_re (m, d) per observation (Q symmetric), gathered in place.
        parts = [(jac[pe][sl], q.eliminated_blocks[e], blocks[sl])]
        parts += [(jac[pa][sl], q.cross_incidence[e][sa], st.incidence_of[(group_index, pa)][sl]) for pa, sa in reduced]
        if compiled:
            g = np.empty((sl.stop - sl.start, m, q.eliminated_blocks[e].shape[1]))
            for k, (j, cofactor, index) in enumerate(parts):
                kernels.matmul_gather_scatter(np.ascontiguousarray(j), cofactor, index, g, overwrite=(k == 0))
        else:
            g = sum(np.matmul(j, cofactor[index]) for j, cofactor, index in parts)
        if whitening is None:
            # J_w already carries sqrt(p) / sigma; W e_i nabla_i = sqrt(p) e_i delta0 / sqrt(r) (along).
            scale = along[sl] if weights is None else along[sl] * np.sqrt(weights[sl])[:, None]
            out[sl] = np.sqrt(np.sum(g * g, axis=2)) * scale
        else:
            wc = whitening[sl] if weights is None else whitening[sl] * np.sqrt(weights[sl])[:, None, None]
            effect = np.matmul(wc.transpose(0, 2, 1), g) * along[sl][:, :, None]  # (W e_c)^T G^T per component c
            out[sl] = np.sqrt(np.sum(effect * effect, axis=2))
    return np.where(np.isfinite(along), out, np.nan)


def _projected_compiled(st, q, group_index, jac, shape):
    """diag(J_o Q J_o^T) per observation row with the compiled quadratic-form kernel.

    The cofactor blocks are read in place (the slots of Q_rr, stacked Q_pp and Q_re); the two cross
    orderings of a pair of blocks are equal (Q symmetric), so each pair is taken once, doubled.
    """
    group = st.problem.residual_groups[group_index]
    reduced, pe, e = st.group_layout[group_index]
    projected = np.zeros(shape)
    for ia, (pa, sa) in enumerate(reduced):
        for pb, sb in reduced[ia:]:
            factor = 1.0 if pa == pb else 2.0
            for selection, array, base, ld in q.block_parts(sa, group.indices[pa], sb, group.indices[pb]):
                if selection is None:
                    kernels.quadratic_rows(jac[pa], jac[pb], array, base, ld, projected, factor)
                    continue
                part = np.zeros((len(selection), shape[1]))
                kernels.quadratic_rows(jac[pa][selection], jac[pb][selection], array, base, ld, part, factor)
                projected[selection] += part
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
