"""Trajectory model ``orientation_fixes``: corrections at fixes, Lagrange-interpolated between them.

Fixes (orientation images) sit every ``fix_interval`` seconds from the strip's first sample,
T_k = t_first + k * fix_interval, k = 0..K with T_K >= t_last.  Each fix holds six corrections
f_k = (dX, dY, dZ, domega, dphi, dkappa) (m, rad); at time t they are interpolated by Lagrange
polynomials of ``degree`` (the project key ``interpolation_order``) through the degree + 1
fixes around t,

    c(t) = sum_j w_j(t) f_{s+j},

and applied to the interpolated GNSS/IMU samples as in :mod:`.corrected`:
X_c = X_b + c_xyz, M = dM_sensor . M_b . M(c_opk).

Observation groups of the model itself:

- ``fix_observations``: f_k = 0 with the GNSS/IMU standard deviations (the samples' accuracy,
  ``fix_position_sigma`` m and ``fix_attitude_sigma`` rad);
- ``fix_smoothness``: f_{k+1} - f_k = 0 with ``smoothness_position_sigma`` and
  ``smoothness_attitude_sigma`` per fix interval: neighbouring fixes stay close, so the fixes
  follow slow GNSS/IMU errors (drifts) and not the image noise.

Parameter set ``trajectory_fixes``: one Euclidean block of 6 per fix, all strips in order.
"""

from __future__ import annotations

import numpy as np

from frame.adjustment.data_layout import DataLayout
from frame.adjustment.manifolds import Euclidean
from frame.adjustment.priors import euclidean_prior_kind
from frame.adjustment.problem import ObservationGroup, ParameterSet, ResidualGroup, ResidualKind, residual_kind
from frame.errors import InputError

from .corrected import BASE_POSE, BORESIGHT_SET, add_boresight_set, base_pose_data, compose_sx
from ..linesensor.interpolation import lagrange_weights_uniform
from .trajectory import TrajectoryModel

__all__ = ["OrientationFixesTrajectory", "fix_difference_kind"]

SET = "trajectory_fixes"


def fix_difference_kind() -> ResidualKind:
    """r = f_b - f_a for two fixes (Euclidean 6 each)."""
    return residual_kind(("fix_difference",), lambda: ResidualKind(
        "fix_difference", [Euclidean(6), Euclidean(6)], 0, lambda blocks, data: blocks[1] - blocks[0]))


