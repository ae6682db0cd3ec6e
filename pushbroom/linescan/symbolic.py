"""CasADi SX forms shared by the trajectory models (the rotation M(omega, phi, kappa) is
:func:`frame.rotation.rotation_matrix_sx`)."""

from __future__ import annotations

import casadi as ca

__all__ = ["polynomial_sx", "pose_vector_sx"]


def polynomial_sx(coefficients, tau, degree: int):
    """sum_k c_k tau^k for k = 0..degree (c an SX slice of length degree + 1)."""
    value = coefficients[degree]
    for k in range(degree - 1, -1, -1):  # Horner
        value = value * tau + coefficients[k]
    return value


def pose_vector_sx(position, rotation):
    """The 12-vector (X_c, M row-major) that :func:`frame.bundle_residuals.collinearity_sx` reads."""
    return ca.vertcat(position, ca.reshape(rotation.T, 9, 1))
