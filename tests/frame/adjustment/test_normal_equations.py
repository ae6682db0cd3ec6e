"""Reduced normal equations (point-block Schur complement) against plain dense algebra.

From the whitened Jacobian J of a Linearization the dense normal matrix N = J^T J is formed and
split into U (reduced-reduced), W (reduced-points) and V (points-points).  The sparse machinery
of ReducedSystem must give exactly the dense S = U - W V^-1 W^T over the free coordinates, a
unit row/column for every fixed one, and the step of the full dense system
(N + lambda D) dx = -J^T r, D = diag(N).
"""

from __future__ import annotations

import numpy as np
import pytest

from frame.adjustment.linear_solvers import factorize
from frame.adjustment.manifolds import PositionRotation
from frame.adjustment.normal_equations import Linearization, NormalEquationStructure, ReducedSystem
from frame.adjustment.problem import ResidualGroup, ResidualKind


def _baseline_kind():
    """A residual with two inputs from the same set: r = X_c(a) - X_c(b) - baseline."""
    return ResidualKind(
        "test_baseline", [PositionRotation(), PositionRotation()], 3,
        lambda blocks, data: blocks[0][0:3] - blocks[1][0:3] - data,
    )


def _problem(case, small_bundle, dense):
    if case == "default":
        return small_bundle.problem
    if case == "interior_free_two_cameras":
        return dense.two_camera_problem(small_bundle)
    if case == "fixed_coordinates":
        return dense.fix_some_coordinates(small_bundle.problem)
    if case == "two_inputs_in_one_set":
        # Pairs of EO blocks in one observation, including a == b (a pair on a diagonal slot,
        # whose two cross terms must add up with the right transposition).
        problem = small_bundle.problem
        a = np.array([0, 1, 2, 3, 3, 6])
        b = np.array([1, 0, 5, 3, 6, 2])
        problem.add_residual_group(
            ResidualGroup("baselines", _baseline_kind(), ["eo", "eo"], [a, b], np.zeros((len(a), 3)), 0.1)
        )
        return problem
    if case == "two_eliminated_point_sets":
        return dense.two_point_sets_problem(small_bundle)
    if case == "eliminated_nuisance_blocks":
        return dense.nuisance_problem(dense.fix_some_coordinates(small_bundle.problem))
    raise AssertionError(case)


CASES = ["default", "interior_free_two_cameras", "fixed_coordinates", "two_inputs_in_one_set",
         "two_eliminated_point_sets", "eliminated_nuisance_blocks"]


def _solve_capturing(system, damping):
    captured = []

    def factor(matrix, check_rank=False):
        captured.append(matrix)
        return factorize(matrix, check_rank=check_rank, backend="scipy")

    dr, de, _ = system.solve(damping, factor)
    assert len(captured) == 1
    return dr, de, captured[0].toarray()


@pytest.mark.parametrize("damping", [0.0, 1e-3])
@pytest.mark.parametrize("case", CASES)
def test_reduced_matrix_and_step_equal_the_dense_normal_equations(case, damping, small_bundle, dense):
    problem = _problem(case, small_bundle, dense)
    structure = NormalEquationStructure(problem)
    lin = Linearization(structure)
    ref = dense.system(structure, lin)
    n_r = ref.n_r

    # The Linearization's contract: fixed coordinates have zero Jacobian columns.
    assert np.all(ref.J[:, ~ref.free] == 0.0)

    x_dense, damped = dense.damped_step(ref, damping)
    dr, de, S = _solve_capturing(ReducedSystem(structure, lin), damping)

    # S = U - W V^-1 W^T over the free coordinates (of the damped N).
    free_r = np.flatnonzero(ref.free[:n_r])
    free_p = n_r + np.flatnonzero(ref.free[n_r:])
    U = damped[np.ix_(free_r, free_r)]
    W = damped[np.ix_(free_r, free_p)]
    V = damped[np.ix_(free_p, free_p)]
    S_dense = U - W @ np.linalg.solve(V, W.T)
    scale = np.abs(S_dense).max()
    np.testing.assert_allclose(S[np.ix_(free_r, free_r)], S_dense, rtol=0, atol=1e-12 * scale)

    # Fixed reduced coordinates: an empty row and column with a unit diagonal.
    fixed_r = np.flatnonzero(~ref.free[:n_r])
    expected_fixed = np.zeros((len(fixed_r), n_r))
    expected_fixed[np.arange(len(fixed_r)), fixed_r] = 1.0
    np.testing.assert_array_equal(S[fixed_r], expected_fixed)
    np.testing.assert_array_equal(S[:, fixed_r], expected_fixed.T)

    # Symmetric (to roundoff of the block products).
    np.testing.assert_allclose(S, S.T, rtol=0, atol=1e-13 * scale)

    # The step equals the dense solution; fixed increments are exactly zero.
    step = np.concatenate([dr, *(d.ravel() for d in de)])
    np.testing.assert_allclose(step, x_dense, rtol=0, atol=1e-9 * np.abs(x_dense).max())
    assert np.all(step[~ref.free] == 0.0)


