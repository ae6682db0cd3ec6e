"""Posterior cofactors from the reduced normal equations, by selected inversion of their factor.

With the undamped normal matrix N = [[U, W], [W^T, V]] at the solution (whitened, so the
cofactor matrix equals the covariance for sigma0 = 1):

    Q_rr = S^-1,                      S = U - W V^-1 W^T
    Q_re = -Q_rr W V^-1               (per point p: -sum_i Q_rr[:, node_i] Y_i, Y_i = W_i V_p^-1)
    Q_pp = V_p^-1 - sum_i Y_i^T Q_re[node_i, p]

The covariance is sigma0^2 Q.  No statistic needs the whole Q_rr: the sigmas need its diagonal
blocks, the point cofactors the blocks Q_rr[node_i, node_j] of reduced nodes that share a point,
and the redundancy numbers those of nodes that share an observation.  These are exactly the
blocks of S, and S's pattern is within that of its Cholesky factor, so Q_rr is computed on the
factor's pattern by Takahashi's recurrence (:mod:`frame.adjustment.selected_inversion`) and kept
on the block pattern of S (:attr:`Cofactors.reduced_slots`, the slot layout of S itself); any
other entry (a trajectory's coefficients that no observation connects, a caller's choice) is
read from the factor's pattern or solved for.  The cost grows like the factorisation's, not like
the square of the reduced unknowns.

With several eliminated sets, Q_re and Q_pp are formed for each (the blocks of one set, and
their cross terms with the reduced unknowns); the cofactors between blocks of two different
eliminated sets are not formed (no observation touches two of them, so no statistic needs them).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from . import kernels
from .linear_solvers import cholesky_factor
from .normal_equations import Linearization, NormalEquationStructure, ReducedSystem, incidence_pairs
from .scatter import scatter_add
from .selected_inversion import SelectedInverse

__all__ = ["Cofactors", "cofactors"]


@dataclass
class Cofactors:
    """Cofactor blocks at the solution.

    Attributes
    ----------
    structure : NormalEquationStructure
    inverse : SelectedInverse
        Q_rr = S^-1 on the pattern of the Cholesky factor of S (fixed coordinates: see
        :meth:`reduced_entries`, which applies the free mask).
    reduced_slots : dict (set pair) -> ndarray (n_slots, k_a, k_b)
        Q_rr on the block pattern of S, in the slot layout of S
        (``structure.slot_tables``), zero rows/columns for fixed coordinates.
    cross_incidence : list (per eliminated set) of list (per reduced set) of ndarray (n_inc, k_s, d)
        Q_re for every incidence of every reduced set with the blocks of each eliminated set.
    eliminated_blocks : list of ndarray (size_e, d_e, d_e)
        Q of every block of every eliminated set (``structure.eliminated_sets`` order).
    """

    structure: NormalEquationStructure
    inverse: SelectedInverse
    reduced_slots: dict
    cross_incidence: list = field(default_factory=list)
    eliminated_blocks: list = field(default_factory=list)

    def __post_init__(self):
        self._transposed = {}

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

    # -- Q_rr -------------------------------------------------------------------------------------
    def reduced_entries(self, rows, columns) -> np.ndarray:
        """Entries Q_rr[rows, columns] (broadcast integer arrays of reduced indices); 0 at fixed coordinates."""
        rows, columns = np.broadcast_arrays(np.asarray(rows, dtype=np.int64), np.asarray(columns, dtype=np.int64))
        free = self.structure.reduced_free
        return np.where(free[rows] & free[columns], self.inverse.entries(rows, columns), 0.0)

    def reduced_submatrix(self, rows, columns=None) -> np.ndarray:
        """The dense block Q_rr[ix_(rows, columns)] (default: the square block of ``rows``)."""
        rows = np.asarray(rows, dtype=np.int64).ravel()
        columns = rows if columns is None else np.asarray(columns, dtype=np.int64).ravel()
        return self.reduced_entries(rows[:, None], columns[None, :])

    def reduced_diagonal(self) -> np.ndarray:
        """diag(Q_rr) (n_reduced,), 0 at fixed coordinates."""
        index = np.arange(self.structure.n_reduced)
        return self.reduced_entries(index, index)

    def reduced_block(self, set_index: int, nodes_a, set_b: int | None = None, nodes_b=None) -> np.ndarray:
        """Q_rr blocks (n, k_a, k_b) between node pairs (default: the diagonal blocks of ``nodes_a``)."""
        set_b = set_index if set_b is None else set_b
        nodes_a = np.asarray(nodes_a, dtype=np.int64)
        nodes_b = nodes_a if nodes_b is None else np.asarray(nodes_b, dtype=np.int64)
        st = self.structure
        ka, kb = st.reduced_sets[set_index].tangent_dim, st.reduced_sets[set_b].tangent_dim
        out = np.empty((len(nodes_a), ka, kb))
        for selection, array, base, ld in self.block_parts(set_index, nodes_a, set_b, nodes_b):
            index = np.arange(len(nodes_a)) if selection is None else selection
            flat = array.reshape(-1)
            out[index] = flat[base[:, None, None] + np.arange(ka)[:, None] * ld + np.arange(kb)]
        return out

    def block_parts(self, sa: int, nodes_a, sb: int, nodes_b):
        """Where the blocks Q_rr[node_a, node_b] (k_a, k_b) can be read in place, for the kernels.

        Returns a list of ``(selection, array, base, ld)``: for the pairs ``selection`` (None: all),
        block p is ``array.flat[base[p] + u * ld + v]`` (u < k_a, v < k_b).  Blocks of S come from
        :attr:`reduced_slots` (or their transposed copy, made once per set pair); any other
        block is gathered from the selected inverse into a new array.
        """
        st = self.structure
        nodes_a = np.asarray(nodes_a, dtype=np.int64)
        nodes_b = np.asarray(nodes_b, dtype=np.int64)
        ka, kb = st.reduced_sets[sa].tangent_dim, st.reduced_sets[sb].tangent_dim
        pair, slots, transposed, found = st.find_slots(sa, nodes_a, sb, nodes_b)
        parts = []
        n = len(nodes_a)
        for wanted, flip in ((found & ~transposed, False), (found & transposed, True)):
            if not wanted.any():
                continue
            selection = None if wanted.all() else np.flatnonzero(wanted)
            chosen = slots if selection is None else slots[selection]
            array = self._transposed_slots(pair) if flip else self.reduced_slots[pair]
            parts.append((selection, array, chosen * (ka * kb), kb))
        if not found.all():
            missing = np.flatnonzero(~found)
            rows = st.node_offsets(sa, nodes_a[missing])[:, None] + np.arange(ka)
            cols = st.node_offsets(sb, nodes_b[missing])[:, None] + np.arange(kb)
            gathered = np.ascontiguousarray(self.reduced_entries(rows[:, :, None], cols[:, None, :]))
            parts.append((None if len(missing) == n else missing, gathered, np.arange(len(missing)) * (ka * kb), kb))
        return parts

    def _transposed_slots(self, pair):
        array = self._transposed.get(pair)
        if array is None:
            array = np.ascontiguousarray(self.reduced_slots[pair].transpose(0, 2, 1))
            self._transposed[pair] = array
        return array


def _reduced_slot_cofactors(st: NormalEquationStructure, inverse: SelectedInverse) -> dict:
    """Q_rr on the block pattern of S, slot by slot (every entry is on the factor's pattern)."""
    out = {}
    free = st.reduced_free
    for pair, table in st.slot_tables.items():
        sa, sb = pair
        ka, kb = st.reduced_sets[sa].tangent_dim, st.reduced_sets[sb].tangent_dim
        n_b = len(st.reduced_sets[sb])
        rows = (st.node_offsets(sa, table // n_b)[:, None] + np.arange(ka))[:, :, None]
        cols = (st.node_offsets(sb, table % n_b)[:, None] + np.arange(kb))[:, None, :]
        out[pair] = np.where(free[rows] & free[cols], inverse.entries(rows, cols), 0.0)
    return out


def cofactors(structure: NormalEquationStructure, lin: Linearization, linear_solver=None) -> Cofactors:
    """Cofactor matrices at the linearization ``lin`` (normally the solution).

    ``linear_solver``: the backend whose Cholesky factor is inverted
    (:func:`frame.adjustment.linear_solvers.cholesky_factor`); None: the fastest installed.
    """
    st = structure
    system = ReducedSystem(st, lin)
    S, _, v_inverses, _ = system.reduce(0.0)
    inverse = SelectedInverse(*cholesky_factor(S, linear_solver))
    q = Cofactors(structure=st, inverse=inverse, reduced_slots=_reduced_slot_cofactors(st, inverse))
    compiled = kernels.available()
    for e, eliminated in enumerate(st.eliminated_sets):
        if not eliminated.size:
            q.cross_incidence.append([np.zeros((0, s.tangent_dim, eliminated.dim)) for s in st.reduced_sets])
            q.eliminated_blocks.append(np.zeros((0, eliminated.dim, eliminated.dim)))
            continue
        v_inv = v_inverses[e] * (eliminated.free[:, :, None] & eliminated.free[:, None, :])
        point_cofactors = _point_cofactors_compiled if compiled else _point_cofactors_numpy
        cross_e, q_pp = point_cofactors(st, eliminated, system.w_incidence[e], v_inv, q)
        q.cross_incidence.append(cross_e)
        q.eliminated_blocks.append(q_pp)
    return q


def _point_cofactors_numpy(st, eliminated, w_incidence, v_inv, q: Cofactors):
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
            blocks = q.reduced_block(sa, nodes_a[ia], sb, nodes_b[ib])
            acc -= scatter_add(ia, np.matmul(blocks, y[sb][ib]), len(points_a))
        cross.append(acc)
        q_pp -= scatter_add(points_a, np.matmul(y[sa].transpose(0, 2, 1), acc), eliminated.size)
    q_pp = 0.5 * (q_pp + q_pp.transpose(0, 2, 1))
    return cross, q_pp


def _point_cofactors_compiled(st, eliminated, w_incidence, v_inv, q: Cofactors):
    """Q_re per incidence and Q_pp per block with the compiled kernels (Q_rr blocks read in place).

    Q_re[i] = -sum_j Q_rr[node_i, node_j] Y_j over the incidences j of the block of incidence i,
    Q_pp = V^-1 - sum_i Y_i^T Q_re[i].  The pairs (i, j) sharing a block are the structure's
    Schur pairs, each stored once with the slot of its Q_rr block B = Q_rr[node_i, node_j]: it
    adds B Y_j to incidence i and B^T Y_i to incidence j (once for a pair of an incidence with
    itself), reading B from the slots of S or from their transposed copy.
    """
    d = eliminated.dim
    y = []
    for w, (points, _) in zip(w_incidence, eliminated.incidences):
        out = np.empty_like(w)
        kernels.matmul_gather_scatter(w, v_inv, points, out, overwrite=True)  # Y_i = W_i V_p^-1
        y.append(out)
    cross = [np.zeros((len(points), s.tangent_dim, d)) for (points, _), s in zip(eliminated.incidences, st.reduced_sets)]
    for sa, sb, ia, ib, slots, pair in eliminated.schur_pairs:
        ka, kb = st.reduced_sets[sa].tangent_dim, st.reduced_sets[sb].tangent_dim
        base = slots * (ka * kb)
        kernels.strided_block_matmul(q.reduced_slots[pair], base, kb, ka, y[sb], ib, cross[sa], ia, sign=-1.0)
        mirror = np.flatnonzero(ia != ib) if sa == sb else None
        if mirror is not None and len(mirror) == 0:
            continue
        transposed = q._transposed_slots(pair)
        if mirror is None:
            kernels.strided_block_matmul(transposed, base, ka, kb, y[sa], ia, cross[sb], ib, sign=-1.0)
        else:
            kernels.strided_block_matmul(transposed, base[mirror], ka, kb, y[sa], ia[mirror], cross[sb], ib[mirror],
                                         sign=-1.0)
    q_pp = v_inv.copy()
    for sa, (points_a, _) in enumerate(eliminated.incidences):
        kernels.matmul_gather_scatter(
            y[sa], cross[sa], np.arange(len(cross[sa])), q_pp, out_index=points_a, sign=-1.0, transpose_a=True
        )
    q_pp = 0.5 * (q_pp + q_pp.transpose(0, 2, 1))
    return cross, q_pp
