/* out[index[i]] += values[i] for values (n, w), out (n_out, w).
   Threads split the output rows (parallel.h): each row's terms are added in observation order.
   Returns 1 without writing anything when check is set and an index is out of range. */
#include "parallel.h"
typedef long long i64;

int scatter_rows(i64 n, i64 w, const i64* index, i64 n_out, const double* values, double* out, int check,
                 int threads) {
  if (check) for (i64 i = 0; i < n; ++i) if ((unsigned long long) index[i] >= (unsigned long long) n_out) return 1;
  i64 bounds[PB_MAX_THREADS + 1];
  const int T = pb_owner_bounds(index, n, n_out, pb_team_size(threads, n * w), bounds);
#pragma omp parallel num_threads(T) if (T > 1)
  PB_FOR_PARTS(part, T) {
    for (i64 i = 0; i < n; ++i) {
      if (!PB_OWNS(bounds, part, index[i])) continue;
      const double* v = values + i * w;
      double* o = out + index[i] * w;
      for (i64 j = 0; j < w; ++j) o[j] += v[j];
    }
  }
  return 0;
}
