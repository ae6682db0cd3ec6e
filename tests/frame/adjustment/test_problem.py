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
