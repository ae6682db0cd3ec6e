"""Certified tables of a sensor's pose and detector: the surrogates the ground-to-image search runs on.

Finding where a ground point is seen means evaluating the camera pose and the detector's line
of sight many times per point.  Both are tabulated once per image as piecewise cubic Hermite
polynomials, and every table is *certified*: its deviation from the exact model is measured
inside every interval and the table is refined until it is below a stated bound, so that a
result computed on the tables is a result of the exact model within that bound.

:class:`PoseTable`: on each interval [t_k, t_{k+1}] (h = t_{k+1} - t_k, u = (t - t_k) / h) the 12
pose values f = (C, camera_from_world row-major) are

    f(t) = H00(u) f_k + H10(u) h f'_k+ + H01(u) f_{k+1} + H11(u) h f'_{k+1}-,
    H00 = 2u^3 - 3u^2 + 1, H10 = u^3 - 2u^2 + u, H01 = -2u^3 + 3u^2, H11 = u^3 - u^2,

with the one-sided derivatives f'_k+ (from inside the interval, at its start) and f'_{k+1}-
(at its end) by second-order differences, so that a trajectory that is smooth only between its
samples (``breakpoints``, which become nodes) is followed across its joints.  Certification:
the exact pose at u = 1/4, 1/2, 3/4 of every interval; intervals whose position or rotation
error exceeds the targets are halved, up to ``max_refinements`` times.

:class:`DetectorTable`: the line of sight's directions d(col) in a camera basis (e1 along the
detector, e2 across it, e3 the mean viewing direction) as normalised coordinates
a = d.e1 / d.e3, b = d.e2 / d.e3; the detector is the curve b = b_line(a), col = col(a) (a
increases with col), both Hermite in a, certified at the midpoints of the column intervals.
Beyond the tabulated columns (a few pixels past both ends) the curve continues linearly.
"""

from __future__ import annotations

import numpy as np

from frame.errors import InputError

__all__ = ["PoseTable", "DetectorTable", "hermite_basis"]


def hermite_basis(u):
    """H00, H10, H01, H11 and their derivatives by u at u (any shape)."""
    u2 = u * u
    u3 = u2 * u
    basis = (2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, -2 * u3 + 3 * u2, u3 - u2)
    slopes = (6 * u2 - 6 * u, 3 * u2 - 4 * u + 1, -6 * u2 + 6 * u, 3 * u2 - 2 * u)
    return basis, slopes


def _one_sided(f0, f1, f2, d1, d2):
    """f'(t0) of the parabola through f(t0), f(t0 + d1), f(t0 + d2) (d1, d2 of one sign, d1 != d2)."""
    d1, d2 = d1[:, None], d2[:, None]
    return (-(d1 + d2) / (d1 * d2) * f0 + d2 / (d1 * (d2 - d1)) * f1 - d1 / (d2 * (d2 - d1)) * f2)


def _pose_values(trajectory, t):
    position, rotation = trajectory.pose(t)
    return np.hstack([np.asarray(position, float).reshape(-1, 3), np.asarray(rotation, float).reshape(-1, 9)])


