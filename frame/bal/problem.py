"""A BAL problem as a problem of the adjustment core, and the way back to BAL camera vectors.

Parameter sets: ``cameras`` (one exterior orientation per camera, :class:`PositionRotation`),
``intrinsics`` (f, k1, k2 per camera), ``points`` (eliminated by the Schur complement).  One
residual group ``bal_observations`` with unit sigma, so the solver's cost
1/2 sum |predicted - measured|^2 (px^2) is the cost BAL solvers report.  Nothing is fixed: the
problem has the seven-parameter similarity datum defect of every free network, which the
Levenberg-Marquardt damping regularises (solve with ``check_rank=False``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..adjustment.manifolds import Euclidean, PositionRotation
from ..adjustment.problem import ParameterSet, Problem, ResidualGroup
from ..errors import InputError, ProjectFormatError
from ..rotation import rotation_from_rotvec, rotvec_from_rotation
from .reader import BalData
from .residuals import BAL_OBSERVATION_DATA, bal_projection_kind

__all__ = ["BalProblem", "build_bal_problem", "bal_cameras", "pose_from_bal", "bal_from_pose", "check_start",
           "START_MAGNITUDE_LIMIT"]

#: Largest |residual| (px) and |Jacobian entry| accepted at the start: their squares and the sums
#: of the normal equations must stay finite in double precision (1e308).
START_MAGNITUDE_LIMIT = 1e100


@dataclass
class BalProblem:
    """The core problem of a BAL data set."""

    data: BalData
    problem: Problem


def pose_from_bal(cameras: np.ndarray) -> np.ndarray:
    """PositionRotation ambient values (n, 12) of BAL cameras (n, 9): M = R(a), X_c = -R^T t."""
    cameras = np.asarray(cameras, dtype=float).reshape(-1, 9)
    rotation = rotation_from_rotvec(cameras[:, 0:3])
    centre = -np.einsum("nji,nj->ni", rotation, cameras[:, 3:6])
    return np.hstack([centre, rotation.reshape(-1, 9)])


def bal_from_pose(pose: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """BAL camera vectors (n, 9) of PositionRotation values (n, 12) and intrinsics (n, 3): t = -M X_c."""
    pose = np.asarray(pose, dtype=float).reshape(-1, 12)
    rotation = pose[:, 3:12].reshape(-1, 3, 3)
    translation = -np.einsum("nij,nj->ni", rotation, pose[:, 0:3])
    return np.hstack([rotvec_from_rotation(rotation), translation, np.asarray(intrinsics, dtype=float).reshape(-1, 3)])


def build_bal_problem(data: BalData) -> BalProblem:
    """Parameter sets and the observation group of a BAL data set (its values as the start).

    Raises
    ------
    ProjectFormatError, InputError
        The start cannot be adjusted: :func:`check_start`.
    """
    problem = Problem()
    problem.add_parameter_set(ParameterSet("cameras", PositionRotation(), pose_from_bal(data.cameras)))
    problem.add_parameter_set(ParameterSet("intrinsics", Euclidean(3), data.cameras[:, 6:9]))
    problem.add_parameter_set(ParameterSet("points", Euclidean(3), data.points, eliminate=True))
    problem.add_residual_group(
        ResidualGroup(
            name="bal_observations",
            kind=bal_projection_kind(),
            parameter_sets=["cameras", "intrinsics", "points"],
            indices=[data.camera_index, data.camera_index, data.point_index],
            data=BAL_OBSERVATION_DATA.pack(len(data.observations), observed=data.observations),
            sigma=1.0,
        )
    )
    check_start(problem, data)
    return BalProblem(data=data, problem=problem)


def check_start(problem: Problem, data: BalData) -> None:
    """Refuse a start whose cost or normal equations are not finite, naming the observation.

    Every value of a BAL file may be finite and still give a residual that is not (a point at a
    camera's centre: 0/0) or one whose square, or the products of the normal equations, overflow
    (an observation of 1e160 px, k1 = 1e100): the solver would then fail to decrease an infinite
    cost and end with "maximum iterations".  All observations are evaluated in bulk once; the
    first whose residual or Jacobian is not finite or exceeds :data:`START_MAGNITUDE_LIMIT` is
    named by its line in the file (``ProjectFormatError``; ``InputError`` without a file).
    """
    group = problem.group("bal_observations")
    values = [problem.parameter_sets[name].values for name in group.parameter_sets]
    with np.errstate(all="ignore"):
        residual, jacobians = group.kind.evaluate(values, group.data, rows=group.indices)
        arrays = [residual.reshape(len(residual), -1)] + [j.reshape(len(j), -1) for j in jacobians]
        if all(float(np.max(np.abs(a), initial=0.0)) <= START_MAGNITUDE_LIMIT for a in arrays):
            return  # also false for NaN: max propagates it
        size = np.max(np.abs(np.hstack(arrays)), axis=1)  # the error path only: which observations
    bad = np.flatnonzero(~(size <= START_MAGNITUDE_LIMIT))
    i = int(bad[0])
    what = (f"camera {int(data.camera_index[i])} and point {int(data.point_index[i])} give a reprojection "
            f"residual or derivative of {float(size[i]):.3g} at the start (expected a finite number of magnitude "
            f"at most {START_MAGNITUDE_LIMIT:g}: the cost would not be finite); {len(bad)} observation(s) affected")
    if data.path is not None:
        raise ProjectFormatError(what, data.path, i + 2)
    raise InputError(f"BAL observation {i}: {what}")


def bal_cameras(problem: Problem) -> np.ndarray:
    """Current BAL camera vectors (n, 9) of a problem built by :func:`build_bal_problem`."""
    return bal_from_pose(problem.parameter_sets["cameras"].values, problem.parameter_sets["intrinsics"].values)
