"""Shared fixtures of the adjustment-core tests: small simulated blocks and dense references.

The dense references rebuild, from a :class:`~frame.adjustment.normal_equations.Linearization`,
the whole whitened Jacobian J (rows: every residual component of every group, in group order;
columns: the reduced unknowns in the structure's order, then every point's 3 coordinates) so
that the sparse, Schur-reduced machinery of the core can be compared with plain dense algebra
(N = J^T J, numpy.linalg.solve and inv).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from frame.adjustment.manifolds import Euclidean
from frame.adjustment.priors import euclidean_prior_kind
from frame.adjustment.problem import ParameterSet, Problem, ResidualGroup
from frame.bundle import build_bundle
from pushbroom.project.reader import read_project
from pushbroom.simulate.frame_block import FrameBlockSpec, simulate_frame_block

#: The small block of the normal-equation and covariance tests (8 images, ~90 points).
SMALL_BLOCK = dict(strips=2, images_per_strip=4, points_per_image=30, control_points=4, check_points=2)


@pytest.fixture(scope="session")
def simulated(tmp_path_factory):
    """``simulated(**spec) -> (SimulatedBlock, FrameBlock)``, each spec simulated once per session.

    The FrameBlock is never modified by the tests (every test builds its own problem from it).
    """
    cache = {}

    def get(**spec):
        key = tuple(sorted(spec.items()))
        if key not in cache:
            out = tmp_path_factory.mktemp("block")
            truth = simulate_frame_block(FrameBlockSpec(**spec), out)
            cache[key] = (truth, read_project(out))
        return cache[key]

    return get


@pytest.fixture
def small_bundle(simulated):
    """A fresh FrameBundle of the small block (GNSS/IMU EO observations, 4 control points)."""
    return build_bundle(simulated(**SMALL_BLOCK)[1])


def two_camera_problem(bundle, interior_free=True):
    """The bundle's problem with a second camera: images of strip 2 are taken with camera "b".

    Both cameras start from the same interior values; with ``interior_free`` all of (f, x0, y0)
    of both cameras are free unknowns, so the normal equations have interior-EO blocks and,
    through points seen from both strips, interior-interior Schur blocks between the cameras.
    """
    old = bundle.problem
    problem = Problem()
    for name, pset in old.parameter_sets.items():
        if name == "interior":
            free = np.ones((2, 3), bool) if interior_free else np.zeros((2, 3), bool)
            pset = ParameterSet("interior", pset.manifold, np.vstack([pset.values, pset.values]), free, ids=["a", "b"])
        problem.add_parameter_set(pset)
    strip_two = np.array([str(i).startswith("s02") for i in old.parameter_sets["eo"].ids])
    assert 0 < strip_two.sum() < len(strip_two)
    for group in old.residual_groups:
        if group.name == "image_points":
            indices = list(group.indices)
            indices[1] = strip_two[indices[0]].astype(np.int64)
            group = ResidualGroup(
                group.name, group.kind, group.parameter_sets, indices, group.data, group.sigma,
                labels=group.labels, robust=group.robust,
            )
        problem.add_residual_group(group)
    return problem


def two_point_sets_problem(bundle):
    """The bundle's problem with its points in two eliminated sets: ground points and tie points.

    The image points split into one group per set and the control points read the ground set:
    the same least-squares problem, partitioned differently (every group touches one eliminated
    set), so every estimate and statistic must equal that of the one-set problem.
    """
    old = bundle.problem
    points = old.parameter_sets["points"]
    ground = np.flatnonzero(np.isin(bundle.point_role, ["control", "check"]))
    tie = np.flatnonzero(bundle.point_role == "tie")
    new_index = np.empty(len(points), dtype=np.int64)
    new_index[ground] = np.arange(len(ground))
    new_index[tie] = np.arange(len(tie))
    problem = Problem()
    for name, pset in old.parameter_sets.items():
        if name != "points":
            problem.add_parameter_set(pset)
    for name, rows in (("ground_points", ground), ("tie_points", tie)):
        problem.add_parameter_set(ParameterSet(name, points.manifold, points.values[rows], points.free[rows],
                                               eliminate=True, ids=np.asarray(points.ids)[rows]))
    is_ground = np.zeros(len(points), dtype=bool)
    is_ground[ground] = True
    for group in old.residual_groups:
        if "points" not in group.parameter_sets:
            problem.add_residual_group(group)
            continue
        position = group.parameter_sets.index("points")
        point = group.indices[position]
        for name, keep in (("ground_points", is_ground[point]), ("tie_points", ~is_ground[point])):
            if not keep.any():
                continue
            sets = [name if s == "points" else s for s in group.parameter_sets]
            indices = [new_index[i[keep]] if p == position else i[keep] for p, i in enumerate(group.indices)]
            problem.add_residual_group(ResidualGroup(
                f"{group.name}@{name}", group.kind, sets, indices, group.data[keep], group.sigma[keep],
                labels=None, robust=group.robust))
    return problem


def _offset_kind():
    from frame.adjustment.manifolds import Euclidean, PositionRotation
    from frame.adjustment.problem import ResidualKind, residual_kind

    return residual_kind(("test_offset_of_two_images",), lambda: ResidualKind(
        "test_offset_of_two_images", [PositionRotation(), Euclidean(2)], 2,
        lambda blocks, data: blocks[0][0:2] + blocks[1] - data))


def nuisance_problem(problem):
    """``problem`` with a second eliminated set of 2-D nuisance blocks, each shared by two images.

    Observations r = (X_c, Y_c)(eo) + o - l couple every pair of images through its block o (a
    Schur term between different EO nodes), and a weighted observation of o keeps V regular:
    an eliminated set of another dimension (2) beside the points (3).
    """
    eo = problem.parameter_sets["eo"]
    n_blocks = (len(eo) + 1) // 2
    rng = np.random.default_rng(11)
    problem.add_parameter_set(ParameterSet("offsets", Euclidean(2), rng.normal(scale=0.1, size=(n_blocks, 2)),
                                           eliminate=True))
    images = np.arange(len(eo))
    observed = eo.values[:, 0:2] + rng.normal(scale=0.05, size=(len(eo), 2))
    problem.add_residual_group(ResidualGroup("image_offsets", _offset_kind(), ["eo", "offsets"],
                                             [images, images // 2], observed, 0.05))
    problem.add_residual_group(ResidualGroup("offset_prior", euclidean_prior_kind(2), ["offsets"],
                                             [np.arange(n_blocks)], np.zeros((n_blocks, 2)), 0.2))
    return problem


def fix_some_coordinates(problem):
    """Fix whole and partial points and EO blocks (and free one interior coordinate)."""
    points = problem.parameter_sets["points"].free
    points[0] = False  # a whole control point
    points[7, 2] = False  # only the height of a tie point
    points[9, :2] = False  # only the planimetry of another
    eo = problem.parameter_sets["eo"].free
    eo[0, :3] = False  # a perspective centre
    eo[3, 3:] = False  # an attitude
    eo[5, 1] = False  # one coordinate
    problem.parameter_sets["interior"].free[0, 0] = True  # the focal length
    return problem


def eliminated_offsets(structure):
    """First dense column of every eliminated set (after the reduced unknowns, in structure order), and the total."""
    offsets = [structure.n_reduced]
    for e in structure.eliminated_sets:
        offsets.append(offsets[-1] + e.size * e.dim)
    return offsets


def column_layout(structure):
    """For every group and input, the dense column of each observation's tangent coordinates."""
    st = structure
    problem = st.problem
    offsets = eliminated_offsets(st)
    layout = []
    for group in problem.residual_groups:
        columns = []
        for name, index in zip(group.parameter_sets, group.indices):
            pset = problem.parameter_sets[name]
            k = pset.tangent_dim
            if pset.eliminate:
                columns.append(offsets[st.eliminated_index[name]] + index[:, None] * k + np.arange(k))
            else:
                s = st.set_index[name]
                columns.append(st.set_offset[s] + index[:, None] * k + np.arange(k))
        layout.append(columns)
    return layout


