/* Space intersection (frame.intersection_kernel): the linear start and one Gauss-Newton
   linearisation of frame.intersection.intersect_points in one pass over the observations each.
   Operations are written in numpy's order and built without fused multiply-add
   (-ffp-contract=off), and the sums run in observation order like np.bincount, so that both
   paths give the same numbers.  Threads split the points (parallel.h): each observation is
   handled by the part that owns its point, so every point's sums run in observation order. */
#include <math.h>
#include "parallel.h"
typedef long long i64;

static const int I[6] = {0, 1, 2, 0, 0, 1}, J[6] = {0, 1, 2, 1, 2, 2};

/* m (9, n), c (3, n), xr = (x - x0, y - y0) (2, n), f (n); n_lin (6, n_points), t_lin (3, n_points)
   accumulated (zeroed by the caller); d (3, n) receives the unit rays. */
void linear_sums(i64 n, i64 n_points, const i64* pi, const double* m, const double* c, const double* xr,
                 const double* f, double* n_lin, double* t_lin, double* d, int threads) {
  i64 bounds[PB_MAX_THREADS + 1];
  const int T = pb_owner_bounds(pi, n, n_points, pb_team_size(threads, n), bounds);
#pragma omp parallel num_threads(T) if (T > 1)
  PB_FOR_PARTS(part, T) for (i64 i = 0; i < n; ++i) {
    const i64 p = pi[i];
    if (!PB_OWNS(bounds, part, p)) continue;
    double r[3];
    for (int j = 0; j < 3; ++j) r[j] = m[j * n + i] * xr[i] + m[(3 + j) * n + i] * xr[n + i] - m[(6 + j) * n + i] * f[i];
    const double norm = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    for (int j = 0; j < 3; ++j) { r[j] = r[j] / norm; d[j * n + i] = r[j]; }
    const double dc = r[0] * c[i] + r[1] * c[n + i] + r[2] * c[2 * n + i];
    for (int k = 0; k < 6; ++k) {
      if (I[k] == J[k]) n_lin[k * n_points + p] += 1.0 - r[I[k]] * r[I[k]];
      else n_lin[k * n_points + p] += -(r[I[k]] * r[J[k]]);
    }
    for (int j = 0; j < 3; ++j) t_lin[j * n_points + p] += c[j * n + i] - r[j] * dc;
  }
}

/* Components are stored row-wise: m (9, n), c (3, n), w (2, n), xy (2, n), pp (2, n); xyz (3, n_points);
   normal (6, n_points), rhs (3, n_points), length (n_points) are accumulated (zeroed by the caller);
   v (2, n) receives computed - observed.  Returns the number of observations with W >= 0 (or nan),
   flagged in behind (n); the sums are then incomplete and the caller drops those points. */
i64 linearize(i64 n, i64 n_points, const i64* pi, const double* xyz, const double* m, const double* c,
              const double* f, const double* w, const double* xy, const double* pp,
              double* normal, double* rhs, double* length, double* v, unsigned char* behind, int threads) {
  i64 n_behind = 0;
  i64 bounds[PB_MAX_THREADS + 1];
  const int T = pb_owner_bounds(pi, n, n_points, pb_team_size(threads, n), bounds);
#pragma omp parallel num_threads(T) if (T > 1) reduction(+: n_behind)
  PB_FOR_PARTS(part, T) for (i64 i = 0; i < n; ++i) {
    const i64 p = pi[i];
    if (!PB_OWNS(bounds, part, p)) continue;
    double dx[3], r[3];
    for (int j = 0; j < 3; ++j) dx[j] = xyz[j * n_points + p] - c[j * n + i];
    for (int k = 0; k < 3; ++k)
      r[k] = m[(3 * k) * n + i] * dx[0] + m[(3 * k + 1) * n + i] * dx[1] + m[(3 * k + 2) * n + i] * dx[2];
    const double uu = r[0], vv = r[1], ww = r[2];
    if (!(ww < 0.0)) { behind[i] = 1; ++n_behind; continue; }
    behind[i] = 0;
    length[p] += sqrt(uu * uu + vv * vv + ww * ww);
    const double s = -f[i] / ww, ru = uu / ww, rv = vv / ww;
    const double bx = xy[i] - (pp[i] + s * uu), by = xy[n + i] - (pp[n + i] + s * vv);
    v[i] = -bx; v[n + i] = -by;
    double a0[3], a1[3], aw0[3], aw1[3];
    for (int j = 0; j < 3; ++j) {
      a0[j] = s * (m[j * n + i] - ru * m[(6 + j) * n + i]);
      a1[j] = s * (m[(3 + j) * n + i] - rv * m[(6 + j) * n + i]);
      aw0[j] = w[i] * a0[j];
      aw1[j] = w[n + i] * a1[j];
    }
    for (int k = 0; k < 6; ++k) normal[k * n_points + p] += aw0[I[k]] * a0[J[k]] + aw1[I[k]] * a1[J[k]];
    for (int j = 0; j < 3; ++j) rhs[j * n_points + p] += aw0[j] * bx + aw1[j] * by;
  }
  return n_behind;
}
