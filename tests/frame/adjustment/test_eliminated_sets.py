"""Several eliminated parameter sets.

The reduced matrix, the step, the cofactors and the redundancy numbers of problems with two
eliminated sets are checked against dense algebra with the cases ``two_eliminated_point_sets``
and ``eliminated_nuisance_blocks`` of test_normal_equations.py and test_covariance.py.  Here: the
same block with its points in one set or split into two gives the same estimates and statistics,
and a group that would couple two eliminated sets is refused.
"""

from __future__ import annotations

import numpy as np
import pytest

from frame.adjustment.covariance import cofactors
from frame.adjustment.linear_solvers import factorize
from frame.adjustment.manifolds import Euclidean
from frame.adjustment.normal_equations import Linearization, NormalEquationStructure, ReducedSystem
from frame.adjustment.problem import ParameterSet, Problem, ResidualGroup, ResidualKind
from frame.adjustment.reliability import observation_tests
from frame.adjustment.solver import SolverOptions, solve
from frame.errors import InputError


def _solved(problem):
    structure = NormalEquationStructure(problem)
    summary = solve(problem, SolverOptions(function_tolerance=1e-14), structure)
    assert summary.converged
    lin = Linearization(structure)
    return structure, lin, cofactors(structure, lin, "scipy")


def test_points_in_two_eliminated_sets_give_the_estimates_and_statistics_of_one(simulated, dense):
    from frame.bundle import build_bundle

    from .conftest import SMALL_BLOCK

    block = simulated(**SMALL_BLOCK)[1]
    one = build_bundle(block)
    two_problem = dense.two_point_sets_problem(build_bundle(block))
    st_one, lin_one, q_one = _solved(one.problem)
    st_two, lin_two, q_two = _solved(two_problem)
    assert [e.name for e in st_two.eliminated_sets] == ["ground_points", "tie_points"]

    ground = np.flatnonzero(np.isin(one.point_role, ["control", "check"]))
    tie = np.flatnonzero(one.point_role == "tie")
    points = one.problem.parameter_sets["points"].values
    sigma = np.sqrt(np.einsum("nii->ni", q_one.points))
    for name, rows in (("ground_points", ground), ("tie_points", tie)):
        np.testing.assert_allclose(two_problem.parameter_sets[name].values, points[rows], rtol=0,
                                   atol=1e-6 * sigma[rows].min())
        np.testing.assert_allclose(q_two.eliminated(name), q_one.points[rows], rtol=1e-7, atol=1e-12)
    every = np.arange(st_one.n_reduced)
    q_reduced_one, q_reduced_two = q_one.reduced_submatrix(every), q_two.reduced_submatrix(every)
    np.testing.assert_allclose(q_reduced_two, q_reduced_one, rtol=1e-7, atol=1e-9 * np.abs(q_reduced_one).max())
    assert lin_two.cost() == pytest.approx(lin_one.cost(), rel=1e-9)

    # Redundancy numbers and w of every image point, whichever group it went to.
    g_one = [g.name for g in one.problem.residual_groups].index("image_points")
    r_one, w_one = observation_tests(st_one, lin_one, q_one, g_one)[:2]
    point_of = one.problem.residual_groups[g_one].indices[2]
    is_ground = np.isin(point_of, ground)
    for name, keep in (("ground_points", is_ground), ("tie_points", ~is_ground)):
        g_two = [g.name for g in two_problem.residual_groups].index(f"image_points@{name}")
        r_two, w_two = observation_tests(st_two, lin_two, q_two, g_two)[:2]
        np.testing.assert_allclose(r_two, r_one[keep], rtol=0, atol=1e-7)
        np.testing.assert_allclose(w_two, w_one[keep], rtol=1e-6, atol=1e-6)


def test_the_nuisance_case_couples_different_images_through_the_second_set(small_bundle, dense):
    """Guard: the blocks of the second eliminated set produce Schur terms between two EO nodes."""
    problem = dense.nuisance_problem(small_bundle.problem)
    structure = NormalEquationStructure(problem)
    offsets = structure.eliminated_sets[structure.eliminated_index["offsets"]]
    assert offsets.dim == 2
    s_eo = structure.set_index["eo"]
    (sa, sb, ia, ib, _, _), = [p for p in offsets.schur_pairs if p[0] == p[1] == s_eo]
    nodes = offsets.incidences[s_eo][1]
    assert np.any(nodes[ia] != nodes[ib])
    dr, de, _ = ReducedSystem(structure, Linearization(structure)).solve(
        1e-3, lambda m, check_rank=False: factorize(m, backend="scipy"))
    assert [d.shape for d in de] == [(len(problem.parameter_sets["points"]), 3), (offsets.size, 2)]


def test_a_group_touching_two_eliminated_sets_is_refused_naming_both():
    problem = Problem()
    problem.add_parameter_set(ParameterSet("points", Euclidean(3), np.zeros((2, 3)), eliminate=True))
    problem.add_parameter_set(ParameterSet("offsets", Euclidean(3), np.zeros((2, 3)), eliminate=True))
    kind = ResidualKind("test_difference", [Euclidean(3), Euclidean(3)], 3, lambda b, d: b[0] - b[1] - d)
    problem.add_residual_group(ResidualGroup("differences", kind, ["points", "offsets"], [[0, 1], [1, 0]],
                                             np.zeros((2, 3)), 1.0))
    with pytest.raises(InputError, match="'differences' touches two eliminated sets, 'points' and 'offsets'"):
        NormalEquationStructure(problem)
    twice = Problem()
    twice.add_parameter_set(ParameterSet("points", Euclidean(3), np.zeros((2, 3)), eliminate=True))
    twice.add_residual_group(ResidualGroup("pairs", kind, ["points", "points"], [[0, 1], [1, 0]], np.zeros((2, 3)), 1.0))
    with pytest.raises(InputError, match="'pairs' touches the eliminated set 'points' twice"):
        NormalEquationStructure(twice)
