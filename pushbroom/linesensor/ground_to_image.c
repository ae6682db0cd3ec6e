/* Compiled form of pushbroom/linesensor/ground_to_image.py (search_numpy): the ground-to-image
   search of a line sensor on its certified pose and detector tables, one point at a time.
   The formulas and their order follow the numpy form; see that module's docstring.  Threads
   (frame.native.threads) take points in chunks: each point's search is independent of the others,
   so its numbers do not depend on the number of threads. */
#include <math.h>
#include <string.h>

typedef long long i64;

#define SPEED_OF_LIGHT 299792458.0
#define OK 0
#define OUTSIDE_TIME 1
#define OUTSIDE_DETECTOR 2
#define BEHIND 3
#define NOT_CONVERGED 5

/* A node array with its bucket index: bucket[j] is the interval holding nodes[0] + j / inv_step,
   so that the interval of any x is a lookup and a step or two (the nodes are refined unevenly:
   a binary search there cost a third of the search's time) */
typedef struct {
  const double* nodes; i64 n_nodes; const i64* bucket; i64 n_buckets; double inv_step;
} Nodes;

typedef struct {
  /* pose table */
  Nodes time; const double *values, *start, *end;
  /* detector table */
  const double* basis; Nodes det; const double *b, *bs, *col, *cs, *pix;
  /* corrections */
  int light_time, aberration; const double* omega;
  /* the detector planes at the pose nodes, (n_x, n_y, n_z, c) each, and their time derivatives at
     both ends of every interval, (n', c') from inside it at its start and at its end (_planes) */
  const double *planes, *plane_slopes;
} Tables;

static i64 find_interval(const Nodes* N, double x, i64 hint) {
  /* the k with nodes[k] <= x < nodes[k+1], clipped to 0 .. n_nodes - 2 (numpy searchsorted right - 1):
     the hint when it holds x, else from the bucket of x */
  const double* nodes = N->nodes;
  if (!(x == x)) return 0;
  const i64 last = N->n_nodes - 2;
  if (x < nodes[1]) return 0;
  if (x >= nodes[last]) return last;
  if (hint >= 0 && hint <= last && x >= nodes[hint] && x < nodes[hint + 1]) return hint;
  double position = (x - nodes[0]) * N->inv_step;
  i64 j = position > 0 ? (i64) position : 0;
  if (j > N->n_buckets) j = N->n_buckets;
  i64 k = N->bucket[j];
  while (k > 0 && x < nodes[k]) --k;       /* rounding of the bucket's edge */
  while (x >= nodes[k + 1]) ++k;           /* stops at last: x < nodes[last + 1] here */
  return k;
}

static void hermite(double u, double* h, double* d) {
  double u2 = u * u, u3 = u2 * u;
  h[0] = 2 * u3 - 3 * u2 + 1; h[1] = u3 - 2 * u2 + u; h[2] = -2 * u3 + 3 * u2; h[3] = u3 - u2;
  d[0] = 6 * u2 - 6 * u; d[1] = 3 * u2 - 4 * u + 1; d[2] = -6 * u2 + 6 * u; d[3] = 3 * u2 - 2 * u;
}

/* b_line(a), db/da, col(a): Hermite inside, linear beyond the end nodes */
static void curve(const Tables* T, double a, i64* hint, double* b_line, double* b_slope, double* col) {
  const i64 n = T->det.n_nodes;
  const double* A = T->det.nodes;
  if (a < A[0]) {
    *b_line = T->b[0] + T->bs[0] * (a - A[0]); *b_slope = T->bs[0]; *col = T->col[0] + T->cs[0] * (a - A[0]);
    return;
  }
  if (a > A[n - 1]) {
    *b_line = T->b[n - 1] + T->bs[n - 1] * (a - A[n - 1]); *b_slope = T->bs[n - 1];
    *col = T->col[n - 1] + T->cs[n - 1] * (a - A[n - 1]);
    return;
  }
  i64 k = find_interval(&T->det, a, *hint);
  *hint = k;
  double h = A[k + 1] - A[k];
  double u = (a - A[k]) / h;
  if (u < 0) u = 0;
  if (u > 1) u = 1;
  double w[4], dw[4];
  hermite(u, w, dw);
  *b_line = w[0] * T->b[k] + w[1] * h * T->bs[k] + w[2] * T->b[k + 1] + w[3] * h * T->bs[k + 1];
  *b_slope = (dw[0] * T->b[k] + dw[2] * T->b[k + 1]) / h + dw[1] * T->bs[k] + dw[3] * T->bs[k + 1];
  *col = w[0] * T->col[k] + w[1] * h * T->cs[k] + w[2] * T->col[k + 1] + w[3] * h * T->cs[k + 1];
}

