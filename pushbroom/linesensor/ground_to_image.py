"""Ground to image: the time at which a line sensor sees a ground point, and its column.

For a ground point X (world frame) and a time t the camera, at C(t) with camera_from_world
M(t), sees X along the apparent direction

    w = (X' - C) / |X' - C| (+ V / c with aberration),    d = M w,

where X' is X moved by the corrections (:mod:`.corrections`: refraction to the straight line
of sight, light time to the point's place when the light left it) and V the sensor's inertial
velocity.  In the detector basis of :class:`.tables.DetectorTable` d has the coordinates
p = (p1, p2, p3); the point is imaged when its normalised coordinates (a, b) = (p1, p2) / p3 lie
on the detector curve b = b_line(a), i.e. when

    g(t) = p2 - b_line(p1 / p3) p3 = 0                      (finite even where p3 -> 0)

and then col = col(a), row = datation.row(t).  The search, for every point at once, runs on the
certified pose and detector tables:

1. g at both ends of the searched span (the image's rows within the trajectory): no sign
   change -> ``outside_time`` (``behind`` when p3 <= 0 at both ends);
2. safeguarded Newton iterations, the bracket kept with the sign of g and bisection where a
   step leaves it, until the step is below ``time_tolerance_s``, from the root of a cheap
   surrogate of |X' - C| g: the detector's plane through C(t) at the pose nodes, offset to the
   exact values at the span's ends (:func:`_plane_start`), itself found from the regula falsi
   start on the two ends;
3. at the root: p3 <= 0 -> ``behind``; col outside -0.5 .. n_cols - 0.5 -> ``outside_detector``;
   otherwise the result is *verified*: the residual |g / p3| in pixels plus the tables'
   certified deviation from the exact model, (dC / |X - C| + dM) / pixel + detector error,
   must stay below ``tolerance_px``, else ``not_converged``.

dg/dt comes from the tables' derivatives with the corrections' own time derivatives left out
(relative size 1e-5): the Newton steps converge all the same, only a little less than
quadratically.  :func:`search` runs this as one compiled pass over the points when a C compiler
is available and as the vectorised numpy form below otherwise; both evaluate the same formulas.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .corrections import (GLADSTONE_DALE_M3_KG, LOWEST_ATMOSPHERE_HEIGHT_M, SPEED_OF_LIGHT_M_S,
                          STANDARD_GRAVITY_M_S2, refraction_column_m)
from .status import BEHIND, NOT_CONVERGED, OK, OUTSIDE_DETECTOR, OUTSIDE_TIME

__all__ = ["PointCorrections", "SearchResult", "search", "search_numpy", "compiled_available"]


@dataclass
class PointCorrections:
    """Per-point and per-image constants of the corrections for a batch of points.

    up : (n, 3) ellipsoid normals at the points and ``column`` (n,) K_gd p(h) / g for refraction
    (None without it); ``light_time``, ``aberration`` flags; ``omega`` the body's spin (3,).
    ``refraction_ellipsoid``: refraction on this ellipsoid with ``up`` and ``column`` not given;
    the search computes them at the points (:meth:`at_points`; the compiled search point by
    point, which spares the batch's geodetic conversion in numpy, a third of a satellite
    image's time).
    """

    up: np.ndarray | None
    column: np.ndarray | None
    light_time: bool
    aberration: bool
    omega: np.ndarray
    refraction_ellipsoid: object = None

    def at_points(self, xyz) -> "PointCorrections":
        """These corrections with ``up`` and ``column`` computed at the points ``xyz`` (n, 3), where
        ``refraction_ellipsoid`` asks for them: the normal of the point's geodetic latitude and
        the refraction column of its height (:func:`.corrections.refraction_column_m`)."""
        if self.refraction_ellipsoid is None or self.up is not None:
            return self
        from ..geodesy.crs import enu_from_ecef_rotation, geodetic_from_ecef

        lon, lat, h = geodetic_from_ecef(xyz, self.refraction_ellipsoid)
        return replace(self, up=np.ascontiguousarray(enu_from_ecef_rotation(lon, lat)[:, 2, :]),
                       column=refraction_column_m(h))


@dataclass
class SearchResult:
    """time_s, col, residual_px (the verified bound) of verified roots (``ok`` and ``outside_detector``,
    nan for the others), and the status (int8)."""

    time_s: np.ndarray
    col: np.ndarray
    status: np.ndarray
    residual_px: np.ndarray


def _moved_points(xyz, centre, corr: PointCorrections, idx):
    """X' of the points: X moved by refraction to the straight ray and by light time (both at X)."""
    x = xyz
    if corr.column is not None:
        up = corr.up[idx]
        los = centre - x
        los = los / np.linalg.norm(los, axis=1, keepdims=True)
        cos_z = np.sum(los * up, axis=1)
        horizontal = los - cos_z[:, None] * up
        sin_z = np.linalg.norm(horizontal, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            delta = np.where(sin_z > 0, corr.column[idx] / (cos_z * cos_z * cos_z), 0.0)
        x = x - delta[:, None] * horizontal  # delta tan(z)/cos^2(z) toward the nadir: |horizontal| = sin z
    if corr.light_time:
        # at the true point, as the inverse in the model's localize (a fixed point of both shifts)
        tau = np.linalg.norm(xyz - centre, axis=1) / SPEED_OF_LIGHT_M_S
        x = x - np.cross(corr.omega, xyz) * tau[:, None]
    return x


def evaluate_g(pose_table, detector, xyz, corr: PointCorrections, t, idx, derivative: bool = True):
    """g(t) (n,), dg/dt, p3, a and col at times t of the points ``idx`` (module docstring)."""
    f, df = pose_table.evaluate(t)
    centre, m = f[:, :3], f[:, 3:12].reshape(-1, 3, 3)
    velocity = df[:, :3]
    x = _moved_points(xyz[idx], centre, corr, idx)
    v = x - centre
    r = np.linalg.norm(v, axis=1)
    w = v / r[:, None]
    wa = w
    if corr.aberration:
        wa = w + (velocity + np.cross(corr.omega, centre)) / SPEED_OF_LIGHT_M_S
    basis = detector.basis
    p = np.einsum("ij,njk,nk->ni", basis, m, wa)
    a = p[:, 0] / p[:, 2]
    b_line, b_slope, col, _ = detector.curve(a)
    g = p[:, 1] - b_line * p[:, 2]
    if not derivative:
        return g, None, p[:, 2], a, col, r
    dm = df[:, 3:12].reshape(-1, 3, 3)
    dw = -(velocity - np.sum(w * velocity, axis=1)[:, None] * w) / r[:, None]
    dp = np.einsum("ij,njk,nk->ni", basis, dm, wa) + np.einsum("ij,njk,nk->ni", basis, m, dw)
    dg = dp[:, 1] - b_slope * (dp[:, 0] - a * dp[:, 2]) - b_line * dp[:, 2]
    return g, dg, p[:, 2], a, col, r


def _planes(pose_table, detector):
    """The detector's plane through C(t) at every pose node, and its time derivatives (cached).

    The detector's curve b_line(a) taken as its least-squares line b0 + b1 a (exact for a straight
    CCD line), g = m . p with m = (-b1, 1, -b0) and p = B M (X - C) / r, so that r g = n . X - c
    with n = M^T B^T m and c = n . C at the node's pose (M camera_from_world, B the detector basis).

    Returns
    -------
    planes : (N + 1, 4)
        (n, c) at the nodes.
    slopes : (N, 8)
        (n', c') at the start of every interval and at its end, from inside it (the pose
        table's one-sided slopes), for the cubic Hermite of n . X - c between the nodes.
    """
    cache = pose_table.__dict__.setdefault("_planes", {})
    entry = cache.get(id(detector))
    if entry is not None and entry[0] is detector:
        return entry[1]
    slope, intercept = np.polyfit(detector.a, detector.b, 1)
    normal = detector.basis.T @ np.array([-slope, 1.0, -intercept])
    centre = pose_table.values[:, :3]
    n = np.einsum("kji,j->ki", pose_table.values[:, 3:].reshape(-1, 3, 3), normal)
    planes = np.ascontiguousarray(np.column_stack([n, np.sum(n * centre, axis=1)]))
    sides = []
    for slopes, node in ((pose_table.slopes_start, slice(0, -1)), (pose_table.slopes_end, slice(1, None))):
        dn = np.einsum("kji,j->ki", slopes[:, 3:].reshape(-1, 3, 3), normal)
        sides += [dn, (np.sum(dn * centre[node], axis=1) + np.sum(n[node] * slopes[:, :3], axis=1))[:, None]]
    entry = (planes, np.ascontiguousarray(np.hstack(sides)))
    cache[id(detector)] = (detector, entry)
    return entry


def _plane_hermite(pose_table, planes, k, u, x):
    """The plane surrogate n . X - c of the points ``x`` in intervals ``k`` at ``u`` and its u-derivative."""
    nodes, slopes = planes
    h = pose_table.times[k + 1] - pose_table.times[k]
    da = h * (np.einsum("ni,ni->n", x, slopes[k, 0:3]) - slopes[k, 3])
    db = h * (np.einsum("ni,ni->n", x, slopes[k, 4:7]) - slopes[k, 7])
    ha = np.einsum("ni,ni->n", x, nodes[k, :3]) - nodes[k, 3]
    hb = np.einsum("ni,ni->n", x, nodes[k + 1, :3]) - nodes[k + 1, 3]
    from .tables import hermite_basis

    (w0, w1, w2, w3), (d0, d1, d2, d3) = hermite_basis(u)
    return w0 * ha + w1 * da + w2 * hb + w3 * db, d0 * ha + d1 * da + d2 * hb + d3 * db


def _plane_start(pose_table, planes, xyz, span, w_lo, w_hi, t0, passes: int = 8):
    """The start of the Newton iterations: the root of the planes' surrogate of r g (one row per point).

    H(t) = n(t) . X - c(t) + offset(t): the detector plane through C(t) (:func:`_planes`, cubic
    Hermite between the pose nodes, as the pose table), plus the offset that makes it equal the
    exact r g at both ends of the span (``w_lo``, ``w_hi``), linear in t: the corrections
    (aberration, light time, refraction) and the detector's curvature, which vary slowly along the
    image.  Its root, by secants of the nodes' values from interval to interval from the regula
    falsi start ``t0``, then two Newton steps on the cubic of its interval, is within 1e-8 rows of
    the exact one on an aerial strip (a straight CCD line, no corrections: the surrogate is the
    model but for the table's cubic) and some 2e-4 rows on the satellite images (the offset is
    linear), so that Newton's method needs one or two steps instead of three to five.
    """
    t_lo, t_hi = span
    times = pose_table.times
    n = len(xyz)

    def at(t):
        k = pose_table.interval(np.full(n, t))
        return k, (t - times[k]) / (times[k + 1] - times[k])

    offset_lo = w_lo - _plane_hermite(pose_table, planes, *at(t_lo), xyz)[0]
    offset_slope = ((w_hi - _plane_hermite(pose_table, planes, *at(t_hi), xyz)[0]) - offset_lo) / (t_hi - t_lo)
    nodes = planes[0]
    t = t0.copy()
    k = pose_table.interval(t)
    inside = np.zeros(n, dtype=bool)
    going = np.arange(n)
    for _ in range(passes):
        if len(going) == 0:
            break
        x = xyz[going]
        k[going] = kg = pose_table.interval(t[going])
        ta, tb = times[kg], times[kg + 1]
        ha = np.einsum("ni,ni->n", x, nodes[kg, :3]) - nodes[kg, 3] + offset_lo[going] + offset_slope[going] * (ta - t_lo)
        hb = np.einsum("ni,ni->n", x, nodes[kg + 1, :3]) - nodes[kg + 1, 3] + offset_lo[going] \
            + offset_slope[going] * (tb - t_lo)
        moving = hb != ha
        with np.errstate(divide="ignore", invalid="ignore"):
            root = np.clip(ta - ha * (tb - ta) / (hb - ha), t_lo, t_hi)
        here = moving & (root >= ta) & (root <= tb)
        t[going[moving]] = root[moving]
        inside[going[here]] = True
        going = going[moving & ~here]
    refine = np.flatnonzero(inside)
    if len(refine):
        kr = k[refine]
        ta, h = times[kr], times[kr + 1] - times[kr]
        u = (t[refine] - ta) / h
        for _ in range(2):
            value, slope = _plane_hermite(pose_table, planes, kr, u, xyz[refine])
            offset_now = offset_lo[refine] + offset_slope[refine] * (ta + u * h - t_lo)
            with np.errstate(divide="ignore", invalid="ignore"):
                step = (value + offset_now) / (slope + offset_slope[refine] * h)
            u = np.where(np.isfinite(step), np.clip(u - step, 0.0, 1.0), u)
        t[refine] = np.clip(ta + u * h, t_lo, t_hi)
    return np.where(np.isfinite(t), t, t0)


def search_numpy(pose_table, detector, xyz, corr: PointCorrections, span, n_cols: int, time_tolerance_s: float,
                 tolerance_px: float, max_iterations: int = 60) -> SearchResult:
    """The search of the module docstring, vectorised over the points still iterating."""
    corr = corr.at_points(xyz)
    n = len(xyz)
    t_lo, t_hi = span
    every = np.arange(n)
    g_lo, _, p3_lo, _, _, r_lo = evaluate_g(pose_table, detector, xyz, corr, np.full(n, t_lo), every, derivative=False)
    g_hi, _, p3_hi, _, _, r_hi = evaluate_g(pose_table, detector, xyz, corr, np.full(n, t_hi), every, derivative=False)
    status = np.full(n, NOT_CONVERGED, dtype=np.int8)
    behind = (p3_lo <= 0) & (p3_hi <= 0)
    bracketed = (np.sign(g_lo) * np.sign(g_hi) <= 0) & np.isfinite(g_lo) & np.isfinite(g_hi)
    status[behind] = BEHIND
    status[~behind & ~bracketed] = OUTSIDE_TIME
    time_s = np.full(n, np.nan)
    active = np.flatnonzero(~behind & bracketed)
    a_t, b_t = np.full(len(active), t_lo), np.full(len(active), t_hi)
    a_g = g_lo[active]
    b_g = g_hi[active]
    # the start: regula falsi on r g, the unnormalised form (linear in C(t) for a fixed attitude,
    # where g, divided by the range, is not): some 40 rows from the root instead of 1200 on an
    # aircraft's 20-second strip
    a_w, b_w = a_g * r_lo[active], b_g * r_hi[active]
    with np.errstate(divide="ignore", invalid="ignore"):
        cur = np.where(b_w != a_w, a_t - a_w * (b_t - a_t) / (b_w - a_w), 0.5 * (a_t + b_t))
    cur = np.clip(np.nan_to_num(cur, nan=0.5 * (t_lo + t_hi)), t_lo, t_hi)
    # the surrogate's root is the search's first iteration, Newton's steps the others
    if max_iterations > 0:
        cur = _plane_start(pose_table, _planes(pose_table, detector), xyz[active], span, a_w, b_w, cur)
    for _ in range(max_iterations - 1):
        if len(active) == 0:
            break
        g, dg, *_ = evaluate_g(pose_table, detector, xyz, corr, cur, active)
        left = np.sign(g) == np.sign(a_g)
        a_t, a_g = np.where(left, cur, a_t), np.where(left, g, a_g)
        b_t = np.where(left, b_t, cur)
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = cur - g / np.where(dg != 0, dg, np.nan)
        lo, hi = np.minimum(a_t, b_t), np.maximum(a_t, b_t)
        bad = ~np.isfinite(newton) | (newton < lo) | (newton > hi)
        new = np.where(g == 0, cur, np.where(bad, 0.5 * (a_t + b_t), newton))
        done = ((np.abs(new - cur) <= time_tolerance_s) & ~bad) | (g == 0) | (hi - lo <= time_tolerance_s)
        time_s[active[done]] = new[done]
        keep = ~done
        active, cur, a_t, a_g, b_t = active[keep], new[keep], a_t[keep], a_g[keep], b_t[keep]
    found = np.flatnonzero(np.isfinite(time_s))
    col = np.full(n, np.nan)
    residual = np.full(n, np.nan)
    if len(found):
        g, _, p3, _, col_f, r = evaluate_g(pose_table, detector, xyz, corr, time_s[found], found, derivative=False)
        pixel = detector.pixel_size_at(col_f)
        residual_f = (np.abs(g / p3) + pose_table.position_error_m / r + pose_table.rotation_error_rad) / pixel \
            + detector.error_px
        st = np.full(len(found), OK, dtype=np.int8)
        st[(col_f < -0.5) | (col_f > n_cols - 0.5)] = OUTSIDE_DETECTOR
        st[~(residual_f <= tolerance_px)] = NOT_CONVERGED
        st[~(p3 > 0)] = BEHIND
        status[found] = st
        col[found], residual[found] = col_f, residual_f
    # verified roots keep their numbers, also off the detector (the caller decides what to show)
    verified = (status == OK) | (status == OUTSIDE_DETECTOR)
    return SearchResult(np.where(verified, time_s, np.nan), np.where(verified, col, np.nan), status,
                        np.where(verified, residual, np.nan))


_SOURCE = Path(__file__).with_name("ground_to_image.c")
_ARGTYPES = None


def _kernel():
    from frame.native import DBL, I64, INT, PTR, load_kernel

    global _ARGTYPES
    if _ARGTYPES is None:
        _ARGTYPES = [I64, PTR, PTR, PTR, PTR, INT, INT, PTR, I64, PTR, PTR, I64, DBL, PTR, PTR, PTR, PTR, I64, PTR, PTR,
                     I64, DBL, PTR, PTR, PTR, PTR, PTR, PTR, PTR, DBL, DBL, DBL, DBL, DBL, DBL, DBL, DBL, INT, PTR, PTR,
                     PTR, PTR, INT]  # the last: the number of threads
    return load_kernel(_SOURCE.read_text(), "linesensor_ground_to_image", "search", _ARGTYPES,
                       origin="pushbroom/linesensor/ground_to_image.c")


def _buckets(table, name: str, nodes):
    """The bucket index of ``nodes`` (cached on ``table``): for j = 0 .. m, the interval holding
    nodes[0] + j * step, with m = 2 x the intervals, so that the compiled search finds any
    value's interval in a lookup and a step or two."""
    cached = getattr(table, "_buckets", {}).get(name)
    if cached is not None and cached[0] is nodes:
        return cached[1:]
    count = 2 * (len(nodes) - 1)
    step = (nodes[-1] - nodes[0]) / count
    edges = nodes[0] + step * np.arange(count + 1)
    bucket = np.ascontiguousarray(np.clip(np.searchsorted(nodes, edges, side="right") - 1, 0, len(nodes) - 2),
                                  dtype=np.int64)
    entry = (bucket, count, 1.0 / step)
    table.__dict__.setdefault("_buckets", {})[name] = (nodes,) + entry
    return entry


def compiled_available() -> bool:
    """True when the compiled search can be used (a compiler, and code generation not disabled)."""
    return _kernel() is not None


def search(pose_table, detector, xyz, corr: PointCorrections, span, n_cols: int, time_tolerance_s: float,
           tolerance_px: float, max_iterations: int = 60, compiled: bool | None = None) -> SearchResult:
    """The search of the module docstring: the compiled pass, or :func:`search_numpy`.

    ``compiled``: None uses the compiled pass when it is available, True requires it, False forces numpy.
    """
    from frame.native import thread_count

    kernel = _kernel() if compiled is not False else None
    if compiled and kernel is None:
        raise RuntimeError("project: the compiled ground-to-image search is not available (no C compiler, or "
                           "PUSHBROOM_NO_CODEGEN set)")
    if kernel is None:
        return search_numpy(pose_table, detector, xyz, corr, span, n_cols, time_tolerance_s, tolerance_px,
                            max_iterations)
    n = len(xyz)
    xyz = np.ascontiguousarray(xyz, dtype=np.float64)
    up = None if corr.up is None else np.ascontiguousarray(corr.up, dtype=np.float64)
    column = None if corr.column is None else np.ascontiguousarray(corr.column, dtype=np.float64)
    refraction = None  # the constants of the refraction terms the kernel computes point by point
    if corr.refraction_ellipsoid is not None and up is None:
        ellipsoid = corr.refraction_ellipsoid
        refraction = np.array([ellipsoid.a_m, ellipsoid.e2, GLADSTONE_DALE_M3_KG / STANDARD_GRAVITY_M_S2,
                               LOWEST_ATMOSPHERE_HEIGHT_M])
    omega = np.ascontiguousarray(corr.omega, dtype=np.float64)
    basis = np.ascontiguousarray(detector.basis, dtype=np.float64)
    out_t, out_col, out_residual = np.empty(n), np.empty(n), np.empty(n)
    status = np.empty(n, dtype=np.int8)
    pointer = lambda a: None if a is None else a.ctypes.data  # noqa: E731
    time_bucket, n_time_buckets, time_inv_step = _buckets(pose_table, "times", pose_table.times)
    a_bucket, n_a_buckets, a_inv_step = _buckets(detector, "a", detector.a)
    planes = _planes(pose_table, detector)
    kernel(n, xyz.ctypes.data, pointer(up), pointer(column), pointer(refraction), int(corr.light_time),
           int(corr.aberration),
           omega.ctypes.data, len(pose_table.times), pose_table.times.ctypes.data, time_bucket.ctypes.data,
           n_time_buckets, time_inv_step, pose_table.values.ctypes.data, pose_table.slopes_start.ctypes.data,
           pose_table.slopes_end.ctypes.data, basis.ctypes.data, len(detector.a), detector.a.ctypes.data,
           a_bucket.ctypes.data, n_a_buckets, a_inv_step, detector.b.ctypes.data, detector.b_slope.ctypes.data,
           detector.col.ctypes.data, detector.col_slope.ctypes.data, detector.pixel_size.ctypes.data,
           planes[0].ctypes.data, planes[1].ctypes.data,
           float(span[0]), float(span[1]), float(n_cols), float(time_tolerance_s), float(tolerance_px),
           float(pose_table.position_error_m), float(pose_table.rotation_error_rad), float(detector.error_px),
           int(max_iterations), out_t.ctypes.data, out_col.ctypes.data, status.ctypes.data, out_residual.ctypes.data,
           thread_count())
    return SearchResult(out_t, out_col, status, out_residual)
