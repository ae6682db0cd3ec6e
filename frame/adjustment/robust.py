"""Robust weights for iteratively reweighted least squares.

Each function maps standardised residual magnitudes |v| (residual over its a priori sigma;
for an observation with several components, the root mean square of its standardised
components, so that both image coordinates of a point share one weight) to weights p in (0, 1].

An observation with correlated components (a covariance block C, whitened by W = L^-1) is
standardised by its whitened residual W v, whose root mean square is sqrt(v^T C^-1 v / m): its
Mahalanobis norm over the square root of its size, which for uncorrelated components is the
root mean square above.  The weight applies to the observation as a whole (P -> p P), so that
the robust estimate does not depend on the order of the Cholesky factorisation and keeps the
correlations of the components.

- ``seed``: the course chapter's weight function  p = 1 / (1 + (a |v|)^b),  a > 0, b > 0.
  With the defaults a = 1/3, b = 4 an observation at 3 sigma keeps half its weight, one at
  6 sigma about 6 %, one at 1 sigma 99 %.
- ``huber``: p = 1 for |v| <= k, else k / |v| (the weight of Huber's loss, rho'(s)/s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["RobustWeighting", "seed_weight", "huber_weight"]


def seed_weight(v_abs, a: float, b: float):
    """p = 1 / (1 + (a |v|)^b) of the course chapter."""
    return 1.0 / (1.0 + (a * np.asarray(v_abs, dtype=float)) ** b)


def huber_weight(v_abs, k: float):
    """p = min(1, k / |v|): Huber's weight."""
    v_abs = np.asarray(v_abs, dtype=float)
    return np.where(v_abs <= k, 1.0, k / np.maximum(v_abs, 1e-300))


@dataclass(frozen=True)
class RobustWeighting:
    """Which weight function, with its constants.

    Parameters
    ----------
    kind : {"none", "seed", "huber"}
    a, b : float
        Constants of the chapter's function (``seed``).
    k : float
        Huber's threshold in sigmas.
    """

    kind: str = "none"
    a: float = 1.0 / 3.0
    b: float = 4.0
    k: float = 1.5

    def __post_init__(self):
        if self.kind not in ("none", "seed", "huber"):
            raise InputError(f"robust: expected 'none', 'seed' or 'huber', found {self.kind!r}")
        for name in ("a", "b", "k"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"robust_{name}: expected a positive number, found {value!r}")

    def weights(self, standardized: np.ndarray) -> np.ndarray:
        """Per-observation weights from standardised (whitened) residuals (n, m)."""
        magnitude = np.sqrt(np.mean(np.asarray(standardized) ** 2, axis=1))
        if self.kind == "seed":
            return seed_weight(magnitude, self.a, self.b)
        if self.kind == "huber":
            return huber_weight(magnitude, self.k)
        return np.ones(len(magnitude))
