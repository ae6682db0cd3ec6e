"""Accuracy tables of the ISPRS 1980 paper: RMSE and maximum absolute differences per axis."""

from __future__ import annotations

import numpy as np

__all__ = ["difference_table", "image_residual_summary"]


def difference_table(estimated: np.ndarray, reference: np.ndarray, axes=("x", "y", "z")):
    """RMSE and maximum absolute difference per axis of ``estimated - reference``.

    RMSE_a = sqrt(mean_i (e_ia - r_ia)^2),  AVMR_a = max_i |e_ia - r_ia|.

    Parameters
    ----------
    estimated, reference : ndarray, shape (n, len(axes))

    Returns
    -------
    dict or None
        ``{"rmse": {axis: value}, "max_abs": {axis: value}, "count": n}``; None when n = 0.
    """
    estimated = np.asarray(estimated, dtype=float).reshape(-1, len(axes))
    reference = np.asarray(reference, dtype=float).reshape(-1, len(axes))
    if len(estimated) == 0:
        return None
    difference = estimated - reference
    rmse = np.sqrt(np.mean(difference**2, axis=0))
    max_abs = np.max(np.abs(difference), axis=0)
    return {
        "rmse": {a: float(v) for a, v in zip(axes, rmse)},
        "max_abs": {a: float(v) for a, v in zip(axes, max_abs)},
        "count": int(len(difference)),
    }


def image_residual_summary(residuals_px: np.ndarray) -> dict:
    """RMSE and maximum absolute value of the image residuals (n, 2) in px (report.json ``image_residuals``).

    RMSE = sqrt(mean of every v_col^2 and v_row^2); both 0 without residuals.
    """
    v = np.asarray(residuals_px, dtype=float).reshape(-1, 2)
    return {"rmse_px": float(np.sqrt(np.mean(v**2))) if len(v) else 0.0,
            "max_px": float(np.max(np.abs(v))) if len(v) else 0.0}
