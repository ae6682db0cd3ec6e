"""GNSS/IMU observations of frame images as they are recorded: lever arm, strip shift and drift, boresight.

A GNSS receiver measures the position of its antenna, not the perspective centre, and the IMU the
attitude of its own body, not the camera's.  With the images' exterior orientation (X_c, M) the
observations of image i of strip k, taken at time t_i, are (the course chapter's P2 group as
recorded)

    X_gnss = X_c + M^T l + s_k + d_k (t_i - t_k)            (m)
    M_imu  = dM(b)^T M,      dM(b) = M(b_omega, b_phi, b_kappa)

- l: the lever arm, the antenna phase centre in the camera's image system (x, y, z, m); one per
  camera;
- s_k, d_k: the GNSS shift (m) and drift (m/s) of strip k (``strip_correction`` ``"shift"`` or
  ``"shift_drift"``; t_k the mean time of the strip's images), the datum and trajectory errors of
  a GNSS solution per flight line;
- b: the boresight, the misalignment of the IMU body axes against the camera axes on the LEFT of
  the object-to-image matrix, as for line scanners (docs/project-format.md); one per camera.

Each of l, b, s, d is known (fixed), weighted (an observation with a sigma) or free, by the sigma
convention of the project (0 fixed, > 0 weighted, nan free).  Residuals
r = [X_c + M^T l + s + d dt - X_gnss, wrap(opk(dM^T M) - opk_imu)] with the sigmas (or the
correlated covariance) of the GNSS/IMU observations of images.csv.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .adjustment.data_layout import DataLayout
from .adjustment.manifolds import Euclidean, PositionRotation, rotation_sx
from .adjustment.priors import opk_sx
from .adjustment.problem import ResidualKind, residual_kind
from .errors import InputError
from .rotation import rotation_matrix, rotation_matrix_sx

__all__ = ["STRIP_CORRECTIONS", "FrameGnssImu", "GNSS_IMU_DATA", "gnss_imu_kind", "LEVER_ARM_SET", "BORESIGHT_SET",
           "STRIP_SET", "perspective_centre_start"]

#: Free strip coefficients of each ``strip_correction`` (shift x y z, drift x y z).
STRIP_CORRECTIONS = {"none": (), "shift": (0, 1, 2), "shift_drift": (0, 1, 2, 3, 4, 5)}
LEVER_ARM_SET, BORESIGHT_SET, STRIP_SET = "gnss_lever_arm", "imu_boresight", "gnss_strips"

#: Data of one GNSS/IMU observation.
GNSS_IMU_DATA = DataLayout([("position", 3), ("opk", 3), ("dt", 1)])  # m, rad, s


def _triple(name, value):
    v = np.asarray(value, dtype=float).reshape(-1)
    if v.shape != (3,):
        raise InputError(f"FrameGnssImu: {name} must hold 3 numbers, found {np.shape(value)}")
    return v


@dataclass(frozen=True)
class FrameGnssImu:
    """How the GNSS/IMU observations of a block's frame images were recorded (module docstring).

    Attributes
    ----------
    lever_arm_m, lever_arm_sigma_m : (3,)
        A priori lever arm (image system x, y, z) and its sigma convention (0 fixed, > 0 weighted,
        nan free).
    boresight_rad, boresight_sigma_rad : (3,)
        A priori boresight (omega, phi, kappa) and its sigma convention.
    strip_correction : {"none", "shift", "shift_drift"}
    strip_shift_sigma_m, strip_drift_sigma_m_s : float
        Sigma convention of the strips' shift and drift (nan: free, the usual case).
    """

    lever_arm_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    lever_arm_sigma_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    boresight_rad: np.ndarray = field(default_factory=lambda: np.zeros(3))
    boresight_sigma_rad: np.ndarray = field(default_factory=lambda: np.zeros(3))
    strip_correction: str = "none"
    strip_shift_sigma_m: float = float("nan")
    strip_drift_sigma_m_s: float = float("nan")

    def __post_init__(self):
        for name in ("lever_arm_m", "lever_arm_sigma_m", "boresight_rad", "boresight_sigma_rad"):
            object.__setattr__(self, name, _triple(name, getattr(self, name)))
        if self.strip_correction not in STRIP_CORRECTIONS:
            raise InputError(f"FrameGnssImu: strip_correction must be one of {sorted(STRIP_CORRECTIONS)}, found "
                             f"{self.strip_correction!r}")

    @property
    def in_use(self) -> bool:
        """False when the observations are those of the perspective centre and the camera themselves."""
        return bool(np.any(self.lever_arm_m) or np.any(self.boresight_rad) or np.any(self.lever_arm_sigma_m != 0)
                    or np.any(self.boresight_sigma_rad != 0) or self.strip_correction != "none")

    @property
    def frees_strip_shifts(self) -> bool:
        """True when each strip's GNSS shift is free: the GNSS positions then anchor no datum."""
        return self.strip_correction != "none" and not self.strip_shift_sigma_m > 0

    def strip_sigma(self) -> np.ndarray:
        """Sigma convention (6,) of a strip's (shift, drift): 0 where the correction does not estimate it."""
        sigma = np.zeros(6)
        free = list(STRIP_CORRECTIONS[self.strip_correction])
        sigma[[i for i in free if i < 3]] = self.strip_shift_sigma_m
        sigma[[i for i in free if i >= 3]] = self.strip_drift_sigma_m_s
        return sigma


def gnss_imu_kind() -> ResidualKind:
    """Kind ``frame_gnss_imu``: inputs (EO, lever arm 3, boresight 3, strip shift and drift 6), data
    :data:`GNSS_IMU_DATA`; residuals (3 m, 3 rad) of the module docstring."""

    def residual(blocks, data):
        pose, lever, boresight, strip = blocks
        observed = GNSS_IMU_DATA.fields(data)
        m = rotation_sx(pose)
        antenna = pose[0:3] + ca.mtimes(m.T, lever) + strip[0:3] + strip[3:6] * observed.dt
        imu = ca.mtimes(rotation_matrix_sx(boresight[0], boresight[1], boresight[2]).T, m)
        d = opk_sx(imu) - observed.opk
        return ca.vertcat(antenna - observed.position, ca.atan2(ca.sin(d), ca.cos(d)))

    return residual_kind(("frame_gnss_imu",), lambda: ResidualKind(
        "frame_gnss_imu", [PositionRotation(), Euclidean(3), Euclidean(3), Euclidean(6)], GNSS_IMU_DATA.size, residual))


def perspective_centre_start(gnss_imu: FrameGnssImu, position, opk_rad):
    """Approximate (X_c, M) of images from their GNSS/IMU observations with the a priori l and b:
    M = dM(b) M_imu, X_c = X_gnss - M^T l (strip shifts taken as zero)."""
    m = rotation_matrix(*np.asarray(gnss_imu.boresight_rad, float)) @ rotation_matrix(*np.asarray(opk_rad, float).T)
    centre = np.asarray(position, float) - np.einsum("nji,j->ni", m, gnss_imu.lever_arm_m)
    return centre, m
