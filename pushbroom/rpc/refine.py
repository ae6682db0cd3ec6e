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
from .model import RPC

__all__ = ["ControlPoints", "Refinement", "refine"]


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
        The refined model as plain RPC00B.
    correction, correction_sigma : ndarray (6,)
        (a0, a1, a2, b0, b1, b2) px and posterior standard deviations (0 where not estimated).
    residuals_px : ndarray (n, 2)
        Corrected projection minus measurement at the control points.
    rmse_px, sigma0 : float
    export_error_px : float
        0 when the export is exact, else the fit's maximum error.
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

    Raises
    ------
    NotSolvableError
        Too few or collinear control points for the model.
    InputError
        NaN or malformed control.
    """
    if not isinstance(rpc, RPC):
        raise InputError(f"rpc: expected an RPC, found {type(rpc).__name__}")
    if not isinstance(control, ControlPoints):
        control = ControlPoints.from_array(control)
    lon = np.asarray(control.lon, dtype=float).ravel()
    n = len(lon)
    ids = np.asarray(control.ids).astype(str) if control.ids is not None else np.array([f"gcp{i}" for i in range(n)])
    observations = ImagePoints(ids, np.zeros(n, dtype=np.int64), control.col, control.row, control.sigma_px)
    ground = GroundControl(ids, lon, control.lat, control.h, sigma_m=0.0)
    result = adjust_rpc_block([rpc], observations, ground, model=model, options=options, **export_options)
    return Refinement(
        rpc=result.rpcs[0],
        correction=result.corrections[0],
        correction_sigma=result.corrections_sigma[0],
        residuals_px=result.residuals_px,
        rmse_px=result.rmse_px,
        sigma0=result.sigma0,
        export_error_px=float(result.export_error_px[0]),
        converged=result.converged,
        statistics=result.statistics,
    )
