/* out[out_index[i]] += sign * A_i B[b_index[i]] (out[i] when out_index is NULL; with overwrite,
   out[i] = sign * A_i B[b_index[i]]) for A (n, S1 = p, S2 = q), or A_i^T with S4 = 1 and A (n, q, p),
   B (n_b, q, S3 = r), out (n_out, p, r).
   Threads split the output blocks (parallel.h): each block's terms are added in observation order.
   Returns 1 without writing anything when check is set and an index is out of range. */
#include "parallel.h"
typedef long long i64;

static void product(i64 i, const double* A, const double* B, const i64* b_index, double* o, double sign,
                    int overwrite) {
  const double* a = A + i * S1 * S2;
  const double* b = B + b_index[i] * S2 * S3;
  for (int u = 0; u < S1; ++u)
    for (int v = 0; v < S3; ++v) {
      double s = 0.0;
      for (int k = 0; k < S2; ++k) s += (S4 ? a[k * S1 + u] : a[u * S2 + k]) * b[k * S3 + v];
      o[u * S3 + v] = (overwrite ? 0.0 : o[u * S3 + v]) + sign * s;
    }
}

int matmul_gather_scatter(i64 n, const double* A, const double* B, const i64* b_index, i64 n_b,
                          const i64* out_index, i64 n_out, double* out, double sign, int check, int overwrite,
                          int threads) {
  typedef unsigned long long u64;
  if (check) for (i64 i = 0; i < n; ++i)
    if ((u64) b_index[i] >= (u64) n_b || (u64) (out_index ? out_index[i] : i) >= (u64) n_out) return 1;
  if (!out_index) {  /* one output block per observation */
    const int T = pb_team_size(threads, n);
#pragma omp parallel for schedule(static) num_threads(T) if (T > 1)
    for (i64 i = 0; i < n; ++i) product(i, A, B, b_index, out + i * S1 * S3, sign, overwrite);
    return 0;
  }
  i64 bounds[PB_MAX_THREADS + 1];
  const int T = pb_owner_bounds(out_index, n, n_out, pb_team_size(threads, n), bounds);
#pragma omp parallel num_threads(T) if (T > 1)
  PB_FOR_PARTS(part, T) {
    for (i64 i = 0; i < n; ++i)
      if (PB_OWNS(bounds, part, out_index[i])) product(i, A, B, b_index, out + out_index[i] * S1 * S3, sign, overwrite);
  }
  return 0;
}
