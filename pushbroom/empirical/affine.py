"""Affine transformation with elevation: image from ground by two linear equations.

Course chapter ("Simple transformations ... incorporating effects of elevations")::

    x = A1 X + A2 Y + A3 Z + A4
    y = A5 X + A6 Y + A7 Z + A8

with (x, y) = image (col, row) in px and (X, Y, Z) ground coordinates, all normalised
(:mod:`pushbroom.empirical.normalisation`) before fitting, so A1..A8 here are the coefficients
in normalised coordinates.  It is the parallel projection of a narrow-field sensor (a satellite
line scanner over a small window) plus an affine image deformation.  Eight coefficients: at
least 4 control points, not all on one plane (a flat set leaves the height terms A3, A7 to the
plane's tilt and the system singular).
"""

from __future__ import annotations

import numpy as np

from .fitting import ground_degeneracy
from .ground_to_image import GroundToImageModel
from .linear_form import LinearForm

__all__ = ["AffineForm", "AffineModel"]


class AffineForm(LinearForm):
    """Basis (X, Y, Z, 1) for both image coordinates."""

    key = ("affine",)
    name = "affine"
    input_dim = 3
    coefficient_names = [f"A{i}" for i in range(1, 9)]
    min_points = 4

    def basis_sx(self, u):
        return [u[0], u[1], u[2], 1.0]

    def degeneracy(self, u):
        return ground_degeneracy(u)

    # Localisation: x (given Z) is linear in X, Y, numerator a . (X, Y, Z, 1), no denominator.
    def numerator_denominator(self, c):
        """(numerators (2, 4), denominator (4,)) of x = (a . g) / (l . g), g = (X, Y, Z, 1)."""
        return c.reshape(2, 4), np.array([0.0, 0.0, 0.0, 1.0])


class AffineModel(GroundToImageModel):
    """A fitted affine transformation with elevation (see the module docstring).

    Build it with :meth:`fit`; ``project(ground_xyz)`` gives image (col, row), ``localize(col_row,
    height)`` ground (X, Y, Z).
    """

    form = AffineForm()
