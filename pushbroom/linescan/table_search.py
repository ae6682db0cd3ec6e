"""Phase 1 of ``project``: the bracketed search for the scan-line time on the pose table.

For every point with a sign change of g(t) = x(t) - x_line over the trajectory's span, with the
pose (X_c, M) linear between the table's nodes (:class:`.projection._PoseTable`):

    t_0 = a - g(a) (b - a) / (g(b) - g(a))                      (regula falsi start)
    t_{k+1} = t_k - g(t_k) / g'(t_k)   (bisection of [a, b] where this leaves the bracket),

the bracket [a, b] updated with the sign of g(t_k), until |t_{k+1} - t_k| <= tol (a Newton step),
g = 0 or b - a <= tol.  Returns the time t_{k+1}, g'(t_k) and dy/dt(t_k) (y the across-track
image coordinate), nan for a point that did not finish in ``max_iterations``.

Two implementations of the same arithmetic: a C loop per point (one pass over the points, the
table stays in cache; compiled once with :func:`frame.adjustment.kernels.compile_library` and
without floating-point contraction, so it rounds like numpy operation for operation) and the
numpy form over the points still iterating (no compiler, or ``PUSHBROOM_NO_CODEGEN`` set).
"""

from __future__ import annotations

import numpy as np

from frame.native import DBL, I64, INT, PTR, failure, load_kernel

__all__ = ["compiled_available", "table_search", "table_search_numpy"]

# The formulas of _PoseTable.evaluate and of LineSensor.line_target, written in the same order of
# operations (numpy evaluates a + b + c as (a + b) + c).  ``k`` holds the 11 target constants.
_SOURCE = r"""
#include <math.h>
typedef long long i64;

static double nan_min(double a, double b) { if (a != a) return a; if (b != b) return b; return a < b ? a : b; }
static double nan_max(double a, double b) { if (a != a) return a; if (b != b) return b; return a > b ? a : b; }
static double sign(double a) { if (a != a) return a; return (a > 0) - (a < 0); }

static double bend(const double* k, double eta) {
  double u = eta * k[3];
  double u2 = u * u;
  return k[4] * u2 + k[5] + u * (k[6] * u2 + k[7]);
}

static double target(const double* k, double y) {
  double base = y - k[1];
  double eta = base * k[2];
  double along = bend(k, eta);
  if (k[9] != 0.0) {
    eta = (base - k[9] * along) * k[2];
    along = bend(k, eta);
  }
  return k[0] + k[8] * along - k[10] * eta;
}

/* columns, rates: (12, n_nodes - 1) row-major; xyz (n, 3); a_g, b_g (n,); out start, slope,
   slope_y (n,), nan where not finished. */
void search(i64 n, const double* xyz, const double* a_g0, const double* b_g0,
            const double* columns, const double* rates, i64 n_intervals, double t0, double step,
            double t_lo, double t_hi, double f, double x0, double y0, double x_line,
            int calibrated, const double* k, double tol, int max_iterations,
            double* start, double* slope, double* slope_y) {
  for (i64 i = 0; i < n; ++i) {
    const double X = xyz[3 * i], Y = xyz[3 * i + 1], Z = xyz[3 * i + 2];
    double a_t = t_lo, b_t = t_hi, a_g = a_g0[i], b_g = b_g0[i];
    double cur_t = a_t - a_g * (b_t - a_t) / (b_g != a_g ? b_g - a_g : 1.0);
    start[i] = NAN; slope[i] = NAN; slope_y[i] = NAN;
    for (int it = 0; it < max_iterations; ++it) {
      double u = (cur_t - t0) / step;
      i64 j = (u == u && u > -9.0e18 && u < 9.0e18) ? (i64) u : 0;
      if (j < 0) j = 0;
      if (j > n_intervals - 1) j = n_intervals - 1;
      double step_back = (u - (double) j) * step;
      double p[12], r[12];
      for (int c = 0; c < 12; ++c) {
        r[c] = rates[c * n_intervals + j];
        p[c] = columns[c * n_intervals + j] + step_back * r[c];
      }
      double v0 = X - p[0], v1 = Y - p[1], v2 = Z - p[2];
      double uu = p[3] * v0 + p[4] * v1 + p[5] * v2;
      double ww = p[9] * v0 + p[10] * v1 + p[11] * v2;
      double du = r[3] * v0 + r[4] * v1 + r[5] * v2 - (p[3] * r[0] + p[4] * r[1] + p[5] * r[2]);
      double dw = r[9] * v0 + r[10] * v1 + r[11] * v2 - (p[9] * r[0] + p[10] * r[1] + p[11] * r[2]);
      double inv_w = 1.0 / ww;
      double vv = p[6] * v0 + p[7] * v1 + p[8] * v2;
      double xl = calibrated ? target(k, y0 - f * vv * inv_w) : x_line;
      double g = x0 - f * uu * inv_w - xl;
      double dg = -f * (du * ww - uu * dw) * inv_w * inv_w;
      double dvv = r[6] * v0 + r[7] * v1 + r[8] * v2 - (p[6] * r[0] + p[7] * r[1] + p[8] * r[2]);
      double dy = -f * (dvv * ww - vv * dw) * inv_w * inv_w;
      if (sign(g) == sign(a_g)) { a_t = cur_t; a_g = g; } else { b_t = cur_t; }
      double newton = cur_t - g / (dg != 0 ? dg : NAN);
      double lo = nan_min(a_t, b_t), hi = nan_max(a_t, b_t);
      int bad = !isfinite(newton) || newton < lo || newton > hi;
      double new_t = g == 0 ? cur_t : (bad ? 0.5 * (a_t + b_t) : newton);
      if ((fabs(new_t - cur_t) <= tol && !bad) || g == 0 || hi - lo <= tol) {
        start[i] = new_t; slope[i] = dg; slope_y[i] = dy;
        break;
      }
      cur_t = new_t;
    }
  }
}
"""

