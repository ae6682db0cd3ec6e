"""Collinearity equations of the frame camera (course chapter, "Collinearity Equations").

With the object-to-image rotation M (``frame.rotation.rotation_matrix``), the perspective centre
X_c (metres), the object point X (metres) and

    (U, V, W) = M (X - X_c)                                   [metres]

the chapter's collinearity equations

    x - x0 + dx = -f U / W,        y - y0 + dy = -f V / W     [mm]

give the focal-plane coordinates

    x = x0 - f U / W - dx,         y = y0 - f V / W - dy.

``dx, dy`` (``correction_mm``) are the chapter's corrections of the image coordinates
(self-calibration, distortion).  The image vector is (x - x0 + dx, y - y0 + dy, -f) = lambda M
(X - X_c) with lambda > 0 for a point in front of the camera, so the camera looks along its -z
axis and a point is in front of it exactly when **W < 0**.

The equations are written once, as CasADi SX (:func:`collinearity_sx`, :func:`image_ray_sx`);
the numeric functions below evaluate them, and their Jacobians, through the adjustment core's
generated code (:func:`frame.adjustment.codegen.generated_function`: compiled C, or the CasADi
virtual machine without a compiler), and the residual kinds of the bundle adjustment
(:mod:`frame.bundle_residuals`) and the space intersection (:mod:`frame.intersection`) use the
same definitions.

All functions broadcast over leading dimensions: points ``(..., 3)``, positions ``(..., 3)`` or
``(3,)``, rotations ``(..., 3, 3)`` or ``(3, 3)``, focal lengths scalar or ``(...)``, principal
points ``(2,)`` or ``(..., 2)``.
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca
import numpy as np

from . import arguments
from .adjustment.codegen import generated_function
from .rotation import rotation_from_elements_sx, rotation_from_rotvec_sx

__all__ = [
    "FocalPlaneProjection",
    "collinearity_sx",
    "image_ray_sx",
    "project_to_focal_plane",
    "image_ray",
    "collinearity_jacobian_point",
    "collinearity_jacobian_exterior",
]


# ---------------------------------------------------------------------------- the equations
def collinearity_sx(point, position, rotation, focal_length, principal_point):
    """The collinearity equations as CasADi SX: focal-plane (x, y) in mm and (U, V, W) in m.

    (U, V, W) = M (X - X_c),   x = x0 - f U / W,   y = y0 - f V / W.

    Parameters
    ----------
    point, position : SX (3,)
        X and X_c in metres.
    rotation : SX (3, 3)
        The object-to-image rotation M.
    focal_length : SX scalar
        f in mm.
    principal_point : SX (2,)
        (x0, y0) in mm.

    Returns
    -------
    xy : SX (2,)
    uvw : SX (3,)
    """
    uvw = rotation @ (point - position)
    x0, y0 = principal_point[0], principal_point[1]
    return ca.vertcat(x0 - focal_length * uvw[0] / uvw[2], y0 - focal_length * uvw[1] / uvw[2]), uvw


def image_ray_sx(reduced_xy, rotation, focal_length):
    """The image ray as CasADi SX: d = M^T (x - x0, y - y0, -f) / |(x - x0, y - y0, -f)| (unit, object axes).

    ``reduced_xy`` is (x - x0 + dx, y - y0 + dy) in mm, ``rotation`` the SX (3, 3) matrix M.
    """
    d = rotation.T @ ca.vertcat(reduced_xy[0], reduced_xy[1], -focal_length)
    return d / ca.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])


def _symbols():
    return (ca.SX.sym("xyz", 3), ca.SX.sym("position", 3), ca.SX.sym("rotation", 9), ca.SX.sym("f"),
            ca.SX.sym("principal_point", 2))


def _projection_function():
    xyz, position, rotation, f, pp = _symbols()
    xy, uvw = collinearity_sx(xyz, position, rotation_from_elements_sx(rotation), f, pp)
    return ca.Function("collinearity_projection", [xyz, position, rotation, f, pp], [xy, uvw])


def _point_jacobian_function():
    xyz, position, rotation, f, pp = _symbols()
    xy, _ = collinearity_sx(xyz, position, rotation_from_elements_sx(rotation), f, pp)
    return ca.Function("collinearity_point_jacobian", [xyz, position, rotation, f],
                       [ca.densify(ca.jacobian(xy, xyz))])


def _exterior_jacobian_function():
    """d(x, y)/d(position increment, rotation increment d) at 0, with M_new = exp([d]x) M."""
    xyz, position, rotation, f, pp = _symbols()
    increment = ca.SX.sym("increment", 6)
    updated = rotation_from_rotvec_sx(increment[3:6]) @ rotation_from_elements_sx(rotation)
    xy, _ = collinearity_sx(xyz, position + increment[0:3], updated, f, pp)
    jacobian = ca.substitute(ca.densify(ca.jacobian(xy, increment)), increment, ca.SX.zeros(6))
    return ca.Function("collinearity_exterior_jacobian", [xyz, position, rotation, f], [jacobian])


def _ray_function():
    reduced, rotation, f = ca.SX.sym("reduced_xy", 2), ca.SX.sym("rotation", 9), ca.SX.sym("f")
    return ca.Function("image_ray", [reduced, rotation, f],
                       [image_ray_sx(reduced, rotation_from_elements_sx(rotation), f)])


def _elements(rotation: np.ndarray) -> np.ndarray:
    return rotation.reshape(rotation.shape[:-2] + (9,))


# ---------------------------------------------------------------------------- projection
class FocalPlaneProjection(NamedTuple):
    """Result of :func:`project_to_focal_plane` (a named tuple, unpacks as ``xy, in_front, uvw``).

    Attributes
    ----------
    xy_mm : ndarray, shape (..., 2)
        Focal-plane coordinates in mm; nan where W = 0 (point in the camera's principal plane).
    in_front : ndarray of bool, shape (...)
        W < 0: the point lies in front of the camera.  Points behind it (W > 0) still get the
        mathematical (mirrored) projection in ``xy_mm``; check this mask.
    uvw : ndarray, shape (..., 3)
        (U, V, W) = M (X - X_c) in metres, the point in the camera's axes.
    """

    xy_mm: np.ndarray
    in_front: np.ndarray
    uvw: np.ndarray


def project_to_focal_plane(xyz, position, rotation, focal_length_mm, principal_point_mm=(0.0, 0.0),
                           correction_mm=None) -> FocalPlaneProjection:
    """Project object points into the focal plane with the collinearity equations.

    (U, V, W) = M (X - X_c);  x = x0 - f U / W - dx,  y = y0 - f V / W - dy.

    Parameters
    ----------
    xyz : array_like, shape (..., 3)
        Object points X, Y, Z in metres.
    position : array_like, shape (..., 3) or (3,)
        Perspective centre X_c, Y_c, Z_c in metres.
    rotation : array_like, shape (..., 3, 3) or (3, 3)
        Object-to-image rotation M = M_kappa M_phi M_omega.
    focal_length_mm : float or array_like, shape (...)
        Principal distance f in mm.
    principal_point_mm : array_like, shape (2,) or (..., 2), optional
        (x0, y0) in mm.
    correction_mm : array_like, shape (..., 2), optional
        The chapter's corrections (dx, dy) in mm, subtracted from the projection (the chapter:
        x - x0 + dx = -f U / W).  Default none.

    Returns
    -------
    FocalPlaneProjection
        ``(xy_mm, in_front, uvw)``, see :class:`FocalPlaneProjection`.

    Examples
    --------
    A nadir camera (M = I) 1000 m above a point 100 m east of its nadir, f = 100 mm: the scale
    is f / H = 1e-4, so the point images 10 mm to the right.

    >>> import numpy as np
    >>> xy, in_front, _ = project_to_focal_plane([100.0, 0.0, 0.0], [0.0, 0.0, 1000.0], np.eye(3), 100.0)
    >>> xy, bool(in_front)
    (array([10.,  0.]), True)
    """
    name = "project_to_focal_plane"
    xyz = arguments.vectors(name, "xyz", xyz, 3)
    position = arguments.vectors(name, "position", position, 3)
    rotation = arguments.rotation_matrices(name, "rotation", rotation)
    f = arguments.focal_length_mm(name, focal_length_mm)
    pp = arguments.principal_point_mm(name, principal_point_mm)
    xy, uvw = generated_function("collinearity_projection", _projection_function).broadcast(
        xyz, position, _elements(rotation), f, pp)
    xy, uvw = xy[..., 0], uvw[..., 0]
    w = uvw[..., 2]
    xy[w == 0.0] = np.nan
    if correction_mm is not None:
        xy = xy - arguments.vectors(name, "correction_mm", correction_mm, 2)
    return FocalPlaneProjection(xy, w < 0.0, uvw)


def image_ray(xy_mm, rotation, focal_length_mm, principal_point_mm=(0.0, 0.0), correction_mm=None):
    """Unit direction in object space of the ray through focal-plane points.

    d = M^T (x - x0 + dx, y - y0 + dy, -f) / |(x - x0 + dx, y - y0 + dy, -f)|.

    Points on the ray are X = X_c + s d with s > 0 in front of the camera.

    Parameters
    ----------
    xy_mm : array_like, shape (..., 2)
        Focal-plane coordinates x, y in mm.
    rotation : array_like, shape (..., 3, 3) or (3, 3)
        Object-to-image rotation M.
    focal_length_mm : float or array_like, shape (...)
    principal_point_mm : array_like, shape (2,) or (..., 2), optional
    correction_mm : array_like, shape (..., 2), optional
        The chapter's corrections (dx, dy) in mm, added to the measured coordinates.

    Returns
    -------
    ndarray, shape (..., 3)
        Unit vectors (dimensionless) in the object-space axes.
    """
    name = "image_ray"
    xy = arguments.vectors(name, "xy_mm", xy_mm, 2)
    rotation = arguments.rotation_matrices(name, "rotation", rotation)
    f = arguments.focal_length_mm(name, focal_length_mm)
    pp = arguments.principal_point_mm(name, principal_point_mm)
    red = xy - pp
    if correction_mm is not None:
        red = red + arguments.vectors(name, "correction_mm", correction_mm, 2)
    (d,) = generated_function("image_ray", _ray_function).broadcast(red, _elements(rotation), f)
    return d[..., 0]


# ---------------------------------------------------------------------------- Jacobians
def collinearity_jacobian_point(xyz, position, rotation, focal_length_mm):
    """Jacobian of (x, y) with respect to the object point (X, Y, Z): the chapter's A matrix.

    A = -f/W [[m11 - U/W m31, m12 - U/W m32, m13 - U/W m33],
              [m21 - V/W m31, m22 - V/W m32, m23 - V/W m33]]
      = -f/W [[1, 0, -U/W], [0, 1, -V/W]] M

    in mm per metre, generated from :func:`collinearity_sx`.  The Jacobian with respect to the
    perspective centre is -A.  It does not depend on the principal point or on corrections that
    are constant in X.

    Parameters
    ----------
    xyz : array_like, shape (..., 3)
    position : array_like, shape (..., 3) or (3,)
    rotation : array_like, shape (..., 3, 3) or (3, 3)
    focal_length_mm : float or array_like, shape (...)

    Returns
    -------
    ndarray, shape (..., 2, 3)
    """
    name = "collinearity_jacobian_point"
    xyz = arguments.vectors(name, "xyz", xyz, 3)
    position = arguments.vectors(name, "position", position, 3)
    rotation = arguments.rotation_matrices(name, "rotation", rotation)
    f = arguments.focal_length_mm(name, focal_length_mm)
    (jacobian,) = generated_function("collinearity_point_jacobian", _point_jacobian_function).broadcast(
        xyz, position, _elements(rotation), f)
    return jacobian


def collinearity_jacobian_exterior(xyz, position, rotation, focal_length_mm):
    """Jacobian of (x, y) with respect to the exterior orientation, with a minimal rotation increment.

    The attitude is updated as M_new = exp([d]x) M (``frame.rotation.rotation_from_rotvec``), so
    at d = 0, d(U, V, W)/dd = -[u]x with u = (U, V, W).  With B = d(x, y)/d(U, V, W) =
    -f/W [[1, 0, -U/W], [0, 1, -V/W]]:

        d(x, y)/d(X_c, Y_c, Z_c) = -B M        (mm per metre)
        d(x, y)/d(d1, d2, d3)    = -B [u]x     (mm per radian)

    generated from :func:`collinearity_sx` and :func:`frame.rotation.rotation_from_rotvec_sx`.

    Parameters
    ----------
    xyz : array_like, shape (..., 3)
    position : array_like, shape (..., 3) or (3,)
    rotation : array_like, shape (..., 3, 3) or (3, 3)
    focal_length_mm : float or array_like, shape (...)

    Returns
    -------
    ndarray, shape (..., 2, 6)
        Columns X_c, Y_c, Z_c, d1, d2, d3.
    """
    name = "collinearity_jacobian_exterior"
    xyz = arguments.vectors(name, "xyz", xyz, 3)
    position = arguments.vectors(name, "position", position, 3)
    rotation = arguments.rotation_matrices(name, "rotation", rotation)
    f = arguments.focal_length_mm(name, focal_length_mm)
    (jacobian,) = generated_function("collinearity_exterior_jacobian", _exterior_jacobian_function).broadcast(
        xyz, position, _elements(rotation), f)
    return jacobian
