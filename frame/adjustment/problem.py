"""A least-squares problem: parameter sets and residual groups, nothing about solving.

A :class:`ParameterSet` holds many blocks of one kind at once (every image's EO, every point's
XYZ, every camera's interior parameters): ambient values (n, ambient_dim), a free mask over the
tangent coordinates (n, tangent_dim), and whether its blocks are eliminated by the Schur
complement (points).  Fixing is a property of the problem, not of a residual.

A :class:`ConstantSet` holds data shared by many observations (an RPC's 90 coefficients, a
sensor's detector basis): values (k, d), indexed by the observations like a parameter set but
never a parameter (no free mask, no Jacobian).  A kind reads it as an input of its own.

A :class:`ResidualGroup` is one kind of observation in bulk: a :class:`ResidualKind` (built once
from a CasADi SX expression), for each of the kind's inputs the parameter set (or constant set)
and the block index of every observation, per-observation data and the noise model: sigmas per
row (n, m) for uncorrelated components, or a covariance block per observation (n, m, m)
(:mod:`frame.adjustment.noise`).  Weighted observations of parameters (GNSS/IMU EO, control point
coordinates: the chapter's P2, P3) are ordinary residual groups with identity-like Jacobians.

An :class:`ObservationGroup` names a part of a residual group that the statistics report on its
own and that variance component estimation gives its own factor (the image points of one
camera, the GNSS positions and the IMU attitudes of one group of pose observations); a model
declares them with the group (``ResidualGroup.observation_groups``), nothing more.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import InputError, NotSolvableError
from .codegen import BatchFunction
from .manifolds import Manifold
from .noise import CorrelatedNoise, correlated_noise

__all__ = ["ParameterSet", "ConstantSet", "ResidualKind", "ResidualGroup", "ObservationGroup", "Problem"]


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


@dataclass
class ConstantSet:
    """Data shared by many observations, stored once: k rows of d numbers.

    Observations read a row by index, exactly as they read a parameter block
    (``ResidualGroup.constant_indices``), but a constant set is never a parameter: it has no
    free mask and no Jacobian, and the solver never changes it.

    Attributes
    ----------
    name : str
    values : ndarray, shape (k, d)
    ids : sequence or None
        Names of the rows, for reports.
    """

    name: str
    values: np.ndarray
    ids: object = None

    def __post_init__(self):
        values = np.asarray(self.values, dtype=float)
        if values.ndim != 2:
            raise InputError(f"constant set {self.name!r}: expected values of shape (rows, width), found {values.shape}")
        if not np.all(np.isfinite(values)):
            raise InputError(f"constant set {self.name!r}: values must be finite")
        self.values = np.ascontiguousarray(values)

    def __len__(self) -> int:
        return len(self.values)

    @property
    def width(self) -> int:
        return self.values.shape[1]


@dataclass
class ObservationGroup:
    """A part of a residual group with statistics (and a variance component) of its own.

    Attributes
    ----------
    label : str
        What it is, for reports (``"image points, camera dmc"``, ``"GNSS positions"``).
    rows : ndarray of int or None
        Its observations (rows of the residual group); None: all.
    components : sequence of int or None
        Its residual components; None: all.  The parts of a group with covariance blocks must
        not be correlated with each other (their variance factors scale their blocks apart).
    """

    label: str
    rows: np.ndarray | None = None
    components: tuple | None = None


_KIND_CACHE: dict = {}


class ResidualKind:
    """One observation equation, built once as CasADi SX and evaluated in bulk.

    Parameters
    ----------
    name : str
    manifolds : list of Manifold
        One per parameter block the observation touches.
    n_data : int
        Number of per-observation data values (the measured values and anything else fixed
        that differs between observations).
    build : callable
        ``build(blocks, data) -> residual`` (``build(blocks, data, constants)`` for a kind with
        ``constants``): ``blocks`` is a list of SX column vectors holding the *updated* ambient
        values ``plus(x_i, d_i)``, ``data`` an SX column of ``n_data``, ``constants`` a list of
        SX columns, one row of each constant set the kind reads; returns the residual
        r = f(x) - l as an SX column (``n_residual``).
    backend : str
        See :class:`frame.adjustment.codegen.BatchFunction`.
    constants : sequence of int
        Widths of the constant-set rows the kind reads (:class:`ConstantSet`); none by default.

    Notes
    -----
    The generated Function maps (x_1, ..., x_k, c_1, ..., c_q, data) to (r, J_1, ..., J_k) with
    J_i = dr/dd_i at d = 0 (tangent Jacobians, dense); constants have no Jacobian.
    """

    def __init__(self, name: str, manifolds: list, n_data: int, build, backend: str = "auto", constants=()):
        self.name = name
        self.manifolds = list(manifolds)
        self.n_data = int(n_data)
        self.constant_widths = [int(c) for c in constants]
        ambient = [ca.SX.sym(f"x{i}", m.ambient_dim) for i, m in enumerate(self.manifolds)]
        tangent = [ca.SX.sym(f"d{i}", m.tangent_dim) for i, m in enumerate(self.manifolds)]
        constant = [ca.SX.sym(f"c{i}", width) for i, width in enumerate(self.constant_widths)]
        data = ca.SX.sym("data", max(self.n_data, 1))
        updated = [m.plus_sx(x, d) for m, x, d in zip(self.manifolds, ambient, tangent)]
        data_in = data[: self.n_data] if self.n_data else data
        residual = build(updated, data_in, constant) if constant else build(updated, data_in)
        residual = ca.SX(residual)
        zeros = [ca.SX.zeros(m.tangent_dim) for m in self.manifolds]
        jacobians = [ca.densify(ca.jacobian(residual, d)) for d in tangent]
        outputs = ca.substitute([ca.densify(residual), *jacobians], tangent, zeros)
        self.n_residual = residual.shape[0]
        self.function = ca.Function(
            name,
            [*ambient, *constant, data],
            outputs,
            [f"x{i}" for i in range(len(ambient))] + [f"c{i}" for i in range(len(constant))] + ["data"],
            ["residual"] + [f"jacobian_{i}" for i in range(len(ambient))],
        )
        self.batch = BatchFunction(self.function, backend=backend)

    def evaluate(self, values: list, data: np.ndarray, rows=None, out=None, constants=(), constant_rows=None):
        """Residuals (n, m) and tangent Jacobians [(n, m, k_i)] for n observations.

        ``values[i]`` holds one row per observation, or, with ``rows[i]`` (int array (n,)), the
        blocks of a whole parameter set of which observation j reads row ``rows[i][j]``;
        ``constants[i]`` and ``constant_rows[i]`` likewise for the constant sets of the kind.
        ``out`` (optional): arrays of an earlier evaluation that are no longer needed, as
        returned by :meth:`evaluate_buffers`, to be overwritten instead of allocating new ones.
        """
        constants = list(constants)
        if len(constants) != len(self.constant_widths):
            raise InputError(f"residual kind {self.name!r} reads {len(self.constant_widths)} constant set(s), "
                             f"found {len(constants)}")
        if self.n_data == 0:
            n = len(rows[0]) if rows is not None and rows[0] is not None else values[0].shape[0]
            data = np.zeros((n, 1))
        if rows is not None or constant_rows is not None:
            rows = [*(rows if rows is not None else [None] * len(values)),
                    *(constant_rows if constant_rows is not None else [None] * len(constants)), None]
        outputs = self.batch(*values, *constants, data, rows=rows, out=out)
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
        A priori standard deviations of uncorrelated components; weights are 1 / sigma^2
        (inf: a component without an observation).  With ``covariance`` it is derived,
        sqrt(diag(C)), and must not be given.
    active : ndarray of bool, shape (n,)
        Observations taking part (data snooping switches blunders off here).
    labels : object
        Anything that identifies the observations in reports (e.g. point and image ids).
    robust : bool
        Iteratively reweighted with the solver's robust weights (one weight per observation).
    covariance : ndarray, shape (n, m, m), or None
        A covariance block per observation instead of ``sigma`` (correlated components,
        :mod:`frame.adjustment.noise`); change it with :meth:`set_covariance` only.
    constant_sets : list of str
        For each constant input of the kind, the name of the :class:`ConstantSet` it reads.
    constant_indices : list of ndarray of int, each shape (n,)
        For each constant input, the row of every observation.
    observation_groups : list of ObservationGroup or None
        The parts the statistics report apart (disjoint; what they leave out is one more part,
        labelled by the group's name and "other"); None: the whole group, labelled by its name.
    """

    name: str
    kind: ResidualKind
    parameter_sets: list
    indices: list
    data: np.ndarray
    sigma: np.ndarray = None
    active: np.ndarray = None
    labels: object = None
    robust: bool = False
    covariance: np.ndarray = None
    constant_sets: list = field(default_factory=list)
    constant_indices: list = field(default_factory=list)
    observation_groups: list = None

    def __post_init__(self):
        self.indices = [np.asarray(i, dtype=np.int64).ravel() for i in self.indices]
        self.constant_indices = [np.asarray(i, dtype=np.int64).ravel() for i in self.constant_indices]
        self.constant_sets = list(self.constant_sets)
        n = len(self.indices[0]) if self.indices else 0
        # (n, n_data) named explicitly: reshape(n, -1) cannot infer the width of an empty group.
        data = np.asarray(self.data, dtype=float)
        if self.kind.n_data and data.size != n * self.kind.n_data:
            raise InputError(f"residual group {self.name!r}: expected {self.kind.n_data} data values per observation "
                             f"for {n} observations, found {data.size} values")
        self.data = data.reshape(n, self.kind.n_data) if self.kind.n_data else np.zeros((n, 0))
        if self.active is None:
            self.active = np.ones(n, dtype=bool)
        if len(self.parameter_sets) != len(self.kind.manifolds) or len(self.indices) != len(self.kind.manifolds):
            raise InputError(f"residual group {self.name!r}: one parameter set and index array per input is needed")
        widths = self.kind.constant_widths
        if len(self.constant_sets) != len(widths) or len(self.constant_indices) != len(widths):
            raise InputError(f"residual group {self.name!r}: kind {self.kind.name!r} reads {len(widths)} constant "
                             f"set(s); found {len(self.constant_sets)} name(s) and {len(self.constant_indices)} index "
                             "array(s)")
        if any(len(i) != n for i in [*self.indices, *self.constant_indices]):
            raise InputError(f"residual group {self.name!r}: every index array must have one entry per observation ({n})")
        self.noise: CorrelatedNoise | None = None
        if self.covariance is not None:
            if self.sigma is not None:
                raise InputError(f"residual group {self.name!r}: give sigma or covariance, not both (the sigmas of a "
                                 "covariance are the square roots of its diagonal)")
            self.set_covariance(self.covariance)
        else:
            if self.sigma is None:
                raise InputError(f"residual group {self.name!r}: a noise model is needed (sigma or covariance)")
            self.sigma = np.broadcast_to(np.asarray(self.sigma, dtype=float), (n, self.kind.n_residual)).copy()
            if np.any(~(self.sigma > 0)):
                raise InputError(f"residual group {self.name!r}: every sigma must be positive")
        self.observation_groups = self._observation_groups(self.observation_groups)

    def _observation_groups(self, declared) -> list:
        """The declared parts with explicit rows and components, validated, plus the remainder."""
        n, m = len(self), self.kind.n_residual
        if declared is None:
            return [ObservationGroup(self.name, np.arange(n), tuple(range(m)))]
        covered = np.zeros((n, m), dtype=bool)
        out = []
        for part in declared:
            rows = np.arange(n) if part.rows is None else np.asarray(part.rows, dtype=np.int64).ravel()
            components = tuple(range(m)) if part.components is None else tuple(int(c) for c in part.components)
            if len(rows) and (rows.min() < 0 or rows.max() >= n):
                raise InputError(f"residual group {self.name!r}, observation group {part.label!r}: rows must be in "
                                 f"0 .. {n - 1}, found {int(rows.min())} .. {int(rows.max())}")
            if not components or min(components) < 0 or max(components) >= m:
                raise InputError(f"residual group {self.name!r}, observation group {part.label!r}: components must "
                                 f"be in 0 .. {m - 1}, found {list(components)}")
            cells = covered[rows[:, None], np.array(components)[None, :]]
            if cells.any() or len(np.unique(rows)) != len(rows):
                raise InputError(f"residual group {self.name!r}: observation group {part.label!r} overlaps another "
                                 "(every component of every observation belongs to one group)")
            covered[rows[:, None], np.array(components)[None, :]] = True
            if self.noise is not None and len(rows):
                others = np.setdiff1d(np.arange(m), components)
                cross = self.noise.covariance[rows][:, list(components)][:, :, others]
                if np.any(cross != 0):
                    raise InputError(f"residual group {self.name!r}: observation group {part.label!r} is correlated "
                                     "with the other components of its observations; a variance factor cannot scale "
                                     "it apart")
            out.append(ObservationGroup(part.label, rows, components))
        if not covered.all():
            rows = np.flatnonzero(~covered.all(axis=1))
            rest = ~covered[rows]
            if rest.all() or np.all(rest == rest[0]):
                components = tuple(int(c) for c in np.flatnonzero(rest[0]))
                out.append(ObservationGroup(f"{self.name} (other)", rows, components))
            else:
                raise InputError(f"residual group {self.name!r}: its observation groups leave out different "
                                 "components of different observations; declare the rest as a group of its own")
        return out

    def __len__(self) -> int:
        return len(self.indices[0])

    @property
    def correlated(self) -> bool:
        """True when the observations carry covariance blocks (whitening by their Cholesky factors)."""
        return self.noise is not None

    def set_covariance(self, covariance) -> None:
        """Replace the covariance blocks (n, m, m) (validated, :func:`frame.adjustment.noise.correlated_noise`)."""
        self.noise = correlated_noise(covariance, len(self), self.kind.n_residual, self.name, self.labels)
        self.covariance = self.noise.covariance
        self.sigma = self.noise.sigma

    def standardized(self, raw: np.ndarray) -> np.ndarray:
        """Whitened residuals W (f(x) - l) (n, m), unweighted by activity or robust weights.

        Uncorrelated: (f(x) - l) / sigma.  |row|^2 is the observation's squared Mahalanobis norm
        v^T P v; a component without an observation gives 0.
        """
        if self.noise is None:
            return raw / self.sigma
        return np.einsum("nij,nj->ni", self.noise.whitening, raw)

    def evaluate(self, problem: "Problem", out=None):
        """Raw residuals f(x) - l (n, m) and tangent Jacobians [(n, m, k_i)] at the problem's values.

        Whole parameter and constant sets go in with the observations' indices: the compiled
        kernel gathers.  ``out``: see :meth:`ResidualKind.evaluate`.
        """
        values = [problem.parameter_sets[name].values for name in self.parameter_sets]
        constants = [problem.constant_sets[name].values for name in self.constant_sets]
        return self.kind.evaluate(values, self.data, rows=self.indices, out=out, constants=constants,
                                  constant_rows=self.constant_indices)


