"""Common part of the empirical models that map ground to image (DLT, affine with elevation).

Both are rational-linear in the ground coordinates g = (X, Y, Z, 1) (normalised)::

    x_k = (a_k . g) / (l . g),      k = col, row      (l = (0, 0, 0, 1) for the affine model)

``project`` evaluates it (the form's generated equations, :meth:`ModelForm.evaluate`) and
flags a vanishing denominator.  ``localize`` inverts it for a given height Z: multiplying out,
each image coordinate gives one equation linear in X and Y,

    (a_k1 - x_k l_1) X + (a_k2 - x_k l_2) Y = x_k (l_3 Z + l_4) - (a_k3 Z + a_k4),

a 2 x 2 system solved in closed form for all points at once (Cramer's rule); a determinant that
vanishes relative to the coefficients marks the point ``SINGULAR``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import status as st
from .fitting import FitResult, FittedModel, fit_form, points_array

__all__ = ["GroundToImageModel", "Projection", "Localization"]


@dataclass
class Projection:
    """Image coordinates of ground points.

    Attributes
    ----------
    col_row : ndarray (n, 2)
        px, (0, 0) = centre of the top-left pixel; NaN where ``status`` is not OK.
    status : ndarray of int (n,)
        :mod:`pushbroom.empirical.status` codes.
    """

    col_row: np.ndarray
    status: np.ndarray


@dataclass
class Localization:
    """Ground coordinates of image points.

    Attributes
    ----------
    xyz : ndarray (n, 3)
        Ground X, Y, Z in the units of the control (Z = the given height, NaN if none was given
        to a 2D model); NaN where ``status`` is not OK.
    status : ndarray of int (n,)
    """

    xyz: np.ndarray
    status: np.ndarray


class GroundToImageModel(FittedModel):
    """A fitted ground-to-image model; subclasses set ``form`` (a form with ``numerator_denominator``).

    Attributes
    ----------
    fit_result : FitResult
        Coefficients (normalised), their covariance, sigma0, residuals (px) at the control points.
    """

    form = None

    def __init__(self, fit_result: FitResult):
        self.fit_result = fit_result

    @classmethod
    def fit(cls, ground_xyz, col_row, sigma_px=1.0, options=None):
        """Fit to control: ground (n, 3) and measured image (col, row) (n, 2) px, sigma in px.

        Raises
        ------
        InputError, NotSolvableError, DegenerateGeometryError
            See :func:`pushbroom.empirical.fitting.fit_form`.
        """
        return cls(fit_form(cls.form, ground_xyz, col_row, sigma_px, input_name="ground_xyz",
                            output_name="col_row", options=options))

    @property
    def ground_normalisation(self):
        return self.fit_result.input_normalisation

    @property
    def image_normalisation(self):
        return self.fit_result.output_normalisation

    def coefficients_in_units(self):
        """The chapter's coefficients in the units of the data, with their covariance.

        The normalisations are affine, so the fitted equation rewritten in raw ground (X, Y, Z)
        and image (px) coordinates has the same form: with the homogeneous normalised ground
        g_n = T g (T from the offsets and scales) and x = o_x + s_x (a_k . g_n) / (l . g_n),

            x = ((o_x l + s_x a_k)^T T g) / (l^T T g),

        divided through by the constant of the denominator (1 in the chapter's form of the DLT).
        The covariance is propagated with the Jacobian of this map (central differences).

        Returns
        -------
        values : ndarray (n_coefficients,)
            A1..A8 (affine) or L1..L11 (DLT) in px per ground unit.
        covariance : ndarray (n_coefficients, n_coefficients)
        """
        c = self.coefficients
        values = self._raw_coefficients(c)
        step = 1e-7
        jac = np.empty((len(values), len(c)))
        for k in range(len(c)):
            d = np.zeros(len(c))
            d[k] = step
            jac[:, k] = (self._raw_coefficients(c + d) - self._raw_coefficients(c - d)) / (2 * step)
        return values, jac @ self.covariance @ jac.T

    def _raw_coefficients(self, c):
        a, l = self.form.numerator_denominator(c)
        gn, im = self.ground_normalisation, self.image_normalisation
        t = np.zeros((4, 4))
        t[np.arange(3), np.arange(3)] = 1.0 / gn.scale
        t[:3, 3] = -gn.offset / gn.scale
        t[3, 3] = 1.0
        numerators = (im.offset[:, None] * l[None, :] + im.scale[:, None] * a) @ t
        denominator = l @ t
        numerators, denominator = numerators / denominator[3], denominator / denominator[3]
        if self.form.n_coefficients == 8:
            return numerators.reshape(-1)
        return np.concatenate([numerators.reshape(-1), denominator[:3]])

    def project(self, ground_xyz) -> Projection:
        """Image (col, row) in px of ground points (n, 3); status per point."""
        g = points_array("ground_xyz", ground_xyz, 3)
        valid = np.all(np.isfinite(g), axis=1)
        u = self.ground_normalisation.normalise(np.where(valid[:, None], g, 0.0))
        _, denominator = self.form.numerator_denominator(self.coefficients)
        singular = np.abs(u @ denominator[:3] + denominator[3]) < 1e-12
        col_row = self.image_normalisation.denormalise(self.form.evaluate(self.coefficients, u))
        status = np.where(valid, np.where(singular, st.SINGULAR, st.OK), st.INVALID_INPUT)
        col_row[status != st.OK] = np.nan
        return Projection(col_row, status.astype(np.int8))

    def localize(self, col_row, height) -> Localization:
        """Ground (X, Y, Z) of image points (n, 2) px at heights Z (n,) or scalar; status per point."""
        v_raw = points_array("col_row", col_row, 2)
        n = len(v_raw)
        z = np.broadcast_to(np.asarray(height, dtype=float), (n,)).astype(float)
        valid = np.all(np.isfinite(v_raw), axis=1) & np.isfinite(z)
        v = self.image_normalisation.normalise(np.where(valid[:, None], v_raw, 0.0))
        gn = self.ground_normalisation
        h = (np.where(valid, z, 0.0) - gn.offset[2]) / gn.scale[2]
        a, l = self.form.numerator_denominator(self.coefficients)
        # Rows k = 0, 1: m_k1 X + m_k2 Y = r_k.
        m1 = a[None, :, 0] - v * l[0]
        m2 = a[None, :, 1] - v * l[1]
        r = v * (l[2] * h + l[3])[:, None] - (a[None, :, 2] * h[:, None] + a[None, :, 3])
        det = m1[:, 0] * m2[:, 1] - m1[:, 1] * m2[:, 0]
        size = np.abs(m1).max(axis=1) * np.abs(m2).max(axis=1)
        singular = ~(np.abs(det) > 1e-12 * np.maximum(size, 1e-300))
        safe = np.where(singular, 1.0, det)
        x = (r[:, 0] * m2[:, 1] - r[:, 1] * m2[:, 0]) / safe
        y = (m1[:, 0] * r[:, 1] - m1[:, 1] * r[:, 0]) / safe
        xyz = np.column_stack([gn.offset[0] + gn.scale[0] * x, gn.offset[1] + gn.scale[1] * y, z])
        status = np.where(valid, np.where(singular, st.SINGULAR, st.OK), st.INVALID_INPUT)
        xyz[status != st.OK] = np.nan
        return Localization(xyz, status.astype(np.int8))
