"""Comparison of models on a block: every model fitted with each number of control points.

For each control count n (and each repetition): the n control points are chosen from the
project's control points (:mod:`pushbroom.compare.selection`), every model is fitted with
them, and the project's check points are evaluated.

- ``rigorous`` on a frame block: :func:`frame.bundle.adjust_block` on the block whose ground points are the n
  control points and the check points (the other control points' image measurements remain as
  tie points).  Ground errors are adjusted minus given coordinates; pixel errors are the image
  residuals of the control observations and, at the check points, the projection of the given
  check coordinates through the adjusted orientation minus the measurements.
- image-scope models (``dlt``, ``affine``, ``poly2d``): one model per image fitted to the
  measurements of the chosen control points in that image (images with too few, or degenerate,
  control are left out and counted).  Pixel errors: ``project`` of the given coordinates minus
  the measurements (at the control: the fit residuals).  Ground errors: the least-squares
  intersection over the fitted images that see the point
  (:func:`pushbroom.empirical.intersection.intersect`, at least two images) minus the given
  coordinates; the 2D polynomial gives planimetry only (mean of the per-image localisations,
  no Z).
- ``rigorous`` on a pushbroom block: :mod:`.linescan_engine`; ``rpc``: :mod:`.rpc_engine`
  (block-scope models with an ``evaluate(context, control, check)`` of their registry entry).

Error tables per axis: RMSE = sqrt(mean e^2) and AVMR = max |e| (ISPRS 1980 paper), e =
estimated - given, in metres (X, Y, Z) and in pixels (col, row).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from frame.block import FrameBlock, GroundPointTable
from frame.bundle import BundleOptions, adjust_block
from frame.collinearity import project_to_focal_plane
from frame.errors import DegenerateGeometryError, InputError, NotSolvableError
from frame.rotation import rotation_matrix

from ..empirical import status as st
from ..empirical.intersection import intersect, mean_localization
from .evaluation import (ObservationArrays, block_with_points, ground_error_table, pixel_error_table,
                         rigorous_ground_tables)
from .registry import ModelEntry
from .rounding import round_to
from .selection import random_subset, well_distributed

__all__ = ["RunResult", "RUN_STATUSES", "run_status", "Comparison", "ComparisonContext", "compare_block", "compare_frame_block", "block_kind",
           "evaluate_frame_rigorous"]

@dataclass
class RunResult:
    """One model fitted with one control set and evaluated.

    Attributes
    ----------
    model : str
    control_count : int
    repeat : int
        Index of the random draw (0 for the well-distributed set).
    ground : dict
        ``{"control": table, "check": table}``, tables of :func:`difference_table` (metres)
        or None.
    pixels : dict
        The same in pixels (axes col, row).
    counts : dict
        ``images_fitted``, ``images``, ``check_points_evaluated``, ``check_points``.
    note : str
        Why something could not be evaluated (empty when all went well).
    check_vectors : ndarray (n, 4)
        Measured (col, row) and error (d_col, d_row) of every evaluated check observation.
    seconds : float
    status : str
        One of :data:`RUN_STATUSES` (:func:`run_status`): ``ok``; ``exact``, every fit without
        redundancy (as many unknowns as observations: the control residuals are 0 by
        construction, so the control tables are None); ``unusable``, no image had a usable fit
        (fit reports worse than the stated threshold, see the note); ``not_evaluated``, no
        number at all (see the note).
    """

    model: str
    control_count: int
    repeat: int
    control_ids: list
    ground: dict
    pixels: dict
    counts: dict
    note: str = ""
    check_vectors: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    seconds: float = 0.0
    status: str = "ok"


#: The states of a run (:attr:`RunResult.status`).
RUN_STATUSES = ("ok", "exact", "unusable", "not_evaluated")


def run_status(ground: dict, pixels: dict, counts: dict) -> str:
    """The :attr:`RunResult.status` of an evaluator's tables and counts.

    ``counts`` may say ``images_exact`` (fitted images without redundancy) and
    ``images_unusable`` (images whose fit was left out as unusable).
    """
    fitted = counts.get("images_fitted", 0)
    if fitted == 0 and counts.get("images_unusable", 0) > 0:
        return "unusable"
    if all(table is None for tables in (ground, pixels) for table in tables.values()):
        return "not_evaluated"
    if fitted > 0 and counts.get("images_exact", 0) == fitted:
        return "exact"
    return "ok"


@dataclass
class Comparison:
    """All runs of one comparison; ``notes``: remarks that concern the whole comparison (e.g. RPC fits)."""

    project_name: str
    models: list
    control_counts: list
    repeat: int
    selection: str
    runs: list
    notes: list = field(default_factory=list)


@dataclass
class ComparisonContext:
    """What block-scope evaluators (``ModelEntry.evaluate``) get besides the control and check indices.

    Attributes
    ----------
    block : FrameBlock or LinescanBlock
        As read (its coordinates are the truth errors are computed against: ``reference``).
    fit_block : FrameBlock or LinescanBlock
        The block given to the models (control coordinates rounded with ``round_control``).
    kind : {"frame", "pushbroom"}
    obs : ObservationArrays
    reference : ndarray (n_points, 3)
    local_origin : tuple or None
        Assumed (lon, lat, h) of a local block's origin, for models in geodetic coordinates.
    rpc_refinement : str
        Image-space correction of the ``rpc`` model.
    rpc_max_fit_error_px : float
        An image's RPC whose fit to its a priori model errs by more (the fit report's maximum on
        its check grid) is unusable: left out of the ``rpc`` model, with the reason.
    cache : dict
        For results that do not depend on the control (e.g. the RPCs fitted to the a priori models).
    notes : list
        Remarks for the whole comparison (appended by evaluators, printed once).
    """

    block: object
    fit_block: object
    kind: str
    obs: ObservationArrays
    reference: np.ndarray
    local_origin: tuple | None = None
    rpc_refinement: str = "affine"
    rpc_max_fit_error_px: float = 0.5
    cache: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)


def _evaluate_image_models(entry: ModelEntry, block: FrameBlock, obs: ObservationArrays, control: np.ndarray,
                           check: np.ndarray, reference: np.ndarray):
    gp = block.ground_points
    xyz = np.asarray(gp.xyz, dtype=float)
    is_control = np.zeros(len(gp), dtype=bool)
    is_control[control] = True
    control_obs = (obs.ground_point >= 0) & is_control[np.maximum(obs.ground_point, 0)]
    models, reasons = [None] * obs.n_images, {}
    exact = np.zeros(obs.n_images, dtype=bool)  # fitted without redundancy: residuals 0 by construction
    residual_blocks = []
    for k in range(obs.n_images):  # one vectorised fit per image
        sel = np.flatnonzero(control_obs & (obs.image == k))
        try:
            model = entry.fit_image(xyz[obs.ground_point[sel]], obs.col_row[sel], obs.sigma_px[sel])
        except (NotSolvableError, DegenerateGeometryError) as exc:
            reason = str(exc).split(":", 1)[-1].strip()
            reason = reason.split(", found")[0] if "needs at least" in reason else reason
            reasons[reason] = reasons.get(reason, 0) + 1
            continue
        models[k] = model
        exact[k] = model.fit_result.redundancy == 0
        residual_blocks.append(model.fit_result.residuals if entry.ground_to_image else None)
    fitted = np.flatnonzero([m is not None for m in models])
    counts = {"images_fitted": int(len(fitted)), "images": obs.n_images, "images_exact": int(exact.sum())}
    note = "; ".join(f"{n} image(s): {r}" for r, n in reasons.items())
    empty = {"control": None, "check": None}
    if len(fitted) == 0:
        counts.update(check_points_evaluated=0, check_points=int(len(check)))
        return dict(empty), dict(empty), counts, note or "no image could be fitted", np.zeros((0, 4))
    renumber = np.full(obs.n_images, -1, dtype=np.int64)
    renumber[fitted] = np.arange(len(fitted))
    fitted_models = [models[k] for k in fitted]

    def evaluate(points):
        """Pixel differences (observations) and ground differences (points) for point indices."""
        wanted = np.zeros(len(gp), dtype=bool)
        wanted[points] = True
        sel = np.flatnonzero((obs.ground_point >= 0) & wanted[np.maximum(obs.ground_point, 0)]
                             & (renumber[obs.image] >= 0))
        predicted = np.full((len(sel), 2), np.nan)
        for j, k in enumerate(fitted):
            here = obs.image[sel] == k
            if np.any(here):
                predicted[here] = fitted_models[j].project(xyz[obs.ground_point[sel[here]]]).col_row
        good = np.all(np.isfinite(predicted), axis=1)
        local = np.full(len(gp), -1, dtype=np.int64)
        local[points] = np.arange(len(points))
        args = (renumber[obs.image[sel]], local[obs.ground_point[sel]], obs.col_row[sel], len(points))
        if entry.ground_to_image:
            located = intersect(fitted_models, *args, sigma_px=obs.sigma_px[sel])
        else:
            located = mean_localization(fitted_models, *args)
        ok = located.status == st.OK
        return sel[good], predicted[good], located.xyz[ok], reference[points][ok], ok

    c_sel, c_pred, c_est, c_given, _ = evaluate(control)
    k_sel, k_pred, k_est, k_given, k_ok = evaluate(check) if len(check) else (np.zeros(0, int),) * 2 + (None,) * 3
    redundant = ~exact[obs.image[c_sel]]  # the control residuals of exactly determined fits say nothing
    pixels = {"control": pixel_error_table(c_pred[redundant], obs.col_row[c_sel[redundant]]),
              "check": pixel_error_table(k_pred, obs.col_row[k_sel]) if len(check) else None}
    ground = {"control": ground_error_table(c_est, c_given) if len(c_est) else None,
              "check": ground_error_table(k_est, k_given) if len(check) and len(k_est) else None}
    counts.update(check_points_evaluated=int(k_ok.sum()) if len(check) else 0, check_points=int(len(check)))
    vectors = np.hstack([obs.col_row[k_sel], k_pred - obs.col_row[k_sel]]) if len(check) else np.zeros((0, 4))
    return ground, pixels, counts, note, vectors


def evaluate_frame_rigorous(block: FrameBlock, obs: ObservationArrays, control: np.ndarray, check: np.ndarray,
                            reference: np.ndarray):
    """The ``rigorous`` model on a frame block: adjust with the chosen control, evaluate (module docstring).

    Returns
    -------
    ground, pixels, counts, note, check_vectors
        As every block-scope evaluator (:class:`pushbroom.compare.registry.ModelEntry`).
    """
    keep = np.sort(np.concatenate([control, check]))
    sub = block_with_points(block, keep)
    options = BundleOptions.from_settings(block.settings)
    options.covariance = False
    result = adjust_block(sub, options)
    bundle = result.bundle
    counts = {"images_fitted": len(block.images), "images": len(block.images),
              "images_exact": len(block.images) if result.redundancy == 0 else 0,
              "check_points_evaluated": int(len(bundle.check_index)), "check_points": int(len(check))}
    note = "" if result.converged else "the adjustment did not converge"
    role = bundle.point_role[bundle.observation_point]
    control_residuals = result.residuals_px[(role == "control") & result.observation_active]
    pixels = {"control": pixel_error_table(control_residuals, np.zeros_like(control_residuals)), "check": None}
    vectors = np.zeros((0, 4))
    gp = sub.ground_points
    gp_index = {str(p): k for k, p in enumerate(gp.ids)}
    is_check = role == "check"
    if np.any(is_check):
        image = bundle.observation_image[is_check]
        point = bundle.observation_point[is_check]
        given = np.asarray(gp.xyz)[[gp_index[str(p)] for p in bundle.point_ids[point]]]
        rotations = rotation_matrix(*result.eo_opk_rad[image].T)
        camera_index = np.array([bundle.camera_ids.index(c) for c in block.images.camera_ids])[image]
        interior = result.interior[camera_index]
        xy = project_to_focal_plane(given, result.eo_position[image], rotations, interior[:, 0], interior[:, 1:3]).xy_mm
        predicted = np.empty_like(xy)
        for ci, camera in enumerate(bundle.cameras):  # few cameras
            here = camera_index == ci
            predicted[here] = camera.focal_plane_to_pixel(xy[here])
        measured = block.observations.col_row[bundle.kept_observations[is_check]]
        pixels["check"] = pixel_error_table(predicted, measured)
        vectors = np.hstack([measured, predicted - measured])
    ground = rigorous_ground_tables(block, bundle, result, reference)
    return ground, pixels, counts, note, vectors


def _rounded_block(block: FrameBlock, step: float) -> FrameBlock:
    """The block with its control coordinates rounded to ``step`` and weighted by at least step / sqrt(12)."""
    gp = block.ground_points
    control = (np.asarray(gp.role) == "control")[:, None]
    xyz = np.where(control, round_to(gp.xyz, step), gp.xyz)
    sigma = np.asarray(gp.sigma, dtype=float)
    rounded_sigma = np.where(np.isnan(sigma), np.nan, np.maximum(np.nan_to_num(sigma), step / np.sqrt(12.0)))
    table = GroundPointTable(ids=gp.ids, xyz=xyz, sigma=np.where(control, rounded_sigma, sigma), role=gp.role)
    return replace(block, ground_points=table)


def block_kind(block) -> str:
    """``"pushbroom"`` for a line-scanner block (:class:`pushbroom.linescan.block.LinescanBlock`), else ``"frame"``.

    Raises
    ------
    InputError
        A pushbroom block with frame images as well (not compared yet).
    """
    if hasattr(block, "strips"):
        if getattr(block, "frame", None) is not None:
            raise InputError("compare: pushbroom projects with frame images as well ([[cameras]] and images.csv) "
                             "are not supported; compare the line images and the frame images as separate projects")
        return "pushbroom"
    return "frame"


def compare_block(block, entries: list, control_counts, repeat: int | None = None, seed: int = 0,
                  progress=None, round_control: float | None = None, local_origin=None,
                  rpc_refinement: str = "affine", rpc_max_fit_error_px: float = 0.5) -> Comparison:
    """Fit every model with every control count and evaluate it at the check points.

    Parameters
    ----------
    block : FrameBlock or LinescanBlock
        Its ``control`` points are the pool the control sets are drawn from; its ``check``
        points are the evaluation points.
    entries : list of ModelEntry
    control_counts : sequence of int
    repeat : int or None
        None: one well-distributed control set per count; N: N random sets per count.
    seed : int
        Of the random draws.
    progress : callable or None
        ``progress(message)`` after every run.
    round_control : float or None
        Round the control coordinates given to the models to this step (m), as read from a
        small-scale map (the ISPRS 1980 paper's Table 2), and weight them with at least
        step / sqrt(12); errors are still computed against the unrounded coordinates.
    local_origin : (lon, lat, h) or None
        Assumed geodetic position of a local block's origin, for the ``rpc`` model
        (:mod:`pushbroom.compare.geodetic`; default lon 0, lat 45 deg, h 0).
    rpc_refinement : {"shift", "shift_drift", "affine"}
        Image-space correction of the ``rpc`` model.
    rpc_max_fit_error_px : float
        Largest error (px, the fit report's maximum on its independent check grid) of an image's
        RPC fitted to its a priori model for the ``rpc`` model to use it; worse fits are
        unusable, left out with the reason (default 0.5 px, as ``rpc fit --max-error-px``).

    Returns
    -------
    Comparison
    """
    gp = block.ground_points
    role = np.asarray(gp.role, dtype=str)
    pool = np.flatnonzero(role == "control")
    check = np.flatnonzero(role == "check")
    counts = [int(c) for c in control_counts]
    if not counts:
        raise InputError("--control-counts: expected at least one count, found none")
    too_many = [c for c in counts if c > len(pool) or c < 1]
    if too_many:
        raise InputError(
            f"--control-counts: expected counts between 1 and the {len(pool)} control points of the project, "
            f"found {', '.join(map(str, too_many))}"
        )
    if repeat is not None and (repeat < 1):
        raise InputError(f"--repeat: expected a positive integer, found {repeat}")
    from .rpc_engine import REFINEMENTS

    if rpc_refinement not in REFINEMENTS:
        raise InputError(f"--rpc-refinement: expected one of {', '.join(REFINEMENTS)}, found {rpc_refinement!r}")
    if not (isinstance(rpc_max_fit_error_px, (int, float)) and np.isfinite(rpc_max_fit_error_px)
            and rpc_max_fit_error_px > 0):
        raise InputError(f"--rpc-max-fit-error-px: expected a positive number of pixels, found {rpc_max_fit_error_px!r}")
    kind = block_kind(block)
    reference = np.asarray(gp.xyz, dtype=float)
    fit_block = block if round_control is None else _rounded_block(block, round_control)
    obs = ObservationArrays(block)
    context = ComparisonContext(block, fit_block, kind, obs, reference, local_origin, rpc_refinement,
                                rpc_max_fit_error_px)
    rng = np.random.default_rng(seed)
    runs = []
    xy = np.asarray(gp.xyz, dtype=float)[pool, :2]
    for count in counts:
        draws = [pool[well_distributed(xy, count)]] if repeat is None else \
            [pool[random_subset(len(pool), count, rng)] for _ in range(repeat)]
        for r, control in enumerate(draws):
            for entry in entries:
                started = time.perf_counter()
                try:
                    if entry.scope == "block":
                        ground, pixels, n, note, vectors = entry.evaluate(context, control, check)
                    else:
                        ground, pixels, n, note, vectors = _evaluate_image_models(entry, fit_block, obs, control,
                                                                                  check, reference)
                except NotSolvableError as exc:
                    ground = {"control": None, "check": None}
                    pixels = dict(ground)
                    n = {"images_fitted": 0, "images": obs.n_images, "check_points_evaluated": 0,
                         "check_points": int(len(check))}
                    note, vectors = f"not solvable: {exc}", np.zeros((0, 4))
                status = run_status(ground, pixels, n)
                if status == "exact":  # residuals that are 0 by construction are no result
                    ground, pixels = {**ground, "control": None}, {**pixels, "control": None}
                    exact_note = "no redundancy (as many unknowns as observations): the control residuals are 0 " \
                                 "by construction and not tabulated"
                    note = f"{note}; {exact_note}" if note else exact_note
                elif n.get("images_exact", 0):
                    exact_note = (f"{n['images_exact']} of {n['images_fitted']} fitted image(s) without redundancy: "
                                  "their control residuals (0 by construction) are left out of the image table")
                    note = f"{note}; {exact_note}" if note else exact_note
                run = RunResult(entry.name, count, r, [str(i) for i in np.asarray(gp.ids)[control]], ground, pixels,
                                n, note, vectors, time.perf_counter() - started, status)
                runs.append(run)
                if progress:
                    progress(f"{entry.name}: {count} control points" + (f", draw {r + 1}" if repeat else "")
                             + f" ({run.seconds:.1f} s)")
    _refuse_when_nothing_was_evaluated(runs)
    selection = "random" if repeat else "well distributed"
    if round_control is not None:
        selection += f", coordinates rounded to {round_control:g} m"
    return Comparison(block.name, [e.name for e in entries], counts, repeat or 0, selection, runs, context.notes)


def _refuse_when_nothing_was_evaluated(runs: list) -> None:
    """A comparison in which no model could be fitted with any control set has no result at all:
    :class:`NotSolvableError` with the reasons (the runs' notes), instead of tables of '-'."""
    if any(table is not None for run in runs for tables in (run.ground, run.pixels) for table in tables.values()):
        return
    reasons = list(dict.fromkeys(f"{run.model} with {run.control_count} control points: {run.note or 'no result'}"
                                 for run in runs))
    raise NotSolvableError(f"no model could be fitted and evaluated with the given control ({len(runs)} run(s)): "
                           + "; ".join(reasons[:6]) + (" ..." if len(reasons) > 6 else "")
                           + "; give more control points (--control-counts) or other models (--models)")


def compare_frame_block(block: FrameBlock, entries: list, control_counts, **options) -> Comparison:
    """:func:`compare_block` for a frame block (kept for existing callers)."""
    return compare_block(block, entries, control_counts, **options)
