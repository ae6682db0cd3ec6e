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
   Threads split the blocks of every output array (parallel.h): part p adds an observation's
   terms to the blocks of its ranges only, so each block receives its terms in observation order.
   Returns 1 without writing anything when an index is out of range. */
#include "parallel.h"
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
                           double* V, double* BE, const i64** incidence, double** W, int threads) {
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
  /* the output arrays in the order of limit: nodes, slots, points, incidences */
  enum { n_outputs = n_inputs + n_pairs + (GROUP_POINT_DIM ? 1 + n_inputs : 0) };
  const i64* owner[n_outputs > 0 ? n_outputs : 1];
  {
    int o = 0;
#define INPUT(a, k) owner[o++] = node[a];
    GROUP_INPUTS
#undef INPUT
#define PAIR(q, a, b, ka, kb) owner[o++] = slot[q];
    GROUP_PAIRS
#undef PAIR
#if GROUP_POINT_DIM
    owner[o++] = point;
#define INPUT(a, k) owner[o++] = incidence[a];
    GROUP_INPUTS
#undef INPUT
#endif
    (void) o;
  }
  const int T = pb_team_size(threads, n);
  i64 bounds[n_outputs > 0 ? n_outputs : 1][PB_MAX_THREADS + 1];
  for (int o = 0; o < n_outputs; ++o) pb_owner_bounds(owner[o], n, limit[o], T, bounds[o]);
#pragma omp parallel num_threads(T) if (T > 1)
  PB_FOR_PARTS(part, T) {
    for (i64 i = 0; i < n; ++i) {
      const double* r = R + i * GROUP_M;
      int array = 0;
#define INPUT(a, k) const double* j##a = J[a] + i * (GROUP_M * (k));
      GROUP_INPUTS
#undef INPUT
      (void) r;
#define OWNED (PB_OWNS(bounds[array], part, owner[array][i]))
#define INPUT(a, k) if (OWNED) GRAM(j##a, k, r, 1, B[a] + node[a][i] * (k), -=) ++array;
      GROUP_INPUTS
#undef INPUT
#define PAIR(q, a, b, ka, kb) if (OWNED) GRAM(j##a, ka, j##b, kb, U[q] + slot[q][i] * ((ka) * (kb)), +=) ++array;
      GROUP_PAIRS
#undef PAIR
#if GROUP_POINT_DIM
      const double* je = JE + i * (GROUP_M * GROUP_POINT_DIM);
      if (OWNED) {
        GRAM(je, GROUP_POINT_DIM, je, GROUP_POINT_DIM, V + point[i] * (GROUP_POINT_DIM * GROUP_POINT_DIM), +=)
        GRAM(je, GROUP_POINT_DIM, r, 1, BE + point[i] * GROUP_POINT_DIM, -=)
      }
      ++array;
#define INPUT(a, k) if (OWNED) GRAM(j##a, k, je, GROUP_POINT_DIM, W[a] + incidence[a][i] * ((k) * GROUP_POINT_DIM), +=) ++array;
      GROUP_INPUTS
#undef INPUT
#endif
#undef OWNED
      (void) array;
    }
  }
  return 0;
}
