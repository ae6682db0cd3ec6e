"""The statistics of a solved BAL problem: a free network, judged under a minimal datum.

A BAL problem fixes nothing: its normal equations are singular by the seven parameters of a
similarity (translation, rotation, scale), which the solver's damping regularises.  The
redundancy numbers, w-tests, minimal detectable blunders, the residuals and sigma0 do not
depend on the datum (A Q A^T is the same for every generalised inverse of the normal matrix);
the cofactors of the parameters do.  So the statistics are computed with a minimal datum: the
pose of camera 0 (6 coordinates) and, for the scale, the coordinate of the perspective centre of
the camera farthest from it along which the two differ most.  The redundancy is then n - u + 7,
and the covariances are those of that datum.
"""

from __future__ import annotations

import numpy as np

from ..adjustment.covariance import cofactors
from ..adjustment.normal_equations import Linearization, NormalEquationStructure
from ..adjustment.statistics import AdjustmentStatistics, adjustment_statistics
from ..errors import NotSolvableError

__all__ = ["bal_statistics", "minimal_datum", "SIMILARITY_DEFECT"]

#: The datum defect of a free network of images: translation, rotation, scale.
SIMILARITY_DEFECT = 7


def minimal_datum(problem) -> list:
    """The tangent coordinates ``(set, block, coordinate)`` a minimal datum holds (module docstring)."""
    centres = problem.parameter_sets["cameras"].values[:, 0:3]
    if len(centres) < 2:
        raise NotSolvableError("BAL statistics: a minimal datum needs two cameras, found one")
    far = int(np.argmax(np.linalg.norm(centres - centres[0], axis=1)))
    axis = int(np.argmax(np.abs(centres[far] - centres[0])))
    if not np.abs(centres[far, axis] - centres[0, axis]) > 0:
        raise NotSolvableError("BAL statistics: every camera is at the same place; no scale can be defined")
    return [("cameras", 0, k) for k in range(6)] + [("cameras", far, axis)]


def bal_statistics(problem, weights=None, linear_solver=None) -> AdjustmentStatistics:
    """:func:`frame.adjustment.statistics.adjustment_statistics` of a solved BAL problem under a minimal datum.

    The problem's free masks are restored afterwards.

    Raises
    ------
    NotSolvableError
        When the normal equations stay singular with the minimal datum (a camera or point that
        its observations do not determine).
    """
    held = minimal_datum(problem)
    saved = {name: pset.free.copy() for name, pset in problem.parameter_sets.items()}
    try:
        for name, block, coordinate in held:
            problem.parameter_sets[name].free[block, coordinate] = False
        structure = NormalEquationStructure(problem)
        lin = Linearization(structure, weights)
        # With the datum held the free unknowns are u - 7: the redundancy counts n - (u - 7).
        return adjustment_statistics(structure, lin, cofactors(structure, lin, linear_solver), weights=weights)
    finally:
        for name, free in saved.items():
            problem.parameter_sets[name].free = free
