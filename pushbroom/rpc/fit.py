"""Fit an RPC00B model to any ground-to-image function (terrain-independent fit).

The sensor model to approximate is a vectorised callable ``project(lon, lat, h) -> (col, row)``
(degrees, degrees, metres -> pixels in the convention of docs/project-format.md); rigorous line scanners,
frame cameras or a corrected RPC plug in alike.

Method (terrain-independent, Tao & Hu 2001): a 3D grid of ground points over the given ground
box at several heights is projected; the offsets and scales normalise the box and the projected
image coordinates to [-1, 1].  For each image coordinate y the ratio y = N(m) / D(m), D(0) = 1,
is linearised as

    N . m - y (D[1:] . m[1:]) = y,

39 unknowns, solved by regularised (Tikhonov) weighted least squares

    (A^T W A + lambda s I) x = A^T W y,   s = trace(A^T W A) / 39,

with the weights W = 1 / D_k^2 of the previous solution (iteratively, so that the residuals
minimised tend to the true ones, (N - y D) / D).  The fit is checked on an independent, denser
grid whose nodes sit at the centres of its own cells (with the default grids none of them is a
fitting node): the report gives its maximum and RMS errors in pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.errors import InputError, NotSolvableError

from .model import RPC, monomials

__all__ = ["fit_rpc", "fit_rpc_to_sensor", "image_border", "FitReport", "ground_grid"]


@dataclass(frozen=True)
class FitReport:
    """How well the fitted RPC reproduces the sensor model (pixels).

    Attributes
    ----------
    max_error_px, rms_error_px : float
        Over the independent check grid, of the image distance |fitted - model|.
    fit_max_error_px, fit_rms_error_px : float
        Over the fitting grid.
    n_fit, n_check : int
        Ground points used (points the model could not project are left out).
    """

    max_error_px: float
    rms_error_px: float
    fit_max_error_px: float
    fit_rms_error_px: float
    n_fit: int
    n_check: int

    def __str__(self):
        return (
            f"RPC fit: check grid max {self.max_error_px:.3g} px, RMS {self.rms_error_px:.3g} px "
            f"({self.n_check} points); fit grid max {self.fit_max_error_px:.3g} px ({self.n_fit} points)"
        )


def ground_grid(bounds, shape, offset=0.0):
    """Ground points (lon, lat, h) of a regular grid over ``bounds``, flattened.

    ``shape`` = (n_lon, n_lat, n_h); ``offset`` in grid steps shifts every node (0.5 puts the
    nodes between those of the unshifted grid; the outer half cell is then dropped).
    """
    axes = []
    for (low, high), n in zip(zip(bounds[0::2], bounds[1::2]), shape):
        if offset:
            step = (high - low) / n
            axes.append(low + step * (np.arange(n) + offset))
        else:
            axes.append(np.linspace(low, high, n))
    lon, lat, h = np.meshgrid(*axes, indexing="ij")
    return lon.ravel(), lat.ravel(), h.ravel()


def _validate_bounds(bounds):
    try:
        bounds = tuple(float(b) for b in bounds)
    except (TypeError, ValueError):
        raise InputError(f"bounds: expected (lon_min, lon_max, lat_min, lat_max, h_min, h_max), found {bounds!r}") from None
    if len(bounds) != 6 or not all(np.isfinite(bounds)):
        raise InputError(f"bounds: expected 6 finite numbers (lon_min, lon_max, lat_min, lat_max, h_min, h_max), found {bounds!r}")
    for name, low, high in zip(("lon", "lat", "h"), bounds[0::2], bounds[1::2]):
        if not high > low:
            raise InputError(f"bounds: {name}_max must exceed {name}_min, found {low} .. {high}")
    return bounds


def _project(function, lon, lat, h):
    col, row = function(lon, lat, h)
    col = np.asarray(col, dtype=float).ravel()
    row = np.asarray(row, dtype=float).ravel()
    if col.shape != lon.shape or row.shape != lon.shape:
        raise InputError(f"project function: expected (col, row) of shape {lon.shape}, found {col.shape} and {row.shape}")
    return col, row


def _solve_ratio(m, y, regularisation, iterations):
    """Numerator (20) and denominator (20, d[0] = 1) of y ~ N.m / D.m by reweighted ridge LSQ."""
    A = np.hstack([m, -y[:, None] * m[:, 1:]])
    weight = np.ones(len(y))
    for _ in range(iterations):
        Aw = A * weight[:, None]
        normal = Aw.T @ A
        rhs = Aw.T @ y
        normal[np.diag_indices_from(normal)] += regularisation * np.trace(normal) / normal.shape[0]
        try:
            x = np.linalg.solve(normal, rhs)
        except np.linalg.LinAlgError:
            raise NotSolvableError("RPC fit: singular normal equations (too few distinct ground points)") from None
        denominator = 1.0 + m[:, 1:] @ x[20:]
        weight = 1.0 / denominator**2
    return x[:20], np.r_[1.0, x[20:]]


def fit_rpc(
    project,
    bounds,
    grid=(15, 15, 7),
    check_grid=(30, 30, 13),
    regularisation: float = 1e-12,
    iterations: int = 3,
    width=None,
    height=None,
):
    """Fit an RPC00B model to ``project`` over a ground box.

    Parameters
    ----------
    project : callable
        ``project(lon, lat, h) -> (col, row)``, vectorised over 1-D arrays (degrees, degrees,
        metres -> pixels, (0, 0) = centre of the top-left pixel).  NaN marks points it cannot
        project; they are left out.
    bounds : sequence of 6 floats
        (lon_min, lon_max, lat_min, lat_max, h_min, h_max) of the ground the image covers.
    grid : (int, int, int)
        Fitting nodes along lon, lat and h (at least 4 heights to determine the cubic in h).
    check_grid : (int, int, int)
        Independent check points at the cell centres of this grid (offset by half a step).
    regularisation : float
        Tikhonov weight lambda relative to the mean diagonal of the normal equations.
    iterations : int
        Reweighting passes (1 = plain linearised least squares).
    width, height : int, optional
        Image size recorded in the RPC.

    Returns
    -------
    rpc : RPC
    report : FitReport
    """
    bounds = _validate_bounds(bounds)
    grid = tuple(int(g) for g in grid)
    if len(grid) != 3 or min(grid[:2]) < 4 or grid[2] < 4:
        raise InputError(f"grid: expected (n_lon, n_lat, n_h) with n >= 4 each, found {grid}")
    if not (regularisation >= 0 and np.isfinite(regularisation)):
        raise InputError(f"regularisation: expected a finite number >= 0, found {regularisation!r}")
    if int(iterations) < 1:
        raise InputError(f"iterations: expected an integer >= 1, found {iterations!r}")
    lon, lat, h = ground_grid(bounds, grid)
    col, row = _project(project, lon, lat, h)
    good = np.isfinite(col) & np.isfinite(row)
    if good.sum() < 39:
        raise NotSolvableError(
            f"RPC fit: the model projects only {int(good.sum())} of {len(lon)} grid points; at least 39 are needed "
            "(check that bounds cover the image)"
        )
    lon, lat, h, col, row = lon[good], lat[good], h[good], col[good], row[good]
    offsets = dict(
        lon_off=(bounds[0] + bounds[1]) / 2, lon_scale=(bounds[1] - bounds[0]) / 2,
        lat_off=(bounds[2] + bounds[3]) / 2, lat_scale=(bounds[3] - bounds[2]) / 2,
        height_off=(bounds[4] + bounds[5]) / 2, height_scale=(bounds[5] - bounds[4]) / 2,
        samp_off=(col.max() + col.min()) / 2, samp_scale=max((col.max() - col.min()) / 2, 1e-9),
        line_off=(row.max() + row.min()) / 2, line_scale=max((row.max() - row.min()) / 2, 1e-9),
    )  # fmt: skip
    m = monomials(
        (lon - offsets["lon_off"]) / offsets["lon_scale"],
        (lat - offsets["lat_off"]) / offsets["lat_scale"],
        (h - offsets["height_off"]) / offsets["height_scale"],
    )
    samp_num, samp_den = _solve_ratio(m, (col - offsets["samp_off"]) / offsets["samp_scale"], regularisation, iterations)
    line_num, line_den = _solve_ratio(m, (row - offsets["line_off"]) / offsets["line_scale"], regularisation, iterations)
    rpc = RPC(line_num=line_num, line_den=line_den, samp_num=samp_num, samp_den=samp_den, width=width, height=height, **offsets)

    fit_error = np.hypot(*(np.stack(rpc.project(lon, lat, h)) - np.stack([col, row])))
    lon_c, lat_c, h_c = ground_grid(bounds, check_grid, offset=0.5)
    col_c, row_c = _project(project, lon_c, lat_c, h_c)
    ok = np.isfinite(col_c) & np.isfinite(row_c)
    check_error = np.hypot(*(np.stack(rpc.project(lon_c[ok], lat_c[ok], h_c[ok])) - np.stack([col_c[ok], row_c[ok]])))
    report = FitReport(
        max_error_px=float(np.max(check_error)) if ok.any() else float("nan"),
        rms_error_px=float(np.sqrt(np.mean(check_error**2))) if ok.any() else float("nan"),
        fit_max_error_px=float(np.max(fit_error)),
        fit_rms_error_px=float(np.sqrt(np.mean(fit_error**2))),
        n_fit=int(len(lon)),
        n_check=int(ok.sum()),
    )
    return rpc, report


def image_border(width, height, first_row: float = 0.0, across: int = 9, along: int = 33):
    """(col, row) of points along the border of an image: ``across`` per row edge, ``along`` per column edge."""
    c = np.linspace(0.0, width - 1.0, across)
    r = np.linspace(first_row, height - 1.0, along)
    col = np.concatenate([c, c, np.zeros(along), np.full(along, width - 1.0)])
    row = np.concatenate([np.full(across, first_row), np.full(across, height - 1.0), r, r])
    return col, row


def fit_rpc_to_sensor(sensor, heights, **fit_options):
    """An RPC00B fitted to a sensor whose ground coordinates are geodetic (lon deg, lat deg, h m).

    ``sensor`` follows the sensor interface of :mod:`pushbroom.georef.adapters` (``width``,
    ``height``, ``localize(col, row, h) -> (lon, lat, ok)``, ``project(lon, lat, h) -> (col, row,
    ok)``), e.g. :class:`pushbroom.georef.adapters.SatelliteSensor`.  The ground box is the image
    border localised at the lowest and the highest of ``heights`` (padded by 1 % of its extent, so
    that the RPC also holds just outside the image); :func:`fit_rpc` does the rest.

    Returns
    -------
    rpc : RPC
    report : FitReport
    """
    low, high = (float(h) for h in heights)
    if not (np.isfinite(low) and np.isfinite(high) and high > low):
        raise InputError(f"heights: expected (h_min, h_max) with h_max > h_min, found {heights!r}")
    col, row = image_border(sensor.width, sensor.height)
    lon, lat = [], []
    for h in (low, high):
        x, y, ok = sensor.localize(col, row, np.full(col.shape, h))
        lon.append(np.asarray(x)[ok])
        lat.append(np.asarray(y)[ok])
    lon, lat = np.concatenate(lon), np.concatenate(lat)
    if len(lon) < 4:
        raise NotSolvableError(f"RPC fit: the image border reaches the ground at only {len(lon)} of {2 * len(col)} "
                               f"points at heights {low:g} .. {high:g} m; no ground box to fit over")
    pad_lon, pad_lat = 0.01 * np.ptp(lon), 0.01 * np.ptp(lat)
    bounds = (lon.min() - pad_lon, lon.max() + pad_lon, lat.min() - pad_lat, lat.max() + pad_lat, low, high)

    def project(lon_deg, lat_deg, h_m):
        c, r, ok = sensor.project(lon_deg, lat_deg, h_m)
        return np.where(ok, c, np.nan), np.where(ok, r, np.nan)

    return fit_rpc(project, bounds, width=int(sensor.width), height=int(sensor.height), **fit_options)
