"""How a parameter block is stored (ambient values) and how the solver updates it (tangent increments).

The solver never differentiates with respect to stored values directly: each residual kind is
differentiated with respect to a tangent increment ``d`` at ``d = 0`` of ``plus(x, d)``.  For
Euclidean blocks ``plus(x, d) = x + d``.  For exterior orientation the stored attitude is the
rotation matrix M itself and the increment is a rotation vector applied on the left,
``M_new = exp([d]x) M`` (a minimal local rotation increment): it is regular at every attitude,
so no omega/phi/kappa singularity can stall the adjustment, while the block is still read in and
written out as omega, phi, kappa.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..rotation import (opk_from_rotation, rotation_from_elements_sx, rotation_from_rotvec, rotation_from_rotvec_sx,
                        rotation_matrix)

__all__ = ["Manifold", "Euclidean", "PositionRotation"]


class Manifold:
    """Interface: ``ambient_dim`` stored numbers, ``tangent_dim`` solver unknowns."""

    ambient_dim: int
    tangent_dim: int

    def plus_sx(self, x, d):  # pragma: no cover - interface
        """Symbolic ``plus(x, d)`` as CasADi SX column vectors."""
        raise NotImplementedError

    def plus(self, x: np.ndarray, d: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        """Numeric ``plus`` for many blocks: ``x`` (n, ambient_dim), ``d`` (n, tangent_dim)."""
        raise NotImplementedError

    def key(self) -> str:
        return f"{type(self).__name__}({self.ambient_dim},{self.tangent_dim})"


class Euclidean(Manifold):
    """Vector space of dimension ``dim``: plus(x, d) = x + d."""

    def __init__(self, dim: int):
        self.ambient_dim = self.tangent_dim = int(dim)

    def plus_sx(self, x, d):
        return x + d

    def plus(self, x, d):
        return x + d


class PositionRotation(Manifold):
    """Exterior orientation: position X_c (m) and the object-to-image rotation matrix M itself.

    No angles are stored (omega, phi, kappa are only how EO is read in and written out:
    :meth:`from_opk`, :meth:`to_opk`).  Ambient (12): X_c, Y_c, Z_c, then M row-major (m11, m12, ..., m33).
    Tangent (6): position increment (m), then rotation vector d (rad) with M_new = exp([d]x) M.
    """

    ambient_dim = 12
    tangent_dim = 6

    def plus_sx(self, x, d):
        updated = rotation_from_rotvec_sx(d[3:6]) @ rotation_sx(x)
        return ca.vertcat(x[0:3] + d[0:3], ca.reshape(updated.T, 9, 1))

    def plus(self, x, d):
        out = np.empty_like(x)
        out[:, 0:3] = x[:, 0:3] + d[:, 0:3]
        rotation = x[:, 3:12].reshape(-1, 3, 3)
        out[:, 3:12] = (rotation_from_rotvec(d[:, 3:6]) @ rotation).reshape(-1, 9)
        return out

    @staticmethod
    def from_opk(position: np.ndarray, opk_rad: np.ndarray) -> np.ndarray:
        """Ambient values (n, 12) from positions (n, 3) and omega, phi, kappa (n, 3) radians."""
        position = np.asarray(position, dtype=float).reshape(-1, 3)
        opk_rad = np.asarray(opk_rad, dtype=float).reshape(-1, 3)
        m = rotation_matrix(opk_rad[:, 0], opk_rad[:, 1], opk_rad[:, 2])
        return np.hstack([position, m.reshape(-1, 9)])

    @staticmethod
    def to_opk(ambient: np.ndarray):
        """Positions (n, 3) and omega, phi, kappa (n, 3) radians of ambient values (n, 12)."""
        ambient = np.asarray(ambient, dtype=float).reshape(-1, 12)
        omega, phi, kappa = opk_from_rotation(ambient[:, 3:12].reshape(-1, 3, 3))
        return ambient[:, 0:3].copy(), np.stack([omega, phi, kappa], axis=1)


def rotation_sx(ambient_pose):
    """SX rotation matrix M (3x3) of an ambient pose vector (12): its elements 3..11 are M row-major."""
    return rotation_from_elements_sx(ambient_pose[3:12])
