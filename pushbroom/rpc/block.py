"""RPC block adjustment: image-space corrections of several RPC images with tie and control points.

The API form of the satellite images of a block (:mod:`pushbroom.satellite.adjustment`, the
component every project block with RPC images uses): the images are RPC images of one sensor
with the correction ``model``; the ground points live in the east-north-up frame at the
centre of the control points, control coordinates are weighted observations in metres (east,
north, up; a sigma of 0 holds the coordinate fixed), and the shared core solves it (points
eliminated by the Schur complement, Levenberg-Marquardt).  The results come back in lon, lat, h.

Unknowns: one correction per image (:mod:`pushbroom.rpc.correction`, the free coefficients of
the chosen model) and every ground point; observations: every image point, corrected RPC
projection of its ground point - measured (col, row), px (kind
:func:`pushbroom.rpc.residuals.rpc_frame_point_kind`).

Grodecki, J., Dial, G., 2003. Block adjustment of high-resolution satellite images described by
rational polynomials. PE&RS 69(1), 59-68.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.adjustment.statistics import AdjustmentStatistics
from frame.adjustment.solver import SolverOptions
from frame.block import GroundPointTable, ImageObservationTable
from frame.bundle import BundleOptions, solve_block
from frame.components import assemble
from frame.errors import InputError, NotSolvableError

from .correction import correction_mask, image_frame
from .model import RPC

__all__ = ["ImagePoints", "GroundControl", "RPCBlockResult", "adjust_rpc_block"]


def _column(name, value, n=None, dtype=float):
    try:
        array = np.asarray(value, dtype=dtype).ravel()
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected numbers, found {value!r}") from None
    if n is not None and array.size == 1:
        array = np.full(n, array[0], dtype=array.dtype)
    if n is not None and len(array) != n:
        raise InputError(f"{name}: expected {n} values, found {len(array)}")
    if dtype is float and not np.all(np.isfinite(array)):
        raise InputError(f"{name}: expected finite numbers, found NaN or inf at {np.flatnonzero(~np.isfinite(array))[:5].tolist()}")
    return array


@dataclass
class ImagePoints:
    """Measured image points: ``point`` ids, ``image`` indices into the list of RPCs, (col, row) px.

    ``sigma_px``: standard deviation of col and row (scalar or per point), pixels.
    """

    point: object
    image: object
    col: object
    row: object
    sigma_px: object = 1.0

    def __post_init__(self):
        self.point = np.asarray(self.point).astype(str).ravel()
        n = len(self.point)
        self.image = _column("image points: image", self.image, n, dtype=np.int64)
        self.col = _column("image points: col", self.col, n)
        self.row = _column("image points: row", self.row, n)
        self.sigma_px = _column("image points: sigma_px", self.sigma_px, n)
        if np.any(self.sigma_px <= 0):
            raise InputError("image points: sigma_px must be positive")

    def __len__(self):
        return len(self.point)


@dataclass
class GroundControl:
    """Control points: ``point`` ids, lon, lat (deg), h (m) and sigmas (m; east, north, up).

    ``sigma_m`` is a scalar, (n,) or (n, 3); 0 holds a coordinate fixed.
    """

    point: object
    lon: object
    lat: object
    h: object
    sigma_m: object = 0.0

    def __post_init__(self):
        self.point = np.asarray(self.point).astype(str).ravel()
        n = len(self.point)
        self.lon = _column("control: lon", self.lon, n)
        self.lat = _column("control: lat", self.lat, n)
        self.h = _column("control: h", self.h, n)
        sigma = np.asarray(self.sigma_m, dtype=float)
        self.sigma_m = np.broadcast_to(sigma.reshape(-1, 1) if sigma.ndim == 1 else sigma, (n, 3)).astype(float)
        if not np.all(np.isfinite(self.sigma_m)) or np.any(self.sigma_m < 0):
            raise InputError("control: sigma_m must be finite and >= 0 (0 holds a coordinate fixed)")
        if len(np.unique(self.point)) != n:
            raise InputError("control: point ids must be unique")

    def __len__(self):
        return len(self.point)


@dataclass
class RPCBlockResult:
    """Outcome of :func:`adjust_rpc_block`.

    Attributes
    ----------
    rpcs : list of RPC
        The refined models exported as plain RPC00B (GDAL and rasterio use them directly).
    corrections, corrections_sigma : ndarray (n_images, 6)
        (a0, a1, a2, b0, b1, b2) px and their posterior standard deviations (0 where not free).
    export_error_px : ndarray (n_images,)
        Largest difference between the exported RPC00B and the corrected model (0 when exact).
    point_ids : ndarray of str
    points : ndarray (n_points, 3)
        Adjusted lon, lat (deg), h (m).
    residuals_px : ndarray (n_observations, 2)
        Corrected projection minus measurement.
    sigma0 : float
    redundancy : int
    converged : bool
    summary : SolverSummary
    statistics : AdjustmentStatistics
        The core's statistics of the adjustment (groups, tests, cofactors of every set).
    """

    rpcs: list
    corrections: np.ndarray
    corrections_sigma: np.ndarray
    export_error_px: np.ndarray
    point_ids: np.ndarray
    points: np.ndarray
    residuals_px: np.ndarray
    sigma0: float
    redundancy: int
    converged: bool
    summary: object
    statistics: AdjustmentStatistics = None

    @property
    def rmse_px(self) -> float:
        return float(np.sqrt(np.mean(self.residuals_px**2)))


def _check_geometry(rpcs, observations, model):
    """Refuse images whose observations cannot determine the chosen correction model."""
    need = {"shift": 1, "shift_drift": 2, "affine": 3}[model]
    for k, rpc in enumerate(rpcs):
        sel = observations.image == k
        n = int(sel.sum())
        if n < need:
            raise NotSolvableError(f"image {k}: model {model!r} needs at least {need} image points, found {n}")
        if model == "shift":
            continue
        cc, ch, rc, rh = image_frame(rpc)
        r = (observations.row[sel] - rc) / rh
        c = (observations.col[sel] - cc) / ch
        if model == "shift_drift" and np.ptp(r) < 1e-6:
            raise NotSolvableError(
                f"image {k}: model 'shift_drift' needs image points on different rows, "
                f"all lie on row {observations.row[sel][0]:.3f}"
            )
        if model == "affine":
            centred = np.stack([c - c.mean(), r - r.mean()], 1)
            s = np.linalg.svd(centred, compute_uv=False)
            if s[-1] < 1e-6 * max(s[0], 1e-300) or s[0] < 1e-9:
                raise NotSolvableError(
                    f"image {k}: model 'affine' needs image points that are not collinear; the {n} given lie on one line"
                )


def adjust_rpc_block(
    rpcs,
    observations: ImagePoints,
    control: GroundControl | None = None,
    model: str = "shift",
    options: SolverOptions | None = None,
    eliminate_points: bool = True,
    export: bool = True,
    **export_options,
) -> RPCBlockResult:
    """Adjust image-space corrections of RPC images with tie and control points.

    Parameters
    ----------
    rpcs : sequence of RPC
        One model per image; ``observations.image`` indexes this sequence.
    observations : ImagePoints
    control : GroundControl, optional
        Ground coordinates of some of the observed points (weighted or fixed); the others are
        tie points.  Without control the block has a datum defect and is refused.
    model : {"shift", "shift_drift", "affine"}
    options : SolverOptions, optional
    eliminate_points : bool
        Eliminate the ground points by the Schur complement (reduced normal equations).
    export : bool
        Export the refined models as RPC00B (False: ``rpcs`` are None and ``export_error_px``
        NaN, for repeated refinements that need the corrections alone).
    **export_options
        Passed to :func:`pushbroom.rpc.correction.corrected_rpc` (fit options for inexact exports).

    Raises
    ------
    NotSolvableError
        Too few or collinear image points for the model, points seen by one image only and not
        controlled, or a datum defect (no control).
    """
    rpcs = list(rpcs)
    if not rpcs or not all(isinstance(r, RPC) for r in rpcs):
        raise InputError(f"rpcs: expected a non-empty sequence of RPC, found {rpcs!r}")
    if not isinstance(observations, ImagePoints):
        raise InputError(f"observations: expected ImagePoints, found {type(observations).__name__}")
    if control is not None and not isinstance(control, GroundControl):
        raise InputError(f"control: expected GroundControl or None, found {type(control).__name__}")
    correction_mask(model)  # a known model name
    bad = (observations.image < 0) | (observations.image >= len(rpcs))
    if bad.any():
        raise InputError(
            f"image points: image index out of range 0..{len(rpcs) - 1}: {observations.image[bad][:5].tolist()}"
        )
    _check_geometry(rpcs, observations, model)

    if control is None or len(control) == 0:
        raise NotSolvableError(
            "no control points: the block has a datum defect (a translation of all ground points is absorbed by "
            "the image corrections); give at least one control point with lon, lat and h"
        )
    point_ids, point_index = np.unique(observations.point, return_inverse=True)
    n_points = len(point_ids)
    positions = {p: i for i, p in enumerate(point_ids)}
    unknown = [p for p in control.point if p not in positions]
    if unknown:
        raise InputError(f"control: points without image observations: {unknown[:5]}")
    control_rows = np.array([positions[p] for p in control.point], dtype=np.int64)
    # A point seen in one image only is not determined by its ray (its height is free) unless
    # it is a control point; refuse it by name rather than solve it into noise.
    point_image_pairs = np.unique(point_index * len(rpcs) + observations.image)
    images_per_point = np.bincount(point_image_pairs // len(rpcs), minlength=n_points)
    controlled = np.zeros(n_points, dtype=bool)
    controlled[control_rows] = True
    lonely = np.flatnonzero((images_per_point < 2) & ~controlled)
    if len(lonely):
        names = ", ".join(point_ids[lonely[:10]])
        raise NotSolvableError(
            f"{len(lonely)} tie point(s) are observed in one image only and are not control points: {names}"
        )
    from ..geodesy.crs import ComputationFrame
    from ..satellite.adjustment import SatelliteImagesComponent
    from ..satellite.block import SatelliteImages, SatelliteImageTable, SatelliteSensorSpec

    # The block: points in the east-north-up frame at the centre of the control points.
    given = np.stack([control.lon, control.lat, control.h], 1)
    frame = ComputationFrame.enu_at_centre("EPSG:4979", given)
    image_ids = np.array([str(k) for k in range(len(rpcs))])
    satellite = SatelliteImages(
        {"rpc": SatelliteSensorSpec("rpc", "rpc", model)},
        SatelliteImageTable(image_ids, np.array(["rpc"] * len(rpcs)), [None] * len(rpcs), rpcs),
        ImageObservationTable(observations.point, image_ids[observations.image],
                              np.stack([observations.col, observations.row], 1), observations.sigma_px))
    component = SatelliteImagesComponent(satellite, frame, 1.0)
    component.rpc_export_options = export_options
    component.export_rpcs = export
    ground = GroundPointTable(control.point, frame.to_frame(given), control.sigma_m, np.array(["control"] * len(control)))
    assembly = assemble(ground, [component], failure_note="the RPCs")
    problem = assembly.problem
    problem.parameter_sets["points"].eliminate = eliminate_points
    bundle_options = BundleOptions(solver=options or SolverOptions())
    solution = solve_block(problem, bundle_options, assembly.image_group_indices(), [component])
    part = component.results(problem, solution.structure, solution.q, solution.sigma0, solution.lin,
                             solution.statistics)
    summary = solution.summary
    points = frame.from_frame(problem.parameter_sets["points"].values)
    return RPCBlockResult(
        rpcs=[image.rpc for image in part.images],
        corrections=np.array([image.values for image in part.images]),
        corrections_sigma=np.array([image.sigma for image in part.images]),
        export_error_px=np.array([image.rpc_error_px for image in part.images]),
        point_ids=np.asarray(assembly.points.ids, dtype=str),
        points=points,
        residuals_px=part.residuals_px,
        sigma0=solution.sigma0,
        redundancy=int(solution.redundancy),
        converged=summary.converged,
        summary=summary,
        statistics=solution.statistics,
    )
