"""Refinement of one RPC from ground control points (bias compensation in image space).

The image-space correction of :mod:`pushbroom.rpc.correction` (``shift``, ``shift_drift`` or
``affine``) is estimated by least squares from control points whose ground coordinates are
known and whose image coordinates were measured:

    minimise  sum_i |(col, row)_i - corrected_rpc(lon_i, lat_i, h_i)|^2 / sigma_i^2,

through the shared adjustment core, as a block of one RPC image whose points are all fixed
control points (:func:`pushbroom.rpc.block.adjust_rpc_block`, the satellite images of a block).  The result is exported as a plain RPC00B
(:func:`pushbroom.rpc.correction.corrected_rpc`) so that GDAL and rasterio use the refined model.

Grodecki & Dial 2003 (PE&RS 69(1)); Fraser & Hanley 2003 (PE&RS 69(1)), 2005 (PE&RS 71(8)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.adjustment.solver import SolverOptions
from frame.adjustment.statistics import AdjustmentStatistics
from frame.errors import InputError

from .block import GroundControl, ImagePoints, adjust_rpc_block
from .correction import apply_correction
from .model import RPC

__all__ = ["ControlPoints", "Refinement", "refine", "ResidualStatistics", "projection_residuals_px", "LeaveOneOut",
           "leave_one_out"]


@dataclass
class ControlPoints:
    """Ground control points measured in one image.

    Attributes
    ----------
    lon, lat : array_like (n,)
        Degrees.
    h : array_like (n,)
        Ellipsoidal height, metres.
    col, row : array_like (n,)
        Measured image coordinates, pixels ((0, 0) = centre of the top-left pixel).
    sigma_px : float or array_like (n,)
        Standard deviation of the image measurements, pixels.
    ids : sequence of str, optional
    """

    lon: object
    lat: object
    h: object
    col: object
    row: object
    sigma_px: object = 1.0
    ids: object = None

    @classmethod
    def from_array(cls, array, sigma_px=1.0):
        """From an (n, 5) array of lon, lat, h, col, row."""
        array = np.asarray(array, dtype=float)
        if array.ndim != 2 or array.shape[1] != 5:
            raise InputError(f"control: expected an (n, 5) array of lon, lat, h, col, row, found shape {array.shape}")
        return cls(*array.T, sigma_px=sigma_px)


@dataclass
class Refinement:
    """Result of :func:`refine`.

    Attributes
    ----------
    rpc : RPC
        The refined model as plain RPC00B, with ERR_BIAS and ERR_RAND of the refinement
        (:mod:`pushbroom.rpc.accuracy`).
    correction, correction_sigma : ndarray (6,)
        (a0, a1, a2, b0, b1, b2) px and posterior standard deviations (0 where not estimated).
    residuals_px : ndarray (n, 2)
        Corrected projection minus measurement at the control points.
    rmse_px : float
        sqrt(mean v^2) over both coordinates: the RMS per coordinate (the radial RMS is
        sqrt(2) times it for equal axes; :class:`ResidualStatistics` gives both).
    sigma0 : float
        Posterior standard deviation of unit weight (NaN without redundancy).
    redundancy : int
        2n - u: observations less free coefficients.
    export_error_px : float
        0 when the export is exact, else the fit's maximum error.
    ground_sample_distance_m : float
        g of :func:`pushbroom.rpc.accuracy.ground_sample_distance_m`.
    converged : bool
    statistics : AdjustmentStatistics
        The core's statistics of the refinement (redundancy numbers, w-tests and minimal
        detectable blunders of every control point).
    """

    rpc: RPC
    correction: np.ndarray
    correction_sigma: np.ndarray
    residuals_px: np.ndarray
    rmse_px: float
    sigma0: float
    export_error_px: float
    converged: bool
    statistics: AdjustmentStatistics = None
    redundancy: int = 0
    ground_sample_distance_m: float = float("nan")


@dataclass(frozen=True)
class ResidualStatistics:
    """Image residuals of a set of points, per axis and radial (pixels).

    rms_col = sqrt(mean v_col^2), rms_row = sqrt(mean v_row^2), rms_radial = sqrt(mean (v_col^2 +
    v_row^2)) = sqrt(rms_col^2 + rms_row^2), max_radial = max sqrt(v_col^2 + v_row^2), over the
    ``points`` rows whose residuals are finite (``missing`` the others: not projected, or not
    determined without the point).
    """

    points: int
    rms_col: float
    rms_row: float
    rms_radial: float
    max_radial: float
    missing: int = 0

    @classmethod
    def of(cls, residuals_px) -> "ResidualStatistics":
        from frame.adjustment.accuracy import difference_table

        v = np.asarray(residuals_px, dtype=float).reshape(-1, 2)
        finite = np.all(np.isfinite(v), axis=1)
        table = difference_table(v[finite], np.zeros_like(v[finite]), axes=("col", "row"))
        if table is None:
            return cls(0, *(float("nan"),) * 4, missing=int(len(v)))
        rms_col, rms_row = table["rmse"]["col"], table["rmse"]["row"]
        return cls(int(finite.sum()), rms_col, rms_row, float(np.hypot(rms_col, rms_row)),
                   float(np.max(np.hypot(v[finite, 0], v[finite, 1]))), int((~finite).sum()))


def _arrays(control):
    """(ids, lon, lat, h, col, row, sigma) of control points as arrays of one length."""
    if not isinstance(control, ControlPoints):
        control = ControlPoints.from_array(control)
    lon = np.asarray(control.lon, dtype=float).ravel()
    n = len(lon)
    ids = np.asarray(control.ids).astype(str) if control.ids is not None else np.array([f"gcp{i}" for i in range(n)])
    columns = [np.asarray(getattr(control, name), dtype=float).ravel() for name in ("lat", "h", "col", "row")]
    sigma = np.asarray(control.sigma_px, dtype=float).ravel()
    if sigma.size == 1:
        sigma = np.full(n, sigma[0])
    return ids, lon, *columns, sigma  # lengths are checked by ImagePoints and GroundControl


def _adjust(rpc, ids, lon, lat, h, col, row, sigma, model, options, export, export_options):
    n = len(lon)
    observations = ImagePoints(ids, np.zeros(n, dtype=np.int64), col, row, sigma)
    ground = GroundControl(ids, lon, lat, h, sigma_m=0.0)
    return adjust_rpc_block([rpc], observations, ground, model=model, options=options, export=export,
                            **export_options)


def refine(rpc: RPC, control, model: str = "affine", options: SolverOptions | None = None, **export_options) -> Refinement:
    """Estimate an image-space correction of ``rpc`` from control points.

    Parameters
    ----------
    rpc : RPC
    control : ControlPoints or array_like (n, 5)
        lon, lat (deg), h (m), col, row (px).
    model : {"shift", "shift_drift", "affine"}
        Needs at least 1, 2 (on different rows) or 3 (not collinear) control points.
    options : SolverOptions, optional

    Returns
    -------
    Refinement
        Its ``rpc`` carries ERR_BIAS and ERR_RAND of the refinement (metres per horizontal axis,
        :mod:`pushbroom.rpc.accuracy`).

    Raises
    ------
    NotSolvableError
        Too few or collinear control points for the model.
    InputError
        NaN or malformed control.
    """
    from .accuracy import rpc00b_errors_m

    if not isinstance(rpc, RPC):
        raise InputError(f"rpc: expected an RPC, found {type(rpc).__name__}")
    arrays = _arrays(control)
    result = _adjust(rpc, *arrays, model, options, True, export_options)
    redundancy = int(result.redundancy)
    err_bias, err_rand, gsd = rpc00b_errors_m(rpc, result.residuals_px, redundancy, result.corrections_sigma[0])
    return Refinement(
        rpc=result.rpcs[0].replace(err_bias=err_bias, err_rand=err_rand),
        correction=result.corrections[0],
        correction_sigma=result.corrections_sigma[0],
        residuals_px=result.residuals_px,
        rmse_px=result.rmse_px,
        sigma0=result.sigma0,
        export_error_px=float(result.export_error_px[0]),
        converged=result.converged,
        statistics=result.statistics,
        redundancy=redundancy,
        ground_sample_distance_m=gsd,
    )


def projection_residuals_px(rpc: RPC, control, correction=None) -> np.ndarray:
    """(col, row) of the control's ground points by ``rpc`` (with the image-space ``correction``
    (6,) of :mod:`pushbroom.rpc.correction`, when given) minus their measurements, (n, 2) px;
    NaN where the projection is not finite or outside the model's domain."""
    _, lon, lat, h, col, row, _ = _arrays(control)
    if correction is None:
        predicted_col, predicted_row, _ = rpc.project_status(lon, lat, h)
    else:
        predicted_col, predicted_row = apply_correction(rpc, correction, lon, lat, h)
    return np.stack([predicted_col - col, predicted_row - row], axis=-1)


