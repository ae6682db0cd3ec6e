"""Control coordinates rounded to a map's resolution: Table 1 of the ISPRS 1980 paper.

The paper simulates control read from small-scale maps by rounding the map coordinates of its
control points to the nearest 100, 200, ..., 1000 m, and tabulates, per axis, the RMSE and the
absolute value of the maximum residual (AVMR) of the differences v = rounded - map:

    RMSE = sqrt(sum v^2 / n),       AVMR = max |v|.

When the coordinates spread over many rounding steps, v is uniform on [-s/2, s/2] for step s, so

    E[RMSE^2] = s^2 / 12 (RMSE about s / sqrt(12) = 0.289 s),   sd(RMSE^2) = s^2 / sqrt(180 n),
    E[AVMR]   = (s / 2) n / (n + 1),

the figures against which :func:`rounding_table` is read (:func:`expected_rounding`).
Rounding is half up, v = s floor(x / s + 1/2) - x, as a map reader would round.
"""

from __future__ import annotations

import numpy as np

from frame.adjustment.accuracy import difference_table
from frame.errors import InputError

__all__ = ["round_to", "rounding_table", "expected_rounding"]


def round_to(values, step: float) -> np.ndarray:
    """Values rounded half up to the nearest multiple of ``step`` (same shape)."""
    if not (np.isfinite(step) and step > 0):
        raise InputError(f"rounding step: expected a positive number of metres, found {step!r}")
    return step * np.floor(np.asarray(values, dtype=float) / step + 0.5)


def rounding_table(xyz, steps, subsets=()):
    """Rows of Table 1: rounding residuals of control coordinates per step and point set.

    Parameters
    ----------
    xyz : array_like (n, 3)
        Map coordinates of the control points, metres.
    steps : sequence of float
        Rounding steps (m), each evaluated on all n points.
    subsets : sequence of (step, index array)
        Further rows: a step evaluated on a subset of the points (the paper: 500 m with 3, 7,
        14 and 21 of its 28 points).

    Returns
    -------
    list of dict
        ``{"step": s, "points": n, "rmse": {x, y, z}, "max_abs": {x, y, z}}`` per row.
    """
    xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
    rows = []
    for step, index in [(s, np.arange(len(xyz))) for s in steps] + [(s, np.asarray(i)) for s, i in subsets]:
        points = xyz[index]
        table = difference_table(round_to(points, step), points)
        rows.append({"step": float(step), "points": int(len(points)), "rmse": table["rmse"],
                     "max_abs": table["max_abs"]})
    return rows


def expected_rounding(step: float, n: int) -> dict:
    """Expected RMSE (sqrt of E[RMSE^2]), its 1-sigma band on RMSE^2, and E[AVMR], for n uniform residuals."""
    mean_square = step**2 / 12.0
    sd = step**2 / np.sqrt(180.0 * n)
    return {"rmse": float(np.sqrt(mean_square)), "rmse_squared_sd": float(sd),
            "avmr": float(step / 2.0 * n / (n + 1.0))}
