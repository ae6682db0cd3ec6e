"""Radial-tangential distortion of the ideal normalised image point: ``self_calibration = "radial_tangential"``.

Every other set of the package models the chapter's correction of the *measured* coordinates,
``x_ideal = x + dx(x)``.  This set models the other convention, that of the camera models of
the COLMAP sparse-model format (SIMPLE_RADIAL, RADIAL, OPENCV, and the pinholes with two focal
lengths): the lens *distorts the ideal point*, in coordinates normalised by the focal length
and with the image rows pointing down,

    u = x̄_ideal / f,                     v = -ȳ_ideal / f                (ideal, normalised)
    r² = u² + v²,   radial = k1 r² + k2 r⁴
    u_d = u + u radial + 2 p1 u v + p2 (r² + 2 u²)
    v_d = v + v radial + 2 p2 u v + p1 (r² + 2 v²)
    x̄ = f (1 + aspect) u_d,              ȳ = -f v_d                      (measured)

with x̄ = x - x0, ȳ = y - y0 in mm (focal-plane system of :mod:`frame.camera`, y up) and f the
principal distance: x̄_ideal = -f U/W, ȳ_ideal = -f V/W are the chapter's ideal projection.
``aspect`` = f_x / f_y - 1 is the relative difference of the two focal lengths of such models
(f = f_y; 0 for square pixels): it scales the measured x only.  The parameters are exactly the numbers
of those files (k1, k2, p1, p2 dimensionless, on the normalised coordinates), so a camera read
from a COLMAP model is this set with its values, nothing fitted.

The correction the collinearity needs is the inverse: ``dx = x̄_ideal(x̄) - x̄``.  Inverting the
polynomial has no closed form, so :meth:`RadialTangentialModel.correction_sx` unrolls
:data:`NEWTON_STEPS` Newton steps on the 2 x 2 system (from the measured point, whose
distance to the solution is the distortion itself); the derivatives of the adjustment are those
of the unrolled steps, which equal the implicit ones once the steps have converged.
:meth:`RadialTangentialModel.check_values` verifies that they have, over the whole format, for
given values: every distorted point is reproduced to 1e-11 in normalised units (1e-7 px at a
focal length of 10,000 px) and the distortion does not fold (its Jacobian determinant stays
positive), else the values are refused.

Conventional units: all five parameters dimensionless; the internal parameters are the same
numbers (they are of order 0.1 and below, well conditioned without scaling).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .base import AdditionalParameterModel, FocalPlaneGeometry, reduced_coordinates

__all__ = ["RadialTangentialModel", "NEWTON_STEPS", "INVERSION_TOLERANCE"]

#: Newton steps of the inversion (quadratic convergence: 5 reach machine precision for any
#: distortion whose Jacobian stays well away from singular; 8 leave a margin).
NEWTON_STEPS = 8
#: Largest accepted |D(u) - u_d| after the inversion, normalised units.
INVERSION_TOLERANCE = 1e-11
#: Points per side of the grid over the format on which check_values verifies the inversion.
CHECK_GRID = 41


def distort_normalised(u, v, k1, k2, p1, p2):
    """(u_d, v_d) of the ideal normalised point (u, v): the forward model of the module docstring.

    Works on CasADi SX and on numpy arrays alike.
    """
    r2 = u * u + v * v
    radial = k1 * r2 + k2 * r2 * r2
    ud = u + u * radial + 2 * p1 * u * v + p2 * (r2 + 2 * u * u)
    vd = v + v * radial + 2 * p2 * u * v + p1 * (r2 + 2 * v * v)
    return ud, vd


def distortion_jacobian(u, v, k1, k2, p1, p2):
    """d(u_d, v_d) / d(u, v) as its four entries (j11, j12, j21, j22); SX or numpy."""
    r2 = u * u + v * v
    radial = k1 * r2 + k2 * r2 * r2
    slope = 2 * (k1 + 2 * k2 * r2)  # d radial / d(r2) * 2
    j11 = 1 + radial + u * u * slope + 2 * p1 * v + 6 * p2 * u
    j12 = u * v * slope + 2 * p1 * u + 2 * p2 * v
    j21 = u * v * slope + 2 * p2 * v + 2 * p1 * u
    j22 = 1 + radial + v * v * slope + 2 * p2 * u + 6 * p1 * v
    return j11, j12, j21, j22


def undistort_normalised(ud, vd, k1, k2, p1, p2, steps: int = NEWTON_STEPS):
    """The ideal (u, v) with D(u, v) = (u_d, v_d), by ``steps`` Newton steps from (u_d, v_d); SX or numpy."""
    u, v = ud, vd
    for _ in range(steps):
        fu, fv = distort_normalised(u, v, k1, k2, p1, p2)
        ru, rv = fu - ud, fv - vd
        j11, j12, j21, j22 = distortion_jacobian(u, v, k1, k2, p1, p2)
        det = j11 * j22 - j12 * j21
        u = u - (j22 * ru - j12 * rv) / det
        v = v - (j11 * rv - j21 * ru) / det
    return u, v


class RadialTangentialModel(AdditionalParameterModel):
    """Distortion of the ideal normalised point: aspect, k1, k2 (radial), p1, p2 (tangential)."""

    name = "radial_tangential"
    parameter_names = ("aspect", "k1", "k2", "p1", "p2")
    parameter_units = ("1", "1", "1", "1", "1")

    def correction_sx(self, xy, interior, params, geometry):
        f = interior[0]
        xb, yb = reduced_coordinates(xy, interior)
        aspect, k1, k2, p1, p2 = (params[i] for i in range(5))
        u, v = undistort_normalised(xb / (f * (1 + aspect)), -yb / f, k1, k2, p1, p2)
        return ca.vertcat(f * u - xb, -f * v - yb)

    def check_values(self, conventional, interior_mm, geometry: FocalPlaneGeometry) -> str | None:
        """Why these values cannot be used (a sentence), or None: the inversion must reproduce every
        point of the format to :data:`INVERSION_TOLERANCE` and the distortion must not fold.

        Parameters
        ----------
        conventional : array_like (5,)
            aspect, k1, k2, p1, p2.
        interior_mm : array_like (3,)
            (f, x0, y0) in mm.
        geometry : FocalPlaneGeometry
            The format: the grid spans -b_x .. b_x and -b_y .. b_y.
        """
        aspect, k1, k2, p1, p2 = (float(v) for v in np.asarray(conventional, dtype=float).reshape(5))
        f, x0, y0 = (float(v) for v in np.asarray(interior_mm, dtype=float).reshape(3))
        if not 1 + aspect > 0:
            return f"aspect = {aspect!r} makes the focal length in x (f (1 + aspect)) not positive"
        grid_x, grid_y = np.meshgrid(np.linspace(-geometry.half_width_mm, geometry.half_width_mm, CHECK_GRID),
                                     np.linspace(-geometry.half_height_mm, geometry.half_height_mm, CHECK_GRID))
        fx = f * (1 + aspect)
        ud, vd = (grid_x.ravel() - x0) / fx, -(grid_y.ravel() - y0) / f
        with np.errstate(all="ignore"):
            u, v = undistort_normalised(ud, vd, k1, k2, p1, p2)
            back_u, back_v = distort_normalised(u, v, k1, k2, p1, p2)
            error = np.hypot(back_u - ud, back_v - vd)
            j11, j12, j21, j22 = distortion_jacobian(u, v, k1, k2, p1, p2)
            det = j11 * j22 - j12 * j21
        worst = int(np.argmax(np.where(np.isfinite(error), error, np.inf)))
        if not (np.all(np.isfinite(error)) and error[worst] <= INVERSION_TOLERANCE):
            return (f"the distortion (k1 = {k1!r}, k2 = {k2!r}, p1 = {p1!r}, p2 = {p2!r}) cannot be inverted over the "
                    f"image: at the focal-plane point ({grid_x.ravel()[worst]:.4f}, {grid_y.ravel()[worst]:.4f}) mm "
                    f"{NEWTON_STEPS} Newton steps leave an error of {error[worst]:.3g} (normalised), more than "
                    f"{INVERSION_TOLERANCE:g}")
        if not np.all(det > 0):
            k = int(np.argmin(det))
            return (f"the distortion (k1 = {k1!r}, k2 = {k2!r}, p1 = {p1!r}, p2 = {p2!r}) folds inside the image: its "
                    f"Jacobian determinant is {det[k]:.3g} at the focal-plane point ({grid_x.ravel()[k]:.4f}, "
                    f"{grid_y.ravel()[k]:.4f}) mm, so measured points have no unique ideal point")
        return None
