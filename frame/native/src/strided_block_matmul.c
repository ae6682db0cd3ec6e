/* out[out_index[p]] += sign * Q_p Y[y_index[p]] for Q_p the (S1, S2) block at Q + base[p] with row stride
   ld, Y (n_y, S2, S3), out (n_out, S1, S3): the reduced-point cofactors over point incidences.
   Threads split the output blocks (parallel.h): each block's terms are added in incidence order.
   Returns 1 without writing anything when check is set and an index or block is out of range. */
#include "parallel.h"
typedef long long i64;

int strided_block_matmul(i64 n, const double* Q, i64 n_q, const i64* base, i64 ld, const double* Y, i64 n_y,
                         const i64* y_index, double* out, i64 n_out, const i64* out_index, double sign, int check,
                         int threads) {
  typedef unsigned long long u64;
  if (check) for (i64 p = 0; p < n; ++p)
    if (base[p] < 0 || base[p] + (S1 - 1) * ld + S2 > n_q || (u64) y_index[p] >= (u64) n_y
        || (u64) out_index[p] >= (u64) n_out) return 1;
  i64 bounds[PB_MAX_THREADS + 1];
  const int T = pb_owner_bounds(out_index, n, n_out, pb_team_size(threads, n), bounds);
#pragma omp parallel num_threads(T) if (T > 1)
  PB_FOR_PARTS(part, T) {
    for (i64 p = 0; p < n; ++p) {
      if (!PB_OWNS(bounds, part, out_index[p])) continue;
      const double* q = Q + base[p];
      const double* y = Y + y_index[p] * S2 * S3;
      double* o = out + out_index[p] * S1 * S3;
      for (int u = 0; u < S1; ++u)
        for (int v = 0; v < S3; ++v) {
          double s = 0.0;
          for (int k = 0; k < S2; ++k) s += q[u * ld + k] * y[k * S3 + v];
          o[u * S3 + v] += sign * s;
        }
    }
  }
  return 0;
}
