"""Forms that are linear in their coefficients: v_k = b(u) . c_k for the two outputs k.

The affine model with elevation and the 2D polynomials are such forms: a basis b(u) of m
functions of the normalised input (monomials, or X, Y, Z, 1), the same for both outputs, and
coefficients c = (c_1, c_2), m each.  Their least-squares solution is closed-form, which gives
the exact start of the core's iteration (it converges in one step), and their design matrix is
the basis itself (dF/dc, generated from :meth:`LinearForm.basis_sx` like every evaluation).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .fitting import ModelForm

__all__ = ["LinearForm"]


class LinearForm(ModelForm):
    """Base of linear forms; subclasses define :meth:`basis_sx`."""

    def basis_sx(self, u):  # pragma: no cover - interface
        """b(u) as a list of m SX scalars."""
        raise NotImplementedError

    @property
    def n_basis(self) -> int:
        return self.n_coefficients // 2

    def sx(self, c, u):
        b = self.basis_sx(u)
        m = self.n_basis
        first = sum(c[i] * b[i] for i in range(m))
        second = sum(c[m + i] * b[i] for i in range(m))
        return ca.vertcat(first, second)

    def basis(self, u: np.ndarray) -> np.ndarray:
        """b(u) for many points, (n, input_dim) -> (n, m): the first row of dF/dc."""
        return self.coefficient_jacobian(np.zeros(self.n_coefficients), u)[:, 0, : self.n_basis]

    def initial(self, u, v):
        b = self.basis(u)
        solution, *_ = np.linalg.lstsq(b, v, rcond=None)
        return np.concatenate([solution[:, 0], solution[:, 1]])
