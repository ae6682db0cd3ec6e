/* out[index[i]] += sign * A_i^T B_i for A (n, S1 = m, S2 = ka), B (n, m, S3 = kb), out (n_out, ka, kb).
   S1..S3 are compile-time constants (-D flags) so that the tiny products are unrolled.
   Threads split the output blocks (parallel.h): each block's terms are added in observation order.
   Returns 1 without writing anything when check is set and an index is out of range. */
#include "parallel.h"
typedef long long i64;

int gram_scatter(i64 n, const double* A, const double* B, const i64* index, i64 n_out, double* out, double sign,
                 int check, int threads) {
  if (check) for (i64 i = 0; i < n; ++i) if ((unsigned long long) index[i] >= (unsigned long long) n_out) return 1;
  i64 bounds[PB_MAX_THREADS + 1];
  const int T = pb_owner_bounds(index, n, n_out, pb_team_size(threads, n), bounds);
#pragma omp parallel num_threads(T) if (T > 1)
  PB_FOR_PARTS(part, T) {
    for (i64 i = 0; i < n; ++i) {
      if (!PB_OWNS(bounds, part, index[i])) continue;
      const double* a = A + i * S1 * S2;
      const double* b = B + i * S1 * S3;
      double* o = out + index[i] * S2 * S3;
      for (int p = 0; p < S2; ++p)
        for (int q = 0; q < S3; ++q) {
          double s = 0.0;
          for (int r = 0; r < S1; ++r) s += a[r * S2 + p] * b[r * S3 + q];
          o[p * S3 + q] += sign * s;
        }
    }
  }
  return 0;
}
