"""Trajectory model ``gnss_imu``: interpolated GNSS/IMU samples plus per-strip corrections.

    X_c(t) = X_gnss(t) + sum_{k=0..p} a_k tau^k                                (m)
    M(t)   = dM_sensor . M_imu(t) . M(sum_{k=0..q} b_k tau^k)                  (q = -1: identity)

with X_gnss, M_imu the samples interpolated at t (:mod:`.interpolation`), tau the normalised strip
time, a_k (3-vectors, m) the position correction of ``position_degree`` p (0: offset, 1: offset
and drift) and b_k (3-vectors, rad) the attitude correction of ``attitude_degree`` q; dM_sensor
is the boresight (:mod:`.corrected`).  The samples are the base of the model, not observations.

Parameter sets: ``trajectory_correction`` (one block of 3 (p + 1) + 3 (q + 1) per strip,
ordered a_0x, a_0y, a_0z, a_1x, ..., then b_0 omega, phi, kappa, b_1, ...; a block of one fixed
dummy value when both degrees are -1) and ``boresight``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from frame.adjustment.data_layout import DataLayout
from frame.adjustment.manifolds import Euclidean
from frame.adjustment.problem import ParameterSet
from frame.errors import InputError

from .corrected import BASE_POSE, BORESIGHT_SET, add_boresight_set, base_pose_data, compose_sx
from .trajectory import TrajectoryModel

__all__ = ["GnssImuTrajectory"]

SET = "trajectory_correction"


class GnssImuTrajectory(TrajectoryModel):
    """EO(t) = GNSS/IMU interpolated + correction polynomials per strip + boresight per sensor."""

    #: Pose data of an image observation: the interpolated samples and the normalised time.
    pose_data = DataLayout([("base", BASE_POSE.size), ("tau", 1)])

    def __init__(self, strips, sensor_ids, position_degree: int = 1, attitude_degree: int = -1,
                 boresight: bool = True):
        super().__init__(strips, sensor_ids)
        for name, value in (("position_degree", position_degree), ("attitude_degree", attitude_degree)):
            if int(value) != value or value < -1:
                raise InputError(f"gnss_imu trajectory: {name} must be an integer >= -1, found {value!r}")
        self.position_degree = int(position_degree)
        self.attitude_degree = int(attitude_degree)
        self.estimate_boresight = bool(boresight)
        self.n_position = 3 * (self.position_degree + 1)
        self.n_attitude = 3 * (self.attitude_degree + 1)
        self.block_dim = max(self.n_position + self.n_attitude, 1)
        self.key = ("gnss_imu", self.position_degree, self.attitude_degree)

    def add_to_problem(self, problem):
        self.problem = problem
        n = len(self.strips)
        free = np.ones((n, self.block_dim), dtype=bool)
        if self.n_position + self.n_attitude == 0:
            free[:] = False
        problem.add_parameter_set(ParameterSet(SET, Euclidean(self.block_dim), np.zeros((n, self.block_dim)), free,
                                               ids=[s.id for s in self.strips]))
        add_boresight_set(problem, self.sensor_ids, self.estimate_boresight)

    def image_inputs(self, strip_index, t, base=None):
        strip_index = np.asarray(strip_index, dtype=np.int64)
        mid = np.array([s.t_mid for s in self.strips])[strip_index]
        half = np.array([s.half_span for s in self.strips])[strip_index]
        data = self.pose_data.pack(len(strip_index), base=base_pose_data(self.strips, strip_index, t, base),
                                   tau=(np.asarray(t) - mid) / half)
        return ([Euclidean(self.block_dim), Euclidean(3)], [SET, BORESIGHT_SET],
                [strip_index, self.strip_sensor[strip_index]], data)

    def _corrections(self, c, tau, power):
        """Position and attitude corrections from a coefficient vector and tau (SX)."""
        position = [0, 0, 0]
        attitude = [0, 0, 0]
        for k in range(self.position_degree + 1):
            for i in range(3):
                position[i] = position[i] + c[3 * k + i] * power(tau, k)
        for k in range(self.attitude_degree + 1):
            for i in range(3):
                attitude[i] = attitude[i] + c[self.n_position + 3 * k + i] * power(tau, k)
        return position, attitude

    def pose_sx(self, blocks, data):
        f = self.pose_data.fields(data)
        position, attitude = self._corrections(blocks[0], f.tau[0], lambda x, k: x**k)
        return compose_sx(f.base, ca.vertcat(*position), ca.vertcat(*attitude), blocks[1])

    def strip_parameters(self, strip_index: int):
        """(set name, block indices) that the pose of one strip depends on."""
        return [(SET, [strip_index]), (BORESIGHT_SET, [int(self.strip_sensor[strip_index])])]
