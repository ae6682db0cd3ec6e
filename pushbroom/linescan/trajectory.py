"""What every trajectory model shares: strips, normalised time and the model interface.

A trajectory model says how the exterior orientation EO(t) of every strip varies with time, as
parameter blocks of the adjustment core.  Time enters every model normalised to its strip,

    tau = (t - t_mid) / half_span,   t_mid, half_span from the strip's first and last sample,

so polynomial coefficients are metres and radians at the strip ends (tau = +-1), whatever the
absolute time (GPS seconds of week are 6-digit numbers): the normal equations stay conditioned.

Interface of a model (see :mod:`.polynomial`, :mod:`.gnss_imu`, :mod:`.orientation_fixes`):

- ``add_to_problem(problem)``: its parameter sets and its own observation groups (GNSS/IMU
  samples, constraints);
- ``image_inputs(strip_index, t)``: for image observations at times t of one strip, the
  parameter sets and block indices they read and the per-observation data of the pose;
- ``pose_data``: the :class:`frame.adjustment.data_layout.DataLayout` of that data;
- ``pose_sx(blocks, data)``: the symbolic pose (X_c, M) from those blocks and data: the one
  definition of the model's EO(t);
- ``pose(strip_index, t, base=None)``: the numeric pose (positions (n, 3), rotations (n, 3, 3))
  at the current parameter values, ``pose_sx`` evaluated by generated code (:meth:`TrajectoryModel.pose`);
  ``base``: the strip's interpolated GNSS/IMU samples at t when the caller has them already;
- ``key``: what identifies its residual kind (model and degrees).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from frame.adjustment.codegen import generated_function
from frame.errors import InputError
from frame.rotation import rotation_matrix

from .interpolation import SampledTrajectory

__all__ = ["Strip", "TrajectoryModel", "StripTrajectory"]


@dataclass
class Strip:
    """One flight strip: its sensor, its GNSS/IMU samples and its images (one per CCD line).

    Attributes
    ----------
    id : str
    sensor : str
        Id of the line sensor.
    times_s : ndarray (n,)
    positions_m : ndarray (n, 3)
    opk_rad : ndarray (n, 3)
    sigma : ndarray (n, 6) or None
        Standard deviations of the samples (m, m, m, rad, rad, rad); nan where not given.
    images : dict of image id -> (line id, time0_s, rows or None)
    interpolation_degree : int
        Degree of the Lagrange polynomials that interpolate the samples.
    """

    id: str
    sensor: str
    times_s: np.ndarray
    positions_m: np.ndarray
    opk_rad: np.ndarray
    sigma: np.ndarray | None = None
    images: dict = field(default_factory=dict)
    interpolation_degree: int = 3

    def __post_init__(self):
        self.times_s = np.asarray(self.times_s, dtype=float).ravel()
        self.positions_m = np.asarray(self.positions_m, dtype=float).reshape(-1, 3)
        self.opk_rad = np.asarray(self.opk_rad, dtype=float).reshape(-1, 3)
        if self.sigma is None:
            self.sigma = np.full((len(self.times_s), 6), np.nan)
        self.sigma = np.asarray(self.sigma, dtype=float).reshape(-1, 6)
        if len(self.times_s) < 2:
            raise InputError(f"strip {self.id!r}: at least 2 trajectory samples are needed, found {len(self.times_s)}")
        self.samples = SampledTrajectory.from_opk(self.times_s, self.positions_m, self.opk_rad,
                                                  min(self.interpolation_degree, len(self.times_s) - 1))
        self.t_mid = 0.5 * (self.times_s[0] + self.times_s[-1])
        self.half_span = 0.5 * (self.times_s[-1] - self.times_s[0])

    def tau(self, t):
        """Normalised strip time (t - t_mid) / half_span."""
        return (np.asarray(t, dtype=float) - self.t_mid) / self.half_span

    @property
    def time_span(self):
        return float(self.times_s[0]), float(self.times_s[-1])

    def sample_rotations(self):
        return rotation_matrix(self.opk_rad[:, 0], self.opk_rad[:, 1], self.opk_rad[:, 2])


class TrajectoryModel:
    """Base of the trajectory models (see the module docstring for the interface)."""

    key: tuple = ()

    def __init__(self, strips: list, sensor_ids: list):
        self.strips = list(strips)
        self.sensor_ids = list(sensor_ids)
        self.strip_sensor = np.array([self.sensor_ids.index(s.sensor) for s in self.strips], dtype=np.int64)
        self.problem = None

    def values(self, name: str) -> np.ndarray:
        return self.problem.parameter_sets[name].values

    def base(self, strip_index: int, t):
        """The interpolated GNSS/IMU samples (positions, rotations) at times t of one strip, or None
        for a model that does not build on them."""
        return self.strips[strip_index].samples.pose(t)

    def pose(self, strip_index: int, t, base=None):
        """Positions (n, 3) and rotations M (n, 3, 3) of one strip at times t (n,): :meth:`pose_sx`
        at the current values, evaluated in bulk by generated code; ``base``: :meth:`base` at t."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        manifolds, set_names, indices, data = self.image_inputs(np.full(len(t), strip_index, dtype=np.int64), t, base)
        values = [self.values(name)[index] for name, index in zip(set_names, indices)]
        position, rotation = self._pose_function(manifolds).broadcast(*values, data)
        return position[:, :, 0], rotation

    def _pose_function(self, manifolds):
        def build():
            blocks = [ca.SX.sym(f"block{i}", m.ambient_dim) for i, m in enumerate(manifolds)]
            data = ca.SX.sym("data", max(self.pose_data.size, 1))
            position, rotation = self.pose_sx(blocks, data)
            name = "trajectory_pose_" + "_".join(str(k).replace("-", "m") for k in self.key)  # a C identifier
            return ca.Function(name, [*blocks, data], [position, rotation])
        return generated_function(("trajectory_pose",) + tuple(self.key), build)

    def breakpoints(self, strip_index: int) -> np.ndarray:
        """Times where the strip's pose is smooth only piecewise: its samples (the interpolation's joints)."""
        return self.strips[strip_index].times_s

    def trajectory(self, strip_index: int) -> "StripTrajectory":
        """A view of one strip's adjusted EO(t) for :func:`project` and :func:`localize`."""
        return StripTrajectory(self, strip_index)


@dataclass
class StripTrajectory:
    """EO(t) of one strip under a model at its current values: ``pose(t)`` and ``time_span``."""

    model: TrajectoryModel
    strip_index: int

    def pose(self, t):
        return self.model.pose(self.strip_index, np.atleast_1d(np.asarray(t, dtype=float)))

    @property
    def time_span(self):
        return self.model.strips[self.strip_index].time_span

    @property
    def breakpoints(self):
        return self.model.breakpoints(self.strip_index)