class PoseTable:
    """Certified cubic Hermite table of a trajectory's pose over [t_lo, t_hi] (module docstring).

    Parameters
    ----------
    trajectory : object with ``pose(t)`` (and optionally ``breakpoints``)
    t_lo, t_hi : float
        The time span to tabulate (within the trajectory's).
    max_step_s : float
        Largest node spacing before refinement.
    position_tolerance_m, rotation_tolerance_rad : float
        Targets of the certification.

    Attributes
    ----------
    times : ndarray (N + 1,)
    values : ndarray (N + 1, 12)
    slopes_start, slopes_end : ndarray (N, 12)
        f'_k+ and f'_{k+1}- of every interval.
    position_error_m, rotation_error_rad : float
        The certified deviation from the exact pose (largest over all intervals and checks).
    """

    def __init__(self, trajectory, t_lo: float, t_hi: float, *, max_step_s: float = 0.05,
                 position_tolerance_m: float = 1e-6, rotation_tolerance_rad: float = 1e-12,
                 max_refinements: int = 12):
        if not (np.isfinite(t_lo) and np.isfinite(t_hi) and t_lo < t_hi):
            raise InputError(f"PoseTable: expected a time span t_lo < t_hi, found {t_lo!r}, {t_hi!r}")
        self.trajectory = trajectory
        count = max(int(np.ceil((t_hi - t_lo) / max_step_s)), 1)
        nodes = np.linspace(t_lo, t_hi, count + 1)
        breaks = np.asarray(getattr(trajectory, "breakpoints", ()), dtype=float).ravel()
        breaks = breaks[(breaks > t_lo) & (breaks < t_hi)]
        nodes = np.union1d(nodes, breaks)
        # nodes closer than 1e-9 of the span would make degenerate intervals
        keep = np.concatenate([[True], np.diff(nodes) > 1e-9 * (t_hi - t_lo)])
        keep[-1] = True
        nodes = nodes[keep]
        if len(nodes) > 2 and nodes[-1] - nodes[-2] <= 1e-9 * (t_hi - t_lo):
            nodes = np.delete(nodes, -2)
        self.position_tolerance_m = float(position_tolerance_m)
        self.rotation_tolerance_rad = float(rotation_tolerance_rad)
        values = _pose_values(trajectory, nodes)
        start, end = self._slopes(nodes, values)
        for refinement in range(max_refinements + 1):
            self.times, self.values, self.slopes_start, self.slopes_end = nodes, values, start, end
            error_position, error_rotation = self._errors()
            bad = (error_position > self.position_tolerance_m) | (error_rotation > self.rotation_tolerance_rad)
            if not np.any(bad) or refinement == max_refinements:
                break
            # halve the intervals that miss a target; keep the others' values and slopes
            middles = 0.5 * (nodes[:-1][bad] + nodes[1:][bad])
            nodes = np.union1d(nodes, middles)
            values = _pose_values(trajectory, nodes)
            start, end = self._slopes(nodes, values)
        self.position_error_m = float(error_position.max())
        self.rotation_error_rad = float(error_rotation.max())
        self.t_lo, self.t_hi = float(self.times[0]), float(self.times[-1])
        # contiguous copies for the compiled search
        self.values = np.ascontiguousarray(self.values)
        self.slopes_start = np.ascontiguousarray(self.slopes_start)
        self.slopes_end = np.ascontiguousarray(self.slopes_end)
        self.times = np.ascontiguousarray(self.times)

    def _slopes(self, nodes, values):
        """One-sided second-order differences at both ends of every interval, from inside it."""
        h = np.diff(nodes)
        delta = h / 64.0
        a = nodes[:-1]
        b = nodes[1:]
        a1, a2, b1, b2 = a + delta, a + 2 * delta, b - delta, b - 2 * delta
        f = _pose_values(self.trajectory, np.concatenate([a1, a2, b1, b2]))
        n = len(h)
        fa1, fa2, fb1, fb2 = f[:n], f[n:2 * n], f[2 * n:3 * n], f[3 * n:]
        # the steps as the times really are (t + delta rounds at GPS-week times of 4e5 s)
        start = _one_sided(values[:-1], fa1, fa2, a1 - a, a2 - a)
        end = _one_sided(values[1:], fb1, fb2, b1 - b, b2 - b)
        return start, end

    def _errors(self):
        """Largest position (m) and rotation-element errors of every interval at u = 1/4, 1/2, 3/4."""
        h = np.diff(self.times)
        n = len(h)
        error_position = np.zeros(n)
        error_rotation = np.zeros(n)
        for u in (0.25, 0.5, 0.75):
            t = self.times[:-1] + u * h
            exact = _pose_values(self.trajectory, t)
            table, _ = self._hermite(np.arange(n), np.full(n, u), h)
            diff = np.abs(table - exact)
            error_position = np.maximum(error_position, np.linalg.norm(table[:, :3] - exact[:, :3], axis=1))
            error_rotation = np.maximum(error_rotation, diff[:, 3:].max(axis=1))
        return error_position, error_rotation

    def _hermite(self, k, u, h):
        (h00, h10, h01, h11), (d00, d10, d01, d11) = hermite_basis(u[:, None])
        hk = h[:, None]
        f0, f1 = self.values[k], self.values[k + 1]
        s0, s1 = self.slopes_start[k], self.slopes_end[k]
        value = h00 * f0 + h10 * hk * s0 + h01 * f1 + h11 * hk * s1
        slope = (d00 * f0 + d01 * f1) / hk + d10 * s0 + d11 * s1
        return value, slope

    def interval(self, t):
        """Interval index (clipped to the table) of times t."""
        return np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)

    def evaluate(self, t):
        """Tabulated pose values (n, 12) and their time derivatives (n, 12) at times t (n,)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = self.interval(t)
        h = self.times[k + 1] - self.times[k]
        return self._hermite(k, (t - self.times[k]) / h, h)


class DetectorTable:
    """Certified table of a line of sight as the curve b = b_line(a), col = col(a) (module docstring).

    Parameters
    ----------
    line_of_sight : LineOfSight
    margin_px : float
        Columns tabulated beyond -0.5 and n_cols - 0.5.
    tolerance_px : float
        Target of the certification (pixels, along and across the line).

    Attributes
    ----------
    basis : ndarray (3, 3)
        Rows e1 (along the detector), e2 (across), e3 (mean viewing direction), camera frame.
    a, b, col, b_slope, col_slope : ndarray (M + 1,)
        Nodes: a, b_line(a), col(a), db/da, dcol/da.
    pixel_size : ndarray (M + 1,)
        |d(a, b)/d col| at the nodes: the angle of one pixel (normalised units).
    error_px : float
        Certified deviation of the table from the line of sight (pixels).
    """

    def __init__(self, line_of_sight, *, margin_px: float = 3.0, tolerance_px: float = 1e-9,
                 max_refinements: int = 16):
        self.line_of_sight = line_of_sight
        n = int(line_of_sight.n_cols)
        lo, hi = -0.5 - margin_px, n - 0.5 + margin_px
        cols = np.linspace(lo, hi, max(int(np.ceil((hi - lo) / 16.0)), 8) + 1)
        unit = line_of_sight.directions(cols)
        unit = unit / np.linalg.norm(unit, axis=1, keepdims=True)
        if not np.all(np.isfinite(unit)):
            raise InputError(f"DetectorTable: the line of sight {type(line_of_sight).__name__} gives non-finite "
                             "directions on its detector")
        e3 = unit.mean(axis=0)
        e3 /= np.linalg.norm(e3)
        along = unit[-1] - unit[0]
        e1 = along - (along @ e3) * e3
        if np.linalg.norm(e1) < 1e-15:
            raise InputError("DetectorTable: every detector looks in the same direction (a line of zero length)")
        e1 /= np.linalg.norm(e1)
        self.basis = np.stack([e1, np.cross(e3, e1), e3])
        for refinement in range(max_refinements + 1):
            a, b, da, db = self._normalised(cols)
            if np.any(da <= 0) or np.any(~np.isfinite(da)):
                raise InputError("DetectorTable: the detector line folds back (its columns do not advance "
                                 "monotonically across the field of view)")
            self._set(cols, a, b, da, db)
            middle = 0.5 * (cols[:-1] + cols[1:])
            am, bm, dam, dbm = self._normalised(middle)
            b_tab, _, col_tab, _ = self.curve(am)
            pixel = np.hypot(dam, dbm)
            errors = np.maximum(np.abs(b_tab - bm) / pixel, np.abs(col_tab - middle))
            bad = errors > tolerance_px
            if not np.any(bad) or refinement == max_refinements:
                break
            cols = np.union1d(cols, middle[bad])
        self.error_px = float(errors.max())
        self.col_range = (float(cols[0]), float(cols[-1]))

    def _normalised(self, cols):
        d = self.line_of_sight.directions(cols)
        dd = self.line_of_sight.derivatives(cols)
        p = d @ self.basis.T
        dp = dd @ self.basis.T
        a = p[:, 0] / p[:, 2]
        b = p[:, 1] / p[:, 2]
        da = (dp[:, 0] * p[:, 2] - p[:, 0] * dp[:, 2]) / p[:, 2] ** 2
        db = (dp[:, 1] * p[:, 2] - p[:, 1] * dp[:, 2]) / p[:, 2] ** 2
        return a, b, da, db

    def _set(self, cols, a, b, da, db):
        self.a = np.ascontiguousarray(a)
        self.b = np.ascontiguousarray(b)
        self.col = np.ascontiguousarray(cols)
        self.b_slope = np.ascontiguousarray(db / da)
        self.col_slope = np.ascontiguousarray(1.0 / da)
        self.pixel_size = np.ascontiguousarray(np.hypot(da, db))

    def curve(self, a):
        """b_line(a), db/da, col(a), dcol/da at normalised along-line coordinates a (any shape).

        Cubic Hermite on the nodes; linear beyond the first and last node (with the end slopes).
        """
        a = np.asarray(a, dtype=float)
        k = np.clip(np.searchsorted(self.a, a, side="right") - 1, 0, len(self.a) - 2)
        h = self.a[k + 1] - self.a[k]
        u = np.clip((a - self.a[k]) / h, 0.0, 1.0)
        (h00, h10, h01, h11), (d00, d10, d01, d11) = hermite_basis(u)
        out = []
        for value, slope in ((self.b, self.b_slope), (self.col, self.col_slope)):
            inside = h00 * value[k] + h10 * h * slope[k] + h01 * value[k + 1] + h11 * h * slope[k + 1]
            inside_slope = (d00 * value[k] + d01 * value[k + 1]) / h + d10 * slope[k] + d11 * slope[k + 1]
            below, above = a < self.a[0], a > self.a[-1]
            inside = np.where(below, value[0] + slope[0] * (a - self.a[0]), inside)
            inside = np.where(above, value[-1] + slope[-1] * (a - self.a[-1]), inside)
            inside_slope = np.where(below, slope[0], np.where(above, slope[-1], inside_slope))
            out += [inside, inside_slope]
        return out[0], out[1], out[2], out[3]

    def pixel_size_at(self, col):
        """The angle of one pixel (normalised units) at columns ``col`` (linear between nodes)."""
        return np.interp(col, self.col, self.pixel_size)
