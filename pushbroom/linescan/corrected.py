"""Pieces shared by the models that correct interpolated GNSS/IMU samples (gnss_imu, orientation_fixes).

Both read the samples interpolated at the observation time (base pose X_b(t), M_b(t), see
:mod:`.interpolation`) as per-observation data, and compose

    X_c(t) = X_b(t) + dX(t),     M(t) = dM_sensor . M_b(t) . M(domega(t), dphi(t), dkappa(t)),

with dM_sensor = M(omega_b, phi_b, kappa_b) the boresight misalignment of the strip's sensor: the
rotation from the IMU body axes to the camera axes, on the LEFT of the object-to-image matrix
(docs/project-format.md).  The boresight angles are one Euclidean block of 3 per sensor (set ``boresight``,
radians), free when the project asks to estimate it, fixed at zero otherwise.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from frame.adjustment.data_layout import DataLayout
from frame.adjustment.manifolds import Euclidean
from frame.adjustment.problem import ParameterSet

from frame.rotation import rotation_matrix_sx

__all__ = ["BORESIGHT_SET", "BASE_POSE", "base_pose_data", "add_boresight_set", "compose_sx"]

BORESIGHT_SET = "boresight"

#: The interpolated samples at an observation's time: X_b (m) and M_b row-major.
BASE_POSE = DataLayout([("position", 3), ("rotation", 9)])


def base_pose_data(strips, strip_index, t, base=None) -> np.ndarray:
    """Interpolated samples (n, :data:`BASE_POSE`.size) at times t of strips ``strip_index``.

    ``base``: (positions (n, 3), rotations (n, 3, 3)) already interpolated at t (one strip).
    """
    strip_index = np.asarray(strip_index, dtype=np.int64)
    t = np.asarray(t, dtype=float)
    if base is not None and base[0] is not None:
        return BASE_POSE.pack(len(t), position=base[0], rotation=np.asarray(base[1]).reshape(-1, 9))
    position, rotation = np.empty((len(t), 3)), np.empty((len(t), 3, 3))
    for s in np.unique(strip_index):  # loop over strips (few), vectorised inside
        sel = strip_index == s
        position[sel], rotation[sel] = strips[s].samples.pose(t[sel])
    return BASE_POSE.pack(len(t), position=position, rotation=rotation)


def add_boresight_set(problem, sensor_ids, estimate: bool, values=None) -> ParameterSet:
    values = np.zeros((len(sensor_ids), 3)) if values is None else values
    free = np.full((len(sensor_ids), 3), bool(estimate))
    return problem.add_parameter_set(ParameterSet(BORESIGHT_SET, Euclidean(3), values, free, ids=list(sensor_ids)))


def compose_sx(base, position_correction, attitude_correction, boresight):
    """SX (X_c, M) from the base pose data (:data:`BASE_POSE`), corrections (3, 3) and boresight angles (3)."""
    base = BASE_POSE.fields(base)
    base_rotation = ca.reshape(base.rotation, 3, 3).T
    rotation = rotation_matrix_sx(boresight[0], boresight[1], boresight[2]) @ base_rotation @ rotation_matrix_sx(
        attitude_correction[0], attitude_correction[1], attitude_correction[2])
    return base.position + position_correction, rotation
