"""Posterior cofactors from the reduced normal equations: Q_xx of reduced parameters and points.

With the undamped normal matrix N = [[U, W], [W^T, V]] at the solution (whitened, so the
cofactor matrix equals the covariance for sigma0 = 1):

    Q_rr = S^-1,                      S = U - W V^-1 W^T
    Q_re = -Q_rr W V^-1               (per point p: -sum_i Q_rr[:, node_i] Y_i, Y_i = W_i V_p^-1)
    Q_pp = V_p^-1 - sum_i Y_i^T Q_re[node_i, p]

The covariance is sigma0^2 Q.  Q_rr is formed densely (one solve per reduced unknown, with the
same factorisation), so this is meant for blocks up to some ten thousand reduced unknowns; the
point blocks and the cross terms come from vectorised gathers of Q_rr over point incidences.
With several eliminated sets, Q_re and Q_pp are formed for each (the blocks of one set, and
their cross terms with the reduced unknowns); the cofactors between blocks of two different
eliminated sets are not formed (no observation touches two of them, so no statistic needs them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from . import kernels
from .linear_solvers import factorize
from .normal_equations import Linearization, NormalEquationStructure, ReducedSystem, incidence_pairs
from .scatter import scatter_add

__all__ = ["Cofactors", "cofactors", "MAX_DENSE_REDUCED"]

#: Largest reduced system whose inverse is formed densely (memory 8 n^2 bytes).
MAX_DENSE_REDUCED = 16000


@dataclass
class Cofactors:
    """Cofactor blocks at the solution.

    Attributes
    ----------
    reduced : ndarray (n_r, n_r)
        Q_rr (zero rows/columns for fixed coordinates).
    cross_incidence : list (per eliminated set) of list (per reduced set) of ndarray (n_inc, k_s, d)
        Q_re for every incidence of every reduced set with the blocks of each eliminated set.
    eliminated_blocks : list of ndarray (size_e, d_e, d_e)
        Q of every block of every eliminated set (``structure.eliminated_sets`` order).
    """

    structure: NormalEquationStructure
    reduced: np.ndarray
    cross_incidence: list
    eliminated_blocks: list

    def eliminated(self, name: str) -> np.ndarray:
        """Q blocks (size, d, d) of the eliminated set ``name``."""
        try:
            return self.eliminated_blocks[self.structure.eliminated_index[name]]
        except KeyError:
            raise InputError(f"cofactors: {name!r} is not an eliminated parameter set (eliminated: "
                             f"{sorted(self.structure.eliminated_index)})") from None

    @property
    def points(self) -> np.ndarray:
        """Q_pp (n_p, 3, 3) of the eliminated set ``points`` (every block's points)."""
        return self.eliminated("points")

    def reduced_block(self, set_index: int, nodes_a, set_b: int | None = None, nodes_b=None) -> np.ndarray:
        """Q_rr blocks (n, k_a, k_b) between node pairs (default: the diagonal blocks of ``nodes_a``)."""
        st = self.structure
        set_b = set_index if set_b is None else set_b
        nodes_b = nodes_a if nodes_b is None else nodes_b
        ka = st.reduced_sets[set_index].tangent_dim
        kb = st.reduced_sets[set_b].tangent_dim
        rows = st.node_offsets(set_index, np.asarray(nodes_a))[:, None] + np.arange(ka)
        cols = st.node_offsets(set_b, np.asarray(nodes_b))[:, None] + np.arange(kb)
        return self.reduced[rows[:, :, None], cols[:, None, :]]


def cofactors(structure: NormalEquationStructure, lin: Linearization, linear_solver=None) -> Cofactors:
    """Cofactor matrices at the linearization ``lin`` (normally the solution)."""
    st = structure
    if st.n_reduced > MAX_DENSE_REDUCED:
        raise InputError(
            f"posterior covariance: {st.n_reduced} reduced unknowns exceed the dense limit {MAX_DENSE_REDUCED}; "
            "switch covariances off for this block"
        )
    system = ReducedSystem(st, lin)
    _, _, info = system.solve(0.0, lambda m, check_rank=False: factorize(m, backend=linear_solver))
    factor = info["factor"]
    free = st.reduced_free.astype(float)
    q_rr = np.zeros((st.n_reduced, st.n_reduced))
    chunk = 512
    for start in range(0, st.n_reduced, chunk):
        stop = min(start + chunk, st.n_reduced)
        rhs = np.zeros((st.n_reduced, stop - start))
        rhs[np.arange(start, stop), np.arange(stop - start)] = 1.0
        q_rr[:, start:stop] = factor.solve(rhs).reshape(st.n_reduced, -1)
    q_rr *= free[:, None] * free[None, :]
    q_rr = 0.5 * (q_rr + q_rr.T)
    cross, blocks = [], []
    compiled = kernels.available()
    for e, eliminated in enumerate(st.eliminated_sets):
        if not eliminated.size:
            cross.append([np.zeros((0, s.tangent_dim, eliminated.dim)) for s in st.reduced_sets])
            blocks.append(np.zeros((0, eliminated.dim, eliminated.dim)))
            continue
        v_inv = info["V_inv"][e] * (eliminated.free[:, :, None] & eliminated.free[:, None, :])
        point_cofactors = _point_cofactors_compiled if compiled else _point_cofactors_numpy
        cross_e, q_pp = point_cofactors(st, eliminated, system.w_incidence[e], v_inv, q_rr)
        cross.append(cross_e)
        blocks.append(q_pp)
    return Cofactors(structure=st, reduced=q_rr, cross_incidence=cross, eliminated_blocks=blocks)


def _point_cofactors_numpy(st, eliminated, w_incidence, v_inv, q_rr):
    """Q_re per incidence and Q_pp per block of one eliminated set by gathered blocks (no compiler)."""
    y = [np.matmul(w, v_inv[points]) for w, (points, _) in zip(w_incidence, eliminated.incidences)]
    q_pp = v_inv.copy()
    cross = []
    for sa, (points_a, nodes_a) in enumerate(eliminated.incidences):
        acc = np.zeros((len(points_a), st.reduced_sets[sa].tangent_dim, eliminated.dim))
        for sb, (points_b, nodes_b) in enumerate(eliminated.incidences):
            ia, ib = incidence_pairs(points_a, points_b, same=False)
            if len(ia) == 0:
                continue
            blocks = _gather(q_rr, st, sa, nodes_a[ia], sb, nodes_b[ib])
            acc -= scatter_add(ia, np.matmul(blocks, y[sb][ib]), len(points_a))
        cross.append(acc)
        q_pp -= scatter_add(points_a, np.matmul(y[sa].transpose(0, 2, 1), acc), eliminated.size)
    q_pp = 0.5 * (q_pp + q_pp.transpose(0, 2, 1))
    return cross, q_pp


def _point_cofactors_compiled(st, eliminated, w_incidence, v_inv, q_rr):
    """Q_re per incidence and Q_pp per block with the compiled kernels (no gathered Q_rr blocks).

    Q_re[i] = -sum_j Q_rr[node_i, node_j] Y_j over the incidences j of the block of incidence i,
    Q_pp = V^-1 - sum_i Y_i^T Q_re[i]; the Q_rr blocks are read in place from the dense matrix.
    """
    d, n_r = eliminated.dim, st.n_reduced
    y = []
    for w, (points, _) in zip(w_incidence, eliminated.incidences):
        out = np.empty_like(w)
        kernels.matmul_gather_scatter(w, v_inv, points, out, overwrite=True)  # Y_i = W_i V_p^-1
        y.append(out)
    q_pp = v_inv.copy()
    cross = []
    for sa, (points_a, nodes_a) in enumerate(eliminated.incidences):
        ka = st.reduced_sets[sa].tangent_dim
        acc = np.zeros((len(points_a), ka, d))
        for sb, (points_b, nodes_b) in enumerate(eliminated.incidences):
            ia, ib = incidence_pairs(points_a, points_b, same=False)
            if len(ia) == 0:
                continue
            base = st.node_offsets(sa, nodes_a[ia]) * n_r + st.node_offsets(sb, nodes_b[ib])
            kernels.strided_block_matmul(q_rr, base, n_r, ka, y[sb], ib, acc, ia, sign=-1.0)
        cross.append(acc)
        kernels.matmul_gather_scatter(
            y[sa], acc, np.arange(len(acc)), q_pp, out_index=points_a, sign=-1.0, transpose_a=True
        )
    q_pp = 0.5 * (q_pp + q_pp.transpose(0, 2, 1))
    return cross, q_pp


def _gather(q, st, sa, nodes_a, sb, nodes_b):
    ka, kb = st.reduced_sets[sa].tangent_dim, st.reduced_sets[sb].tangent_dim
    rows = st.node_offsets(sa, nodes_a)[:, None] + np.arange(ka)
    cols = st.node_offsets(sb, nodes_b)[:, None] + np.arange(kb)
    return q[rows[:, :, None], cols[:, None, :]]
