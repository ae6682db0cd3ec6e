"""Weighted observations of parameters (the chapter's P2 and P3 groups) as residual kinds.

- Euclidean prior:  r = x - x_obs                           (control point coordinates, interior)
- Pose prior:       r = [X_c - X_obs,  wrap(opk(M) - opk_obs)]   (GNSS/IMU exterior orientation)

For the pose prior, omega, phi, kappa are read from the stored rotation M exactly as
:func:`frame.rotation.opk_from_rotation` does (phi = atan2(m31, hypot(m32, m33)),
omega = atan2(-m32, m33), kappa = atan2(-m21, m11)), and angle differences are wrapped to
(-pi, pi] through atan2(sin d, cos d), so observations near +-180 deg do not jump.
Components without an observation get an infinite sigma (zero weight).
"""

from __future__ import annotations

import casadi as ca

from .data_layout import DataLayout
from .manifolds import Euclidean, PositionRotation, rotation_sx
from .problem import ResidualKind, residual_kind

__all__ = ["euclidean_prior_kind", "pose_prior_kind", "opk_sx", "POSE_PRIOR_DATA"]

#: Data of one observation of :func:`pose_prior_kind`.
POSE_PRIOR_DATA = DataLayout([("position", 3), ("opk", 3)])  # X, Y, Z (m); omega, phi, kappa (rad)


def opk_sx(rotation):
    """omega, phi, kappa (SX 3-vector) of an SX rotation matrix, as in ``opk_from_rotation``."""
    phi = ca.atan2(rotation[2, 0], ca.sqrt(rotation[2, 1] ** 2 + rotation[2, 2] ** 2))
    omega = ca.atan2(-rotation[2, 1], rotation[2, 2])
    kappa = ca.atan2(-rotation[1, 0], rotation[0, 0])
    return ca.vertcat(omega, phi, kappa)


def _wrap(angle):
    return ca.atan2(ca.sin(angle), ca.cos(angle))


def euclidean_prior_kind(dim: int) -> ResidualKind:
    """r = x - x_obs for an Euclidean block of ``dim`` values; data = x_obs."""

    def build():
        return ResidualKind(f"prior_euclidean_{dim}", [Euclidean(dim)], dim, lambda blocks, data: blocks[0] - data)

    return residual_kind(("prior_euclidean", dim), build)


def pose_prior_kind() -> ResidualKind:
    """GNSS/IMU observation of an exterior orientation; data = X, Y, Z (m), omega, phi, kappa (rad)."""

    def residual(blocks, data):
        pose, observed = blocks[0], POSE_PRIOR_DATA.fields(data)
        angles = opk_sx(rotation_sx(pose))
        return ca.vertcat(pose[0:3] - observed.position, _wrap(angles - observed.opk))

    return residual_kind(("prior_pose",), lambda: ResidualKind("prior_pose_opk", [PositionRotation()], POSE_PRIOR_DATA.size,
                                                               residual))
