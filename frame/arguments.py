"""Checks of the numeric arguments of the frame camera functions, at their front door.

The collinearity functions (:mod:`frame.collinearity`), the space intersection
(:mod:`frame.intersection`), the space resection (:mod:`frame.resection`) and the camera
(:mod:`frame.camera`) take points, rotations, focal lengths, principal points and image sigmas
in the same shapes and units.  Each check returns its argument as a float array or raises
:class:`frame.errors.InputError` whose message names the function, the argument, what was
expected and what was found::

    space_resection: argument 'xy_mm' must have shape (..., 2), found shape (4, 3)
"""

from __future__ import annotations

import numpy as np

from .errors import InputError

__all__ = ["vectors", "rotation_matrices", "focal_length_mm", "principal_point_mm", "weights_from_sigma_mm"]


def vectors(func: str, name: str, value, size: int) -> np.ndarray:
    """``value`` as a float array of shape (..., ``size``) (points (..., 3), image points (..., 2)).

    Raises
    ------
    InputError
        A scalar, or a last dimension other than ``size``.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim == 0 or array.shape[-1] != size:
        raise InputError(f"{func}: argument {name!r} must have shape (..., {size}), found shape {array.shape}")
    return array


def rotation_matrices(func: str, name: str, value) -> np.ndarray:
    """``value`` as a float array of 3 x 3 matrices, shape (..., 3, 3) (orthonormality is not checked)."""
    array = np.asarray(value, dtype=float)
    if array.ndim < 2 or array.shape[-2:] != (3, 3):
        raise InputError(f"{func}: argument {name!r} must have shape (..., 3, 3), found shape {array.shape}")
    return array


def focal_length_mm(func: str, value) -> np.ndarray:
    """Focal lengths f > 0 (mm), finite; a scalar or any shape that broadcasts."""
    f = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(f)) or np.any(f <= 0.0):
        raise InputError(f"{func}: argument 'focal_length_mm' must be positive and finite, found {value!r}")
    return f


def principal_point_mm(func: str, value) -> np.ndarray:
    """Principal points (x0, y0) in mm, shape (..., 2); None is (0, 0)."""
    if value is None:
        return np.zeros(2)
    return vectors(func, "principal_point_mm", value, 2)


def weights_from_sigma_mm(func: str, sigma_mm, n_obs: int) -> np.ndarray:
    """Weights p = 1 / sigma^2 (1/mm^2) of ``n_obs`` image points, shape (n_obs, 2).

    ``sigma_mm``: None (unit weights), a scalar, one sigma per point (n_obs,) or one per
    coordinate (n_obs, 2); every sigma positive and finite.
    """
    if sigma_mm is None:
        return np.ones((n_obs, 2))
    s = np.asarray(sigma_mm, dtype=float)
    if s.shape == (n_obs,):
        s = s[:, None]
    if s.shape not in ((), (n_obs, 1), (n_obs, 2)):
        raise InputError(
            f"{func}: argument 'sigma_mm' must be a scalar or have shape ({n_obs},) or ({n_obs}, 2), "
            f"found shape {np.shape(sigma_mm)}"
        )
    s = np.broadcast_to(s, (n_obs, 2))
    if not np.all(np.isfinite(s)) or np.any(s <= 0.0):
        raise InputError(f"{func}: argument 'sigma_mm' must be positive and finite, found {sigma_mm!r}")
    return 1.0 / (s * s)
