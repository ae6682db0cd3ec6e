"""What every evaluator of ``pushbroom compare`` shares: observation arrays, error tables, point subsets.

The evaluators (the image-scope models and the frame rigorous model in :mod:`.frame_engine`,
the line-scanner rigorous model in :mod:`.linescan_engine`, the RPC model in :mod:`.rpc_engine`)
all return error tables of :func:`frame.adjustment.accuracy.difference_table`: per axis the
RMSE = sqrt(mean e^2) and the AVMR = max |e| (ISPRS 1980 paper) of e = estimated - given, in
metres on the ground axes (x, y, z) and in pixels on the image axes (col, row).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from frame.adjustment.accuracy import difference_table

__all__ = ["GROUND_AXES", "PIXEL_AXES", "ObservationArrays", "pixel_error_table", "ground_error_table",
           "rigorous_ground_tables", "block_with_points"]

GROUND_AXES = ("x", "y", "z")
PIXEL_AXES = ("col", "row")


class ObservationArrays:
    """The block's image observations as arrays, with the given ground point of each.

    Works for frame blocks and pushbroom blocks (their line images) alike.

    Attributes
    ----------
    image : ndarray of int (n,)
        Index of the observation's image in ``block.images``.
    ground_point : ndarray of int (n,)
        Index of its point in ``block.ground_points``, -1 for a tie point.
    col_row : ndarray (n, 2)
        Measured pixel coordinates.
    sigma_px : ndarray (n,)
        Their sigma (the block's default image sigma where none is given).
    n_images : int
    """

    def __init__(self, block):
        obs = block.observations
        image_of = {str(i): k for k, i in enumerate(block.images.ids)}
        gp = block.ground_points
        point_of = {str(p): k for k, p in enumerate(gp.ids)}
        self.image = np.array([image_of[str(i)] for i in obs.image_ids], dtype=np.int64)
        self.ground_point = np.array([point_of.get(str(p), -1) for p in obs.point_ids], dtype=np.int64)
        self.col_row = np.asarray(obs.col_row, dtype=float)
        sigma = np.asarray(obs.sigma_px, dtype=float)
        self.sigma_px = np.where(np.isfinite(sigma) & (sigma > 0), sigma, block.default_image_sigma_px)
        self.n_images = len(block.images)


def pixel_error_table(predicted, measured) -> dict:
    """RMSE and AVMR of predicted - measured (px) on the axes col, row."""
    return difference_table(predicted, measured, axes=PIXEL_AXES)


def ground_error_table(estimated, given) -> dict:
    """RMSE and AVMR of estimated - given (m) on the axes x, y, z."""
    return difference_table(estimated, given, axes=GROUND_AXES)


def rigorous_ground_tables(block, bundle, result, reference) -> dict:
    """Control and check tables of a rigorous adjustment against ``reference`` (rows of the block's ground points)."""
    full_index = {str(p): k for k, p in enumerate(block.ground_points.ids)}

    def table(indices):
        if len(indices) == 0:
            return None
        given = reference[[full_index[str(p)] for p in bundle.point_ids[indices]]]
        return ground_error_table(result.points_xyz[indices], given)

    return {"control": table(bundle.control_index), "check": table(bundle.check_index)}


def block_with_points(block, keep: np.ndarray):
    """The block (frame or pushbroom) with only the ground points ``keep`` (indices); the image
    observations of the others remain, as tie points."""
    return replace(block, ground_points=block.ground_points.subset(keep))
