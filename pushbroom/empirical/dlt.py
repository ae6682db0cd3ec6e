"""Direct linear transformation (DLT): image from ground by a projective transformation.

Course chapter (and close-range photogrammetry)::

    x = (L1 X + L2 Y + L3 Z + L4) / (L9 X + L10 Y + L11 Z + 1)
    y = (L5 X + L6 Y + L7 Z + L8) / (L9 X + L10 Y + L11 Z + 1)

with (x, y) = image (col, row) in px and (X, Y, Z) ground, all normalised before fitting
(L1..L11 are the coefficients in normalised coordinates; composing the normalisations with a
projective map gives again a projective map, so the model is the same).  It is exactly the
central projection of an undistorted frame camera (11 = 6 exterior + 5 interior/affinity
parameters).  The start is the linear (algebraic) solution

    L1 X + L2 Y + L3 Z + L4 - x (L9 X + L10 Y + L11 Z) = x     (and likewise for y),

refined by the core to the least-squares image (geometric) error.  At least 6 control points,
not all on one plane (a plane gives a homography, 8 parameters, and the system is singular).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .fitting import ModelForm, ground_degeneracy
from .ground_to_image import GroundToImageModel

__all__ = ["DLTForm", "DLTModel"]


class DLTForm(ModelForm):
    """The eleven-parameter DLT in normalised coordinates."""

    key = ("dlt",)
    name = "dlt"
    input_dim = 3
    coefficient_names = [f"L{i}" for i in range(1, 12)]
    min_points = 6

    def sx(self, c, u):
        den = c[8] * u[0] + c[9] * u[1] + c[10] * u[2] + 1.0
        x = (c[0] * u[0] + c[1] * u[1] + c[2] * u[2] + c[3]) / den
        y = (c[4] * u[0] + c[5] * u[1] + c[6] * u[2] + c[7]) / den
        return ca.vertcat(x, y)

    def initial(self, u, v):
        n = len(u)
        g = np.column_stack([u, np.ones(n)])
        a = np.zeros((2 * n, 11))
        a[0::2, 0:4] = g
        a[0::2, 8:11] = -v[:, 0:1] * u
        a[1::2, 4:8] = g
        a[1::2, 8:11] = -v[:, 1:2] * u
        solution, *_ = np.linalg.lstsq(a, v.reshape(-1), rcond=None)
        return solution

    def degeneracy(self, u):
        return ground_degeneracy(u)

    def numerator_denominator(self, c):
        """(numerators (2, 4), denominator (4,)) of x = (a . g) / (l . g), g = (X, Y, Z, 1)."""
        return c[0:8].reshape(2, 4), np.array([c[8], c[9], c[10], 1.0])


class DLTModel(GroundToImageModel):
    """A fitted DLT (see the module docstring).

    Build it with :meth:`fit`; ``project(ground_xyz)`` gives image (col, row), ``localize(col_row,
    height)`` ground (X, Y, Z).
    """

    form = DLTForm()