static double pixel_size(const Tables* T, double col, i64 k) {
  /* numpy interp over the column nodes; k: the interval of a, the same as col's (a increases with col) */
  const i64 n = T->det.n_nodes;
  if (col <= T->col[0]) return T->pix[0];
  if (col >= T->col[n - 1]) return T->pix[n - 1];
  while (k > 0 && col < T->col[k]) --k;
  while (k < n - 2 && col >= T->col[k + 1]) ++k;
  double u = (col - T->col[k]) / (T->col[k + 1] - T->col[k]);
  return T->pix[k] + u * (T->pix[k + 1] - T->pix[k]);
}

static void cross(const double* a, const double* b, double* out) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

/* the tabulated pose f (C, camera_from_world row-major) and its time derivative df at t: all of
   df with ``derivative``, else its first 3 (the velocity, for the aberration) */
static void pose_at(const Tables* T, double t, i64* k_pose, int derivative, double* f, double* df) {
  i64 k = find_interval(&T->time, t, *k_pose);
  *k_pose = k;
  const double* times = T->time.nodes;
  double h = times[k + 1] - times[k];
  double u = (t - times[k]) / h;
  double w[4], dw[4];
  hermite(u, w, dw);
  /* the products with h and 1 / h once per call, not once per value */
  const double w1 = w[1] * h, w3 = w[3] * h, inv_h = 1.0 / h, d0 = dw[0] * inv_h, d2 = dw[2] * inv_h;
  const double *f0 = T->values + 12 * k, *f1 = T->values + 12 * (k + 1), *s0 = T->start + 12 * k,
               *s1 = T->end + 12 * k;
  for (int c = 0; c < 12; ++c) f[c] = w[0] * f0[c] + w1 * s0[c] + w[2] * f1[c] + w3 * s1[c];
  const int n_df = derivative ? 12 : (T->aberration ? 3 : 0);
  for (int c = 0; c < n_df; ++c) df[c] = d0 * f0[c] + d2 * f1[c] + dw[1] * s0[c] + dw[3] * s1[c];
}

/* g, dg/dt, p3, a, col and the range |X' - C| of one point at the pose f, df (ground_to_image.evaluate_g) */
static void evaluate_pose(const Tables* T, const double* X, const double* up, double column, const double* f,
                          const double* df, i64* k_det, int derivative, double* g, double* dg, double* p3,
                          double* a_out, double* col, double* range) {
  const double* C = f;
  const double* M = f + 3;
  const double* V = df;
  double x[3] = {X[0], X[1], X[2]};
  double range0 = -1.0;  /* |X - C|, once for both corrections */
  if (up) {
    double los[3] = {C[0] - x[0], C[1] - x[1], C[2] - x[2]};
    range0 = sqrt(los[0] * los[0] + los[1] * los[1] + los[2] * los[2]);
    const double inv = 1.0 / range0;
    los[0] *= inv; los[1] *= inv; los[2] *= inv;
    double cz = los[0] * up[0] + los[1] * up[1] + los[2] * up[2];
    double hor[3] = {los[0] - cz * up[0], los[1] - cz * up[1], los[2] - cz * up[2]};
    /* |hor| = sin z > 0: its square says it without a square root */
    double delta = hor[0] * hor[0] + hor[1] * hor[1] + hor[2] * hor[2] > 0 ? column / (cz * cz * cz) : 0.0;
    x[0] -= delta * hor[0]; x[1] -= delta * hor[1]; x[2] -= delta * hor[2];
  }
  if (T->light_time) {
    double v0[3] = {X[0] - C[0], X[1] - C[1], X[2] - C[2]};
    if (range0 < 0) range0 = sqrt(v0[0] * v0[0] + v0[1] * v0[1] + v0[2] * v0[2]);
    double tau = range0 / SPEED_OF_LIGHT;
    double ox[3];
    cross(T->omega, X, ox);
    x[0] -= ox[0] * tau; x[1] -= ox[1] * tau; x[2] -= ox[2] * tau;
  }
  double v[3] = {x[0] - C[0], x[1] - C[1], x[2] - C[2]};
  double r = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  double inv_r = 1.0 / r;
  double wv[3] = {v[0] * inv_r, v[1] * inv_r, v[2] * inv_r};
  double wa[3] = {wv[0], wv[1], wv[2]};
  if (T->aberration) {
    double oc[3];
    cross(T->omega, C, oc);
    for (int i = 0; i < 3; ++i) wa[i] = wv[i] + (V[i] + oc[i]) / SPEED_OF_LIGHT;
  }
  double d[3], p[3];
  for (int i = 0; i < 3; ++i) d[i] = M[3 * i] * wa[0] + M[3 * i + 1] * wa[1] + M[3 * i + 2] * wa[2];
  for (int i = 0; i < 3; ++i) p[i] = T->basis[3 * i] * d[0] + T->basis[3 * i + 1] * d[1] + T->basis[3 * i + 2] * d[2];
  double a = p[0] / p[2];
  double b_line, b_slope, c;
  curve(T, a, k_det, &b_line, &b_slope, &c);
  *g = p[1] - b_line * p[2];
  *p3 = p[2]; *a_out = a; *col = c; *range = r;
  if (!derivative) return;
  const double* dM = df + 3;
  double wV = wv[0] * V[0] + wv[1] * V[1] + wv[2] * V[2];
  double dwv[3] = {-(V[0] - wV * wv[0]) * inv_r, -(V[1] - wV * wv[1]) * inv_r, -(V[2] - wV * wv[2]) * inv_r};
  double dd[3], dp[3];
  for (int i = 0; i < 3; ++i)
    dd[i] = dM[3 * i] * wa[0] + dM[3 * i + 1] * wa[1] + dM[3 * i + 2] * wa[2]
          + (M[3 * i] * dwv[0] + M[3 * i + 1] * dwv[1] + M[3 * i + 2] * dwv[2]);
  for (int i = 0; i < 3; ++i)
    dp[i] = T->basis[3 * i] * dd[0] + T->basis[3 * i + 1] * dd[1] + T->basis[3 * i + 2] * dd[2];
  *dg = dp[1] - b_slope * (dp[0] - a * dp[2]) - b_line * dp[2];
}

