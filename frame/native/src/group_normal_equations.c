/* The normal-equation blocks of one residual group in one pass over its observations
   (frame.adjustment.kernels.group_normal_equations).  For observation i, with the whitened
   residual r_i (GROUP_M,), the tangent Jacobians J_a,i (GROUP_M, k_a) of the reduced inputs and
   J_e,i (GROUP_M, d) of the eliminated point:

     U_q[slot_q[i]]      += J_a,i^T J_b,i     for every pair q = (a, b)
     B_a[node_a[i]]      -= J_a,i^T r_i       for every reduced input a
     V[point[i]]         += J_e,i^T J_e,i,    BE[point[i]] -= J_e,i^T r_i
     W_a[incidence_a[i]] += J_a,i^T J_e,i

   The layout is compile-time (-D flags), as lists of macro calls, so that every block product
   has literal bounds and is unrolled:
     GROUP_M          rows of the residual
     GROUP_INPUTS     INPUT(a, k_a) for every reduced input
     GROUP_PAIRS      PAIR(q, a, b, k_a, k_b) for every pair of inputs
     GROUP_POINT_DIM  d, or 0 without an eliminated point
   limit: n_nodes per input, n_slots per pair, then n_points and n_incidences per input.
   Returns 1 without writing anything when an index is out of range. */
typedef long long i64;
typedef unsigned long long u64;

/* o[p, q] (op)= sum_t x[t, p] y[t, q] for x (GROUP_M, kx), y (GROUP_M, ky) */
#define GRAM(x, kx, y, ky, target, op)                                             \
  {                                                                                \
    double* o = (target);                                                          \
    for (int p = 0; p < (kx); ++p)                                                 \
      for (int q = 0; q < (ky); ++q) {                                             \
        double s = 0.0;                                                            \
        for (int t = 0; t < GROUP_M; ++t) s += (x)[t * (kx) + p] * (y)[t * (ky) + q]; \
        o[p * (ky) + q] op s;                                                      \
      }                                                                            \
  }

int group_normal_equations(i64 n, const double* R, const double** J, const i64** node, double** B,
                           const i64** slot, double** U, const i64* limit, const double* JE, const i64* point,
                           double* V, double* BE, const i64** incidence, double** W) {
  enum { n_inputs = 0
#define INPUT(a, k) + 1
    GROUP_INPUTS
#undef INPUT
  };
  enum { n_pairs = 0
#define PAIR(q, a, b, ka, kb) + 1
    GROUP_PAIRS
#undef PAIR
  };
  (void) n_pairs;
  for (i64 i = 0; i < n; ++i) {
    if (0
#define INPUT(a, k) || (u64) node[a][i] >= (u64) limit[a]
        GROUP_INPUTS
#undef INPUT
#define PAIR(q, a, b, ka, kb) || (u64) slot[q][i] >= (u64) limit[n_inputs + q]
        GROUP_PAIRS
#undef PAIR
#if GROUP_POINT_DIM
        || (u64) point[i] >= (u64) limit[n_inputs + n_pairs]
#define INPUT(a, k) || (u64) incidence[a][i] >= (u64) limit[n_inputs + n_pairs + 1 + a]
        GROUP_INPUTS
#undef INPUT
#endif
        ) return 1;
  }
  for (i64 i = 0; i < n; ++i) {
    const double* r = R + i * GROUP_M;
#define INPUT(a, k) const double* j##a = J[a] + i * (GROUP_M * (k));
    GROUP_INPUTS
#undef INPUT
#define PAIR(q, a, b, ka, kb) GRAM(j##a, ka, j##b, kb, U[q] + slot[q][i] * ((ka) * (kb)), +=)
    GROUP_PAIRS
#undef PAIR
#define INPUT(a, k) GRAM(j##a, k, r, 1, B[a] + node[a][i] * (k), -=)
    GROUP_INPUTS
#undef INPUT
#if GROUP_POINT_DIM
    const double* je = JE + i * (GROUP_M * GROUP_POINT_DIM);
    GRAM(je, GROUP_POINT_DIM, je, GROUP_POINT_DIM, V + point[i] * (GROUP_POINT_DIM * GROUP_POINT_DIM), +=)
    GRAM(je, GROUP_POINT_DIM, r, 1, BE + point[i] * GROUP_POINT_DIM, -=)
#define INPUT(a, k) GRAM(j##a, k, je, GROUP_POINT_DIM, W[a] + incidence[a][i] * ((k) * GROUP_POINT_DIM), +=)
    GROUP_INPUTS
#undef INPUT
#endif
  }
  return 0;
}
