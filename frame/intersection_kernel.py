"""Compiled forms of the linear start and of one Gauss-Newton linearisation of
:func:`frame.intersection.intersect_points`.

``linear_sums``: one pass over the observations for the rays d = M^T (x - x0, y - y0, -f) / |.|
and the sums per point of the 6 upper entries of (I - d d^T) and of (I - d d^T) C.
``linearize``: one pass over the observations of the active points: (U, V, W) = M (X - C), the residual
b = observed - (x0 - f U / W, y0 - f V / W), the chapter's A = -f/W [[m1j - U/W m3j],
[m2j - V/W m3j]] and the sums per point of the 6 upper entries of A^T P A, of A^T P b and of
the ray lengths |(U, V, W)|.  The numpy path of :mod:`frame.intersection` makes some forty
passes over (n_obs,) temporaries for the same numbers.  Operations are written in numpy's order
and compiled without fused multiply-add, and the sums run in observation order like
``np.bincount``: both paths give the same numbers.  The C is ``frame/native/src/intersection.c``,
built once by :mod:`frame.native`; ``None`` (numpy path) when no compiler works or
``PUSHBROOM_NO_CODEGEN`` is set.
"""

from __future__ import annotations

import numpy as np

from . import native
from .native import I64, PTR

__all__ = ["linear_sums", "linearize"]

_UNIT = native.BuildUnit("intersection", native.source_file("intersection.c"), exact_rounding=True)
_ARGTYPES = {"linearize": ([I64, I64] + [PTR] * 13, I64), "linear_sums": ([I64, I64] + [PTR] * 8, None)}


def _kernel(name: str):
    """The ctypes entry ``name`` of ``frame/native/src/intersection.c``, or None (numpy path) when it cannot be had."""
    argtypes, restype = _ARGTYPES[name]
    return native.function_or_none(_UNIT, name, argtypes, restype)


def linear_sums(pi, n_points, m, c, xr, f):
    """Sums per point for the linear start, or None without the compiled kernel.

    Parameters
    ----------
    pi : ndarray of int64, shape (n,)
    n_points : int
    m, c, xr, f : ndarray, shapes (9, n), (3, n), (2, n), (n,)
        Rotation elements m_ij (row-major), centred perspective centres (m), reduced image
        coordinates (x - x0, y - y0) and focal lengths (mm); C-contiguous float64.

    Returns
    -------
    tuple or None
        ``(n_lin, t_lin, d)``: upper entries (6, n_points) of sum (I - d d^T), sum (I - d d^T) C
        (3, n_points) in m, unit rays d (3, n).
    """
    kernel = _kernel("linear_sums")
    if kernel is None:
        return None
    n = len(pi)
    pi = np.ascontiguousarray(pi, dtype=np.int64)
    m, c, xr, f = (np.ascontiguousarray(a, dtype=np.float64) for a in (m, c, xr, f))
    n_lin = np.zeros((6, n_points))
    t_lin = np.zeros((3, n_points))
    d = np.empty((3, n))
    kernel(n, n_points, pi.ctypes.data, m.ctypes.data, c.ctypes.data, xr.ctypes.data, f.ctypes.data,
           n_lin.ctypes.data, t_lin.ctypes.data, d.ctypes.data)
    return n_lin, t_lin, d


def linearize(pi, xyz, m, c, f, w, xy, pp):
    """Sums per point for one Gauss-Newton step, or None without the compiled kernel.

    Parameters
    ----------
    pi : ndarray of int64, shape (n,)
        Point of each observation.
    xyz : ndarray, shape (3, n_points)
        Current points (centred object coordinates, m).
    m, c, f, w, xy, pp : ndarray, shapes (9, n), (3, n), (n,), (2, n), (2, n), (2, n)
        Rotation elements m_ij (row-major), centred perspective centres (m), focal lengths (mm),
        weights 1/sigma^2 (mm^-2), observed and principal-point coordinates (mm); C-contiguous float64.

    Returns
    -------
    tuple or None
        ``(behind, normal, rhs, length, v)``: bool (n,) observations with W >= 0 (the sums are
        incomplete when any), upper entries (6, n_points) of A^T P A, A^T P b (3, n_points),
        summed ray lengths (n_points,) in m, v = computed - observed (2, n) in mm.
    """
    kernel = _kernel("linearize")
    if kernel is None:
        return None
    n, n_points = len(pi), xyz.shape[1]
    pi = np.ascontiguousarray(pi, dtype=np.int64)
    xyz, m, c, f, w, xy, pp = (np.ascontiguousarray(a, dtype=np.float64) for a in (xyz, m, c, f, w, xy, pp))
    normal = np.zeros((6, n_points))
    rhs = np.zeros((3, n_points))
    length = np.zeros(n_points)
    v = np.empty((2, n))
    behind = np.empty(n, dtype=np.uint8)
    kernel(n, n_points, pi.ctypes.data, xyz.ctypes.data, m.ctypes.data, c.ctypes.data, f.ctypes.data,
           w.ctypes.data, xy.ctypes.data, pp.ctypes.data, normal.ctypes.data, rhs.ctypes.data,
           length.ctypes.data, v.ctypes.data, behind.ctypes.data)
    return behind.view(bool), normal, rhs, length, v