def dense_system(structure, lin):
    """Dense whitened Jacobian, residuals and bookkeeping of a linearization.

    Returns
    -------
    SimpleNamespace
        ``J`` (rows, n_r + columns of every eliminated set), ``r`` (rows,), ``free`` (columns,)
        bool, ``n_r``, ``eliminated_offsets`` (first column of each eliminated set, then the
        total), ``group_rows`` list of slices, ``N = J^T J``, ``b = -J^T r``.
    """
    st = structure
    problem = st.problem
    offsets = eliminated_offsets(st)
    n_columns = offsets[-1]
    blocks, residuals, group_rows, start = [], [], [], 0
    for g, (group, columns) in enumerate(zip(problem.residual_groups, column_layout(st))):
        n, m = lin.residuals[g].shape
        block = np.zeros((n * m, n_columns))
        rows = np.arange(n)[:, None] * m + np.arange(m)
        for position, cols in enumerate(columns):
            # add.at: two inputs of one observation may be the same block (same columns).
            np.add.at(block, (rows[:, :, None], cols[:, None, :]), lin.jacobians[g][position])
        blocks.append(block)
        residuals.append(lin.residuals[g].ravel())
        group_rows.append(slice(start, start + n * m))
        start += n * m
    J = np.vstack(blocks)
    r = np.concatenate(residuals)
    free = np.concatenate([st.reduced_free, *(e.free.ravel() for e in st.eliminated_sets)])
    return SimpleNamespace(J=J, r=r, free=free, n_r=st.n_reduced, eliminated_offsets=offsets, group_rows=group_rows,
                           N=J.T @ J, b=-J.T @ r)


def dense_damped_step(dense, damping):
    """Solution of (N + damping D) dx = -J^T r over the free coordinates, 0 for fixed ones.

    D = diag(N), with the reduced part floored at 1e-12 (the rule of ReducedSystem.solve).
    """
    diagonal = np.diag(dense.N).copy()
    diagonal[: dense.n_r] = np.maximum(diagonal[: dense.n_r], 1e-12)
    damped = dense.N + damping * np.diag(diagonal)
    f = np.flatnonzero(dense.free)
    x = np.zeros(len(dense.free))
    x[f] = np.linalg.solve(damped[np.ix_(f, f)], dense.b[f])
    return x, damped


def dense_inverse(dense):
    """Q = (N restricted to the free coordinates)^-1, embedded with zero rows/columns for fixed ones."""
    f = np.flatnonzero(dense.free)
    q = np.zeros_like(dense.N)
    q[np.ix_(f, f)] = np.linalg.inv(dense.N[np.ix_(f, f)])
    return q


@pytest.fixture
def dense():
    """The dense reference helpers of this module."""
    return SimpleNamespace(
        system=dense_system,
        damped_step=dense_damped_step,
        inverse=dense_inverse,
        two_camera_problem=two_camera_problem,
        two_point_sets_problem=two_point_sets_problem,
        nuisance_problem=nuisance_problem,
        fix_some_coordinates=fix_some_coordinates,
    )
