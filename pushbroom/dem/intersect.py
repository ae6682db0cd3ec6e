"""Ray-DEM intersection and localisation of image points on a DEM, vectorised over rays.

A ray X(s) = O + s d (s > 0, metres, in a Cartesian frame) meets the terrain where

    g(s) = h_ray(s) - h_dem(x(s), y(s)) = 0

with (x, y, h_ray) the ray point in the DEM's CRS (identity in a local frame; through pyproj
from e.g. geocentric coordinates otherwise) and h_dem the DEM's bilinear ellipsoidal height.

Method (finds the FIRST intersection, also for rays that graze a ridge or hit a slope before
reaching the height of the nadir):

1. bounds: s_in where h_ray = h_max + margin and s_out where h_ray = h_min - margin (the DEM's
   height range; Newton steps with a finite-difference slope, exact in a local frame);
2. march from s_in, bracketing the first change of g from > 0 to <= 0, with the step
   max(ds, g / rate): ds moves the ray half a DEM pixel horizontally (the bilinear terrain
   cannot cross the ray twice within that distance unless the ray is tangent to it), and
   g / rate is a distance within which no crossing can lie, rate = |dh_ray/ds| + L_x |dx/ds|
   + L_y |dy/ds| bounding how fast g can fall (L the DEM's largest slopes), so rays far above
   the terrain jump and rays near it creep;
3. refine in the bracket by the Illinois variant of regula falsi (secant steps that keep the
   bracket, so it never leaves it) to |s_b - s_a| < ``tolerance_m``.

Rays that leave the DEM, point upwards or never meet the terrain get ``status`` False.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.errors import InputError

from ..georef.crs_transforms import as_crs, same_crs, transform_xy, transform_xyz
from .dem import DEM

__all__ = ["RayHits", "intersect_rays", "localize_on_dem"]

_MAX_SUBSET_PIXELS = 16_000_000  # an in-memory DEM window for a batch of rays: 128 MB of float64
_RATE_SAFETY = 1.25  # margin on the slope bound (curved rays in a geographic DEM, geoid slope)


@dataclass
class RayHits:
    """Result of :func:`intersect_rays` (arrays of the rays' shape).

    Attributes
    ----------
    x, y, h : ndarray
        The hit in the DEM's CRS (map coordinates) with its ellipsoidal height (m).
    xyz : ndarray, shape (..., 3)
        The hit O + s d in the rays' Cartesian frame (m).
    s : ndarray
        Distance along the ray (m).
    status : ndarray of bool
        True where an intersection was found and refined.
    """

    x: np.ndarray
    y: np.ndarray
    h: np.ndarray
    xyz: np.ndarray
    s: np.ndarray
    status: np.ndarray


class _RayGeometry:
    """Ray points in the DEM's CRS: (x, y, h) of O + s d."""

    def __init__(self, origin, direction, cartesian_crs, dem_crs):
        self.o, self.d = origin, direction
        if (cartesian_crs is None) != (dem_crs is None):
            raise InputError(
                "intersect_rays: the rays are in a local frame and the DEM has a CRS (or the reverse); "
                f"found ray frame {cartesian_crs} and DEM crs {dem_crs}"
            )
        self.identity = cartesian_crs is None or same_crs(cartesian_crs, dem_crs)
        self.src, self.dst = cartesian_crs, dem_crs

    def at(self, s, idx=None):
        o = self.o if idx is None else self.o[idx]
        d = self.d if idx is None else self.d[idx]
        if s.ndim == o.ndim:  # (n, k) parameters for (n, 3) rays
            pts = o[:, None, :] + s[..., None] * d[:, None, :]
        else:
            pts = o + s[:, None] * d
        if self.identity:
            return pts[..., 0], pts[..., 1], pts[..., 2]
        return transform_xyz(self.src, self.dst, pts[..., 0], pts[..., 1], pts[..., 2])


def _solve_height(geom, target, s0, iterations=8):
    """s with h_ray(s) = target by Newton steps (slope by a 1 m finite difference); nan if the ray does not descend."""
    s = s0.copy()
    for _ in range(iterations):
        _, _, h0 = geom.at(s)
        _, _, h1 = geom.at(s + 1.0)
        slope = h1 - h0
        with np.errstate(divide="ignore", invalid="ignore"):
            step = (target - h0) / slope
        step = np.where(slope < 0.0, step, np.nan)
        s = s + step
        if np.all(~np.isfinite(step) | (np.abs(step) < 1e-3)):
            break
    return s


def _illinois(g, a, b, ga, gb, tolerance_m, iterations):
    """Refine brackets [a, b] with g(a) > 0 >= g(b) (vectorised Illinois regula falsi)."""
    side = np.zeros(a.shape, dtype=np.int8)
    for _ in range(iterations):
        with np.errstate(divide="ignore", invalid="ignore"):
            c = b - gb * (b - a) / (gb - ga)
        c = np.where(np.isfinite(c) & (c > np.minimum(a, b)) & (c < np.maximum(a, b)), c, 0.5 * (a + b))
        gc = g(c)
        gc = np.where(np.isfinite(gc), gc, 0.0)  # a nodata hole at the root: stop there
        right = gc <= 0.0  # root in [a, c]
        # Illinois: halve the retained end's value when the same end is kept twice
        ga = np.where(right & (side == 1), ga * 0.5, ga)
        gb = np.where(~right & (side == -1), gb * 0.5, gb)
        b, gb = np.where(right, c, b), np.where(right, gc, gb)
        a, ga = np.where(right, a, c), np.where(right, ga, gc)
        side = np.where(right, 1, -1).astype(np.int8)
        if np.all(np.abs(b - a) < tolerance_m):
            break
    with np.errstate(divide="ignore", invalid="ignore"):
        s = a - ga * (b - a) / (gb - ga)
    return np.where(np.isfinite(s) & (s >= a) & (s <= b), s, 0.5 * (a + b))


def intersect_rays(origin, direction, dem: DEM, cartesian_crs=None, tolerance_m=1e-4, margin_m=1.0,
                   max_steps=100_000) -> RayHits:
    """First intersection of rays with the DEM (module docstring).

    Parameters
    ----------
    origin, direction : array_like, shape (..., 3)
        Ray origins (m) and directions (normalised here) in the Cartesian frame ``cartesian_crs``.
    dem : DEM
    cartesian_crs : pyproj.CRS or None
        Frame of the rays (``None``: the DEM's local frame; a projected CRS: its mapping frame
        with heights as Z; EPSG:4978: geocentric).
    tolerance_m : float
        Length of the final bracket along the ray.
    margin_m : float
        Added to the DEM's height range for the marching bounds.
    max_steps : int
        Marching steps after which the remaining rays give up (status False).

    Returns
    -------
    RayHits
    """
    if not isinstance(dem, DEM):
        raise InputError(f"intersect_rays: argument 'dem' must be a DEM, found {type(dem).__name__}")
    o = np.asarray(origin, dtype=float)
    d = np.asarray(direction, dtype=float)
    if o.shape[-1:] != (3,) or d.shape[-1:] != (3,):
        raise InputError(f"intersect_rays: 'origin' and 'direction' must have shape (..., 3), found {o.shape} and {d.shape}")
    shape = np.broadcast_shapes(o.shape, d.shape)[:-1]
    o = np.broadcast_to(o, shape + (3,)).reshape(-1, 3)
    d = np.broadcast_to(d, shape + (3,)).reshape(-1, 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    n = o.shape[0]
    geom = _RayGeometry(o, d, as_crs(cartesian_crs, "cartesian_crs"), dem.crs)
    hmin, hmax = dem.height_range()
    hmin, hmax = hmin - margin_m, hmax + margin_m

    _, _, h_origin = geom.at(np.zeros(n))
    s_in = np.where(h_origin > hmax, _solve_height(geom, hmax, np.zeros(n)), 0.0)
    s_out = _solve_height(geom, hmin, np.maximum(s_in, 0.0))
    ok = np.isfinite(s_in) & np.isfinite(s_out) & (s_out > s_in) & np.all(np.isfinite(d), axis=-1)

    # horizontal speed in DEM units per metre of ray at the entry: the marching step
    idx_ok = np.flatnonzero(ok)
    ds = np.full(n, np.nan)
    if idx_ok.size:
        x0, y0, _ = geom.at(s_in[idx_ok], idx_ok)
        x1, y1, _ = geom.at(s_in[idx_ok] + 1.0, idx_ok)
        speed = np.hypot(x1 - x0, y1 - y0)
        with np.errstate(divide="ignore"):
            step = 0.5 * dem.resolution / speed
        ds[idx_ok] = np.minimum(step, (s_out[idx_ok] - s_in[idx_ok]) / 4.0)
        # one in-memory DEM window for all the rays: no file reads inside the march
        xa, ya, _ = geom.at(s_in[idx_ok], idx_ok)
        xb, yb, _ = geom.at(s_out[idx_ok], idx_ok)
        xs, ys = np.concatenate([xa, xb]), np.concatenate([ya, yb])
        fin = np.isfinite(xs) & np.isfinite(ys)
        if dem.grid.path is not None and np.any(fin):
            bx0, bx1, by0, by1 = xs[fin].min(), xs[fin].max(), ys[fin].min(), ys[fin].max()
            res = dem.grid.resolution
            if (bx1 - bx0) / res[0] * (by1 - by0) / res[1] <= _MAX_SUBSET_PIXELS:
                try:
                    dem = dem.subset(bx0, by0, bx1, by1)
                except InputError:
                    pass  # the rays miss the DEM: sampling gives nan and status False
    # bound of the rate at which g can fall along each ray: |dh_ray/ds| + Lx |dx/ds| + Ly |dy/ds|
    # with Lx, Ly the largest slopes of the bilinear DEM (in m per DEM unit); no crossing can
    # lie within g / rate of a point, so the march may jump that far (never less than ds)
    rate = np.full(n, np.inf)
    lx, ly = dem.grid.max_slopes()
    if idx_ok.size and np.isfinite(lx) and np.isfinite(ly):
        _, _, h0 = geom.at(s_in[idx_ok], idx_ok)
        _, _, h1 = geom.at(s_in[idx_ok] + 1.0, idx_ok)
        rate[idx_ok] = _RATE_SAFETY * (np.abs(h1 - h0) + lx * np.abs(x1 - x0) + ly * np.abs(y1 - y0))

    def g_of(s, idx):
        x, y, h = geom.at(s, idx)
        return h - dem.heights(x, y)

    lo = np.full(n, np.nan)
    hi = np.full(n, np.nan)
    g_lo = np.full(n, np.nan)
    g_hi = np.full(n, np.nan)
    active = np.flatnonzero(ok)
    s_cur = s_in[active]
    g_cur = g_of(s_cur, active)
    steps = 0
    while active.size and steps < max_steps:
        with np.errstate(invalid="ignore", divide="ignore"):
            jump = np.where(np.isfinite(g_cur) & (g_cur > 0.0), g_cur / rate[active], 0.0)
        s_new = s_cur + np.maximum(ds[active], jump)
        g_new = g_of(s_new, active)
        found = (g_cur > 0.0) & (g_new <= 0.0)
        f_idx = active[found]
        lo[f_idx], hi[f_idx] = s_cur[found], s_new[found]
        g_lo[f_idx], g_hi[f_idx] = g_cur[found], g_new[found]
        keep = ~found & (s_new <= s_out[active] + ds[active])
        active, s_cur, g_cur = active[keep], s_new[keep], g_new[keep]
        steps += 1
    bracketed = np.isfinite(lo)
    s_hit = np.full(n, np.nan)
    bi = np.flatnonzero(bracketed)
    if bi.size:
        s_hit[bi] = _illinois(lambda s: g_of(s, bi), lo[bi], hi[bi], g_lo[bi], g_hi[bi], tolerance_m, 60)
    xyz = o + s_hit[:, None] * d
    x, y, _ = geom.at(np.where(bracketed, s_hit, 0.0))
    h = dem.heights(x, y)
    status = bracketed & np.isfinite(h)
    nanify = lambda a: np.where(status, a, np.nan)  # noqa: E731
    return RayHits(
        x=nanify(x).reshape(shape), y=nanify(y).reshape(shape), h=nanify(h).reshape(shape),
        xyz=np.where(status[:, None], xyz, np.nan).reshape(shape + (3,)), s=nanify(s_hit).reshape(shape),
        status=status.reshape(shape),
    )


def localize_on_dem(sensor, col, row, dem: DEM, tolerance_m=1e-3, max_iterations=50, chunk=262_144,
                    ray_shift_passes=3):
    """Image points to the ground on a DEM, for any sensor of :mod:`pushbroom.georef.sensor`.

    With ``line_of_sight``: the first ray-DEM intersection (:func:`intersect_rays`).  Otherwise,
    with ``localize(col, row, h)``: the fixed point h_{k+1} = h_dem(localize(col, row, h_k)),
    starting at the middle of the DEM's height range.  That iteration converges where the
    terrain slope times the tangent of the viewing angle is below one, and may find a later
    intersection than the first one on rays that graze the terrain; points that do not
    converge in ``max_iterations`` get status False.

    A sensor with rays may also offer ``ray_shift(ground_xyz, col, row) -> (..., 3)``: the
    displacement, in the rays' frame, from the straight ray to the point actually seen at a
    ground point (atmospheric refraction of satellite images).  The hit G then solves
    G = first hit of the ray moved by shift(G), by ``ray_shift_passes`` re-intersections.

    Parameters
    ----------
    sensor : LineOfSightSensor or HeightLocalizingSensor
    col, row : array_like, one shape
        Pixel coordinates.
    dem : DEM
    tolerance_m : float
        Height change that ends the fixed-point iteration.
    chunk : int
        Rays processed at once (bounds memory).
    ray_shift_passes : int
        Re-intersections for sensors with ``ray_shift``.

    Returns
    -------
    x, y, h : ndarray
        Ground points in the sensor's ``crs`` (h ellipsoidal, or Z in a local frame).
    status : ndarray of bool
    """
    col = np.asarray(col, dtype=float)
    row = np.asarray(row, dtype=float)
    shape = np.broadcast_shapes(col.shape, row.shape)
    col, row = np.broadcast_to(col, shape).ravel(), np.broadcast_to(row, shape).ravel()
    out = [np.full(col.size, np.nan) for _ in range(3)] + [np.zeros(col.size, dtype=bool)]
    if hasattr(sensor, "line_of_sight"):
        for i0 in range(0, col.size, chunk):
            sl = slice(i0, i0 + chunk)
            origin, direction = sensor.line_of_sight(col[sl], row[sl])
            frame_crs = getattr(sensor, "cartesian_crs", None)
            hits = intersect_rays(origin, direction, dem, cartesian_crs=frame_crs)
            if hasattr(sensor, "ray_shift"):
                # a ray bent near the ground (refraction): the point seen is the straight ray's
                # point moved by shift(G); G = first hit of the ray moved by shift(G), a fixed
                # point reached in a few passes (the shift varies by millimetres per metre)
                for _ in range(ray_shift_passes):
                    shift = sensor.ray_shift(np.where(hits.status[:, None], hits.xyz, np.nan), col[sl], row[sl])
                    hits = intersect_rays(origin + shift, direction, dem, cartesian_crs=frame_crs)
            gx, gy, gh = transform_xyz(dem.crs, sensor.crs, hits.x, hits.y, hits.h)
            out[0][sl], out[1][sl], out[2][sl], out[3][sl] = gx, gy, gh, hits.status & np.isfinite(gx)
    elif hasattr(sensor, "localize"):
        hmin, hmax = dem.height_range()
        h = np.full(col.size, 0.5 * (hmin + hmax))
        done = np.zeros(col.size, dtype=bool)
        x = y = None
        for _ in range(max_iterations):
            x, y, st = sensor.localize(col, row, h)
            dx, dy = transform_xy(sensor.crs, dem.crs, x, y)
            h_new = dem.heights(dx, dy)
            done = st & np.isfinite(h_new) & (np.abs(h_new - h) < tolerance_m)
            h = np.where(np.isfinite(h_new), h_new, h)
            if np.all(done | ~np.isfinite(h_new)):
                break
        x, y, st = sensor.localize(col, row, h)
        status = done & st
        out = [np.where(status, x, np.nan), np.where(status, y, np.nan), np.where(status, h, np.nan), status]
    else:
        raise InputError(
            f"localize_on_dem: the sensor {type(sensor).__name__} has neither 'line_of_sight' nor 'localize'"
        )
    return tuple(a.reshape(shape) for a in out)
