"""2D polynomial from image to ground, the course chapter's simple transformation, and its inverse.

Course chapter ("Simple transformations for 2D only")::

    X_T = a1 + a2 x + a3 y + a4 x^2 + a5 x^3 + a6 x y + a7 x^2 y + a8 x y^2 + a9 y^2 + a10 y^3
    Y_T = b1 + b2 x + b3 y + b4 x^2 + b5 x^3 + b6 x y + b7 x^2 y + b8 x y^2 + b9 y^2 + b10 y^3

with (x, y) image (col, row) in px and (X_T, Y_T) ground, all normalised before fitting.
``degree`` 3 is the chapter's full set (10 + 10 coefficients, at least 10 control points),
``degree`` 2 keeps the terms of total degree <= 2 (a1, a2, a3, a4, a6, a9: at least 6 points),
``degree`` 1 the affine terms (a1, a2, a3: at least 3 points); coefficient names keep the
chapter's numbering.  Heights do not enter: relief displacement is an error of this model.

``localize(col_row)`` evaluates the polynomial.  ``project(ground)`` inverts it by Newton's
method, all points at once: start u_0 from the linear part at the centre,
u_{k+1} = u_k - J(u_k)^-1 (F(u_k) - X), J = dF/du the 2 x 2 Jacobian of the polynomial, until
|du| < 1e-12 (normalised, about 1e-9 px), at most 30 iterations; points that do not converge or
meet a singular J get their status.
"""

from __future__ import annotations

import numpy as np

from frame.errors import InputError

from . import status as st
from .fitting import FitResult, FittedModel, fit_form, points_array
from .ground_to_image import Localization, Projection
from .linear_form import LinearForm

__all__ = ["Poly2DForm", "Poly2DModel", "CHAPTER_TERMS"]

#: The chapter's terms in its order: (power of x, power of y) of a1 ... a10.
CHAPTER_TERMS = [(0, 0), (1, 0), (0, 1), (2, 0), (3, 0), (1, 1), (2, 1), (1, 2), (0, 2), (0, 3)]

NEWTON_TOLERANCE = 1e-12
NEWTON_ITERATIONS = 30


class Poly2DForm(LinearForm):
    """The chapter's polynomial terms of total degree <= ``degree``."""

    input_dim = 2

    def __init__(self, degree: int = 3):
        if degree not in (1, 2, 3):
            raise InputError(f"Poly2DForm: degree must be 1, 2 or 3, found {degree!r}")
        self.degree = int(degree)
        self.terms_index = [i for i, (p, q) in enumerate(CHAPTER_TERMS) if p + q <= degree]
        self.terms = [CHAPTER_TERMS[i] for i in self.terms_index]
        self.key = ("poly2d", self.degree)
        self.name = f"poly2d (degree {self.degree})"
        self.coefficient_names = [f"a{i + 1}" for i in self.terms_index] + [f"b{i + 1}" for i in self.terms_index]
        self.min_points = len(self.terms)

    def basis_sx(self, u):
        return [u[0] ** p * u[1] ** q for p, q in self.terms]

    def degeneracy(self, u):
        centred = u - u.mean(axis=0)
        singular = np.linalg.svd(centred, compute_uv=False) if len(u) > 1 else np.zeros(2)
        if singular[-1] <= 1e-9 * max(singular[0], 1e-300):
            return "the image points are collinear (or coincide)"
        return f"the image points lie on a curve of degree {self.degree} (add well-distributed points)"


class Poly2DModel(FittedModel):
    """A fitted 2D polynomial image -> ground (see the module docstring).

    Attributes
    ----------
    form : Poly2DForm
    fit_result : FitResult
        Coefficients (normalised), covariance, sigma0 and ground residuals (m) at the control.
    """

    def __init__(self, form: Poly2DForm, fit_result: FitResult):
        self.form = form
        self.fit_result = fit_result

    @classmethod
    def fit(cls, col_row, ground_xy, degree: int = 3, sigma_m=1.0, options=None) -> "Poly2DModel":
        """Fit to control: measured image (col, row) (n, 2) px and ground (X, Y) (n, 2), sigma in ground units.

        ``ground_xy`` may also be (n, 3); Z is then ignored (the model is 2D).
        """
        ground = np.asarray(ground_xy, dtype=float)
        if ground.ndim == 2 and ground.shape[1] == 3:
            ground = ground[:, :2]
        form = Poly2DForm(degree)
        return cls(form, fit_form(form, col_row, ground, sigma_m, input_name="col_row", output_name="ground_xy",
                                  options=options))

    def localize(self, col_row, height=None) -> Localization:
        """Ground (X, Y, Z) of image points (n, 2) px: Z is ``height`` (NaN without it)."""
        v_raw = points_array("col_row", col_row, 2)
        n = len(v_raw)
        valid = np.all(np.isfinite(v_raw), axis=1)
        u = self.fit_result.input_normalisation.normalise(np.where(valid[:, None], v_raw, 0.0))
        xy = self.fit_result.output_normalisation.denormalise(self.form.evaluate(self.coefficients, u))
        z = np.full(n, np.nan) if height is None else np.broadcast_to(np.asarray(height, dtype=float), (n,))
        xyz = np.column_stack([xy, z])
        xyz[~valid] = np.nan
        return Localization(xyz, np.where(valid, st.OK, st.INVALID_INPUT).astype(np.int8))

    def project(self, ground) -> Projection:
        """Image (col, row) px of ground (X, Y) (n, 2) or (X, Y, Z) (n, 3, Z ignored), by Newton."""
        g = np.asarray(ground, dtype=float)
        if g.ndim == 2 and g.shape[1] == 3:
            g = g[:, :2]
        g = points_array("ground", g, 2)
        valid = np.all(np.isfinite(g), axis=1)
        target = self.fit_result.output_normalisation.normalise(np.where(valid[:, None], g, 0.0))
        c = self.coefficients
        origin = np.zeros((1, 2))
        j0 = self.form.input_jacobian(c, origin)[0]
        f0 = self.form.evaluate(c, origin)[0]
        try:
            u = np.linalg.solve(j0, (target - f0).T).T
        except np.linalg.LinAlgError:
            u = np.zeros_like(target)
        status = np.where(valid, st.NOT_CONVERGED, st.INVALID_INPUT)
        active = valid.copy()
        for _ in range(NEWTON_ITERATIONS):
            if not np.any(active):
                break
            ua = u[active]
            jac = self.form.input_jacobian(c, ua)
            residual = self.form.evaluate(c, ua) - target[active]
            det = jac[:, 0, 0] * jac[:, 1, 1] - jac[:, 0, 1] * jac[:, 1, 0]
            singular = ~(np.abs(det) > 1e-14)
            safe = np.where(singular, 1.0, det)
            du0 = (jac[:, 1, 1] * residual[:, 0] - jac[:, 0, 1] * residual[:, 1]) / safe
            du1 = (-jac[:, 1, 0] * residual[:, 0] + jac[:, 0, 0] * residual[:, 1]) / safe
            step = np.column_stack([du0, du1])
            idx = np.flatnonzero(active)
            u[idx] = ua - np.where(singular[:, None], 0.0, step)
            done = ~singular & (np.max(np.abs(step), axis=1) < NEWTON_TOLERANCE)
            status[idx[singular]] = st.SINGULAR
            status[idx[done]] = st.OK
            active[idx[singular | done]] = False
        col_row = self.fit_result.input_normalisation.denormalise(u)
        col_row[status != st.OK] = np.nan
        return Projection(col_row, status.astype(np.int8))
