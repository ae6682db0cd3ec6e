"""The ``rpc`` model of ``pushbroom compare``: an RPC per image, refined with the control, intersected.

For every image an RPC00B fitted terrain-independently to its a priori rigorous model
(:mod:`.apriori`, fitted once per comparison) is refined with the chosen control points it
sees (:func:`pushbroom.rpc.refine`: the image-space correction ``shift``, ``shift_drift`` or
``affine``, Grodecki & Dial 2003), in geodetic coordinates of :class:`.geodetic.GeodeticMapping`.
Images without an RPC, with an unusable one (its fit to the a priori model worse than the
comparison's threshold), or with too few control points for the correction, are left out and
counted; the control residuals of refinements without redundancy are left out of the image
table.  Evaluation as for the other per-image models:

- pixels: the refined RPC's projection of the given coordinates minus the measurements (at the
  control: the refinement residuals);
- ground: the least-squares intersection of the refined RPCs' rays
  (:func:`pushbroom.rpc.block.intersect`) over the fitted images that see the point (at least
  two), converted back to block coordinates, minus the given coordinates.
"""

from __future__ import annotations

import numpy as np

from frame.errors import NotSolvableError

from ..rpc.intersection import intersect
from ..rpc.refine import ControlPoints, refine
from .evaluation import ground_error_table, pixel_error_table

__all__ = ["evaluate_rpc", "REFINEMENTS"]

REFINEMENTS = ("shift", "shift_drift", "affine")


def evaluate_rpc(image_rpcs, block, obs, control, check, reference, mapping, refinement="affine"):
    """Refine every image's RPC with the control in it and evaluate control and check points.

    Parameters
    ----------
    image_rpcs : list of apriori.ImageRpc
        One per image of the block (``rpc`` None where none could be fitted or the fit is
        ``unusable``: left out, with its reason).
    block : FrameBlock or LinescanBlock
        Its ground coordinates are those given to the model (rounded, if so asked).
    obs : evaluation.ObservationArrays
    control, check : ndarray of int
        Ground point indices.
    reference : ndarray (n_points, 3)
        Coordinates the errors are computed against.
    mapping : GeodeticMapping
    refinement : {"shift", "shift_drift", "affine"}

    Returns
    -------
    ground, pixels, counts, note, check_vectors
        As every block-scope evaluator (:class:`pushbroom.compare.registry.ModelEntry`).
    """
    gp = block.ground_points
    xyz = np.asarray(gp.xyz, dtype=float)
    lon, lat, h = mapping.to_geodetic(xyz)
    is_control = np.zeros(len(gp), dtype=bool)
    is_control[control] = True
    control_obs = (obs.ground_point >= 0) & is_control[np.maximum(obs.ground_point, 0)]
    refined, reasons = [None] * obs.n_images, {}
    exact = np.zeros(obs.n_images, dtype=bool)  # refined without redundancy
    unusable = 0
    for k in range(obs.n_images):  # one refinement per image, vectorised inside
        if image_rpcs[k].rpc is None:
            reason = image_rpcs[k].reason if image_rpcs[k].unusable else f"no RPC: {image_rpcs[k].reason}"
            reasons[reason] = reasons.get(reason, 0) + 1
            unusable += image_rpcs[k].unusable
            continue
        sel = np.flatnonzero(control_obs & (obs.image == k))
        p = obs.ground_point[sel]
        try:
            if len(sel) == 0:
                raise NotSolvableError("no control point in the image")
            result = refine(image_rpcs[k].rpc, ControlPoints(lon[p], lat[p], h[p], obs.col_row[sel, 0],
                                                             obs.col_row[sel, 1], obs.sigma_px[sel]), model=refinement)
        except NotSolvableError as exc:
            reason = str(exc).split(":", 1)[-1].strip()
            reason = reason.split(", found")[0] if "needs at least" in reason else reason
            reasons[f"{refinement} refinement: {reason}"] = reasons.get(f"{refinement} refinement: {reason}", 0) + 1
            continue
        refined[k] = result.rpc
        exact[k] = result.redundancy == 0
    fitted = np.flatnonzero([r is not None for r in refined])
    counts = {"images_fitted": int(len(fitted)), "images": obs.n_images, "check_points": int(len(check)),
              "images_exact": int(exact.sum()), "images_unusable": int(unusable)}
    note = "; ".join(f"{n} image(s): {r}" for r, n in reasons.items())
    if len(fitted) == 0:
        counts["check_points_evaluated"] = 0
        empty = {"control": None, "check": None}
        return dict(empty), dict(empty), counts, note or "no image could be refined", np.zeros((0, 4))
    usable = np.zeros(obs.n_images, dtype=bool)
    usable[fitted] = True

    def evaluate(points):
        wanted = np.zeros(len(gp), dtype=bool)
        wanted[points] = True
        sel = np.flatnonzero((obs.ground_point >= 0) & wanted[np.maximum(obs.ground_point, 0)] & usable[obs.image])
        p = obs.ground_point[sel]
        predicted = np.full((len(sel), 2), np.nan)
        for k in fitted:
            here = obs.image[sel] == k
            if np.any(here):
                predicted[here] = np.stack(refined[k].project(lon[p[here]], lat[p[here]], h[p[here]]), axis=1)
        good = np.all(np.isfinite(predicted), axis=1)
        local = np.full(len(gp), -1, dtype=np.int64)
        local[points] = np.arange(len(points))
        point_index = local[p]
        # Only points seen in at least two refined images are intersected.
        pairs = np.unique(point_index * obs.n_images + obs.image[sel])
        seen = np.bincount(pairs // obs.n_images, minlength=len(points)) >= 2
        keep = seen[point_index]
        ok = np.zeros(len(points), dtype=bool)
        estimated = np.zeros((0, 3))
        if np.any(keep):
            compact = np.cumsum(seen) - 1
            geo = intersect([refined[k] if refined[k] is not None else refined[fitted[0]] for k in range(obs.n_images)],
                            compact[point_index[keep]], obs.image[sel][keep], obs.col_row[sel][keep, 0],
                            obs.col_row[sel][keep, 1], int(seen.sum()))
            finite = np.all(np.isfinite(geo), axis=1)
            estimated = mapping.from_geodetic(geo[finite, 0], geo[finite, 1], geo[finite, 2])
            ok[np.flatnonzero(seen)[finite]] = True
        return sel[good], predicted[good], estimated, reference[points][ok], ok

    c_sel, c_pred, c_est, c_given, _ = evaluate(control)
    redundant = ~exact[obs.image[c_sel]]  # the control residuals of exactly determined refinements say nothing
    pixels = {"control": pixel_error_table(c_pred[redundant], obs.col_row[c_sel[redundant]]), "check": None}
    ground = {"control": ground_error_table(c_est, c_given) if len(c_est) else None, "check": None}
    vectors = np.zeros((0, 4))
    counts["check_points_evaluated"] = 0
    if len(check):
        k_sel, k_pred, k_est, k_given, k_ok = evaluate(check)
        pixels["check"] = pixel_error_table(k_pred, obs.col_row[k_sel])
        ground["check"] = ground_error_table(k_est, k_given) if len(k_est) else None
        counts["check_points_evaluated"] = int(k_ok.sum())
        vectors = np.hstack([obs.col_row[k_sel], k_pred - obs.col_row[k_sel]])
    return ground, pixels, counts, note, vectors
