"""The linear start and one Gauss-Newton linearisation of :func:`frame.intersection.intersect_points`:
hand-written C where a compiler works, otherwise the same sums from the symbolic equations.

``linear_sums``: one pass over the observations for the rays d = M^T (x - x0, y - y0, -f) / |.|
(:func:`frame.collinearity.image_ray_sx`) and the sums per point of the 6 upper entries of
(I - d d^T) and of (I - d d^T) C.
``linearize``: one pass over the observations of the active points: (U, V, W) = M (X - C), the
residual b = observed - (x0 - f U / W, y0 - f V / W) (:func:`frame.collinearity.collinearity_sx`),
the chapter's A = d(x, y)/dX = -f/W [[m1j - U/W m3j], [m2j - V/W m3j]] and the sums per point of
the 6 upper entries of A^T P A, of A^T P b and of the ray lengths |(U, V, W)|.

Two forms of the same numbers:

- ``frame/native/src/intersection.c`` (built by :mod:`frame.native`, without fused multiply-add):
  one pass that accumulates as it goes and writes nothing per observation but v.  It stays
  because it is measured to be needed: on 1,000,000 observations of 200,000 points one
  linearisation takes 25 ms, the generated form 97 ms (77 ms for the 13 numbers per observation,
  20 ms to sum them per point), five times per intersection of the large frame block;
- the generated form (:func:`linear_sums_generated`, :func:`linearize_generated`): the per-
  observation numbers evaluated from the symbolic equations by the core's generated code (A by
  differentiation), summed per point in observation order.  It runs where the C cannot be had
  (no compiler, ``PUSHBROOM_NO_CODEGEN``: then on the CasADi virtual machine, slowly), and the
  tests hold the C to it.

Both sum in observation order; they agree to rounding (a few 1e-16, relative).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from . import native
from .adjustment.codegen import generated_function
from .adjustment.scatter import scatter_add
from .collinearity import collinearity_sx, image_ray_sx
from .native import I64, INT, PTR
from .rotation import rotation_from_elements_sx

__all__ = ["linear_sums", "linearize", "linear_sums_generated", "linearize_generated"]

_UNIT = native.source_unit("intersection", "intersection.c", exact_rounding=True)
#: The last argument is the number of threads (frame.native.thread_count).
_ARGTYPES = {"linearize": ([I64, I64] + [PTR] * 13 + [INT], I64), "linear_sums": ([I64, I64] + [PTR] * 8 + [INT], None)}
#: The upper entries of a symmetric 3 x 3 matrix in the order of the sums: 00, 11, 22, 01, 02, 12.
UPPER = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _kernel(name: str):
    """The ctypes entry ``name`` of ``frame/native/src/intersection.c``, or None when it cannot be had."""
    argtypes, restype = _ARGTYPES[name]
    return native.function_or_none(_UNIT, name, argtypes, restype)


def _upper(matrix):
    return [matrix[i, j] for i, j in UPPER]


def _linear_start_function():
    """Per observation: upper (I - d d^T) (6), (I - d d^T) C (3) and the ray d (3)."""
    rotation, centre, reduced, f = ca.SX.sym("rotation", 9), ca.SX.sym("centre", 3), ca.SX.sym("reduced_xy", 2), ca.SX.sym("f")
    d = image_ray_sx(reduced, rotation_from_elements_sx(rotation), f)
    projector = ca.SX.eye(3) - d @ d.T
    return ca.Function("intersection_linear_start", [rotation, centre, reduced, f],
                       [ca.vertcat(*_upper(projector), projector @ centre, d)])


def _linearization_function():
    """Per observation: upper A^T P A (6), A^T P b (3), |(U, V, W)|, v = computed - observed (2), W."""
    point, centre, rotation = ca.SX.sym("point", 3), ca.SX.sym("centre", 3), ca.SX.sym("rotation", 9)
    f, weight, observed, pp = ca.SX.sym("f"), ca.SX.sym("weight", 2), ca.SX.sym("observed", 2), ca.SX.sym("pp", 2)
    computed, uvw = collinearity_sx(point, centre, rotation_from_elements_sx(rotation), f, pp)
    a = ca.jacobian(computed, point)
    b = observed - computed
    weighted = ca.diag(weight) @ a
    return ca.Function(
        "intersection_linearization", [point, centre, rotation, f, weight, observed, pp],
        [ca.vertcat(*_upper(a.T @ weighted), weighted.T @ b, ca.norm_2(uvw), -b, uvw[2])],
    )


def linear_sums_generated(pi, n_points, m, c, xr, f):
    """:func:`linear_sums` from the symbolic ray equation (the core's generated code); same arguments and result."""
    (out,) = generated_function("intersection_linear_start", _linear_start_function)(m.T, c.T, xr.T, f)
    out = out[:, :, 0]
    sums = scatter_add(pi, out[:, :9], n_points)
    return np.ascontiguousarray(sums[:, :6].T), np.ascontiguousarray(sums[:, 6:9].T), np.ascontiguousarray(out[:, 9:12].T)


def linearize_generated(pi, xyz, m, c, f, w, xy, pp):
    """:func:`linearize` from the symbolic collinearity equations (the core's generated code); same arguments and result."""
    n_points = xyz.shape[1]
    (out,) = generated_function("intersection_linearization", _linearization_function)(
        xyz.T, c.T, m.T, f, w.T, xy.T, pp.T, rows=[pi, None, None, None, None, None, None])
    out = out[:, :, 0]
    behind = ~(out[:, 12] < 0.0)
    front = ~behind
    sums = scatter_add(pi[front], out[front, :10], n_points)
    return (behind, np.ascontiguousarray(sums[:, :6].T), np.ascontiguousarray(sums[:, 6:9].T),
            np.ascontiguousarray(sums[:, 9]), np.ascontiguousarray(out[:, 10:12].T))


def linear_sums(pi, n_points, m, c, xr, f):
    """Sums per point for the linear start.

    Parameters
    ----------
    pi : ndarray of int64, shape (n,)
    n_points : int
    m, c, xr, f : ndarray, shapes (9, n), (3, n), (2, n), (n,)
        Rotation elements m_ij (row-major), centred perspective centres (m), reduced image
        coordinates (x - x0, y - y0) and focal lengths (mm); C-contiguous float64.

    Returns
    -------
    tuple
        ``(n_lin, t_lin, d)``: upper entries (6, n_points) of sum (I - d d^T), sum (I - d d^T) C
        (3, n_points) in m, unit rays d (3, n).
    """
    kernel = _kernel("linear_sums")
    if kernel is None:
        return linear_sums_generated(pi, n_points, m, c, xr, f)
    n = len(pi)
    pi = np.ascontiguousarray(pi, dtype=np.int64)
    m, c, xr, f = (np.ascontiguousarray(a, dtype=np.float64) for a in (m, c, xr, f))
    n_lin = np.zeros((6, n_points))
    t_lin = np.zeros((3, n_points))
    d = np.empty((3, n))
    kernel(n, n_points, pi.ctypes.data, m.ctypes.data, c.ctypes.data, xr.ctypes.data, f.ctypes.data,
           n_lin.ctypes.data, t_lin.ctypes.data, d.ctypes.data, native.thread_count())
    return n_lin, t_lin, d


def linearize(pi, xyz, m, c, f, w, xy, pp):
    """Sums per point for one Gauss-Newton step.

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
    tuple
        ``(behind, normal, rhs, length, v)``: bool (n,) observations with W >= 0 (or nan; their
        sums are left out, the caller drops their points), upper entries (6, n_points) of
        A^T P A, A^T P b (3, n_points), summed ray lengths (n_points,) in m, v = computed -
        observed (2, n) in mm (undefined where ``behind``).
    """
    kernel = _kernel("linearize")
    if kernel is None:
        return linearize_generated(pi, xyz, m, c, f, w, xy, pp)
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
           length.ctypes.data, v.ctypes.data, behind.ctypes.data, native.thread_count())
    return behind.view(bool), normal, rhs, length, v