static void evaluate(const Tables* T, const double* X, const double* up, double column, double t, i64* k_pose,
                     i64* k_det, int derivative, double* g, double* dg, double* p3, double* a_out, double* col,
                     double* range) {
  double f[12], df[12];
  pose_at(T, t, k_pose, derivative, f, df);
  evaluate_pose(T, X, up, column, f, df, k_det, derivative, g, dg, p3, a_out, col, range);
}

/* The refraction terms at a point X (PointCorrections.at_points, the twin of geodesy's
   geodetic_from_ecef): the ellipsoid normal of its geodetic latitude, by the same fixed-point
   iteration from Bowring's parametric latitude with (cos, sin) pairs for the angles, and the
   column K_gd p(h) / g of the ICAO standard pressure at its height (corrections.py).
   constants: a, e^2, K_gd / g, the lowest height of the atmosphere. */
static void refraction_terms(const double* X, const double* constants, double* up, double* column) {
  const double a = constants[0], e2 = constants[1], b = a * sqrt(1.0 - e2), ep2 = e2 / (1.0 - e2);
  const double x = X[0], y = X[1], z = X[2];
  const double p = sqrt(x * x + y * y);
  double n = sqrt((b * p) * (b * p) + (a * z) * (a * z));
  const double cb = b * p / n, sb = a * z / n;
  double c = p - e2 * a * cb * cb * cb, s = z + ep2 * b * sb * sb * sb;
  n = sqrt(c * c + s * s);
  c /= n; s /= n;
  for (int k = 0; k < 5; ++k) {  /* five passes at most, as geodetic_from_ecef; fewer once converged */
    const double N = a / sqrt(1.0 - e2 * s * s), s_before = s;
    s = z + e2 * N * s;
    n = sqrt(p * p + s * s);
    c = p / n; s /= n;
    if (s == s_before) break;
  }
  const double N = a / sqrt(1.0 - e2 * s * s);
  double h = fabs(c) > 0.1 ? p / c - N : z / s - N * (1.0 - e2);
  up[0] = p > 0 ? c * x / p : c; up[1] = p > 0 ? c * y / p : 0.0; up[2] = s;
  if (h < constants[3]) h = constants[3];
  double base = 1.0 - 2.25577e-5 * h;
  if (base < 1e-6) base = 1e-6;
  *column = constants[2] * 101325.0 * pow(base, 5.25588);
}

/* n . X - c of the plane at node k */
static double plane_at(const Tables* T, const double* X, i64 k) {
  const double* P = T->planes + 4 * k;
  return P[0] * X[0] + P[1] * X[1] + P[2] * X[2] - P[3];
}

