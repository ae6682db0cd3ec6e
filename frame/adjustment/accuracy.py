"""Accuracy tables of the ISPRS 1980 paper: RMSE and maximum absolute differences per axis."""

from __future__ import annotations

import numpy as np

__all__ = ["difference_table"]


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
