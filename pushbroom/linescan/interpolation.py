"""Interpolation of GNSS/IMU samples at arbitrary times (the Lagrange windows of :mod:`pushbroom.linesensor.interpolation`).

Positions: Lagrange polynomials of ``degree`` through the ``degree + 1`` samples around t,

    X(t) = sum_j w_j(t) X_j,     w_j(t) = prod_{k != j} (t - t_k) / (t_j - t_k).

Attitude: the same Lagrange weights applied to rotation vectors of the window's rotations
relative to the window's first sample k,

    M(t) = exp([sum_j w_j(t) r_j]x) M_k,     r_j = log(M_j M_k^T),

so the interpolation never sees an angle, a sign or a wrap-around (kappa crossing +-180 deg is
as smooth as kappa crossing 0).  The relative rotation vectors of every window are computed once
per trajectory (``(n_samples, degree + 1, 3)``), so evaluating is a gather, a weighted sum and one
Rodrigues formula per time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.errors import InputError
from frame.rotation import rotation_from_rotvec, rotvec_from_rotation

from ..linesensor.interpolation import lagrange_window, window_denominators
from .interpolation_kernel import interpolate_pose

__all__ = ["SampledTrajectory"]


@dataclass
class SampledTrajectory:
    """Tabulated exterior orientation (GNSS/IMU samples) of one strip, interpolated at any time.

    Parameters
    ----------
    times_s : ndarray, shape (n,)
        Strictly increasing sample times.
    positions_m : ndarray, shape (n, 3)
        Perspective centres X_c.
    rotations : ndarray, shape (n, 3, 3)
        Object-to-image rotations M.
    degree : int
        Degree of the Lagrange polynomials (3: cubic through 4 samples).
    """

    times_s: np.ndarray
    positions_m: np.ndarray
    rotations: np.ndarray
    degree: int = 3

    def __post_init__(self):
        self.times_s = np.ascontiguousarray(np.asarray(self.times_s, dtype=float).ravel())
        self.positions_m = np.ascontiguousarray(np.asarray(self.positions_m, dtype=float).reshape(-1, 3))
        self.rotations = np.ascontiguousarray(np.asarray(self.rotations, dtype=float).reshape(-1, 3, 3))
        n = len(self.times_s)
        if len(self.positions_m) != n or len(self.rotations) != n:
            raise InputError(f"SampledTrajectory: {n} times but {len(self.positions_m)} positions "
                             f"and {len(self.rotations)} rotations")
        if n < self.degree + 1:
            raise InputError(f"SampledTrajectory: Lagrange degree {self.degree} needs at least {self.degree + 1} "
                             f"samples, found {n}")
        if np.any(np.diff(self.times_s) <= 0):
            bad = int(np.flatnonzero(np.diff(self.times_s) <= 0)[0]) + 1
            raise InputError(f"SampledTrajectory: sample times must increase strictly; sample {bad} "
                             f"({self.times_s[bad]!r}) does not follow {self.times_s[bad - 1]!r}")
        # Relative rotation vectors of every window: r[k, j] = log(M_{k+j} M_k^T).
        m = self.degree + 1
        last = n - m
        idx = np.arange(last + 1)[:, None] + np.arange(m)
        relative = self.rotations[idx] @ np.swapaxes(self.rotations[idx[:, :1]], -1, -2)
        self._relative_rotvec = np.ascontiguousarray(rotvec_from_rotation(relative))  # (last+1, m, 3)
        self._inverse_denominators = np.ascontiguousarray(window_denominators(self.times_s, self.degree))

    @property
    def time_span(self):
        return float(self.times_s[0]), float(self.times_s[-1])

    @property
    def breakpoints(self) -> np.ndarray:
        """The sample times: the piecewise interpolation is smooth between them (:class:`pushbroom.linesensor.tables.PoseTable`)."""
        return self.times_s

    @classmethod
    def from_opk(cls, times_s, positions_m, opk_rad, degree: int = 3) -> "SampledTrajectory":
        """From omega, phi, kappa (n, 3) radians."""
        from frame.rotation import rotation_matrix

        opk = np.asarray(opk_rad, dtype=float).reshape(-1, 3)
        return cls(times_s, positions_m, rotation_matrix(opk[:, 0], opk[:, 1], opk[:, 2]), degree)

    def pose(self, t, compiled: bool = True):
        """Interpolated positions (n, 3) and rotations (n, 3, 3) at times t (n,).

        ``compiled``: use the C loop of :mod:`.interpolation_kernel` when it is available (the
        same formulas in one pass; sums may round differently, a few 1e-16 relative), else numpy.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if compiled and t.ndim == 1:
            out = interpolate_pose(self.times_s, self.positions_m, self._relative_rotvec, self.rotations,
                                   self._inverse_denominators, self.degree, t)
            if out is not None:
                return out
        start, weights = lagrange_window(self.times_s, t, self.degree, self._inverse_denominators)
        window = start[:, None] + np.arange(self.degree + 1)
        position = np.einsum("nj,njk->nk", weights, self.positions_m[window])
        rotvec = np.einsum("nj,njk->nk", weights, self._relative_rotvec[start])
        rotation = rotation_from_rotvec(rotvec) @ self.rotations[start]
        return position, rotation
