/* J_i[r, c] *= row_scale[i, r] * column_scale[index[i], c] in place for J (n, S1 = m, S2 = k); either
   scale may be NULL (then 1): the whitening of a Jacobian and the zeroing of fixed columns in one pass.
   Threads split the observations (each scales its own block).
   Returns 1 without writing anything when check is set and an index is out of range. */
#include "parallel.h"
typedef long long i64;

int scale_rows_columns(i64 n, double* J, const double* row_scale, const i64* index, i64 n_blocks,
                       const double* column_scale, int check, int threads) {
  if (check && column_scale)
    for (i64 i = 0; i < n; ++i) if ((unsigned long long) index[i] >= (unsigned long long) n_blocks) return 1;
  const int T = pb_team_size(threads, n);
#pragma omp parallel for schedule(static) num_threads(T) if (T > 1)
  for (i64 i = 0; i < n; ++i) {
    double* j = J + i * S1 * S2;
    const double* c = column_scale ? column_scale + index[i] * S2 : 0;
    for (int r = 0; r < S1; ++r) {
      const double s = row_scale ? row_scale[i * S1 + r] : 1.0;
      for (int q = 0; q < S2; ++q) j[r * S2 + q] *= c ? s * c[q] : s;
    }
  }
  return 0;
}
