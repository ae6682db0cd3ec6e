"""Trajectory model ``polynomial``: each EO element a polynomial in normalised strip time.

    E_i(t) = sum_{k=0..d} c_{i,k} tau^k,   i = X_c, Y_c, Z_c, omega, phi, kappa,
    tau = (t - t_mid) / half_span,
    M(t) = M(omega(t), phi(t), kappa(t))   (course chapter's matrix).

One parameter block of 6 (d + 1) coefficients per strip (``trajectory_polynomial``), row-major
by element: c_{X,0..d}, c_{Y,0..d}, ..., c_{kappa,0..d}; coefficients are metres and radians at
the strip ends.  The GNSS/IMU samples are weighted observations of it (their sigma columns):

    r = [E_xyz(tau_j) - X_j,  wrap(E_opk(tau_j) - opk_j)]      (group ``trajectory_samples``).

Starting values: a least-squares fit to the samples (angles unwrapped along the strip first).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from frame.adjustment.data_layout import DataLayout
from frame.adjustment.manifolds import Euclidean
from frame.adjustment.problem import ObservationGroup, ParameterSet, ResidualGroup, ResidualKind, residual_kind
from frame.errors import InputError
from frame.rotation import rotation_matrix_sx

from .symbolic import polynomial_sx
from .trajectory import TrajectoryModel

__all__ = ["PolynomialTrajectory"]

SET = "trajectory_polynomial"

#: Data of one GNSS/IMU sample of the ``trajectory_samples`` group: tau, X, Y, Z (m), omega, phi, kappa (rad).
SAMPLE_DATA = DataLayout([("tau", 1), ("position", 3), ("opk", 3)])


def _wrap_sx(angle):
    return ca.atan2(ca.sin(angle), ca.cos(angle))


class PolynomialTrajectory(TrajectoryModel):
    """EO(t) = polynomials of degree ``degree`` per element and strip."""

    def __init__(self, strips, sensor_ids, degree: int = 2):
        super().__init__(strips, sensor_ids)
        if int(degree) != degree or degree < 0:
            raise InputError(f"polynomial trajectory: degree must be an integer >= 0, found {degree!r}")
        self.degree = int(degree)
        self.key = ("polynomial", self.degree)
        self.n_coefficients = 6 * (self.degree + 1)

    # -- starting values -------------------------------------------------------------------
    def initial_coefficients(self) -> np.ndarray:
        out = np.zeros((len(self.strips), self.n_coefficients))
        for s, strip in enumerate(self.strips):
            tau = strip.tau(strip.times_s)
            if len(tau) < self.degree + 1:
                raise InputError(f"strip {strip.id!r}: a polynomial of degree {self.degree} needs at least "
                                 f"{self.degree + 1} trajectory samples, found {len(tau)}")
            basis = tau[:, None] ** np.arange(self.degree + 1)
            elements = np.hstack([strip.positions_m, np.unwrap(strip.opk_rad, axis=0)])
            coefficients, *_ = np.linalg.lstsq(basis, elements, rcond=None)  # (d+1, 6)
            out[s] = coefficients.T.ravel()
        return out

    # -- the problem -----------------------------------------------------------------------
    def add_to_problem(self, problem):
        self.problem = problem
        ids = [s.id for s in self.strips]
        problem.add_parameter_set(ParameterSet(SET, Euclidean(self.n_coefficients), self.initial_coefficients(), ids=ids))
        strip_index, data, sigma, times = [], [], [], []
        for s, strip in enumerate(self.strips):
            observed = np.any(np.isfinite(strip.sigma), axis=1)
            if not np.any(observed):
                continue
            strip_index.append(np.full(int(observed.sum()), s))
            times.append(strip.times_s[observed])
            data.append(SAMPLE_DATA.pack(int(observed.sum()), tau=strip.tau(strip.times_s)[observed],
                                         position=strip.positions_m[observed], opk=strip.opk_rad[observed]))
            sigma.append(np.where(np.isfinite(strip.sigma[observed]), strip.sigma[observed], np.inf))
        if strip_index:
            problem.add_residual_group(ResidualGroup(
                "trajectory_samples", self.sample_kind(), [SET], [np.concatenate(strip_index)],
                np.vstack(data), np.vstack(sigma),
                labels={"strip": np.asarray(ids, dtype=str)[np.concatenate(strip_index)],
                        "time_s": np.char.mod("%.6f", np.concatenate(times))},
                observation_groups=[
                    ObservationGroup("trajectory samples, positions", components=(0, 1, 2)),
                    ObservationGroup("trajectory samples, attitudes", components=(3, 4, 5))]))

    def sample_kind(self) -> ResidualKind:
        d = self.degree

        def residual(blocks, data):
            c, f = blocks[0], SAMPLE_DATA.fields(data)
            e = [polynomial_sx(c[i * (d + 1):(i + 1) * (d + 1)], f.tau[0], d) for i in range(6)]
            return ca.vertcat(e[0] - f.position[0], e[1] - f.position[1], e[2] - f.position[2],
                              _wrap_sx(e[3] - f.opk[0]), _wrap_sx(e[4] - f.opk[1]), _wrap_sx(e[5] - f.opk[2]))

        return residual_kind(("polynomial_samples", d), lambda: ResidualKind(
            f"polynomial_samples_{d}", [Euclidean(self.n_coefficients)], SAMPLE_DATA.size, residual))

    def image_inputs(self, strip_index, t, base=None):
        """Inputs of image observations of strips ``strip_index`` (n,) at times t (n,) (no base: the
        polynomial model does not build on the samples)."""
        strip_index = np.asarray(strip_index, dtype=np.int64)
        tau = (np.asarray(t) - np.array([s.t_mid for s in self.strips])[strip_index]) / \
            np.array([s.half_span for s in self.strips])[strip_index]
        return [Euclidean(self.n_coefficients)], [SET], [strip_index], self.pose_data.pack(len(tau), tau=tau)

    #: Pose data of an image observation: the normalised time.
    pose_data = DataLayout([("tau", 1)])

    def pose_sx(self, blocks, data):
        d = self.degree
        c, tau = blocks[0], self.pose_data.fields(data).tau[0]
        e = [polynomial_sx(c[i * (d + 1):(i + 1) * (d + 1)], tau, d) for i in range(6)]
        return ca.vertcat(e[0], e[1], e[2]), rotation_matrix_sx(e[3], e[4], e[5])

    def strip_parameters(self, strip_index: int):
        """(set name, block indices) that the pose of one strip depends on."""
        return [(SET, [strip_index])]

    def base(self, strip_index: int, t):
        return None
