/* Threads of the kernels (frame.native.threads, PUSHBROOM_THREADS), with results that do not
   depend on their number: no floating-point sum is ever split between threads.

   - Kernels whose every output belongs to one observation split the observations into
     contiguous ranges (PB_PARALLEL_FOR).
   - Kernels that add many observations into one output block (out[index[i]] += ...) split the
     OUTPUT blocks into T contiguous ranges, each holding about n / T of the n indices
     (pb_owner_bounds); part p walks all observations in their order and adds only those whose
     block lies in its range.  Every block thus receives its terms in observation order, as in
     the one-thread loop, and the sums are the same to the last bit.
   Without OpenMP (a compiler without it) the pragmas are ignored and the loops run on one thread.
   Inlined into every kernel's text by frame.native.source_file, so that it is part of its key. */
#ifndef PB_PARALLEL_H
#define PB_PARALLEL_H
#include <stdlib.h>
#ifdef _OPENMP
#include <omp.h>
#endif

/* More threads than this are not used; a thread gets at least PB_GRAIN observations. */
#define PB_MAX_THREADS 64
#define PB_GRAIN 512

static int pb_thread_index(void) {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

static int pb_team_threads(void) {
#ifdef _OPENMP
  return omp_get_num_threads();
#else
  return 1;
#endif
}

/* the threads worth starting for n observations: at most `threads`, at least PB_GRAIN each */
static int pb_team_size(int threads, long long n) {
  long long t = threads < 1 ? 1 : threads;
  if (t > PB_MAX_THREADS) t = PB_MAX_THREADS;
  if (t > n / PB_GRAIN) t = n / PB_GRAIN;
  return t < 1 ? 1 : (int) t;
}

/* bounds[0..T]: T contiguous ranges of the blocks [0, n_out) with about n / T of the indices
   each (valid indices: checked before).  Returns the number of ranges worth running: T, or 1 when
   there is one thread, one block, or the counts cannot be allocated (then part 0 holds every
   block and the others none). */
static int pb_owner_bounds(const long long* index, long long n, long long n_out, int T, long long* bounds) {
  bounds[0] = 0;
  for (int part = 1; part <= T; ++part) bounds[part] = n_out;
  long long* count = T > 1 && n_out > 1 ? (long long*) calloc((size_t) n_out, sizeof(long long)) : 0;
  if (!count) return 1;
  for (long long i = 0; i < n; ++i) ++count[index[i]];
  long long seen = 0, block = 0;
  for (int part = 1; part < T; ++part) {
    const long long target = (n * part) / T;
    while (block < n_out && seen + count[block] <= target) seen += count[block++];
    bounds[part] = block;
  }
  free(count);
  return T;
}

/* the parts of T this thread runs: all of them when OpenMP gave fewer threads than asked */
#define PB_FOR_PARTS(part, T) for (int part = pb_thread_index(); part < (T); part += pb_team_threads())

/* true when block o is in part's range */
#define PB_OWNS(bounds, part, o) ((o) >= (bounds)[part] && (o) < (bounds)[(part) + 1])

#endif
