"""Statistics of a free BAL network under a minimal datum: datum-invariant, against a pseudo-inverse."""

from __future__ import annotations

import numpy as np
import pytest

from frame.adjustment.normal_equations import Linearization, NormalEquationStructure
from frame.adjustment.solver import SolverOptions, solve
from frame.bal import build_bal_problem, simulate_bal
from frame.bal.statistics import SIMILARITY_DEFECT, bal_statistics, minimal_datum
from pushbroom.commands.bal import solve_bal


@pytest.fixture(scope="module")
def solved():
    _, start = simulate_bal(n_cameras=5, n_points=40, seed=3, noise_px=0.5)
    bal = build_bal_problem(start)
    solve(bal.problem, SolverOptions(check_rank=False, max_iterations=100, function_tolerance=1e-14))
    return bal


def _dense_jacobian(problem):
    """Whitened J (rows, every tangent coordinate), nothing held: the singular free network."""
    structure = NormalEquationStructure(problem)
    lin = Linearization(structure)
    offsets, start = {}, 0
    for name, pset in problem.parameter_sets.items():
        offsets[name] = start
        start += len(pset) * pset.tangent_dim
    group = problem.residual_groups[0]
    n, m = lin.residuals[0].shape
    J = np.zeros((n * m, start))
    rows = np.arange(n)[:, None] * m + np.arange(m)
    for name, index, jac in zip(group.parameter_sets, group.indices, lin.jacobians[0]):
        k = problem.parameter_sets[name].tangent_dim
        cols = offsets[name] + index[:, None] * k + np.arange(k)
        np.add.at(J, (rows[:, :, None], cols[:, None, :]), jac)
    return J, lin.raw_residuals[0]


def test_redundancy_numbers_and_w_do_not_depend_on_the_datum_and_equal_the_pseudo_inverse(solved):
    problem = solved.problem
    stats = bal_statistics(problem)
    J, v = _dense_jacobian(problem)
    rank = np.linalg.matrix_rank(J.T @ J)
    assert J.shape[1] - rank == SIMILARITY_DEFECT
    r = 1.0 - np.einsum("ij,ji->i", J, np.linalg.pinv(J))  # 1 - diag of the projection on J's columns
    tests = stats.tests["bal_observations"]
    np.testing.assert_allclose(tests.redundancy.ravel(), r, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(tests.w.ravel(), v.ravel() / np.sqrt(r), rtol=1e-8)
    assert stats.redundancy == J.shape[0] - rank
    assert stats.redundancy == pytest.approx(tests.redundancy.sum(), rel=1e-9)
    assert stats.sigma0 == pytest.approx(np.sqrt(v.ravel() @ v.ravel() / (J.shape[0] - rank)), rel=1e-10)
    assert all(problem.parameter_sets[name].free.all() for name in problem.parameter_sets)  # restored


def test_solve_bal_returns_the_statistics_apart_from_its_total(solved):
    _, start = simulate_bal(n_cameras=4, n_points=30, seed=5, noise_px=1.0)
    result = solve_bal(start, statistics=True)
    assert "statistics" in result["seconds"] and result["statistics"].sigma0 == pytest.approx(1.0, abs=0.3)
    held = minimal_datum(build_bal_problem(start).problem)
    assert len(held) == SIMILARITY_DEFECT and held[0] == ("cameras", 0, 0)