class OrientationFixesTrajectory(TrajectoryModel):
    """Corrections at orientation fixes every ``fix_interval`` s, Lagrange of ``degree`` between them."""

    def __init__(self, strips, sensor_ids, fix_interval: float = 2.0, degree: int = 3, boresight: bool = True,
                 fix_position_sigma: float = 0.1, fix_attitude_sigma: float = np.radians(0.005),
                 smoothness_position_sigma: float = 0.02, smoothness_attitude_sigma: float = np.radians(0.0005)):
        super().__init__(strips, sensor_ids)
        if not (np.isfinite(fix_interval) and fix_interval > 0):
            raise InputError(f"orientation_fixes: fix_interval must be a positive number of seconds, found {fix_interval!r}")
        if int(degree) != degree or degree < 1:
            raise InputError(f"orientation_fixes: the interpolation degree must be an integer >= 1, found {degree!r}")
        for name, value in (("fix_position_sigma", fix_position_sigma), ("fix_attitude_sigma", fix_attitude_sigma),
                            ("smoothness_position_sigma", smoothness_position_sigma),
                            ("smoothness_attitude_sigma", smoothness_attitude_sigma)):
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"orientation_fixes: {name} must be a positive number, found {value!r}")
        self.fix_interval = float(fix_interval)
        self.degree = int(degree)
        self.estimate_boresight = bool(boresight)
        self.prior_sigma = np.array([fix_position_sigma] * 3 + [fix_attitude_sigma] * 3)
        self.smoothness_sigma = np.array([smoothness_position_sigma] * 3 + [smoothness_attitude_sigma] * 3)
        self.key = ("orientation_fixes", self.degree)
        #: Pose data of an image observation: the interpolated samples, the Lagrange weights of its fixes.
        self.pose_data = DataLayout([("base", BASE_POSE.size), ("weights", self.degree + 1)])
        self.fix_count = []
        self.fix_offset = np.zeros(len(self.strips) + 1, dtype=np.int64)
        for s, strip in enumerate(self.strips):
            span = strip.times_s[-1] - strip.times_s[0]
            count = max(int(np.ceil(span / self.fix_interval - 1e-9)) + 1, self.degree + 1)
            self.fix_count.append(count)
            self.fix_offset[s + 1] = self.fix_offset[s] + count
        self.fix_count = np.array(self.fix_count)

    def fix_times(self, strip_index: int) -> np.ndarray:
        strip = self.strips[strip_index]
        return strip.times_s[0] + self.fix_interval * np.arange(self.fix_count[strip_index])

    def breakpoints(self, strip_index: int) -> np.ndarray:
        """The samples and the fixes: the corrections' Lagrange windows switch at the fixes."""
        return np.union1d(super().breakpoints(strip_index), self.fix_times(strip_index))

    def add_to_problem(self, problem):
        self.problem = problem
        n = int(self.fix_offset[-1])
        ids = np.array([f"{strip.id}:{k}" for s, strip in enumerate(self.strips) for k in range(self.fix_count[s])],
                       dtype=str)
        problem.add_parameter_set(ParameterSet(SET, Euclidean(6), np.zeros((n, 6)), ids=ids))
        add_boresight_set(problem, self.sensor_ids, self.estimate_boresight)
        problem.add_residual_group(ResidualGroup("fix_observations", euclidean_prior_kind(6), [SET], [np.arange(n)],
                                                 np.zeros((n, 6)), np.broadcast_to(self.prior_sigma, (n, 6)),
                                                 labels={"fix": ids},
                                                 observation_groups=[
                                                     ObservationGroup("orientation fixes, positions", components=(0, 1, 2)),
                                                     ObservationGroup("orientation fixes, attitudes", components=(3, 4, 5))]))
        first = np.concatenate([self.fix_offset[s] + np.arange(self.fix_count[s] - 1) for s in range(len(self.strips))])
        problem.add_residual_group(ResidualGroup("fix_smoothness", fix_difference_kind(), [SET, SET],
                                                 [first, first + 1], np.zeros((len(first), 0)),
                                                 np.broadcast_to(self.smoothness_sigma, (len(first), 6)),
                                                 labels={"fixes": np.char.add(np.char.add(ids[first], " - "), ids[first + 1])},
                                                 observation_groups=[ObservationGroup("smoothness of the fixes")]))

    def _window(self, strip_index, t):
        """First fix (global index) and Lagrange weights (n, degree + 1) for times t of one strip each."""
        strip_index = np.asarray(strip_index, dtype=np.int64)
        t0 = np.array([s.times_s[0] for s in self.strips])[strip_index]
        count = self.fix_count[strip_index]
        u = (np.asarray(t, dtype=float) - t0) / self.fix_interval
        interval = np.clip(np.floor(u).astype(np.int64), 0, count - 2)
        start = np.clip(interval - (self.degree - 1) // 2, 0, count - self.degree - 1)
        weights = lagrange_weights_uniform(u - start, self.degree)
        return self.fix_offset[strip_index] + start, weights

    def image_inputs(self, strip_index, t, base=None):
        strip_index = np.asarray(strip_index, dtype=np.int64)
        start, weights = self._window(strip_index, t)
        data = self.pose_data.pack(len(strip_index), base=base_pose_data(self.strips, strip_index, t, base),
                                   weights=weights)
        m = self.degree + 1
        return ([Euclidean(6)] * m + [Euclidean(3)], [SET] * m + [BORESIGHT_SET],
                [start + j for j in range(m)] + [self.strip_sensor[strip_index]], data)

    def pose_sx(self, blocks, data):
        m = self.degree + 1
        f = self.pose_data.fields(data)
        correction = sum(f.weights[j] * blocks[j] for j in range(m))
        return compose_sx(f.base, correction[0:3], correction[3:6], blocks[m])

    def strip_parameters(self, strip_index: int):
        """(set name, block indices) that the pose of one strip depends on."""
        fixes = range(int(self.fix_offset[strip_index]), int(self.fix_offset[strip_index + 1]))
        return [(SET, list(fixes)), (BORESIGHT_SET, [int(self.strip_sensor[strip_index])])]
