/* out[out_index[i]] += sign * A_i B[b_index[i]] (out[i] when out_index is NULL; with overwrite,
   out[i] = sign * A_i B[b_index[i]]) for A (n, S1 = p, S2 = q), or A_i^T with S4 = 1 and A (n, q, p),
   B (n_b, q, S3 = r), out (n_out, p, r).
   Returns 1 without writing anything when check is set and an index is out of range. */
typedef long long i64;

int matmul_gather_scatter(i64 n, const double* A, const double* B, const i64* b_index, i64 n_b,
                          const i64* out_index, i64 n_out, double* out, double sign, int check, int overwrite) {
  typedef unsigned long long u64;
  if (check) for (i64 i = 0; i < n; ++i)
    if ((u64) b_index[i] >= (u64) n_b || (u64) (out_index ? out_index[i] : i) >= (u64) n_out) return 1;
  for (i64 i = 0; i < n; ++i) {
    const double* a = A + i * S1 * S2;
    const double* b = B + b_index[i] * S2 * S3;
    double* o = out + (out_index ? out_index[i] : i) * S1 * S3;
    for (int u = 0; u < S1; ++u)
      for (int v = 0; v < S3; ++v) {
        double s = 0.0;
        for (int k = 0; k < S2; ++k) s += (S4 ? a[k * S1 + u] : a[u * S2 + k]) * b[k * S3 + v];
        o[u * S3 + v] = (overwrite ? 0.0 : o[u * S3 + v]) + sign * s;
      }
  }
  return 0;
}
