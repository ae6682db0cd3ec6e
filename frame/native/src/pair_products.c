/* out[slot[p]] -= Y[ia[p]] W[ib[p]]^T for Y (n_y, S1 = ka, S3 = d), W (n_w, S2 = kb, d),
   out (n_out, ka, kb): the Schur term of the reduced normal equations.
   Threads split the output blocks (parallel.h): each block's terms are added in pair order.
   Returns 1 without writing anything when check is set and an index is out of range. */
#include "parallel.h"
typedef long long i64;

int pair_products(i64 n, const i64* ia, i64 n_y, const i64* ib, i64 n_w, const i64* slot, i64 n_out,
                  const double* Y, const double* W, double* out, int check, int threads) {
  typedef unsigned long long u64;
  if (check) for (i64 p = 0; p < n; ++p)
    if ((u64) ia[p] >= (u64) n_y || (u64) ib[p] >= (u64) n_w || (u64) slot[p] >= (u64) n_out) return 1;
  i64 bounds[PB_MAX_THREADS + 1];
  const int T = pb_owner_bounds(slot, n, n_out, pb_team_size(threads, n), bounds);
#pragma omp parallel num_threads(T) if (T > 1)
  PB_FOR_PARTS(part, T) {
    for (i64 p = 0; p < n; ++p) {
      if (!PB_OWNS(bounds, part, slot[p])) continue;
      const double* y = Y + ia[p] * S1 * S3;
      const double* w = W + ib[p] * S2 * S3;
      double* o = out + slot[p] * S1 * S2;
      for (int u = 0; u < S1; ++u)
        for (int v = 0; v < S2; ++v) {
          double s = 0.0;
          for (int k = 0; k < S3; ++k) s += y[u * S3 + k] * w[v * S3 + k];
          o[u * S2 + v] -= s;
        }
    }
  }
  return 0;
}