@dataclass
class LeaveOneOut:
    """Each control point predicted by the refinement without it (:func:`leave_one_out`).

    Attributes
    ----------
    ids : ndarray of str (n,)
    residuals_px : ndarray (n, 2)
        Corrected projection (correction estimated without the point) minus its measurement;
        NaN where the other points cannot determine the model.
    reasons : list of str (n,)
        Empty, or why the point could not be predicted.
    """

    ids: np.ndarray
    residuals_px: np.ndarray
    reasons: list


def leave_one_out(rpc: RPC, control, model: str = "affine", options: SolverOptions | None = None) -> LeaveOneOut:
    """Predict every control point by the refinement of the others (cross-validation).

    For each point i the correction is estimated from the n - 1 other points (the same
    adjustment as :func:`refine`, without the RPC00B export) and point i is projected with it:
    e_i = corrected projection_(without i)(lon_i, lat_i, h_i) - (col_i, row_i).  RMS of e is a
    measure of how well the refined model predicts points that were not used, which the
    residuals of the fit (smaller by the redundancy) do not give.  n adjustments of n - 1 points.
    """
    from frame.errors import NotSolvableError

    ids, lon, lat, h, col, row, sigma = _arrays(control)
    n = len(ids)
    residuals = np.full((n, 2), np.nan)
    reasons = [""] * n
    for i in range(n):  # one adjustment per left-out point: n small problems, vectorised inside
        keep = np.arange(n) != i
        try:
            result = _adjust(rpc, ids[keep], lon[keep], lat[keep], h[keep], col[keep], row[keep], sigma[keep], model,
                             options, False, {})
        except NotSolvableError as exc:
            reasons[i] = str(exc).split(": ", 1)[-1]
            continue
        predicted = apply_correction(rpc, result.corrections[0], lon[i], lat[i], h[i])
        residuals[i] = (predicted[0] - col[i], predicted[1] - row[i])
    return LeaveOneOut(ids, residuals, reasons)
