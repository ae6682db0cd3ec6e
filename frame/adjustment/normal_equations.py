"""Normal equations with the Schur complement of eliminated blocks (the chapter's reduced normal equations).

With whitened residuals r (W (f(x) - l), W = diag(1 / sigma) or the inverse Cholesky factor of
an observation's covariance, times the square root of any robust weight) and their tangent
Jacobian J = [J_r J_e] split into reduced parameters (EO, interior, trajectories) and
eliminated blocks (points), the Gauss-Newton / Levenberg-Marquardt step solves

    [ U    W ] [dr]   [b_r]        U = J_r^T J_r + lambda D_r,   W = J_r^T J_e,
    [ W^T  V ] [de] = [b_e],       V = J_e^T J_e + lambda D_e,   b = -J^T r.

V is block diagonal (one 3x3 block per point), so the points are eliminated:

    S dr = b_r - W V^-1 b_e,       S = U - W V^-1 W^T          (reduced normal equations)
    de_p = V_p^-1 (b_e,p - W_p^T dr)                           (back-substitution)

Several parameter sets may be eliminated (points, per-observation nuisance blocks): V is then
block diagonal over all their blocks as long as no observation touches two eliminated blocks,
so every residual group may read at most one eliminated set, once (a group that reads two is
refused with the names of both: its observations would couple their blocks).  Each eliminated
set contributes its own term, S = U - sum_e W_e V_e^-1 W_e^T.

S is sparse: two reduced blocks couple only where one observation, or one point, touches both.
The sparsity pattern of S is computed once per problem (:class:`NormalEquationStructure`); each
iteration only fills values, by block products over all observations (pairs of point-incidences
for the Schur term), never a Python loop over points or observations: with the compiled kernels
of :mod:`frame.adjustment.kernels` (gather, product and accumulation in one pass), otherwise
with vectorised numpy (stacked products, bincount scatters, sorted reduceat).

Fixed tangent coordinates have their Jacobian columns zeroed; their rows and columns of S and V
are then empty and get a unit diagonal, so their increments solve to exactly zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, NotSolvableError
from . import kernels
from .problem import Problem
from .scatter import scatter_add

__all__ = ["NormalEquationStructure", "EliminatedSet", "GroupLayout", "Linearization", "ReducedSystem", "incidence_pairs"]

#: Schur-complement pairs processed per chunk (bounds memory to a few hundred MB).
SCHUR_CHUNK_PAIRS = 400_000


@dataclass
class _Contribution:
    """Blocks of one kind added into canonical slots of S: values (n, k_a, k_b) of set pair (a, b)."""

    pair: tuple  # canonical (set index a, set index b)
    slots: np.ndarray  # (n,) slot index in that pair's slot table
    swap_sets: bool  # values come as (b, a) blocks: transpose all
    transpose: np.ndarray  # (n,) bool, same-set blocks whose nodes were swapped
    symmetrize: np.ndarray  # (n,) bool, cross terms landing on a diagonal slot: add v + v^T


class EliminatedSet:
    """A parameter set eliminated by the Schur complement, and how the reduced sets see it.

    Attributes
    ----------
    parameter_set : ParameterSet
    name : str
    size, dim : int
        Blocks (points) and their tangent dimension d.
    free : ndarray of bool, shape (size, dim)
    incidences : list of (blocks, nodes), one per reduced set
        The unique pairs (eliminated block, reduced node) that some observation touches.
    schur_pairs : list of (sa, sb, ia, ib, slots, pair)
        Pairs of incidences of reduced sets sa <= sb that share an eliminated block, with the
        slot of S every product Y_ia W_ib^T lands in (point order: the compiled kernel's input).
    """

    def __init__(self, parameter_set):
        self.parameter_set = parameter_set
        self.name = parameter_set.name
        self.size = len(parameter_set)
        self.dim = parameter_set.tangent_dim
        self.free = parameter_set.free.copy()
        self.incidences = []
        self.schur_pairs = []
        self._sorted_schur = None

    @property
    def schur_contributions(self):
        """Schur pairs in slot order ``(sa, sb, ia, ib, handle)``: their blocks sum into slots by
        one reduceat (the numpy path); sorted on first use."""
        if self._sorted_schur is None:
            self._sorted_schur = []
            for sa, sb, ia, ib, slot, pair in self.schur_pairs:
                order = np.argsort(slot, kind="stable")
                none = np.zeros(len(slot), dtype=bool)
                contribution = _Contribution(pair=pair, slots=slot[order], swap_sets=False, transpose=none, symmetrize=none)
                self._sorted_schur.append((sa, sb, ia[order], ib[order], {"contribution": contribution}))
        return self._sorted_schur


class GroupLayout(NamedTuple):
    """Which inputs of a residual group are reduced, and which (at most one) is eliminated.

    ``reduced``: (input position, reduced set index) pairs; ``eliminated_position``: the input
    that reads an eliminated set, and ``eliminated_set`` its index in
    ``NormalEquationStructure.eliminated_sets`` (both None when the group touches none).
    """

    reduced: list
    eliminated_position: int | None
    eliminated_set: int | None


class NormalEquationStructure:
    """Everything about the normal equations that does not change between iterations.

    Parameters
    ----------
    problem : Problem
        Any number of parameter sets may have ``eliminate=True`` (points, per-observation
        nuisance blocks); every residual group touches at most one of them, and that one at
        most once, so that V stays block diagonal (module docstring).
    """

    def __init__(self, problem: Problem):
        self.problem = problem
        sets = list(problem.parameter_sets.values())
        self.eliminated_sets = [EliminatedSet(s) for s in sets if s.eliminate]
        self.eliminated_index = {e.name: i for i, e in enumerate(self.eliminated_sets)}
        self.reduced_sets = [s for s in sets if not s.eliminate]
        self.set_index = {s.name: i for i, s in enumerate(self.reduced_sets)}
        self.set_offset = np.zeros(len(self.reduced_sets) + 1, dtype=np.int64)
        for i, s in enumerate(self.reduced_sets):
            self.set_offset[i + 1] = self.set_offset[i] + len(s) * s.tangent_dim
        self.n_reduced = int(self.set_offset[-1])

        # Per group: which inputs are reduced (position, set index) and which is eliminated.
        self.group_layout = []
        for group in problem.residual_groups:
            reduced = []
            eliminated = None
            for position, name in enumerate(group.parameter_sets):
                e = self.eliminated_index.get(name)
                if e is None:
                    reduced.append((position, self.set_index[name]))
                    continue
                if eliminated is not None:
                    other = group.parameter_sets[eliminated[0]]
                    if other == name:
                        raise InputError(f"residual group {group.name!r} touches the eliminated set {name!r} twice")
                    raise InputError(
                        f"residual group {group.name!r} touches two eliminated sets, {other!r} and {name!r}: its "
                        "observations would couple their blocks, and the eliminated part of the normal equations "
                        "would no longer be block diagonal; make one parameter set of the joint blocks, or keep one "
                        "of the two sets reduced (eliminate=False)")
                eliminated = (position, e)
            self.group_layout.append(GroupLayout(reduced, *(eliminated or (None, None))))
        self._slot_keys = {}  # canonical pair -> list of key arrays (node_a * n_b + node_b)
        pending = []
        # U: pairs of reduced inputs of one observation.
        self.u_contributions = []
        for g, (reduced, _, _) in enumerate(self.group_layout):
            group = problem.residual_groups[g]
            for ia, (pa, sa) in enumerate(reduced):
                for pb, sb in reduced[ia:]:
                    handle = self._register(sa, group.indices[pa], sb, group.indices[pb], cross=(pa != pb))
                    pending.append(handle)
                    self.u_contributions.append((g, pa, pb, handle))

        # Incidences: unique (eliminated block, reduced node) pairs per eliminated and reduced set.
        self.incidence_of = {}  # (group, position) -> incidence index per observation
        schur = []
        for e, eliminated in enumerate(self.eliminated_sets):
            for s_index in range(len(self.reduced_sets)):
                keys, owners = [], []
                for g, (reduced, pe, ge) in enumerate(self.group_layout):
                    if ge != e:
                        continue
                    group = problem.residual_groups[g]
                    for pa, sa in reduced:
                        if sa == s_index:
                            keys.append(group.indices[pe] * len(self.reduced_sets[s_index]) + group.indices[pa])
                            owners.append((g, pa))
                if not keys:
                    eliminated.incidences.append((np.zeros(0, np.int64), np.zeros(0, np.int64)))
                    continue
                unique, inverse = np.unique(np.concatenate(keys), return_inverse=True)
                n_nodes = len(self.reduced_sets[s_index])
                eliminated.incidences.append((unique // n_nodes, unique % n_nodes))
                start = 0
                for (g, pa), k in zip(owners, keys):
                    self.incidence_of[(g, pa)] = inverse[start : start + len(k)]
                    start += len(k)
            # Schur: pairs of incidences sharing an eliminated block.
            incidences = eliminated.incidences
            for sa in range(len(self.reduced_sets)):
                for sb in range(sa, len(self.reduced_sets)):
                    ia, ib = incidence_pairs(incidences[sa][0], incidences[sb][0], same=(sa == sb))
                    if len(ia) == 0:
                        continue
                    if sa == sb:
                        # Y_i W_j^T = (Y_j W_i^T)^T: order each pair so the first node is the
                        # smaller one, and every block lands in its slot untransposed.
                        nodes = incidences[sa][1]
                        flip = nodes[ia] > nodes[ib]
                        ia, ib = np.where(flip, ib, ia), np.where(flip, ia, ib)
                    handle = self._register(sa, incidences[sa][1][ia], sb, incidences[sb][1][ib], cross=False)
                    pending.append(handle)
                    schur.append((e, sa, sb, ia, ib, handle))
        self._finalize(pending)
        # Schur pairs in point order (the incidences of one point are read together, so they
        # stay in cache) with the slot of every pair: what the compiled kernel takes.
        for e, sa, sb, ia, ib, h in schur:
            self.eliminated_sets[e].schur_pairs.append((sa, sb, ia, ib, h["contribution"].slots, h["contribution"].pair))

    # -- pattern -------------------------------------------------------------------------------
    def _register(self, sa, nodes_a, sb, nodes_b, cross):
        """Record blocks at (node_a of set a, node_b of set b); returns a handle resolved later."""
        swap = sa > sb
        if swap:
            sa, sb, nodes_a, nodes_b = sb, sa, nodes_b, nodes_a
        transpose = np.zeros(len(nodes_a), dtype=bool)
        if sa == sb:
            transpose = nodes_a > nodes_b
            nodes_a, nodes_b = np.minimum(nodes_a, nodes_b), np.maximum(nodes_a, nodes_b)
        n_b = len(self.reduced_sets[sb])
        key = nodes_a.astype(np.int64) * n_b + nodes_b
        self._slot_keys.setdefault((sa, sb), []).append(key)
        symmetrize = (nodes_a == nodes_b) & np.asarray(cross, dtype=bool) if sa == sb else np.zeros(len(key), dtype=bool)
        return {"pair": (sa, sb), "key": key, "swap": swap, "transpose": transpose, "symmetrize": symmetrize}

    def _finalize(self, pending):
        self.slot_tables = {}
        lookups = {}
        for pair, keys in self._slot_keys.items():
            keys = np.concatenate(keys)
            n_keys = len(self.reduced_sets[pair[0]]) * len(self.reduced_sets[pair[1]])
            if n_keys <= max(4 * len(keys), 1 << 20):
                # Few possible blocks (a dense key space): mark and count instead of sorting.
                present = np.zeros(n_keys, dtype=bool)
                present[keys] = True
                self.slot_tables[pair] = np.flatnonzero(present)
                lookups[pair] = np.cumsum(present) - 1
            else:
                self.slot_tables[pair] = np.unique(keys)
        for handle in pending:
            table = self.slot_tables[handle["pair"]]
            key = handle.pop("key")
            lookup = lookups.get(handle["pair"])
            handle["contribution"] = _Contribution(
                pair=handle["pair"],
                slots=lookup[key] if lookup is not None else np.searchsorted(table, key),
                swap_sets=handle["swap"],
                transpose=handle["transpose"],
                symmetrize=handle["symmetrize"],
            )
        # CSR pattern: every slot block, mirrored below the diagonal, plus the full diagonal.
        rows, cols, self.slot_positions = [], [], {}
        entry = 0
        placements = []
        for pair, table in self.slot_tables.items():
            sa, sb = pair
            ka, kb = self.reduced_sets[sa].tangent_dim, self.reduced_sets[sb].tangent_dim
            n_b = len(self.reduced_sets[sb])
            node_a, node_b = table // n_b, table % n_b
            base_a = self.set_offset[sa] + node_a * ka
            base_b = self.set_offset[sb] + node_b * kb
            r = (base_a[:, None, None] + np.arange(ka)[None, :, None]) + np.zeros((1, 1, kb), np.int64)
            c = (base_b[:, None, None] + np.arange(kb)[None, None, :]) + np.zeros((1, ka, 1), np.int64)
            direct = np.arange(entry, entry + r.size)
            entry += r.size
            rows.append(r.ravel())
            cols.append(c.ravel())
            off_diagonal = ~((sa == sb) & (node_a == node_b))
            mirror_r, mirror_c = c[off_diagonal], r[off_diagonal]
            mirror = np.arange(entry, entry + mirror_r.size)
            entry += mirror_r.size
            rows.append(mirror_r.ravel())
            cols.append(mirror_c.ravel())
            placements.append((pair, direct, mirror, off_diagonal, ka, kb))
        diag = np.arange(self.n_reduced)
        rows.append(diag)
        cols.append(diag)
        diag_entries = np.arange(entry, entry + self.n_reduced)
        entry += self.n_reduced
        rows = np.concatenate(rows) if rows else np.zeros(0, np.int64)
        cols = np.concatenate(cols) if cols else np.zeros(0, np.int64)
        # Duplicates (a slot entry on the diagonal and the explicit diagonal) collapse into one
        # CSR position; keep, for every entry, where it lands.
        key = rows * max(self.n_reduced, 1) + cols
        unique, position = np.unique(key, return_inverse=True)
        self.csr_nnz = len(unique)
        self.csr_rows = (unique // max(self.n_reduced, 1)).astype(np.int64)
        self.csr_cols = (unique % max(self.n_reduced, 1)).astype(np.int64)
        self.csr_indptr = np.searchsorted(self.csr_rows, np.arange(self.n_reduced + 1)).astype(np.int64)
        for pair, direct, mirror, off_diagonal, ka, kb in placements:
            self.slot_positions[pair] = (position[direct], position[mirror], off_diagonal, ka, kb)
        self.diagonal_positions = position[diag_entries]
        free = [s.free.ravel() for s in self.reduced_sets]
        self.reduced_free = np.concatenate(free) if free else np.zeros(0, bool)

    def workspace(self, key, shape) -> np.ndarray:
        """A float64 scratch array of ``shape`` kept between iterations (contents undefined)."""
        if not hasattr(self, "_workspaces"):
            self._workspaces = {}
        array = self._workspaces.get(key)
        if array is None or array.shape != tuple(shape):
            array = np.empty(shape)
            self._workspaces[key] = array
        return array

    def node_offsets(self, set_index: int, nodes: np.ndarray) -> np.ndarray:
        """Global reduced index of the first tangent coordinate of each node."""
        return self.set_offset[set_index] + nodes * self.reduced_sets[set_index].tangent_dim

    def find_slots(self, sa: int, nodes_a, sb: int, nodes_b):
        """Where the blocks at (node_a of set sa, node_b of set sb) of S are stored, if they are.

        Returns
        -------
        (pair, slots, transposed, found)
            The canonical set pair (its slot table), the slot of every block, True where the
            stored block is the transpose of the one asked for (the sets or, in one set, the
            nodes come the other way round), and False where S has no such block (slot 0 then).
        """
        nodes_a = np.asarray(nodes_a, dtype=np.int64)
        nodes_b = np.asarray(nodes_b, dtype=np.int64)
        if sa > sb:
            transposed = np.ones(len(nodes_a), dtype=bool)
            sa, sb, nodes_a, nodes_b = sb, sa, nodes_b, nodes_a
        elif sa == sb:
            transposed = nodes_a > nodes_b
            nodes_a, nodes_b = np.minimum(nodes_a, nodes_b), np.maximum(nodes_a, nodes_b)
        else:
            transposed = np.zeros(len(nodes_a), dtype=bool)
        pair = (sa, sb)
        table = self.slot_tables.get(pair, np.zeros(0, np.int64))
        key = nodes_a * len(self.reduced_sets[sb]) + nodes_b
        at = np.minimum(np.searchsorted(table, key), max(len(table) - 1, 0))
        found = (table[at] == key) if len(table) else np.zeros(len(key), dtype=bool)
        return pair, np.where(found, at, 0), transposed, found

    def new_slot_arrays(self) -> dict:
        out = {}
        for pair, table in self.slot_tables.items():
            ka = self.reduced_sets[pair[0]].tangent_dim
            kb = self.reduced_sets[pair[1]].tangent_dim
            out[pair] = np.zeros((len(table), ka, kb))
        return out

    def add_blocks(self, slots: dict, contribution: _Contribution, values: np.ndarray, subset=None):
        """Scatter blocks (n, k_a, k_b) (in the orientation they were registered) into slots."""
        c = contribution
        if c.swap_sets:
            values = values.transpose(0, 2, 1)
        transpose = c.transpose if subset is None else c.transpose[subset]
        symmetrize = c.symmetrize if subset is None else c.symmetrize[subset]
        target = c.slots if subset is None else c.slots[subset]
        if np.any(transpose) or np.any(symmetrize):
            values = values.copy()
            values[transpose] = values[transpose].transpose(0, 2, 1)
            values[symmetrize] = values[symmetrize] + values[symmetrize].transpose(0, 2, 1)
        array = slots[c.pair]
        array += scatter_add(target, values, len(array))

    def add_sorted_blocks(self, slots: dict, contribution: _Contribution, values: np.ndarray, part: slice):
        """Add blocks (n, k_a, k_b) whose slots ``contribution.slots[part]`` are sorted.

        Runs of equal slots are summed by one ``np.add.reduceat`` pass over contiguous memory,
        much faster than a scatter for the millions of Schur pairs of a large block.
        """
        target = contribution.slots[part]
        if len(target) == 0:
            return
        starts = np.flatnonzero(np.concatenate([[True], target[1:] != target[:-1]]))
        flat = values.reshape(len(values), -1)
        array = slots[contribution.pair]
        array[target[starts]] += np.add.reduceat(flat, starts, axis=0).reshape((len(starts),) + array.shape[1:])

    def assemble_csr(self, slots: dict, diagonal_add: np.ndarray) -> sp.csr_matrix:
        """The symmetric CSR matrix of the slot blocks plus ``diagonal_add`` on the diagonal."""
        data = np.zeros(self.csr_nnz)
        for pair, (direct, mirror, off_diagonal, ka, kb) in self.slot_positions.items():
            values = slots[pair]
            data[direct] += values.ravel()
            # Mirror positions were laid out in the (k_a, k_b) order of the direct block.
            data[mirror] += values[off_diagonal].ravel()
        data[self.diagonal_positions] += diagonal_add
        return sp.csr_matrix((data, self.csr_cols, self.csr_indptr), shape=(self.n_reduced, self.n_reduced))


def incidence_pairs(points_a: np.ndarray, points_b: np.ndarray, same: bool):
    """All pairs (i, j) of incidences with points_a[i] == points_b[j] (i <= j when ``same``).

    ``points_a``, ``points_b``: the eliminated point block each incidence (observation) touches,
    int arrays (n_a,) and (n_b,).  Returns the index arrays (ia, ib) of every pair of incidences
    that share a point: the off-diagonal blocks of the Schur complement (normal equations) and of
    the point-camera covariances (:mod:`.covariance`) come from exactly these pairs.

    Vectorised: sort both lists by point, then for every point repeat its a-incidences over its
    b-incidences.
    """
    if len(points_a) == 0 or len(points_b) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    order_a = np.argsort(points_a, kind="stable")
    order_b = np.argsort(points_b, kind="stable")
    sorted_a, sorted_b = points_a[order_a], points_b[order_b]
    n_points = int(max(sorted_a[-1], sorted_b[-1])) + 1
    count_a = np.bincount(sorted_a, minlength=n_points)
    count_b = np.bincount(sorted_b, minlength=n_points)
    start_a = np.concatenate([[0], np.cumsum(count_a)[:-1]])
    start_b = np.concatenate([[0], np.cumsum(count_b)[:-1]])
    # For each a-incidence (in sorted order) the number of partners = count_b of its point.
    partners = count_b[sorted_a]
    total = int(partners.sum())
    ia_sorted = np.repeat(np.arange(len(sorted_a)), partners)
    # Position within the partner list of its point: running index minus the start of the run.
    run_start = np.repeat(np.cumsum(partners) - partners, partners)
    within = np.arange(total) - run_start
    ib_sorted = start_b[sorted_a[ia_sorted]] + within
    ia, ib = order_a[ia_sorted], order_b[ib_sorted]
    if same:
        keep = ia <= ib
        ia, ib = ia[keep], ib[keep]
    del start_a
    return ia, ib


class Linearization:
    """Residuals and tangent Jacobians of every group at the current parameter values, whitened.

    Attributes
    ----------
    residuals : list of ndarray (n_g, m_g)
        Whitened residuals (r / sigma, or W r for covariance blocks, times the square root of
        any robust weight); inactive observations are 0.
    jacobians : list of list of ndarray (n_g, m_g, k)
        Whitened tangent Jacobians, fixed columns zeroed, inactive rows 0.
    raw_residuals : list of ndarray (n_g, m_g)
        Unweighted residuals f(x) - l.
    """

    def __init__(self, structure: NormalEquationStructure, weights=None, with_jacobians=True, recycle=None):
        """``recycle``: a Linearization of the same structure that is no longer used; its arrays are
        overwritten by this one (the solver passes its rejected trial or its previous point)."""
        problem = structure.problem
        self.residuals, self.jacobians, self.raw_residuals = [], [], []
        self._buffers = []
        spare = recycle._buffers if isinstance(recycle, Linearization) and recycle._structure is structure else None
        if spare is not None:
            recycle._buffers = []  # handed over: the old object must not give them out twice
        self._structure = structure
        compiled = kernels.available()
        for g, group in enumerate(problem.residual_groups):
            out = spare[g] if spare is not None and g < len(spare) else None
            raw, jac = group.evaluate(problem, out=out)
            self._buffers.append(group.kind.evaluate_buffers(raw, jac))
            robust = weights is not None and weights[g] is not None
            self.raw_residuals.append(raw)
            if group.noise is not None:
                # Covariance blocks: r_w = W r, J_w = W J per observation, then the scalar
                # activity and robust weight of the observation.
                whitening = group.noise.whitening
                factor = group.active.astype(float)
                if robust:
                    factor = factor * np.sqrt(weights[g])
                self.residuals.append(np.einsum("nij,nj->ni", whitening, raw) * factor[:, None])
                scale = np.broadcast_to(factor[:, None], raw.shape)
                if with_jacobians:
                    jac = [np.matmul(whitening, j) for j in jac]  # fresh arrays, scaled in place below
            else:
                scale = group.active[:, None] / group.sigma
                if robust:
                    scale = scale * np.sqrt(weights[g])[:, None]
                self.residuals.append(raw * scale)
            if with_jacobians:
                whitened = []
                unit = bool(np.all(scale == 1.0))  # unit weights: the evaluated Jacobian as it is
                for name, index, j in zip(group.parameter_sets, group.indices, jac):
                    free = problem.parameter_sets[name].free
                    # C order: the block kernels read observation-major contiguous blocks.  The
                    # evaluated Jacobian is a fresh array: whiten it in place (no second copy of
                    # the largest arrays of the problem).
                    out = np.ascontiguousarray(j)
                    all_free = bool(free.all())
                    if compiled:
                        if not (unit and all_free):
                            kernels.scale_rows_columns(
                                out, None if unit else np.ascontiguousarray(scale), index,
                                None if all_free else free.astype(float)
                            )
                    else:
                        if not unit:
                            out *= scale[:, :, None]
                        if not all_free:
                            out *= free[index][:, None, :]
                    whitened.append(out)
                self.jacobians.append(whitened)

    def cost(self) -> float:
        """Half the sum of squared whitened residuals."""
        return 0.5 * float(sum(np.sum(r * r) for r in self.residuals))


class ReducedSystem:
    """The normal equations of one linearization, reduced to the non-eliminated parameters.

    Attributes
    ----------
    slots_u : dict
        The blocks of U (and, after :meth:`solve`, nothing else: S is formed from copies).
    b_r : ndarray (n_reduced,)
    V, b_e : list of ndarray (size_e, d_e, d_e) and (size_e, d_e), one per eliminated set
    w_incidence : list (per eliminated set) of list (per reduced set) of ndarray (n_inc, k_s, d_e)
        W = J_r^T J_e of every incidence.
    """

    def __init__(self, structure: NormalEquationStructure, lin: Linearization, recycle=None):
        """``recycle``: a ReducedSystem of the same structure that is no longer used; its arrays
        are zeroed and refilled (the solver passes the system of its previous point), which is
        cheaper than faulting in new memory for the largest of them, W per point incidence."""
        st = structure
        self.structure = st
        if isinstance(recycle, ReducedSystem) and recycle.structure is st and recycle.slots_u is not None:
            slots, V, b_e, w_incidence = recycle.slots_u, recycle.V, recycle.b_e, recycle.w_incidence
            recycle.slots_u = recycle.V = recycle.b_e = recycle.w_incidence = None  # handed over
            for array in [*slots.values(), *V, *b_e, *(w for per_set in w_incidence for w in per_set)]:
                array.fill(0.0)
        else:
            slots = st.new_slot_arrays()
            V = [np.zeros((e.size, e.dim, e.dim)) for e in st.eliminated_sets]
            b_e = [np.zeros((e.size, e.dim)) for e in st.eliminated_sets]
            w_incidence = [[np.zeros((len(inc[0]), s.tangent_dim, e.dim)) for inc, s in zip(e.incidences, st.reduced_sets)]
                           for e in st.eliminated_sets]
        b_r = np.zeros(st.n_reduced)

        compiled = kernels.available()
        if compiled:
            self._fill_compiled(lin, slots, b_r, V, b_e, w_incidence)
        else:
            self._fill_numpy(lin, slots, b_r, V, b_e, w_incidence)
        self.slots_u = slots
        self.b_r = b_r
        self.V = V
        self.b_e = b_e
        self.w_incidence = w_incidence
        self.u_diagonal = self._diagonal(slots)

    def _fill_numpy(self, lin, slots, b_r, V, b_e, w_incidence):
        """U, b_r, V, b_e and W by stacked products and scatters (no compiler)."""
        st = self.structure
        problem = st.problem
        for g, pa, pb, handle in st.u_contributions:
            ja = lin.jacobians[g][pa]
            jb = lin.jacobians[g][pb]
            c = handle["contribution"]
            st.add_blocks(slots, c, np.matmul(ja.transpose(0, 2, 1), jb))
        for g, (reduced, pe, e) in enumerate(st.group_layout):
            group = problem.residual_groups[g]
            r = lin.residuals[g]
            for pa, sa in reduced:
                ja = lin.jacobians[g][pa]
                k = ja.shape[2]
                offsets = st.node_offsets(sa, group.indices[pa])
                grad = -np.einsum("nmk,nm->nk", ja, r)
                b_r += np.bincount((offsets[:, None] + np.arange(k)).ravel(), weights=grad.ravel(), minlength=st.n_reduced)
            if pe is not None:
                je = lin.jacobians[g][pe]
                blocks = group.indices[pe]
                size = st.eliminated_sets[e].size
                V[e] += scatter_add(blocks, np.matmul(je.transpose(0, 2, 1), je), size)
                b_e[e] += scatter_add(blocks, -np.einsum("nmk,nm->nk", je, r), size)
                for pa, sa in reduced:
                    ja = lin.jacobians[g][pa]
                    w = w_incidence[e][sa]
                    w += scatter_add(st.incidence_of[(g, pa)], np.matmul(ja.transpose(0, 2, 1), je), len(w))

    def _fill_compiled(self, lin, slots, b_r, V, b_e, w_incidence):
        """U, b_r, V, b_e and W of every group in one fused pass over its observations."""
        st = self.structure
        problem = st.problem
        pairs_of = {}
        for g, pa, pb, handle in st.u_contributions:
            pairs_of.setdefault(g, []).append((pa, pb, handle["contribution"]))
        for g, (reduced, pe, e) in enumerate(st.group_layout):
            group = problem.residual_groups[g]
            jac = lin.jacobians[g]
            position = {pa: i for i, (pa, _) in enumerate(reduced)}
            inputs = []
            for pa, sa in reduced:
                k = jac[pa].shape[2]
                inputs.append((jac[pa], group.indices[pa], b_r[st.set_offset[sa] : st.set_offset[sa + 1]].reshape(-1, k)))
            pairs = []
            for pa, pb, c in pairs_of.get(g, []):
                if c.transpose.any() or c.symmetrize.any():  # same-set pairs with swapped nodes: apart
                    _gram_into_slots(jac[pa], jac[pb], c, slots[c.pair])
                    continue
                # Blocks registered with the sets swapped are J_b^T J_a.
                a, b = (position[pb], position[pa]) if c.swap_sets else (position[pa], position[pb])
                pairs.append((a, b, c.slots, slots[c.pair]))
            point = None
            if pe is not None:
                w_parts = [(st.incidence_of[(g, pa)], w_incidence[e][sa]) for pa, sa in reduced]
                point = (jac[pe], group.indices[pe], V[e], b_e[e], w_parts)
            kernels.group_normal_equations(lin.residuals[g], inputs, pairs, point)

    def _diagonal(self, slots):
        st = self.structure
        diag = np.zeros(st.n_reduced)
        for (sa, sb), table in st.slot_tables.items():
            if sa != sb:
                continue
            n = len(st.reduced_sets[sa])
            nodes_a, nodes_b = table // n, table % n
            on_diag = nodes_a == nodes_b
            k = st.reduced_sets[sa].tangent_dim
            blocks = slots[(sa, sb)][on_diag]
            offsets = st.node_offsets(sa, nodes_a[on_diag])
            diag[(offsets[:, None] + np.arange(k)).ravel()] += np.einsum("nii->ni", blocks).ravel()
        return diag

    def reduce(self, damping: float):
        """The damped reduced system: (S, rhs, V^-1 per eliminated set, b_e per eliminated set).

        S = U + lambda D - sum_e W_e V_e^-1 W_e^T as CSR (a unit row and column for every fixed
        coordinate), rhs = b_r - sum_e W_e V_e^-1 b_e (0 at fixed coordinates); the V^-1 blocks
        are of the damped V, the b_e have their fixed coordinates zeroed.  Marquardt damping:
        D = diag(N), floored so that unobserved free coordinates stay regular.
        """
        st = self.structure
        free_r = st.reduced_free
        d_u = np.where(free_r, damping * np.maximum(self.u_diagonal, 1e-12), 1.0)
        slots = {pair: array.copy() for pair, array in self.slots_u.items()}
        rhs = self.b_r.copy()
        compiled = kernels.available()
        v_inverses, free_steps = [], []
        for e, eliminated in enumerate(st.eliminated_sets):
            V_inv, b_e = self._eliminate(e, eliminated, damping, slots, rhs, compiled)
            v_inverses.append(V_inv)
            free_steps.append(b_e)
        # Fixed coordinates: zero rows/columns (Jacobian columns were zeroed) plus a unit diagonal.
        S = st.assemble_csr(slots, d_u)
        return S, np.where(free_r, rhs, 0.0), v_inverses, free_steps

    def solve(self, damping: float, factorize, check_rank: bool = False):
        """Solve the damped system (:meth:`reduce`); returns (dr, de, info).

        ``de`` holds the step of every eliminated set (a list, in the order of
        ``structure.eliminated_sets``), ``info`` the factor, S and the inverse V blocks (a list).
        """
        st = self.structure
        S, rhs, v_inverses, free_steps = self.reduce(damping)
        factor = factorize(S, check_rank=check_rank)
        dr = factor.solve(rhs) if st.n_reduced else np.zeros(0)
        compiled = kernels.available()
        de = [self._back_substitute(e, eliminated, dr, v_inverses[e], free_steps[e], compiled)
              for e, eliminated in enumerate(st.eliminated_sets)]
        return dr, de, {"factor": factor, "S": S, "V_inv": v_inverses}

    def _eliminate(self, e, eliminated, damping, slots, rhs, compiled):
        """Damp and invert the V blocks of eliminated set ``e``; S -= W V^-1 W^T, rhs -= W V^-1 b_e.

        Returns (V^-1 blocks, b_e with fixed coordinates zeroed).
        """
        st = self.structure
        V = self.V[e].copy()
        if not eliminated.size:
            return V, self.b_e[e].copy()
        idx = np.arange(eliminated.dim)
        v_diag = V[:, idx, idx]
        free_p = eliminated.free
        V[:, idx, idx] = np.where(free_p, v_diag * (1.0 + damping) + 0.0, 1.0)
        V_inv = _invert_point_blocks(V, eliminated)
        b_e = self.b_e[e] * free_p
        w_incidence = self.w_incidence[e]
        y_incidence = []
        for sa, (points, nodes) in enumerate(eliminated.incidences):
            if compiled:  # Y = W V^-1 and rhs -= Y b_e, gathers and products in one pass each
                # Y lives only inside this call: a workspace kept by the structure saves
                # allocating (and page-faulting) the largest array of the iteration anew.
                y = st.workspace(("y", e, sa), w_incidence[sa].shape)
                kernels.matmul_gather_scatter(w_incidence[sa], V_inv, points, y, overwrite=True)
                y_incidence.append(y)
                k = y.shape[1]
                segment = rhs[st.set_offset[sa] : st.set_offset[sa + 1]].reshape(-1, k, 1)
                kernels.matmul_gather_scatter(y, b_e[:, :, None], points, segment, out_index=nodes, sign=-1.0)
                continue
            y = np.matmul(w_incidence[sa], V_inv[points])
            y_incidence.append(y)
            k = y.shape[1]
            offsets = st.node_offsets(sa, nodes)
            rhs -= np.bincount(
                (offsets[:, None] + np.arange(k)).ravel(),
                weights=np.einsum("nkd,nd->nk", y, b_e[points]).ravel(),
                minlength=st.n_reduced,
            )
        if compiled:  # S -= Y_i W_j^T over all pairs of incidences sharing a point
            for sa, sb, ia, ib, slot, pair in eliminated.schur_pairs:
                kernels.pair_products(y_incidence[sa], w_incidence[sb], ia, ib, slot, slots[pair], check=False)
        else:
            for sa, sb, ia, ib, handle in eliminated.schur_contributions:
                for start in range(0, len(ia), SCHUR_CHUNK_PAIRS):
                    sl = slice(start, start + SCHUR_CHUNK_PAIRS)
                    block = _product_abt(y_incidence[sa][ia[sl]], w_incidence[sb][ib[sl]])
                    np.negative(block, out=block)
                    st.add_sorted_blocks(slots, handle["contribution"], block, sl)
        return V_inv, b_e

    def _back_substitute(self, e, eliminated, dr, V_inv, b_e, compiled):
        """de_p = V_p^-1 (b_e,p - sum_i W_i^T dr_i) over the incidences i of block p, fixed ones 0."""
        st = self.structure
        if not eliminated.size:
            return np.zeros((0, eliminated.dim))
        t = b_e.copy()
        for sa, (points, nodes) in enumerate(eliminated.incidences):
            k = st.reduced_sets[sa].tangent_dim
            if compiled:  # t_p -= W_i^T dr_i over the incidences of p
                x = dr[st.set_offset[sa] : st.set_offset[sa + 1]].reshape(-1, k, 1)
                kernels.matmul_gather_scatter(
                    self.w_incidence[e][sa], x, nodes, t.reshape(-1, eliminated.dim, 1), out_index=points, sign=-1.0,
                    transpose_a=True,
                )
                continue
            offsets = st.node_offsets(sa, nodes)
            x = dr[offsets[:, None] + np.arange(k)]
            t -= scatter_add(points, np.einsum("nkd,nk->nd", self.w_incidence[e][sa], x), eliminated.size)
        return np.einsum("pij,pj->pi", V_inv, t) * eliminated.free


def _gram_into_slots(ja: np.ndarray, jb: np.ndarray, c: _Contribution, out: np.ndarray):
    """out[slot] += the U blocks J_a^T J_b of one contribution, in the orientation of its slots.

    Blocks registered with the sets swapped are (J_a^T J_b)^T = J_b^T J_a; same-set blocks whose
    nodes were swapped likewise; cross terms on a diagonal slot add both orientations.
    """
    a, b = (jb, ja) if c.swap_sets else (ja, jb)
    special = c.transpose | c.symmetrize
    if not special.any():
        kernels.gram_scatter(a, b, c.slots, out)  # product and scatter in one pass
        return
    plain = np.flatnonzero(~special)
    kernels.gram_scatter(a[plain], b[plain], c.slots[plain], out)
    flipped = np.flatnonzero(c.transpose | c.symmetrize)
    kernels.gram_scatter(b[flipped], a[flipped], c.slots[flipped], out)
    both = np.flatnonzero(c.symmetrize & ~c.transpose)
    kernels.gram_scatter(a[both], b[both], c.slots[both], out)


def _product_abt(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Stacked a_n b_n^T for a (n, p, d), b (n, q, d) with small d (the point dimension).

    Summing d broadcast outer products is faster than ``np.matmul`` on millions of tiny matrices.
    """
    out = a[:, :, None, 0] * b[:, None, :, 0]
    for k in range(1, a.shape[2]):
        out += a[:, :, None, k] * b[:, None, :, k]
    return out


def _invert_point_blocks(V, eliminated: EliminatedSet):
    """Inverse of every 3x3 point block; points the observations cannot determine are refused."""
    if V.shape[1] == 3:
        adjugate, det = _adjugate_3x3(V)
    else:
        det = np.linalg.det(V)
    scale = np.einsum("pii->p", V) / V.shape[1]
    bad = ~(np.abs(det) > (1e-12 * np.maximum(scale, 1e-300)) ** V.shape[1])
    if np.any(bad):
        ids = eliminated.parameter_set.ids
        names = [str(ids[i]) if ids is not None else str(i) for i in np.flatnonzero(bad)[:10]]
        raise NotSolvableError(
            f"{int(bad.sum())} point(s) of {eliminated.name!r} are not determined by their observations "
            f"(fewer than two intersecting rays and no coordinate observation): {', '.join(names)}"
        )
    if V.shape[1] == 3:
        return adjugate / det[:, None, None]
    return np.linalg.inv(V)


def _adjugate_3x3(V):
    """Adjugate and determinant of stacked 3x3 blocks (V^-1 = adj V / det V), vectorised.

    Cofactors in closed form: one pass of elementwise products instead of a LAPACK call per
    block, several times faster on tens of thousands of point blocks.
    """
    a, b, c = V[:, 0, 0], V[:, 0, 1], V[:, 0, 2]
    d, e, f = V[:, 1, 0], V[:, 1, 1], V[:, 1, 2]
    g, h, i = V[:, 2, 0], V[:, 2, 1], V[:, 2, 2]
    adjugate = np.empty_like(V)
    adjugate[:, 0, 0] = e * i - f * h
    adjugate[:, 0, 1] = c * h - b * i
    adjugate[:, 0, 2] = b * f - c * e
    adjugate[:, 1, 0] = f * g - d * i
    adjugate[:, 1, 1] = a * i - c * g
    adjugate[:, 1, 2] = c * d - a * f
    adjugate[:, 2, 0] = d * h - e * g
    adjugate[:, 2, 1] = b * g - a * h
    adjugate[:, 2, 2] = a * e - b * d
    det = a * adjugate[:, 0, 0] + b * adjugate[:, 1, 0] + c * adjugate[:, 2, 0]
    return adjugate, det
