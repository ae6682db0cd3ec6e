"""Ground coordinates of points seen in several images, each with its own fitted model.

For ground-to-image models (DLT, affine with elevation) of one form, the ground point X of
every point is the least-squares solution over the images that see it,

    min_X  sum_j |(x_j(X) - x_j_measured) / sigma_j|^2,     x_j(X) = model_j.project(X)  (px),

solved by the core: the models' coefficients are a fixed parameter set, the points an eliminated
one (3 x 3 blocks of the reduced normal equations), one residual group whose CasADi kind is the
form's equation with the per-image normalisations as data.  The start is the mean over the
images of ``localize`` at ``start_height``.  A point needs at least two images; points with fewer
(or whose start fails) are returned NaN with status SINGULAR.

For the 2D polynomial (image -> ground) the least-squares ground (X, Y) over the images with
equal weights is the mean of the per-image localisations; :func:`mean_localization` gives it.
"""

from __future__ import annotations

import numpy as np

from frame.adjustment.data_layout import DataLayout
from frame.adjustment.manifolds import Euclidean
from frame.adjustment.problem import ConstantSet, ParameterSet, Problem, ResidualGroup, ResidualKind, residual_kind
from frame.adjustment.solver import SolverOptions, solve
from frame.errors import InputError

from . import status as st
from .ground_to_image import Localization

__all__ = ["NORMALISATION_ROW", "INTERSECTION_DATA", "normalisation_rows", "intersection_kind", "intersect",
           "mean_localization"]


#: One row per model of the constant set of :func:`intersection_kind`: its normalisations.
NORMALISATION_ROW = DataLayout([
    ("ground_offset", 3), ("ground_scale", 3),    # u = (X - offset) / scale
    ("image_offset", 2), ("image_scale", 2),      # (col, row) = offset + scale v
])

#: Data of one observation of :func:`intersection_kind`.
INTERSECTION_DATA = DataLayout([("observed", 2)])  # measured (col, row), px


def normalisation_rows(models) -> np.ndarray:
    """The constant rows (len(models), :data:`NORMALISATION_ROW`.size) of ground-to-image models."""
    n = len(models)
    ground = np.stack([m.ground_normalisation.as_data() for m in models]).reshape(n, 6)
    image = np.stack([m.image_normalisation.as_data() for m in models]).reshape(n, 4)
    return NORMALISATION_ROW.pack(n, ground_offset=ground[:, :3], ground_scale=ground[:, 3:],
                                  image_offset=image[:, :2], image_scale=image[:, 2:])


def intersection_kind(form) -> ResidualKind:
    """Residual (px) of one image observation: inputs (coefficients, ground point), the model's
    constant row :data:`NORMALISATION_ROW`, data :data:`INTERSECTION_DATA`."""

    def residual(blocks, data, constants):
        c, point = blocks
        norm = NORMALISATION_ROW.fields(constants[0])
        u = (point - norm.ground_offset) / norm.ground_scale
        v = form.sx(c, u)
        return norm.image_offset + norm.image_scale * v - INTERSECTION_DATA.fields(data).observed

    return residual_kind(
        ("empirical_intersection", "normalisation_row") + tuple(form.key),
        lambda: ResidualKind("empirical_intersection_" + "_".join(str(k) for k in form.key),
                             [Euclidean(form.n_coefficients), Euclidean(3)], INTERSECTION_DATA.size, residual,
                             constants=[NORMALISATION_ROW.size]),
    )


def _count(index, n):
    return np.bincount(index, minlength=n)