def test_the_cases_exercise_the_couplings_they_are_meant_to(small_bundle, dense):
    """Guard: the two-camera case really has interior-EO and camera-camera blocks in S."""
    problem = dense.two_camera_problem(small_bundle)
    structure = NormalEquationStructure(problem)
    _, _, S = _solve_capturing(ReducedSystem(structure, Linearization(structure)), 0.0)
    s_int, s_eo = structure.set_index["interior"], structure.set_index["eo"]
    interior = slice(structure.set_offset[s_int], structure.set_offset[s_int + 1])
    eo = slice(structure.set_offset[s_eo], structure.set_offset[s_eo + 1])
    assert np.abs(S[interior, eo]).max() > 0
    camera_a, camera_b = slice(interior.start, interior.start + 3), slice(interior.start + 3, interior.stop)
    assert np.abs(S[camera_a, camera_b]).max() > 0  # only through points seen by both cameras
    pairs = {(sa, sb) for sa, sb, *_ in structure.eliminated_sets[0].schur_contributions}
    assert {(s_int, s_int), (min(s_int, s_eo), max(s_int, s_eo)), (s_eo, s_eo)} <= pairs


def test_the_structure_is_reused_at_new_parameter_values(small_bundle, dense):
    """The sparsity pattern is computed once; values at another point still give the dense S."""
    problem = small_bundle.problem
    structure = NormalEquationStructure(problem)
    rng = np.random.default_rng(3)
    points = problem.parameter_sets["points"]
    points.values = points.values + rng.normal(scale=0.5, size=points.values.shape)
    eo = problem.parameter_sets["eo"]
    eo.values = eo.manifold.plus(eo.values, rng.normal(scale=[0.3] * 3 + [1e-3] * 3, size=(len(eo), 6)))
    lin = Linearization(structure)
    ref = dense.system(structure, lin)
    x_dense, _ = dense.damped_step(ref, 0.0)
    dr, de, _ = _solve_capturing(ReducedSystem(structure, lin), 0.0)
    step = np.concatenate([dr, *(d.ravel() for d in de)])
    np.testing.assert_allclose(step, x_dense, rtol=0, atol=1e-9 * np.abs(x_dense).max())


def test_an_undetermined_point_is_refused_by_name(small_bundle):
    """A tie point whose rays are all switched off cannot be eliminated: NotSolvableError names it."""
    from frame.errors import NotSolvableError

    problem = small_bundle.problem
    group = problem.group("image_points")
    points = problem.parameter_sets["points"]
    tie = int(np.flatnonzero(np.asarray(points.ids) == small_bundle.point_ids[small_bundle.point_role == "tie"][0])[0])
    group.active[group.indices[2] == tie] = False
    structure = NormalEquationStructure(problem)
    system = ReducedSystem(structure, Linearization(structure))
    with pytest.raises(NotSolvableError, match=str(points.ids[tie])):
        system.solve(0.0, lambda m, check_rank=False: factorize(m, backend="scipy"))
