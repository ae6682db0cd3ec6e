/* Batch loop appended to the C that CasADi generates for one Function (frame.adjustment.codegen):
   evaluates it for n observations and stores every output row-major, so that each output is one
   C-ordered (n, rows, cols) array.  Defined on the command line:
     BATCH_FUNCTION   the generated function's name (its work-size query is BATCH_FUNCTION_work)
     BATCH_N_IN, BATCH_N_OUT   numbers of inputs and outputs
     BATCH_OUT_ROWS, BATCH_OUT_COLS   comma-separated rows and columns of every output
   The entry point is BATCH_FUNCTION_batch.  Threads split the observations (parallel.h), each
   with its own work arrays: every observation's numbers are those of the one-thread loop. */
#include <stdlib.h>
#include "parallel.h"

#define BATCH_CAT_(a, b) a##b
#define BATCH_CAT(a, b) BATCH_CAT_(a, b)

/* Rows and columns of every output: CasADi writes each column-major into a scratch buffer, the
   loop stores it row-major. */
static const long long batch_out_rows[] = {BATCH_OUT_ROWS};
static const long long batch_out_cols[] = {BATCH_OUT_COLS};

CASADI_SYMBOL_EXPORT int BATCH_CAT(BATCH_FUNCTION, _batch)(long long n, const double** inputs,
                                                           const long long* in_sizes, const long long** rows,
                                                           double** outputs, const long long* out_sizes,
                                                           int threads) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  if (BATCH_CAT(BATCH_FUNCTION, _work)(&sz_arg, &sz_res, &sz_iw, &sz_w)) return 1;
  long long total = 0;
  for (int j = 0; j < BATCH_N_OUT; ++j) total += out_sizes[j];
  int status = 0;
  const int T = pb_team_size(threads, n);
#pragma omp parallel num_threads(T) if (T > 1) reduction(max: status)
  {
    int failed = 0;  /* this thread's status (the private copy of a max reduction starts below 0) */
    const casadi_real** arg = (const casadi_real**) malloc(sizeof(casadi_real*) * (sz_arg + 1));
    casadi_real** res = (casadi_real**) malloc(sizeof(casadi_real*) * (sz_res + 1));
    casadi_int* iw = (casadi_int*) malloc(sizeof(casadi_int) * (sz_iw + 1));
    casadi_real* w = (casadi_real*) malloc(sizeof(casadi_real) * (sz_w + 1));
    casadi_real* scratch = (casadi_real*) malloc(sizeof(casadi_real) * (total + 1));
    if (!arg || !res || !iw || !w || !scratch) failed = 3;
    else
      for (int j = 0, offset = 0; j < BATCH_N_OUT; offset += out_sizes[j], ++j) res[j] = scratch + offset;
#pragma omp for schedule(static)
    for (long long k = 0; k < n; ++k) {
      if (failed) continue;  /* after a failure: the rest is skipped (a loop of OpenMP cannot break) */
      /* rows[i]: the row of input i for observation k (a gather), or NULL for row k */
      for (int i = 0; i < BATCH_N_IN; ++i) arg[i] = inputs[i] + (rows[i] ? rows[i][k] : k) * in_sizes[i];
      if (BATCH_FUNCTION(arg, res, iw, w, 0)) { failed = 2; continue; }
      for (int j = 0; j < BATCH_N_OUT; ++j) {
        const long long n_rows = batch_out_rows[j], cols = batch_out_cols[j];
        double* out = outputs[j] + k * out_sizes[j];
        for (long long r = 0; r < n_rows; ++r)
          for (long long c = 0; c < cols; ++c) out[r * cols + c] = res[j][c * n_rows + r];
      }
    }
    free(arg); free(res); free(iw); free(w); free(scratch);
    status = failed;
  }
  return status;
}
