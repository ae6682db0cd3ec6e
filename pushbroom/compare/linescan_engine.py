"""The ``rigorous`` model of ``pushbroom compare`` on a pushbroom (line-scanner) block.

:func:`pushbroom.linescan.bundle.adjust_linescan_block` adjusts the block whose ground points are
the chosen control points and the check points; the other control points' image measurements
remain as tie points (as for frame blocks).  The trajectory model and the GNSS/IMU data are those
of the project (``[trajectory]``).  Ground errors: adjusted minus given coordinates.  Pixel
errors: the image residuals of the control observations (px, v_row in rows) and, at the check
points, the projection (:func:`pushbroom.linescan.project`) of the given check coordinates
through the adjusted trajectory (corrections and boresight included) minus the measurements.
"""

from __future__ import annotations

import numpy as np

from frame.bundle import BundleOptions

from ..linescan.bundle import adjust_linescan_block
from ..linescan.image_model import line_image_model
from .evaluation import block_with_points, pixel_error_table, rigorous_ground_tables

__all__ = ["evaluate_linescan_rigorous"]


def evaluate_linescan_rigorous(block, obs, control, check, reference):
    """Adjust the strips with the chosen control and evaluate (see the module docstring).

    Returns
    -------
    ground, pixels, counts, note, check_vectors
        As every block-scope evaluator (:class:`pushbroom.compare.registry.ModelEntry`).
    """
    sub = block_with_points(block, np.sort(np.concatenate([control, check])))
    options = BundleOptions.from_settings(block.settings)
    options.covariance = False
    result = adjust_linescan_block(sub, options, covariance=False)
    bundle = result.bundle
    line = bundle.line_obs
    counts = {"images_fitted": len(block.images), "images": len(block.images),
              "images_exact": len(block.images) if result.redundancy == 0 else 0,
              "check_points_evaluated": int(len(bundle.check_index)), "check_points": int(len(check))}
    note = "" if result.converged else "the adjustment did not converge"
    role = bundle.point_role[line["point"]]
    control_v = result.residuals_px[(role == "control") & result.observation_active]
    pixels = {"control": pixel_error_table(control_v, np.zeros_like(control_v)), "check": None}
    vectors = np.zeros((0, 4))
    gp = sub.ground_points
    gp_index = {str(p): k for k, p in enumerate(gp.ids)}
    is_check = np.flatnonzero(role == "check")
    if len(is_check):
        image = line["image"][is_check]
        given = np.asarray(gp.xyz)[[gp_index[str(p)] for p in bundle.point_ids[line["point"][is_check]]]]
        predicted = np.full((len(is_check), 2), np.nan)
        images = block.images
        strip_of = {s.id: i for i, s in enumerate(block.strips)}
        for k in np.unique(image):  # one vectorised projection per image (few)
            here = image == k
            res = line_image_model(block.sensors[str(images.sensor_ids[k])], str(images.line_ids[k]), images.timing(k),
                                   bundle.model.trajectory(strip_of[str(images.strip_ids[k])])).project(given[here])
            predicted[here] = np.stack([res.col, res.row], axis=1)
        measured = block.observations.col_row[line["kept"][is_check]]
        good = np.all(np.isfinite(predicted), axis=1)
        pixels["check"] = pixel_error_table(predicted[good], measured[good])
        vectors = np.hstack([measured[good], predicted[good] - measured[good]])
    ground = rigorous_ground_tables(block, bundle, result, reference)
    return ground, pixels, counts, note, vectors