/* the plane surrogate in interval k at u (cubic Hermite, as the pose table) and its derivative by u */
static void plane_hermite(const Tables* T, const double* X, i64 k, double u, double* value, double* slope) {
  const double h = T->time.nodes[k + 1] - T->time.nodes[k];
  const double* S = T->plane_slopes + 8 * k;
  const double da = h * (S[0] * X[0] + S[1] * X[1] + S[2] * X[2] - S[3]);
  const double db = h * (S[4] * X[0] + S[5] * X[1] + S[6] * X[2] - S[7]);
  const double ha = plane_at(T, X, k), hb = plane_at(T, X, k + 1);
  double w[4], dw[4];
  hermite(u, w, dw);
  *value = w[0] * ha + w[1] * da + w[2] * hb + w[3] * db;
  *slope = dw[0] * ha + dw[1] * da + dw[2] * hb + dw[3] * db;
}

/* a time's node interval k and its position u in it */
typedef struct { i64 k; double u; } NodePosition;

static NodePosition node_position(const Tables* T, double t) {
  NodePosition at;
  at.k = find_interval(&T->time, t, -1);
  const double* times = T->time.nodes;
  at.u = (t - times[at.k]) / (times[at.k + 1] - times[at.k]);
  return at;
}

/* The start of the Newton iterations (ground_to_image._plane_start): the root of the surrogate
   H(t) = n(t) . X - c(t) + offset(t), the detector's plane through C(t) tabulated at the pose nodes
   (cubic Hermite between them), plus the offset that makes H equal r g at both ends of the span
   (linear in t: the corrections and the detector's curvature, smooth along the image); found by
   secants of the nodes' values from interval to interval from the regula falsi start t0, then two
   Newton steps on the cubic of its interval. */
static double plane_start(const Tables* T, const double* X, double t_lo, double t_hi, NodePosition at_lo,
                          NodePosition at_hi, double w_lo, double w_hi, double t0) {
  double value, slope;
  plane_hermite(T, X, at_lo.k, at_lo.u, &value, &slope);
  const double offset_lo = w_lo - value;
  plane_hermite(T, X, at_hi.k, at_hi.u, &value, &slope);
  const double offset_slope = ((w_hi - value) - offset_lo) / (t_hi - t_lo);
  const double* times = T->time.nodes;
  double t = t0;
  i64 k = -1;
  int inside = 0;
  for (int it = 0; it < 8 && !inside; ++it) {
    k = find_interval(&T->time, t, k);
    const double ta = times[k], tb = times[k + 1];
    const double ha = plane_at(T, X, k) + offset_lo + offset_slope * (ta - t_lo);
    const double hb = plane_at(T, X, k + 1) + offset_lo + offset_slope * (tb - t_lo);
    if (hb == ha) break;
    double root = ta - ha * (tb - ta) / (hb - ha);
    if (root < t_lo) root = t_lo;
    if (root > t_hi) root = t_hi;
    inside = root >= ta && root <= tb;
    t = root;
  }
  if (inside) {
    const double ta = times[k], h = times[k + 1] - ta;
    double u = (t - ta) / h;
    for (int it = 0; it < 2; ++it) {
      plane_hermite(T, X, k, u, &value, &slope);
      const double offset_now = offset_lo + offset_slope * (ta + u * h - t_lo);
      const double step = (value + offset_now) / (slope + offset_slope * h);
      if (!(step == step)) break;
      u -= step;
      if (u < 0.0) u = 0.0;
      if (u > 1.0) u = 1.0;
    }
    t = ta + u * h;
    if (t < t_lo) t = t_lo;
    if (t > t_hi) t = t_hi;
  }
  return t == t ? t : t0;
}

static double sign_of(double x) { if (x != x) return x; return (x > 0) - (x < 0); }

