"""Correlated coordinates of a project CSV file: the ``corr_xy, corr_xz, corr_yz`` columns.

A row with sigmas (sigma_x, sigma_y, sigma_z) and correlation coefficients rho gives the
covariance of its coordinates (docs/project-format.md, "Correlated coordinates"):

    C_ii = sigma_i^2,     C_ij = rho_ij sigma_i sigma_j     (i, j in x, y, z, m^2).

Only weighted coordinates (sigma > 0) can be correlated: a correlation cell of a coordinate that
is free (empty sigma) or fixed (sigma 0) must be empty or 0.  The correlations of a row must give
a positive definite matrix (every |rho| < 1, and together consistent).  A file without the
columns, or whose correlation cells are all empty or 0, gives no covariance (the sigmas alone).
"""

from __future__ import annotations

import numpy as np

from .csv_table import CsvTable

__all__ = ["CORRELATION_COLUMNS", "covariance_of_rows"]

#: (column, first axis, second axis) of every correlation column.
CORRELATION_COLUMNS = (("corr_xy", 0, 1), ("corr_xz", 0, 2), ("corr_yz", 1, 2))

#: Smallest eigenvalue of a row's correlation matrix that counts as positive definite.
MIN_EIGENVALUE = 1e-9


def covariance_of_rows(table: CsvTable, schema, sigma: np.ndarray) -> np.ndarray | None:
    """The covariances (n, 3, 3) of the rows of ``table`` that have correlations, or None.

    Parameters
    ----------
    table : CsvTable
        The file, read by ``schema`` (an optional number column per :data:`CORRELATION_COLUMNS`).
    schema : CsvSchema
    sigma : ndarray, shape (n, 3)
        The rows' sigma_x, sigma_y, sigma_z (sigma convention: nan free, 0 fixed, > 0 weighted).

    Returns
    -------
    ndarray (n, 3, 3) with nan rows for rows without a correlation, or None when no row has one.

    Raises
    ------
    ProjectFormatError
        At the row and correlation column of a correlation of a coordinate without an observation,
        or of correlations that are not positive definite together.
    """
    sigma = np.asarray(sigma, dtype=float).reshape(-1, 3)
    rho = np.zeros((len(sigma), 3, 3))
    given = np.zeros(len(sigma), dtype=bool)
    weighted = sigma > 0
    for name, a, b in CORRELATION_COLUMNS:
        values = schema.values(table, name)
        nonzero = np.isfinite(values) & (values != 0)
        loose = nonzero & ~(weighted[:, a] & weighted[:, b])
        if loose.any():
            row = int(np.flatnonzero(loose)[0])
            axis = "xyz"[a] if not weighted[row, a] else "xyz"[b]
            raise table.error(f"expected an empty cell or 0: sigma_{axis} is empty or 0 (no observation of {axis} to "
                              f"correlate), found {table.cell(name, row)!r}", row, name)
        rho[:, a, b] = rho[:, b, a] = np.where(nonzero, values, 0.0)
        given |= nonzero
    if not given.any():
        return None
    rows = np.flatnonzero(given)
    correlation = rho[rows] + np.eye(3)
    smallest = np.linalg.eigvalsh(correlation)[:, 0]
    bad = np.flatnonzero(~(smallest > MIN_EIGENVALUE))
    if len(bad):
        row = int(rows[bad[0]])
        cells = ", ".join(f"{name} = {table.cell(name, row) or 'empty'}" for name, _, _ in CORRELATION_COLUMNS
                          if table.has(name))
        first = next(name for name, a, b in CORRELATION_COLUMNS if rho[row, a, b] != 0)
        raise table.error(f"expected correlations that give a positive definite covariance (each between -1 and 1 "
                          f"and consistent with each other), found {cells} (the smallest eigenvalue of the correlation "
                          f"matrix is {smallest[bad[0]]:.3g})", row, first)
    scale = np.where(weighted, sigma, 0.0)
    covariance = np.full((len(sigma), 3, 3), np.nan)
    block = (rho[rows] + np.eye(3)) * scale[rows][:, :, None] * scale[rows][:, None, :]
    # Coordinates without an observation: no variance (their rows and columns are ignored).
    block = np.where(weighted[rows][:, :, None] & weighted[rows][:, None, :], block, np.where(
        np.eye(3, dtype=bool), np.nan, 0.0))
    covariance[rows] = block
    return covariance
