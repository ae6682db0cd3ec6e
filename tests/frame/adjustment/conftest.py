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
        fix_some_coordinates=fix_some_coordinates,
    )