@dataclass
class Problem:
    """Parameter sets by name and residual groups: the complete least-squares problem."""

    parameter_sets: dict = field(default_factory=dict)
    residual_groups: list = field(default_factory=list)
    constant_sets: dict = field(default_factory=dict)

    def add_parameter_set(self, parameter_set: ParameterSet) -> ParameterSet:
        if parameter_set.name in self.parameter_sets or parameter_set.name in self.constant_sets:
            raise InputError(f"parameter set {parameter_set.name!r} is defined twice")
        self.parameter_sets[parameter_set.name] = parameter_set
        return parameter_set

    def add_constant_set(self, constant_set: ConstantSet) -> ConstantSet:
        """Add data shared by observations (one namespace with the parameter sets)."""
        if constant_set.name in self.constant_sets or constant_set.name in self.parameter_sets:
            raise InputError(f"constant set {constant_set.name!r} is defined twice")
        self.constant_sets[constant_set.name] = constant_set
        return constant_set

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
        for name, index, width in zip(group.constant_sets, group.constant_indices, group.kind.constant_widths):
            if name not in self.constant_sets:
                raise InputError(f"residual group {group.name!r} reads unknown constant set {name!r}")
            target = self.constant_sets[name]
            if target.width != width:
                raise InputError(f"residual group {group.name!r}: constant set {name!r} has rows of {target.width} "
                                 f"values, the residual kind expects {width}")
            if len(index) and (index.min() < 0 or index.max() >= len(target)):
                raise InputError(f"residual group {group.name!r}: row index out of range for constant set {name!r} "
                                 f"({len(target)} rows, found {int(index.min())} .. {int(index.max())})")
        self.residual_groups.append(group)
        return group

    def group(self, name: str) -> ResidualGroup:
        for g in self.residual_groups:
            if g.name == name:
                return g
        raise KeyError(name)