def intersect(models, model_index, point_index, col_row, n_points, sigma_px=1.0, start_height=None,
              options: SolverOptions | None = None) -> Localization:
    """Multi-image least-squares ground coordinates of points.

    Parameters
    ----------
    models : list of GroundToImageModel
        All of the same form.
    model_index, point_index : array_like of int (n_obs,)
        Model (image) and point of every observation.
    col_row : array_like (n_obs, 2)
        Measured image coordinates, px.
    n_points : int
    sigma_px : float or array_like (n_obs,)
    start_height : float or None
        Height of the start (default: the mean height offset of the models' control).

    Returns
    -------
    Localization
        (n_points, 3) ground coordinates and status.
    """
    if not models:
        raise InputError("intersect: expected at least one fitted model, found none")
    form = models[0].form
    if any(m.form.key != form.key for m in models):
        raise InputError("intersect: every model must be of the same form")
    model_index = np.asarray(model_index, dtype=np.int64)
    point_index = np.asarray(point_index, dtype=np.int64)
    col_row = np.asarray(col_row, dtype=float).reshape(-1, 2)
    sigma = np.broadcast_to(np.asarray(sigma_px, dtype=float), (len(col_row),)).astype(float)
    if start_height is None:
        start_height = float(np.mean([m.ground_normalisation.offset[2] for m in models]))
    # Start: localize every observation at the start height, average per point.
    start = np.full((len(col_row), 3), np.nan)
    for k, model in enumerate(models):  # one vectorised call per image
        sel = model_index == k
        if np.any(sel):
            start[sel] = model.localize(col_row[sel], start_height).xyz
    good = np.all(np.isfinite(start), axis=1) & np.all(np.isfinite(col_row), axis=1)
    rays = _count(point_index[good], n_points)
    usable_point = rays >= 2
    keep = good & usable_point[point_index]
    xyz = np.full((n_points, 3), np.nan)
    status = np.full(n_points, st.SINGULAR, dtype=np.int8)
    if not np.any(keep):
        return Localization(xyz, status)
    sums = np.zeros((n_points, 3))
    np.add.at(sums, point_index[keep], start[keep])
    used = np.flatnonzero(usable_point)
    renumber = np.full(n_points, -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    initial = sums[used] / rays[used][:, None]

    problem = Problem()
    coefficients = np.stack([m.coefficients for m in models])
    problem.add_parameter_set(ParameterSet("models", Euclidean(form.n_coefficients), coefficients,
                                           np.zeros_like(coefficients, dtype=bool)))
    problem.add_parameter_set(ParameterSet("points", Euclidean(3), initial, eliminate=True))
    problem.add_constant_set(ConstantSet("normalisations", normalisation_rows(models)))
    problem.add_residual_group(
        ResidualGroup("image_points", intersection_kind(form), ["models", "points"],
                      [model_index[keep], renumber[point_index[keep]]],
                      INTERSECTION_DATA.pack(int(keep.sum()), observed=col_row[keep]), sigma[keep][:, None],
                      constant_sets=["normalisations"], constant_indices=[model_index[keep]])
    )
    summary = solve(problem, options or SolverOptions(max_iterations=30))
    xyz[used] = problem.parameter_sets["points"].values
    status[used] = st.OK if summary.converged else st.NOT_CONVERGED
    return Localization(xyz, status)


def mean_localization(models, model_index, point_index, col_row, n_points) -> Localization:
    """Per-point mean of the per-image ``localize`` (X, Y) of image -> ground models; Z NaN."""
    model_index = np.asarray(model_index, dtype=np.int64)
    point_index = np.asarray(point_index, dtype=np.int64)
    col_row = np.asarray(col_row, dtype=float).reshape(-1, 2)
    ground = np.full((len(col_row), 3), np.nan)
    for k, model in enumerate(models):
        sel = model_index == k
        if np.any(sel):
            ground[sel] = model.localize(col_row[sel]).xyz
    good = np.all(np.isfinite(ground[:, :2]), axis=1)
    counts = _count(point_index[good], n_points)
    sums = np.zeros((n_points, 2))
    np.add.at(sums, point_index[good], ground[good, :2])
    xyz = np.full((n_points, 3), np.nan)
    ok = counts > 0
    xyz[ok, :2] = sums[ok] / counts[ok, None]
    return Localization(xyz, np.where(ok, st.OK, st.SINGULAR).astype(np.int8))