void search(i64 n, const double* xyz, const double* up, const double* column, const double* refraction,
            int light_time, int aberration,
            const double* omega, i64 n_nodes, const double* times, const i64* time_bucket, i64 n_time_buckets,
            double time_inv_step, const double* values, const double* start, const double* end, const double* basis,
            i64 n_det, const double* a, const i64* a_bucket, i64 n_a_buckets, double a_inv_step, const double* b,
            const double* bs, const double* col, const double* cs, const double* pix, const double* planes,
            const double* plane_slopes, double t_lo, double t_hi,
            double n_cols, double tol_t, double tol_px, double pos_err, double rot_err, double det_err,
            int max_iterations, double* out_t, double* out_col, signed char* out_status, double* out_residual,
            int threads) {
  Tables T = {{times, n_nodes, time_bucket, n_time_buckets, time_inv_step}, values, start, end, basis,
              {a, n_det, a_bucket, n_a_buckets, a_inv_step}, b, bs, col, cs, pix, light_time, aberration, omega,
              planes, plane_slopes};
  /* the span's ends are the same two poses for every point */
  double f_lo[12], df_lo[12], f_hi[12], df_hi[12];
  i64 k_end = 0;
  pose_at(&T, t_lo, &k_end, 1, f_lo, df_lo);
  pose_at(&T, t_hi, &k_end, 1, f_hi, df_hi);
  const NodePosition at_lo = node_position(&T, t_lo), at_hi = node_position(&T, t_hi);
  const int team = threads < 1 ? 1 : (threads > 64 ? 64 : threads);
#pragma omp parallel for schedule(dynamic, 64) num_threads(team) if (team > 1 && n >= 256)
  for (i64 i = 0; i < n; ++i) {
    const double* X = xyz + 3 * i;
    const double* U = up ? up + 3 * i : 0;
    double colmn = column ? column[i] : 0.0;
    i64 kp = -1, kd = -1;
    double g_lo, g_hi, p3_lo, p3_hi, dummy, a_, c_, r_, r_lo, r_hi;
    out_t[i] = NAN; out_col[i] = NAN; out_residual[i] = NAN;
    if (!(X[0] == X[0] && X[1] == X[1] && X[2] == X[2])) { out_status[i] = OUTSIDE_TIME; continue; }
    double up_here[3];
    if (refraction) { refraction_terms(X, refraction, up_here, &colmn); U = up_here; }
    evaluate_pose(&T, X, U, colmn, f_lo, df_lo, &kd, 0, &g_lo, &dummy, &p3_lo, &a_, &c_, &r_lo);
    evaluate_pose(&T, X, U, colmn, f_hi, df_hi, &kd, 0, &g_hi, &dummy, &p3_hi, &a_, &c_, &r_hi);
    if (p3_lo <= 0 && p3_hi <= 0) { out_status[i] = BEHIND; continue; }
    if (!(sign_of(g_lo) * sign_of(g_hi) <= 0) || !isfinite(g_lo) || !isfinite(g_hi)) {
      out_status[i] = OUTSIDE_TIME;
      continue;
    }
    double a_t = t_lo, b_t = t_hi, a_g = g_lo, b_g = g_hi;
    /* regula falsi on the unnormalised r g (linear in C(t) for a fixed attitude) */
    double a_w = a_g * r_lo, b_w = b_g * r_hi;
    double cur = b_w != a_w ? a_t - a_w * (b_t - a_t) / (b_w - a_w) : 0.5 * (a_t + b_t);
    if (!(cur == cur)) cur = 0.5 * (t_lo + t_hi);
    if (cur < t_lo) cur = t_lo;
    if (cur > t_hi) cur = t_hi;
    /* the surrogate's root is the search's first iteration, Newton's steps the others */
    if (max_iterations > 0) cur = plane_start(&T, X, t_lo, t_hi, at_lo, at_hi, a_w, b_w, cur);
    double found = NAN;
    for (int it = 1; it < max_iterations; ++it) {
      double g, dg, p3;
      evaluate(&T, X, U, colmn, cur, &kp, &kd, 1, &g, &dg, &p3, &a_, &c_, &r_);
      if (sign_of(g) == sign_of(a_g)) { a_t = cur; a_g = g; } else { b_t = cur; }
      double newton = cur - g / (dg != 0 ? dg : NAN);
      double lo = a_t < b_t ? a_t : b_t, hi = a_t < b_t ? b_t : a_t;
      int bad = !isfinite(newton) || newton < lo || newton > hi;
      double next = g == 0 ? cur : (bad ? 0.5 * (a_t + b_t) : newton);
      if ((fabs(next - cur) <= tol_t && !bad) || g == 0 || hi - lo <= tol_t) { found = next; break; }
      cur = next;
    }
    if (!(found == found)) { out_status[i] = NOT_CONVERGED; continue; }
    double g, p3, column_px, range;
    evaluate(&T, X, U, colmn, found, &kp, &kd, 0, &g, &dummy, &p3, &a_, &column_px, &range);
    double residual = (fabs(g / p3) + pos_err / range + rot_err) / pixel_size(&T, column_px, kd) + det_err;
    signed char st = OK;
    if (column_px < -0.5 || column_px > n_cols - 0.5) st = OUTSIDE_DETECTOR;
    if (!(residual <= tol_px)) st = NOT_CONVERGED;
    if (!(p3 > 0)) st = BEHIND;
    out_status[i] = st;
    if (st == OK || st == OUTSIDE_DETECTOR) { out_t[i] = found; out_col[i] = column_px; out_residual[i] = residual; }
  }
}
