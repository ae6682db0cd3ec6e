/* out[i, r] += factor * A_i[r, :] Q_i B_i[r, :]^T for A (n, S1 = m, S2 = ka), B (n, m, S3 = kb), Q_i the
   (ka, kb) block at Q + base[i] with row stride ld: the per-observation quadratic forms diag(J Q J^T).
   Threads split the observations (each writes its own row of out).
   Returns 1 without writing anything when check is set and a block lies outside Q (n_q values). */
#include "parallel.h"
typedef long long i64;

int quadratic_rows(i64 n, const double* A, const double* B, const double* Q, i64 n_q, const i64* base, i64 ld,
                   double* out, double factor, int check, int threads) {
  if (check) for (i64 i = 0; i < n; ++i)
    if (base[i] < 0 || base[i] + (S2 - 1) * ld + S3 > n_q) return 1;
  const int T = pb_team_size(threads, n);
#pragma omp parallel for schedule(static) num_threads(T) if (T > 1)
  for (i64 i = 0; i < n; ++i) {
    const double* q = Q + base[i];
    for (int r = 0; r < S1; ++r) {
      const double* a = A + (i * S1 + r) * S2;
      const double* b = B + (i * S1 + r) * S3;
      double s = 0.0;
      for (int u = 0; u < S2; ++u) {
        double t = 0.0;
        for (int v = 0; v < S3; ++v) t += q[u * ld + v] * b[v];
        s += a[u] * t;
      }
      out[i * S1 + r] += factor * s;
    }
  }
  return 0;
}
