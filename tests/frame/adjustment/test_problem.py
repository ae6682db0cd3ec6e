"""The problem container: what it accepts and what it refuses before the solver sees it."""

import numpy as np
import pytest

from frame.adjustment.manifolds import Euclidean
from frame.adjustment.priors import euclidean_prior_kind
from frame.adjustment.problem import ParameterSet, Problem, ResidualGroup
from frame.errors import InputError, NotSolvableError


def _problem():
    problem = Problem()
    problem.add_parameter_set(ParameterSet("x", Euclidean(3), np.zeros((2, 3))))
    return problem


def test_an_empty_residual_group_is_built_and_refused_by_the_problem_by_name():
    """Issue 11, item 1: zero observations gave 'cannot reshape array of size 0' in the group itself."""
    group = ResidualGroup("empty", euclidean_prior_kind(3), ["x"], [np.zeros(0, dtype=int)], np.zeros((0, 3)), 1.0)
    assert len(group) == 0 and group.data.shape == (0, 3) and group.sigma.shape == (0, 3)
    with pytest.raises(NotSolvableError, match="'empty' has no observations"):
        _problem().add_residual_group(group)


def test_data_of_the_wrong_size_is_refused_naming_the_group():
    with pytest.raises(InputError, match="'bad': expected 3 data values per observation for 2 observations, found 5"):
        ResidualGroup("bad", euclidean_prior_kind(3), ["x"], [np.array([0, 1])], np.zeros(5), 1.0)


def test_a_group_with_observations_is_added():
    problem = _problem()
    group = ResidualGroup("prior", euclidean_prior_kind(3), ["x"], [np.array([0, 1])], np.ones((2, 3)), 1.0)
    assert problem.add_residual_group(group) is group and problem.group("prior") is group


# -- constant sets ------------------------------------------------------------------------------

def _scaled_kind(with_constants):
    """r = s * x - l with a per-block scale s: read from a constant set, or from the data."""
    from frame.adjustment.problem import ResidualKind

    if with_constants:
        return ResidualKind("test_scaled_constant", [Euclidean(3)], 3,
                            lambda blocks, data, constants: constants[0][0] * blocks[0] - data, constants=[1])
    return ResidualKind("test_scaled_data", [Euclidean(3)], 4, lambda blocks, data: data[3] * blocks[0] - data[0:3])


def test_a_constant_set_is_read_like_a_parameter_set_and_equals_per_observation_data():
    from frame.adjustment.normal_equations import Linearization, NormalEquationStructure
    from frame.adjustment.problem import ConstantSet

    rng = np.random.default_rng(2)
    scales = rng.uniform(0.5, 2.0, (4, 1))
    rows = rng.integers(0, 4, 30)
    blocks = rng.integers(0, 2, 30)
    observed = rng.standard_normal((30, 3))
    results = []
    for with_constants in (True, False):
        problem = Problem()
        problem.add_parameter_set(ParameterSet("x", Euclidean(3), rng.standard_normal((2, 3)) if not results
                                               else results[0][2]))
        if with_constants:
            problem.add_constant_set(ConstantSet("scales", scales))
            group = ResidualGroup("g", _scaled_kind(True), ["x"], [blocks], observed, 0.5,
                                  constant_sets=["scales"], constant_indices=[rows])
        else:
            group = ResidualGroup("g", _scaled_kind(False), ["x"], [blocks], np.hstack([observed, scales[rows]]), 0.5)
        problem.add_residual_group(group)
        lin = Linearization(NormalEquationStructure(problem))
        results.append((lin.residuals[0], lin.jacobians[0][0], problem.parameter_sets["x"].values))
    np.testing.assert_allclose(results[0][0], results[1][0], rtol=1e-15, atol=1e-15)  # generated code may order
    np.testing.assert_allclose(results[0][1], results[1][1], rtol=1e-15, atol=1e-15)  # the products differently
    np.testing.assert_allclose(results[0][0] * 0.5, scales[rows] * results[0][2][blocks] - observed, rtol=1e-14)


def test_constant_sets_are_validated_by_name():
    from frame.adjustment.problem import ConstantSet

    problem = _problem()
    with pytest.raises(InputError, match="constant set 'x' is defined twice"):
        problem.add_constant_set(ConstantSet("x", np.ones((2, 1))))
    with pytest.raises(InputError, match="constant set 'bad': values must be finite"):
        ConstantSet("bad", np.array([[np.nan]]))
    problem.add_constant_set(ConstantSet("wide", np.ones((2, 2))))
    kind = _scaled_kind(True)
    with pytest.raises(InputError, match="kind 'test_scaled_constant' reads 1 constant set"):
        ResidualGroup("g", kind, ["x"], [[0, 1]], np.zeros((2, 3)), 1.0)
    group = ResidualGroup("g", kind, ["x"], [[0, 1]], np.zeros((2, 3)), 1.0, constant_sets=["wide"],
                          constant_indices=[[0, 1]])
    with pytest.raises(InputError, match="constant set 'wide' has rows of 2 values, the residual kind expects 1"):
        problem.add_residual_group(group)
    problem.add_constant_set(ConstantSet("narrow", np.ones((2, 1))))
    group = ResidualGroup("g", kind, ["x"], [[0, 1]], np.zeros((2, 3)), 1.0, constant_sets=["narrow"],
                          constant_indices=[[0, 2]])
    with pytest.raises(InputError, match=r"row index out of range for constant set 'narrow' \(2 rows, found 0 .. 2\)"):
        problem.add_residual_group(group)
    with pytest.raises(InputError, match="reads unknown constant set 'none'"):
        problem.add_residual_group(ResidualGroup("g", kind, ["x"], [[0, 1]], np.zeros((2, 3)), 1.0,
                                                 constant_sets=["none"], constant_indices=[[0, 1]]))