_STEM = "linescan_table_search"
_ARGTYPES = [I64, PTR, PTR, PTR, PTR, PTR, I64, DBL, DBL, DBL, DBL, DBL, DBL, DBL, DBL, INT, PTR, DBL, INT,
             PTR, PTR, PTR]


def _kernel():
    return load_kernel(_SOURCE, _STEM, "search", _ARGTYPES)


def compiled_available() -> bool:
    """True when the compiled search can be used (a compiler, and codegen not disabled)."""
    return _kernel() is not None


def table_search(table, xyz, a_g, b_g, f, x0, y0, x_line, target, target_constants, tol, max_iterations,
                 compiled: bool | None = None):
    """Phase-1 times, slopes dg/dt and dy/dt (each (n,), nan where unfinished) of points ``xyz`` (n, 3).

    ``a_g``, ``b_g``: g at the span's first and last node (opposite signs); ``target`` the
    calibrated line's y -> x_line (or None) and ``target_constants`` its constants for the compiled
    form.  ``compiled``: None uses the C loop when it is available, True requires it, False
    forces the numpy form.
    """
    kernel = _kernel() if compiled is not False else None
    if compiled and kernel is None:
        raise RuntimeError(f"project: the compiled table search is not available ({failure(_STEM)})")
    if kernel is None:
        return table_search_numpy(table, xyz, a_g, b_g, f, x0, y0, x_line, target, tol, max_iterations)
    n = len(xyz)
    xyz = np.ascontiguousarray(xyz, dtype=np.float64)
    a_g = np.ascontiguousarray(a_g, dtype=np.float64)
    b_g = np.ascontiguousarray(b_g, dtype=np.float64)
    start, slope, slope_y = np.empty(n), np.empty(n), np.empty(n)
    constants = np.ascontiguousarray(target_constants if target_constants is not None else np.zeros(11),
                                     dtype=np.float64)
    kernel(n, xyz.ctypes.data, a_g.ctypes.data, b_g.ctypes.data, table.column_block.ctypes.data,
           table.rate_block.ctypes.data, table.n, table.t0, table.step, table.t_lo, table.t_hi,
           float(f), float(x0), float(y0), float(x_line), int(target_constants is not None),
           constants.ctypes.data, float(tol), int(max_iterations),
           start.ctypes.data, slope.ctypes.data, slope_y.ctypes.data)
    return start, slope, slope_y


def table_search_numpy(table, xyz, a_g, b_g, f, x0, y0, x_line, target, tol, max_iterations):
    """The numpy form of :func:`table_search`, vectorised over the points still iterating."""
    n = len(xyz)
    active = np.arange(n)
    a_t, b_t = np.full(n, table.t_lo), np.full(n, table.t_hi)
    a_g = np.array(a_g, dtype=float)
    cur_t = a_t - a_g * (b_t - a_t) / np.where(b_g != a_g, b_g - a_g, 1.0)
    start = np.full(n, np.nan)
    slope = np.full(n, np.nan)
    slope_y = np.full(n, np.nan)
    for _ in range(max_iterations):
        if len(active) == 0:
            break
        cur_g, cur_dg, _, cur_dy = table.evaluate(cur_t, xyz[active], f, x0, x_line, True, y0, target)
        left = np.sign(cur_g) == np.sign(a_g)
        a_t, a_g = np.where(left, cur_t, a_t), np.where(left, cur_g, a_g)
        b_t = np.where(left, b_t, cur_t)
        newton = cur_t - cur_g / np.where(cur_dg != 0, cur_dg, np.nan)
        lo, hi = np.minimum(a_t, b_t), np.maximum(a_t, b_t)
        bad = ~np.isfinite(newton) | (newton < lo) | (newton > hi)
        new_t = np.where(cur_g == 0, cur_t, np.where(bad, 0.5 * (a_t + b_t), newton))
        done = ((np.abs(new_t - cur_t) <= tol) & ~bad) | (cur_g == 0) | (hi - lo <= tol)
        start[active[done]] = new_t[done]
        slope[active[done]] = cur_dg[done]
        slope_y[active[done]] = cur_dy[done]
        keep = ~done
        active, cur_t = active[keep], new_t[keep]
        a_t, a_g, b_t = a_t[keep], a_g[keep], b_t[keep]
    return start, slope, slope_y
