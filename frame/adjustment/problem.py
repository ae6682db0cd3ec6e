"""A least-squares problem: parameter sets and residual groups, nothing about solving.

A :class:`ParameterSet` holds many blocks of one kind at once (every image's EO, every point's
XYZ, every camera's interior parameters): ambient values (n, ambient_dim), a free mask over the
tangent coordinates (n, tangent_dim), and whether its blocks are eliminated by the Schur
complement (points).  Fixing is a property of the problem, not of a residual.

A :class:`ResidualGroup` is one kind of observation in bulk: a :class:`ResidualKind` (built once
from a CasADi SX expression), for each of the kind's inputs the parameter set and the block index
of every observation, per-observation constant data and per-observation sigmas.  Weighted
observations of parameters (GNSS/IMU EO, control point coordinates: the chapter's P2, P3) are
ordinary residual groups with identity-like Jacobians.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import InputError, NotSolvableError
from .codegen import BatchFunction
from .manifolds import Manifold

__all__ = ["ParameterSet", "ResidualKind", "ResidualGroup", "Problem"]


@dataclass
class ParameterSet:
    """Many parameter blocks of one kind.

    Attributes
    ----------
    name : str
    manifold : Manifold
    values : ndarray, shape (n, manifold.ambient_dim)
    free : ndarray of bool, shape (n, manifold.tangent_dim)
        False for fixed tangent coordinates (their increments are held at zero).
    eliminate : bool
        Eliminate these blocks by the Schur complement (reduced normal equations).
    ids : sequence or None
        Names of the blocks, for reports.
    """

    name: str
    manifold: Manifold
    values: np.ndarray
    free: np.ndarray = None
    eliminate: bool = False
    ids: object = None

    def __post_init__(self):
        self.values = np.array(self.values, dtype=float).reshape(-1, self.manifold.ambient_dim)
        if self.free is None:
            self.free = np.ones((len(self.values), self.manifold.tangent_dim), dtype=bool)
        self.free = np.array(self.free, dtype=bool).reshape(len(self.values), self.manifold.tangent_dim)
        if not np.all(np.isfinite(self.values)):
            raise InputError(f"parameter set {self.name!r}: values must be finite")

    def __len__(self) -> int:
        return len(self.values)

    @property
    def tangent_dim(self) -> int:
        return self.manifold.tangent_dim


_KIND_CACHE: dict = {}


class ResidualKind:
    """One observation equation, built once as CasADi SX and evaluated in bulk.

    Parameters
    ----------
    name : str
    manifolds : list of Manifold
        One per parameter block the observation touches.
    n_data : int
        Number of per-observation constants (the measured values and anything else fixed).
    build : callable
        ``build(blocks, data) -> residual``: ``blocks`` is a list of SX column vectors holding
        the *updated* ambient values ``plus(x_i, d_i)``, ``data`` an SX column of ``n_data``;
        returns the residual r = f(x) - l as an SX column (``n_residual``).
    backend : str
        See :class:`frame.adjustment.codegen.BatchFunction`.

    Notes
    -----
    The generated Function maps (x_1, ..., x_k, data) to (r, J_1, ..., J_k) with
    J_i = dr/dd_i at d = 0 (tangent Jacobians, dense).
    """

    def __init__(self, name: str, manifolds: list, n_data: int, build, backend: str = "auto"):
        self.name = name
        self.manifolds = list(manifolds)
        self.n_data = int(n_data)
        ambient = [ca.SX.sym(f"x{i}", m.ambient_dim) for i, m in enumerate(self.manifolds)]
        tangent = [ca.SX.sym(f"d{i}", m.tangent_dim) for i, m in enumerate(self.manifolds)]
        data = ca.SX.sym("data", max(self.n_data, 1))
        updated = [m.plus_sx(x, d) for m, x, d in zip(self.manifolds, ambient, tangent)]
        residual = build(updated, data[: self.n_data] if self.n_data else data)
        residual = ca.SX(residual)
        zeros = [ca.SX.zeros(m.tangent_dim) for m in self.manifolds]
        jacobians = [ca.densify(ca.jacobian(residual, d)) for d in tangent]
        outputs = ca.substitute([ca.densify(residual), *jacobians], tangent, zeros)
        self.n_residual = residual.shape[0]
        self.function = ca.Function(
            name,
            [*ambient, data],
            outputs,
            [f"x{i}" for i in range(len(ambient))] + ["data"],
            ["residual"] + [f"jacobian_{i}" for i in range(len(ambient))],
        )
        self.batch = BatchFunction(self.function, backend=backend)

    def evaluate(self, values: list, data: np.ndarray, rows=None, out=None):
        """Residuals (n, m) and tangent Jacobians [(n, m, k_i)] for n observations.

        ``values[i]`` holds one row per observation, or, with ``rows[i]`` (int array (n,)), the
        blocks of a whole parameter set of which observation j reads row ``rows[i][j]``.
        ``out`` (optional): arrays of an earlier evaluation that are no longer needed, as
        returned by :meth:`evaluate_buffers`, to be overwritten instead of allocating new ones.
        """
        if self.n_data == 0:
            n = len(rows[0]) if rows is not None and rows[0] is not None else values[0].shape[0]
            data = np.zeros((n, 1))
        outputs = self.batch(*values, data, rows=None if rows is None else [*rows, None], out=out)
        return outputs[0][:, :, 0], outputs[1:]

    @staticmethod
    def evaluate_buffers(residual: np.ndarray, jacobians: list) -> list:
        """The output arrays behind ``evaluate``'s results, for ``evaluate(..., out=...)``."""
        base = residual.base if residual.base is not None else residual
        return [base, *jacobians]


