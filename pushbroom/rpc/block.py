"""RPC block adjustment: image-space corrections of several RPC images with tie and control points.

Unknowns: one correction per image (:mod:`pushbroom.rpc.correction`, the free coefficients of
the chosen model) and every ground point (lon, lat, h), updated in metres east, north, up.
Observations:

- every image point:  corrected RPC projection of its ground point - measured (col, row), px;
- every control point coordinate: a weighted observation of its ground point (sigma in metres,
  east, north, up; a sigma of 0 holds the coordinate fixed).

The ground points are eliminated by the Schur complement of the shared adjustment core (the
reduced normal equations hold the corrections only), and solved by its Levenberg-Marquardt
(:func:`frame.adjustment.solver.solve`).  Tie points start from a vectorised least-squares
intersection of their rays with the uncorrected RPCs.

Grodecki, J., Dial, G., 2003. Block adjustment of high-resolution satellite images described by
rational polynomials. PE&RS 69(1), 59-68.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.adjustment.covariance import cofactors
from frame.adjustment.manifolds import Euclidean
from frame.adjustment.normal_equations import Linearization, NormalEquationStructure
from frame.adjustment.problem import ConstantSet, ParameterSet, Problem, ResidualGroup
from frame.adjustment.solver import SolverOptions, solve
from frame.errors import InputError, NotSolvableError

from .correction import correction_mask, corrected_rpc, image_frame
from .model import RPC
from .residuals import (RPC_POINT_DATA, GeodeticPoint, geodetic_prior_kind, metres_per_degree, rpc_image_point_kind,
                        rpc_model_rows)

__all__ = ["ImagePoints", "GroundControl", "RPCBlockResult", "adjust_rpc_block", "intersect"]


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

    @property
    def rmse_px(self) -> float:
        return float(np.sqrt(np.mean(self.residuals_px**2)))


def intersect(rpcs, point_index, image_index, col, row, n_points, start=None, iterations=10):
    """Least-squares intersection of RPC rays, vectorised over points (Gauss-Newton in lon, lat, h).

    Minimises sum |project_i(X_p) - (col, row)_i|^2 per point p over its observations i.  The
    start is the localisation of each point's first observation at its RPC's height offset.
    Returns (n_points, 3) lon, lat, h; points seen once keep their start, points whose start
    cannot be localised are NaN.
    """
    rpcs = list(rpcs)
    if start is None:
        start = np.full((n_points, 3), np.nan)
        first = np.unique(point_index, return_index=True)[1]
        for k, rpc in enumerate(rpcs):
            sel = first[image_index[first] == k]
            if len(sel):
                h = np.full(len(sel), rpc.height_off)
                lon, lat, _ = rpc.localize(col[sel], row[sel], h)
                start[point_index[sel]] = np.stack([lon, lat, h], 1)
    x = np.array(start, dtype=float)
    for _ in range(iterations):
        normal = np.zeros((n_points, 3, 3))
        rhs = np.zeros((n_points, 3))
        for k, rpc in enumerate(rpcs):
            sel = np.flatnonzero(image_index == k)
            # Points whose start could not be localised stay NaN (the caller decides) instead of
            # failing the whole batch.
            sel = sel[np.all(np.isfinite(x[point_index[sel]]), axis=1)]
            if len(sel) == 0:
                continue
            p = x[point_index[sel]]
            c, r = rpc.project(p[:, 0], p[:, 1], p[:, 2])
            jac = rpc.project_jacobian(p[:, 0], p[:, 1], p[:, 2])
            # Unknowns in metres (east, north, up) for a well-scaled 3x3 system.
            east, north = metres_per_degree(p[:, 1], p[:, 2])
            jac = jac / np.stack([east, north, np.ones_like(east)], 1)[:, None, :]
            v = np.stack([col[sel] - c, row[sel] - r], 1)
            np.add.at(normal, point_index[sel], np.einsum("nki,nkj->nij", jac, jac))
            np.add.at(rhs, point_index[sel], np.einsum("nki,nk->ni", jac, v))
        ok = np.abs(np.linalg.det(normal)) > 1e-12 * np.maximum(np.einsum("pii->p", normal), 1e-300) ** 3
        step = np.zeros_like(rhs)
        step[ok] = np.linalg.solve(normal[ok], rhs[ok][..., None])[..., 0]
        east, north = metres_per_degree(x[:, 1], x[:, 2])
        x = x + np.stack([step[:, 0] / east, step[:, 1] / north, step[:, 2]], 1)
    return x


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
    mask = correction_mask(model)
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
    start = intersect(rpcs, point_index, observations.image, observations.col, observations.row, n_points)
    point_free = np.ones((n_points, 3), dtype=bool)
    unknown = [p for p in control.point if p not in positions]
    if unknown:
        raise InputError(f"control: points without image observations: {unknown[:5]}")
    control_rows = np.array([positions[p] for p in control.point], dtype=np.int64)
    start[control_rows] = np.stack([control.lon, control.lat, control.h], 1)
    point_free[control_rows] = control.sigma_m > 0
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
    if not np.all(np.isfinite(start)):
        raise NotSolvableError("some tie points cannot be localised in their first image")

    problem = Problem()
    corrections = problem.add_parameter_set(
        ParameterSet(
            "rpc_corrections", Euclidean(6), np.zeros((len(rpcs), 6)),
            free=np.tile(mask, (len(rpcs), 1)), ids=list(range(len(rpcs))),
        )  # fmt: skip
    )
    points = problem.add_parameter_set(
        ParameterSet(
            "ground_points", GeodeticPoint(), start, free=point_free, eliminate=eliminate_points, ids=list(point_ids)
        )
    )
    # The RPCs once per image (a constant set), each observation its measured (col, row).
    problem.add_constant_set(ConstantSet("rpc_models", rpc_model_rows(rpcs), ids=list(range(len(rpcs)))))
    data = RPC_POINT_DATA.pack(len(observations), observed=np.column_stack([observations.col, observations.row]))
    problem.add_residual_group(
        ResidualGroup(
            "image_points", rpc_image_point_kind(), ["rpc_corrections", "ground_points"],
            [observations.image, point_index], data, np.repeat(observations.sigma_px[:, None], 2, 1),
            constant_sets=["rpc_models"], constant_indices=[observations.image],
        )  # fmt: skip
    )
    # Weighted control coordinates (sigma > 0) are observations; fixed ones (sigma 0) are held.
    weighted = np.flatnonzero(np.any(control.sigma_m > 0, axis=1))
    n_control_observations = 0
    if len(weighted):
        sigma = np.where(control.sigma_m[weighted] > 0, control.sigma_m[weighted], np.inf)
        observed = np.stack([control.lon, control.lat, control.h], 1)[weighted]
        problem.add_residual_group(
            ResidualGroup(
                "control_points", geodetic_prior_kind(), ["ground_points"], [control_rows[weighted]], observed, sigma
            )
        )
        n_control_observations = int(np.sum(np.isfinite(sigma)))
    redundancy = 2 * len(observations) + n_control_observations - int(corrections.free.sum() + points.free.sum())
    if redundancy < 0:
        raise NotSolvableError(f"too few observations: the redundancy would be {redundancy}")
    structure = NormalEquationStructure(problem)
    summary = solve(problem, options or SolverOptions(), structure)
    lin = Linearization(structure)
    residuals = lin.raw_residuals[0]
    sigma0 = float(np.sqrt(2.0 * lin.cost() / redundancy)) if redundancy > 0 else float("nan")
    q = cofactors(structure, lin)
    q_corrections = q.reduced_block(structure.set_index["rpc_corrections"], np.arange(len(rpcs)))
    scale = sigma0 if np.isfinite(sigma0) else 1.0
    corrections_sigma = scale * np.sqrt(np.clip(np.einsum("nii->ni", q_corrections), 0, None))
    values = problem.parameter_sets["rpc_corrections"].values
    exported = [corrected_rpc(rpc, values[k], **export_options) for k, rpc in enumerate(rpcs)]
    return RPCBlockResult(
        rpcs=[e[0] for e in exported],
        corrections=values.copy(),
        corrections_sigma=corrections_sigma,
        export_error_px=np.array([e[1] for e in exported]),
        point_ids=point_ids,
        points=problem.parameter_sets["ground_points"].values.copy(),
        residuals_px=residuals,
        sigma0=sigma0,
        redundancy=int(redundancy),
        converged=summary.converged,
        summary=summary,
    )
