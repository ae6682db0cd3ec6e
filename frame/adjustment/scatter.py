"""Vectorised scatter-add: sum rows of a batch into bins, without Python loops over rows."""

from __future__ import annotations

import numpy as np

from . import kernels

__all__ = ["scatter_add"]


def scatter_add(index: np.ndarray, values: np.ndarray, n_bins: int) -> np.ndarray:
    """Sum ``values[i]`` into bin ``index[i]``.

    out[b] = sum over i with index[i] == b of values[i]

    Parameters
    ----------
    index : ndarray of int, shape (n,)
    values : ndarray, shape (n, ...)
    n_bins : int

    Returns
    -------
    ndarray, shape (n_bins, ...)

    Notes
    -----
    With the compiled kernels (:mod:`frame.adjustment.kernels`) one loop over the rows; otherwise
    one ``numpy.bincount`` per trailing component: each is a tight C loop over ``n`` and no
    index array larger than ``n`` is ever built (``np.add.at`` is an order of magnitude slower).
    """
    values = np.asarray(values, dtype=float)
    trailing = values.shape[1:]
    flat = values.reshape(len(values), int(np.prod(trailing, dtype=np.int64)))  # also for no rows
    if kernels.available():  # one pass in compiled code
        out = np.zeros((n_bins, flat.shape[1]))
        kernels.scatter_rows(index, flat, out)
        return out.reshape((n_bins,) + trailing)
    out = np.empty((n_bins, flat.shape[1]))
    for j in range(flat.shape[1]):
        out[:, j] = np.bincount(index, weights=flat[:, j], minlength=n_bins)
    return out.reshape((n_bins,) + trailing)
