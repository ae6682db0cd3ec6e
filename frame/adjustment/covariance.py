"""Posterior cofactors from the reduced normal equations: Q_xx of reduced parameters and points.

With the undamped normal matrix N = [[U, W], [W^T, V]] at the solution (whitened, so the
cofactor matrix equals the covariance for sigma0 = 1):

    Q_rr = S^-1,                      S = U - W V^-1 W^T
    Q_re = -Q_rr W V^-1               (per point p: -sum_i Q_rr[:, node_i] Y_i, Y_i = W_i V_p^-1)
    Q_pp = V_p^-1 - sum_i Y_i^T Q_re[node_i, p]

The covariance is sigma0^2 Q.  Q_rr is formed densely (one solve per reduced unknown, with the
same factorisation), so this is meant for blocks up to some ten thousand reduced unknowns; the
point blocks and the cross terms come from vectorised gathers of Q_rr over point incidences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from . import kernels
from .linear_solvers import factorize
from .normal_equations import Linearization, NormalEquationStructure, ReducedSystem, incidence_pairs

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
    cross_incidence : list of ndarray (n_inc_s, k_s, d)
        Q_re for every point incidence of every reduced set.
    points : ndarray (n_p, d, d)
        Q_pp of every point.
    """

    structure: NormalEquationStructure
    reduced: np.ndarray
    cross_incidence: list
    points: np.ndarray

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
    cross, q_pp = [], np.zeros((st.n_points, st.point_dim, st.point_dim))
    if st.n_points and kernels.available():
        v_inv = info["V_inv"] * (st.point_free[:, :, None] & st.point_free[:, None, :])
        cross, q_pp = _point_cofactors_compiled(st, system, v_inv, q_rr)
    elif st.n_points:
        v_inv = info["V_inv"] * (st.point_free[:, :, None] & st.point_free[:, None, :])
        y = [np.matmul(w, v_inv[points]) for w, (points, _) in zip(system.w_incidence, st.incidences)]
        q_pp = v_inv.copy()
        for sa, (points_a, nodes_a) in enumerate(st.incidences):
            acc = np.zeros((len(points_a), st.reduced_sets[sa].tangent_dim, st.point_dim))
            for sb, (points_b, nodes_b) in enumerate(st.incidences):
                ia, ib = incidence_pairs(points_a, points_b, same=False)
                if len(ia) == 0:
                    continue
                blocks = _gather(q_rr, st, sa, nodes_a[ia], sb, nodes_b[ib])
                acc -= _scatter_rows(ia, np.matmul(blocks, y[sb][ib]), len(points_a))
            cross.append(acc)
            q_pp -= _scatter_rows(points_a, np.matmul(y[sa].transpose(0, 2, 1), acc), st.n_points)
        q_pp = 0.5 * (q_pp + q_pp.transpose(0, 2, 1))
    return Cofactors(structure=st, reduced=q_rr, cross_incidence=cross, points=q_pp)


def _point_cofactors_compiled(st, system, v_inv, q_rr):
    """Q_re per incidence and Q_pp per point with the compiled kernels (no gathered Q_rr blocks).

    Q_re[i] = -sum_j Q_rr[node_i, node_j] Y_j over the incidences j of the point of incidence i,
    Q_pp = V^-1 - sum_i Y_i^T Q_re[i]; the Q_rr blocks are read in place from the dense matrix.
    """
    d, n_r = st.point_dim, st.n_reduced
    y = []
    for w, (points, _) in zip(system.w_incidence, st.incidences):
        out = np.empty_like(w)
        kernels.matmul_gather_scatter(w, v_inv, points, out, overwrite=True)  # Y_i = W_i V_p^-1
        y.append(out)
    q_pp = v_inv.copy()
    cross = []
    for sa, (points_a, nodes_a) in enumerate(st.incidences):
        ka = st.reduced_sets[sa].tangent_dim
        acc = np.zeros((len(points_a), ka, d))
        for sb, (points_b, nodes_b) in enumerate(st.incidences):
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


def _scatter_rows(index, values, n):
    from .scatter import scatter_add

    return scatter_add(index, values, n)
