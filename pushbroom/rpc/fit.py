"""Fit an RPC00B model to any sensor model (terrain-independent fit).

Two entry points, one fit:

- :func:`fit_rpc_to_sensor`: a sensor with geodetic ground coordinates and an inverse
  (``localize(col, row, h)``), e.g. a rigorous satellite or line-scanner model.  Method of
  Tao & Hu (2001): a grid of image points (columns x rows of the image) is localised on several
  height layers (ellipsoidal heights h_min .. h_max); these ground points and their pixels are
  the fitting nodes.  The nodes cover exactly the image, so the fit spends nothing on the
  corners of a lon/lat box the image does not reach (where a model may not even be defined:
  a trajectory that ends with the image), and the errors reported are errors in the image.
- :func:`fit_rpc`: any vectorised ``project(lon, lat, h) -> (col, row)`` over a given ground
  box (a corrected RPC, a function without an inverse): the nodes are a 3D grid over the box,
  projected.

The offsets and scales normalise the nodes' ground box and image extent to [-1, 1].  For each
image coordinate y the ratio y = N(m) / D(m), D(0) = 1, is linearised as

    N . m - y (D[1:] . m[1:]) = y,

39 unknowns, solved by regularised (Tikhonov) weighted least squares

    (A^T W A + lambda s I) x = A^T W y,   s = trace(A^T W A) / 39,

with the weights W = 1 / D_k^2 of the previous solution (iteratively, so that the residuals
minimised tend to the true ones, (N - y D) / D).  The linearised problem knows nothing of the
denominator between the nodes: with too little regularisation a denominator can vanish close
to the image (a pole, hundreds of pixels off at points between the nodes: measured on the CTX
image of ``../shared/data/usgscsm``, lambda = 1e-10 gives 130 px where 1e-12 gives 1.5 px),
with too much the fit is biased.  ``regularisation="auto"`` (the default) therefore fits with
each lambda of :data:`REGULARISATION_CANDIDATES` and keeps the one whose largest error at the
centres of the fitting grid's cells (points between the nodes, projected by the model) is
smallest.  The fit is then checked on an independent, denser grid whose nodes sit at the centres
of its own cells: the report gives its maximum and RMS errors in pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.errors import InputError, NotSolvableError

from .model import OFFSET_LIMITS, RPC, monomials

__all__ = ["height_range", "fit_rpc", "fit_rpc_to_sensor", "FitReport", "ground_grid", "REGULARISATION_CANDIDATES"]

#: lambda tried by ``regularisation="auto"`` (relative to the mean diagonal of the normal equations)
REGULARISATION_CANDIDATES = (1e-12, 1e-11, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6)


@dataclass(frozen=True)
class FitReport:
    """How well the fitted RPC reproduces the sensor model (pixels).

    Attributes
    ----------
    max_error_px, rms_error_px : float
        Over the independent check grid, of the image distance |fitted - model|.
    fit_max_error_px, fit_rms_error_px : float
        Over the fitting nodes.
    n_fit, n_check : int
        Nodes and check points used (points the model could not project or localise are left out).
    regularisation : float
        The lambda of the fit (chosen, or given).
    """

    max_error_px: float
    rms_error_px: float
    fit_max_error_px: float
    fit_rms_error_px: float
    n_fit: int
    n_check: int
    regularisation: float = float("nan")

    def as_dict(self) -> dict:
        """The report as JSON-ready numbers (None where a figure is not a number: no check point projected)."""
        number = lambda v: float(v) if np.isfinite(v) else None  # noqa: E731
        return {
            "check_grid": {"points": self.n_check, "max_px": number(self.max_error_px), "rms_px": number(self.rms_error_px)},
            "fit_grid": {"points": self.n_fit, "max_px": number(self.fit_max_error_px),
                         "rms_px": number(self.fit_rms_error_px)},
            "regularisation": number(self.regularisation),
        }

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


def _validate_options(grid, check_grid, regularisation, iterations, what):
    grid = tuple(int(g) for g in grid)
    check_grid = tuple(int(g) for g in check_grid)
    for name, shape in (("grid", grid), ("check_grid", check_grid)):
        if len(shape) != 3 or min(shape) < 4:
            raise InputError(f"{name}: expected {what} with n >= 4 each, found {shape}")
    if not (isinstance(regularisation, str) and regularisation == "auto") and not (
            isinstance(regularisation, (int, float)) and regularisation >= 0 and np.isfinite(regularisation)):
        raise InputError(f"regularisation: expected 'auto' or a finite number >= 0, found {regularisation!r}")
    if int(iterations) < 1:
        raise InputError(f"iterations: expected an integer >= 1, found {iterations!r}")
    return grid, check_grid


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


class _Points:
    """Ground points (lon, lat, h) and their pixels (col, row), 1-D arrays of one length."""

    def __init__(self, lon, lat, h, col, row):
        self.lon, self.lat, self.h, self.col, self.row = lon, lat, h, col, row

    def select(self, keep):
        return _Points(*(a[keep] for a in (self.lon, self.lat, self.h, self.col, self.row)))

    def __len__(self):
        return len(self.lon)

    def errors(self, rpc):
        """|RPC - model| (px) at the points; inf where the RPC has no finite value (a pole)."""
        if not len(self):
            return np.zeros(0)
        with np.errstate(all="ignore"):
            col, row = rpc.project(self.lon, self.lat, self.h)
            error = np.hypot(col - self.col, row - self.row)
        return np.where(np.isfinite(error), error, np.inf)


def _fit_nodes(nodes: _Points, bounds, regularisation, iterations, validation, width, height):
    """The RPC through ``nodes`` and its lambda: the given one, or for ``"auto"`` the candidate
    with the smallest maximum error at the ``validation`` points (module docstring)."""
    offsets = dict(
        lon_off=(bounds[0] + bounds[1]) / 2, lon_scale=(bounds[1] - bounds[0]) / 2,
        lat_off=(bounds[2] + bounds[3]) / 2, lat_scale=(bounds[3] - bounds[2]) / 2,
        height_off=(bounds[4] + bounds[5]) / 2, height_scale=(bounds[5] - bounds[4]) / 2,
        samp_off=(nodes.col.max() + nodes.col.min()) / 2, samp_scale=max((nodes.col.max() - nodes.col.min()) / 2, 1e-3),
        line_off=(nodes.row.max() + nodes.row.min()) / 2, line_scale=max((nodes.row.max() - nodes.row.min()) / 2, 1e-3),
    )  # fmt: skip
    m = monomials(
        (nodes.lon - offsets["lon_off"]) / offsets["lon_scale"],
        (nodes.lat - offsets["lat_off"]) / offsets["lat_scale"],
        (nodes.h - offsets["height_off"]) / offsets["height_scale"],
    )
    samp = (nodes.col - offsets["samp_off"]) / offsets["samp_scale"]
    line = (nodes.row - offsets["line_off"]) / offsets["line_scale"]
    candidates = REGULARISATION_CANDIDATES if isinstance(regularisation, str) else (float(regularisation),)
    best = None
    for lam in candidates:
        samp_num, samp_den = _solve_ratio(m, samp, lam, iterations)
        line_num, line_den = _solve_ratio(m, line, lam, iterations)
        try:
            rpc = RPC(line_num=line_num, line_den=line_den, samp_num=samp_num, samp_den=samp_den, width=width,
                      height=height, **offsets)
        except InputError:
            if len(candidates) == 1:
                raise
            continue  # coefficients beyond RPC00B's range: not a candidate
        if len(candidates) == 1:
            return rpc, lam
        worst = float(np.max(validation.errors(rpc), initial=0.0))
        if best is None or worst < best[0]:
            best = (worst, lam, rpc)
    if best is None:
        raise NotSolvableError("RPC fit: no regularisation gives coefficients RPC00B can hold")
    return best[2], best[1]


def _report(rpc, lam, nodes: _Points, check: _Points) -> FitReport:
    fit_error = nodes.errors(rpc)
    check_error = check.errors(rpc)
    return FitReport(
        max_error_px=float(np.max(check_error)) if len(check) else float("nan"),
        rms_error_px=float(np.sqrt(np.mean(check_error**2))) if len(check) else float("nan"),
        fit_max_error_px=float(np.max(fit_error)),
        fit_rms_error_px=float(np.sqrt(np.mean(fit_error**2))),
        n_fit=len(nodes),
        n_check=len(check),
        regularisation=float(lam),
    )


def fit_rpc(
    project,
    bounds,
    grid=(15, 15, 7),
    check_grid=(30, 30, 13),
    regularisation="auto",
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
    regularisation : "auto" or float
        Tikhonov weight lambda relative to the mean diagonal of the normal equations; "auto"
        chooses it (module docstring) with the centres of the fitting grid's cells.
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
    grid, check_grid = _validate_options(grid, check_grid, regularisation, iterations, "(n_lon, n_lat, n_h)")

    def projected(lon, lat, h):
        col, row = _project(project, lon, lat, h)
        return _Points(lon, lat, h, col, row).select(np.isfinite(col) & np.isfinite(row))

    nodes = projected(*ground_grid(bounds, grid))
    if len(nodes) < 39:
        raise NotSolvableError(
            f"RPC fit: the model projects only {len(nodes)} of {int(np.prod(grid))} grid points; at least 39 are "
            "needed (check that bounds cover the image)"
        )
    # the cells' centres of the fitting grid: between its nodes, where a pole would show
    validation = projected(*ground_grid(bounds, tuple(n - 1 for n in grid), offset=0.5)) \
        if isinstance(regularisation, str) else None
    rpc, lam = _fit_nodes(nodes, bounds, regularisation, iterations, validation, width, height)
    return rpc, _report(rpc, lam, nodes, projected(*ground_grid(bounds, check_grid, offset=0.5)))


def _validate_heights(heights):
    try:
        low, high = (float(h) for h in heights)
    except (TypeError, ValueError):
        raise InputError(f"heights: expected two numbers (h_min, h_max) in metres, found {heights!r}") from None
    if not (np.isfinite(low) and np.isfinite(high) and high > low):
        raise InputError(f"heights: expected (h_min, h_max) with h_max > h_min, found {heights!r}")
    limit = OFFSET_LIMITS["height_off"]  # what an RPC00B can hold
    if max(abs(low), abs(high)) > limit:
        raise InputError(f"heights: expected heights within +-{limit:g} m (the RPC00B height offset limit), "
                         f"found {low:g} .. {high:g} m")
    return low, high


def _image_grid(sensor, shape, rows, heights, kind):
    """Axes (col, row, h) of an image grid of ``shape`` nodes over the image and the heights.

    ``kind``: ``"nodes"`` from the first to the last value, ``"between"`` the centres of the
    cells of that grid (n - 1 per axis, midway between its nodes), ``"centres"`` the centres of
    n equal cells (an independent grid).
    """
    axes = []
    for (low, high), n in zip(((0.0, sensor.width - 1.0), rows, heights), shape):
        if kind == "centres":
            axes.append(low + (high - low) * (np.arange(n) + 0.5) / n)
        else:
            nodes = np.linspace(low, high, n)
            axes.append(nodes if kind == "nodes" else (nodes[1:] + nodes[:-1]) / 2)
    return axes


def _localized(sensor, axes, centre=None):
    """The pixels of the grid ``axes`` that reach the ground, with their ground points (longitudes within
    180 degrees of ``centre``, when given: a scene across the antimeridian keeps its own width)."""
    col, row, h = (a.ravel() for a in np.meshgrid(*axes, indexing="ij"))
    lon, lat, ok = sensor.localize(col, row, h)
    lon, lat = np.asarray(lon, dtype=float), np.asarray(lat, dtype=float)
    ok = np.asarray(ok, dtype=bool) & np.isfinite(lon) & np.isfinite(lat)
    if centre is not None:
        lon = centre + (lon - centre + 180.0) % 360.0 - 180.0
    return _Points(lon, lat, h, col, row).select(ok)


def fit_rpc_to_sensor(sensor, heights, first_row: float = 0.0, grid=(15, 15, 7), check_grid=(30, 30, 13),
                      regularisation="auto", iterations: int = 3):
    """An RPC00B fitted to a sensor with geodetic ground coordinates, over its image (module docstring).

    Parameters
    ----------
    sensor : object
        ``width``, ``height`` and ``localize(col, row, h) -> (lon, lat, ok)`` (degrees, ellipsoidal
        metres), as in the sensor interface of :mod:`pushbroom.georef.adapters`: e.g.
        :class:`~pushbroom.georef.adapters.SatelliteSensor`, or a Cartesian sensor seen through
        :class:`~pushbroom.georef.adapters.GeodeticSensor`.
    heights : (float, float)
        h_min < h_max (m above the ellipsoid, within +-100 km): the height layers span them.
    first_row : float
        The image rows of the grid run from here to the last (an image whose first rows the
        trajectory does not cover).
    grid : (int, int, int)
        Fitting nodes: columns, rows and height layers (>= 4 each).
    check_grid : (int, int, int)
        Independent check points at the centres of the cells of this image grid.
    regularisation, iterations
        As for :func:`fit_rpc`.

    Returns
    -------
    rpc : RPC
        Its ground box is that of the nodes, longitudes unwrapped about the scene's centre (they
        may exceed 180 degrees across the antimeridian, which RPC00B allows).
    report : FitReport
        Errors of the RPC at the check points' pixels, of which the sensor's ``localize`` gives
        the ground points.

    Raises
    ------
    NotSolvableError
        When fewer than 39 grid points reach the ground at those heights (the model does not see
        it there).
    """
    low, high = _validate_heights(heights)
    grid, check_grid = _validate_options(grid, check_grid, regularisation, iterations, "(n_col, n_row, n_h)")
    rows, layers = (float(first_row), sensor.height - 1.0), (low, high)
    nodes = _localized(sensor, _image_grid(sensor, grid, rows, layers, "nodes"))
    if len(nodes) < 39:
        raise NotSolvableError(
            f"RPC fit: only {len(nodes)} of {int(np.prod(grid))} image grid points reach the ground at heights "
            f"{low:g} .. {high:g} m; at least 39 are needed (does the model see the ground there?)")
    radians = np.radians(nodes.lon)
    centre = float(np.degrees(np.arctan2(np.mean(np.sin(radians)), np.mean(np.cos(radians)))))
    nodes.lon = centre + (nodes.lon - centre + 180.0) % 360.0 - 180.0
    bounds = (float(nodes.lon.min()), float(nodes.lon.max()), float(nodes.lat.min()), float(nodes.lat.max()), low, high)
    if not (bounds[1] > bounds[0] and bounds[3] > bounds[2]):
        raise NotSolvableError(f"RPC fit: the image's ground points span no area (lon {bounds[0]:g} .. {bounds[1]:g}, "
                               f"lat {bounds[2]:g} .. {bounds[3]:g})")
    # "auto": judged between the nodes, where a pole would show
    validation = _localized(sensor, _image_grid(sensor, grid, rows, layers, "between"), centre) \
        if isinstance(regularisation, str) else None
    rpc, lam = _fit_nodes(nodes, bounds, regularisation, iterations, validation, int(sensor.width), int(sensor.height))
    check = _localized(sensor, _image_grid(sensor, check_grid, rows, layers, "centres"), centre)
    return rpc, _report(rpc, lam, nodes, check)


def height_range(z, margin_fraction: float = 0.1, minimum_margin_m: float = 20.0):
    """(z_min, z_max) (of a block's points, for the RPCs fitted to its images), widened by 10 % of their range, at least 20 m each side."""
    z = np.asarray(z, dtype=float)
    z = z[np.isfinite(z)]
    low, high = float(z.min()), float(z.max())
    margin = max(margin_fraction * (high - low), minimum_margin_m)
    return low - margin, high + margin