def residual_kind(key, factory):
    """Build a :class:`ResidualKind` once per process: ``factory()`` is called on first use of ``key``."""
    kind = _KIND_CACHE.get(key)
    if kind is None:
        kind = factory()
        _KIND_CACHE[key] = kind
    return kind


@dataclass
class ResidualGroup:
    """One kind of observation in bulk.

    Attributes
    ----------
    name : str
        For reports (``"image_points"``, ``"eo_observations"``, ``"control_points"``).
    kind : ResidualKind
    parameter_sets : list of str
        For each input of the kind, the name of the parameter set it reads.
    indices : list of ndarray of int, each shape (n,)
        For each input, the block of every observation.
    data : ndarray, shape (n, kind.n_data)
    sigma : ndarray, shape (n, kind.n_residual)
        A priori standard deviations; weights are 1 / sigma^2.
    active : ndarray of bool, shape (n,)
        Observations taking part (data snooping switches blunders off here).
    labels : object
        Anything that identifies the observations in reports (e.g. point and image ids).
    """

    name: str
    kind: ResidualKind
    parameter_sets: list
    indices: list
    data: np.ndarray
    sigma: np.ndarray
    active: np.ndarray = None
    labels: object = None
    robust: bool = False

    def __post_init__(self):
        self.indices = [np.asarray(i, dtype=np.int64).ravel() for i in self.indices]
        n = len(self.indices[0]) if self.indices else 0
        # (n, n_data) named explicitly: reshape(n, -1) cannot infer the width of an empty group.
        data = np.asarray(self.data, dtype=float)
        if self.kind.n_data and data.size != n * self.kind.n_data:
            raise InputError(f"residual group {self.name!r}: expected {self.kind.n_data} data values per observation "
                             f"for {n} observations, found {data.size} values")
        self.data = data.reshape(n, self.kind.n_data) if self.kind.n_data else np.zeros((n, 0))
        self.sigma = np.broadcast_to(np.asarray(self.sigma, dtype=float), (n, self.kind.n_residual)).copy()
        if self.active is None:
            self.active = np.ones(n, dtype=bool)
        if len(self.parameter_sets) != len(self.kind.manifolds) or len(self.indices) != len(self.kind.manifolds):
            raise InputError(f"residual group {self.name!r}: one parameter set and index array per input is needed")
        if np.any(~(self.sigma > 0)):
            raise InputError(f"residual group {self.name!r}: every sigma must be positive")

    def __len__(self) -> int:
        return len(self.indices[0])


@dataclass
class Problem:
    """Parameter sets by name and residual groups: the complete least-squares problem."""

    parameter_sets: dict = field(default_factory=dict)
    residual_groups: list = field(default_factory=list)

    def add_parameter_set(self, parameter_set: ParameterSet) -> ParameterSet:
        if parameter_set.name in self.parameter_sets:
            raise InputError(f"parameter set {parameter_set.name!r} is defined twice")
        self.parameter_sets[parameter_set.name] = parameter_set
        return parameter_set

    def add_residual_group(self, group: ResidualGroup) -> ResidualGroup:
        """Add a group of observations; a group without any is refused (:class:`NotSolvableError`).

        An empty group would contribute nothing to the normal equations, and every array of its
        linearization would have zero rows; a model whose observations of one kind all dropped
        out says so here rather than deep inside the solver.
        """
        if len(group) == 0:
            raise NotSolvableError(f"residual group {group.name!r} has no observations: the block gives nothing "
                                   "of this kind to adjust")
        for name, index, manifold in zip(group.parameter_sets, group.indices, group.kind.manifolds):
            if name not in self.parameter_sets:
                raise InputError(f"residual group {group.name!r} reads unknown parameter set {name!r}")
            target = self.parameter_sets[name]
            if target.manifold.key() != manifold.key():
                raise InputError(
                    f"residual group {group.name!r}: parameter set {name!r} is {target.manifold.key()}, "
                    f"the residual kind expects {manifold.key()}"
                )
            if len(index) and (index.min() < 0 or index.max() >= len(target)):
                raise InputError(f"residual group {group.name!r}: block index out of range for {name!r}")
        self.residual_groups.append(group)
        return group

    def group(self, name: str) -> ResidualGroup:
        for g in self.residual_groups:
            if g.name == name:
                return g
        raise KeyError(name)
