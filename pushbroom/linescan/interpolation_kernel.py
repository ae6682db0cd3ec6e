"""Compiled form of :meth:`.interpolation.SampledTrajectory.pose`: one pass per time.

For each t: the window start by binary search (numpy's ``searchsorted(side="right")``), the
Lagrange weights from prefix and suffix products, the weighted sums of the window's positions and
relative rotation vectors, Rodrigues' formula (:func:`frame.rotation.rotation_from_rotvec`, its
series below t^2 = 1e-8) and the product with the window's first rotation, written as
:mod:`.interpolation` writes them; numpy's vectorised form makes a dozen passes over (n, 4, 3)
and (n, 3, 3) temporaries for the same numbers.  The sums of 4 products may round differently
from numpy's einsum and matmul (a few 1e-16, relative).
"""

from __future__ import annotations

import numpy as np

from frame.native import I64, INT, PTR, load_kernel

__all__ = ["MAX_DEGREE", "interpolate_pose"]

MAX_DEGREE = 15

_SOURCE = r"""
#include <math.h>
typedef long long i64;

void pose(i64 n, const double* t, i64 n_samples, const double* times, const double* positions,
          const double* relative, const double* rotations, const double* inverse, int degree,
          double* out_position, double* out_rotation) {
  const int m = degree + 1;
  for (i64 i = 0; i < n; ++i) {
    const double ti = t[i];
    i64 k;
    if (ti != ti) {
      k = n_samples;
    } else {
      i64 lo = 0, hi = n_samples;
      while (lo < hi) { i64 mid = lo + (hi - lo) / 2; if (times[mid] <= ti) lo = mid + 1; else hi = mid; }
      k = lo;
    }
    i64 interval = k - 1;
    if (interval < 0) interval = 0;
    if (interval > n_samples - 2) interval = n_samples - 2;
    i64 s = interval - (degree - 1) / 2;
    if (s < 0) s = 0;
    if (s > n_samples - degree - 1) s = n_samples - degree - 1;
    double diff[16], prefix[16], suffix[16], w[16];
    for (int j = 0; j < m; ++j) diff[j] = ti - times[s + j];
    prefix[0] = 1.0;
    for (int j = 0; j < degree; ++j) prefix[j + 1] = prefix[j] * diff[j];
    suffix[degree] = 1.0;
    for (int j = degree; j > 0; --j) suffix[j - 1] = suffix[j] * diff[j];
    const double* inv = inverse + s * m;
    for (int j = 0; j < m; ++j) w[j] = prefix[j] * suffix[j] * inv[j];
    const double* rel = relative + s * m * 3;
    double p[3], r[3];
    for (int c = 0; c < 3; ++c) {
      double sp = 0.0, sr = 0.0;
      for (int j = 0; j < m; ++j) { sp += w[j] * positions[(s + j) * 3 + c]; sr += w[j] * rel[j * 3 + c]; }
      p[c] = sp; r[c] = sr;
    }
    double t2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    double a, b;
    if (t2 < 1e-8) {
      a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0;
      b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0;
    } else {
      double tt = sqrt(t2);
      a = sin(tt) / tt;
      b = (1.0 - cos(tt)) / (tt * tt);
    }
    const double x = r[0], y = r[1], z = r[2];
    double e[9];
    double diagonal = 1.0 - b * t2;
    e[0] = diagonal + b * x * x; e[4] = diagonal + b * y * y; e[8] = diagonal + b * z * z;
    double bxy = b * x * y, bxz = b * x * z, byz = b * y * z, ax = a * x, ay = a * y, az = a * z;
    e[1] = bxy - az; e[3] = bxy + az; e[2] = bxz + ay; e[6] = bxz - ay; e[5] = byz - ax; e[7] = byz + ax;
    const double* base = rotations + s * 9;
    double* o = out_rotation + i * 9;
    for (int u = 0; u < 3; ++u)
      for (int v = 0; v < 3; ++v)
        o[u * 3 + v] = e[u * 3] * base[v] + e[u * 3 + 1] * base[3 + v] + e[u * 3 + 2] * base[6 + v];
    out_position[i * 3] = p[0]; out_position[i * 3 + 1] = p[1]; out_position[i * 3 + 2] = p[2];
  }
}
"""

_ARGTYPES = [I64, PTR, I64, PTR, PTR, PTR, PTR, PTR, INT, PTR, PTR]


def interpolate_pose(times_s, positions_m, relative_rotvec, rotations, inverse_denominators, degree, t):
    """Positions (n, 3) and rotations (n, 3, 3) at times t (n,), or None without the compiled kernel.

    Arrays as held by :class:`.interpolation.SampledTrajectory` (C-contiguous float64): sample
    times (s,), positions (s, 3), relative rotation vectors (s - degree, degree + 1, 3), rotations
    (s, 3, 3) and inverse Lagrange denominators (s - degree, degree + 1).
    """
    if degree > MAX_DEGREE or degree < 1:
        return None
    kernel = load_kernel(_SOURCE, "linescan_interpolate_pose", "pose", _ARGTYPES)
    if kernel is None:
        return None
    # Contiguous float64 for the C loop (no copy for the arrays SampledTrajectory holds).
    times_s, positions_m, relative_rotvec, rotations, inverse_denominators, t = (
        np.ascontiguousarray(a, dtype=np.float64)
        for a in (times_s, positions_m, relative_rotvec, rotations, inverse_denominators, t))
    n = len(t)
    position = np.empty((n, 3))
    rotation = np.empty((n, 3, 3))
    kernel(n, t.ctypes.data, len(times_s), times_s.ctypes.data, positions_m.ctypes.data,
           relative_rotvec.ctypes.data, rotations.ctypes.data, inverse_denominators.ctypes.data, int(degree),
           position.ctypes.data, rotation.ctypes.data)
    return position, rotation
