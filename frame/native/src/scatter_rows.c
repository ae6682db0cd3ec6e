/* out[index[i]] += values[i] for values (n, w), out (n_out, w).
   Returns 1 without writing anything when check is set and an index is out of range. */
typedef long long i64;

int scatter_rows(i64 n, i64 w, const i64* index, i64 n_out, const double* values, double* out, int check) {
  if (check) for (i64 i = 0; i < n; ++i) if ((unsigned long long) index[i] >= (unsigned long long) n_out) return 1;
  for (i64 i = 0; i < n; ++i) {
    const double* v = values + i * w;
    double* o = out + index[i] * w;
    for (i64 j = 0; j < w; ++j) o[j] += v[j];
  }
  return 0;
}
