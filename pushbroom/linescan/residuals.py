"""The line sensor's observation equation as a residual kind of the adjustment core.

Every measured image point (col, row) of a CCD line image is the frame collinearity of
:func:`frame.bundle_residuals.collinearity_sx` with the exterior orientation of its own time
t = time0 + row * line_period, read from the strip's trajectory model:

    (X_c, M) = EO(t; trajectory blocks, per-observation data)
    r = [x0 - f U / W,  y0 - f V / W] - [x_line, y(col)]      (mm),  (U, V, W) = M (X - X_c).

The row enters through t, so the along-track residual is in the focal-plane x; its standard
deviation is the row sigma times the image motion per row (see :mod:`.bundle`).

Inputs: the model's trajectory blocks, then the point (X, Y, Z); data: the model's pose data,
then the sensor's interior (f, x0, y0) and (x_line, y), all in mm.  The interior of the line
sensors is calibrated (not estimated), so it is data: the normal equations carry no block for it.

Self-calibration (kind ``linescan_collinearity_cal``, :mod:`.calibration`): two more inputs, the
CCD line's block of 6 internal parameters (dx, dy, s b, theta b, c2, c3; mm) and the sensor's
focal-length correction df (mm), and the measured point enters as its nominal detector position
eta instead of (x, y):

    r = [x0 - (f + df) U / W,  y0 - (f + df) V / W] - [x, y](eta; x_line, y_offset, b, line parameters)

data: pose data, (f, x0, y0), x_line, y_offset, eta, b (mm).
"""

from __future__ import annotations

from frame.adjustment.data_layout import DataLayout
from frame.adjustment.manifolds import Euclidean
from frame.adjustment.problem import ResidualKind, residual_kind
from frame.bundle_residuals import collinearity_sx

import casadi as ca

from .calibration import N_LINE, calibrated_focal_plane
from .symbolic import pose_vector_sx

__all__ = ["linescan_collinearity_kind", "linescan_calibrated_collinearity_kind", "point_data", "calibrated_point_data"]


def point_data(model) -> DataLayout:
    """Data of one observation of :func:`linescan_collinearity_kind`: the model's pose data, the
    sensor's interior (f, x0, y0) and the measured (x_line, y), mm."""
    return DataLayout([("pose", model.pose_data.size), ("interior", 3), ("observed", 2)])


def calibrated_point_data(model) -> DataLayout:
    """Data of one observation of :func:`linescan_calibrated_collinearity_kind` (mm): pose data,
    interior (f, x0, y0), the line's x_line and y_offset, the detector position eta, the half length b."""
    return DataLayout([("pose", model.pose_data.size), ("interior", 3), ("x_line", 1), ("y_offset", 1), ("eta", 1),
                       ("half", 1)])


def linescan_collinearity_kind(model, trajectory_manifolds) -> ResidualKind:
    """Residual kind ``linescan_collinearity`` of a trajectory model (cached per model key)."""
    n_traj = len(trajectory_manifolds)
    layout = point_data(model)

    def residual(blocks, data):
        f = layout.fields(data)
        position, rotation = model.pose_sx(blocks[:n_traj], f.pose)
        predicted = collinearity_sx(pose_vector_sx(position, rotation), f.interior, blocks[n_traj])
        return predicted - f.observed

    name = "linescan_collinearity_" + "_".join(str(k).replace("-", "m") for k in model.key)
    return residual_kind(("linescan_collinearity", model.key), lambda: ResidualKind(
        name, [*trajectory_manifolds, Euclidean(3)], layout.size, residual))


def linescan_calibrated_collinearity_kind(model, trajectory_manifolds) -> ResidualKind:
    """Residual kind ``linescan_collinearity_cal``: with the line and sensor calibration blocks."""
    n_traj = len(trajectory_manifolds)
    layout = calibrated_point_data(model)

    def residual(blocks, data):
        d = layout.fields(data)
        position, rotation = model.pose_sx(blocks[:n_traj], d.pose)
        line, sensor, point = blocks[n_traj], blocks[n_traj + 1], blocks[n_traj + 2]
        f, x0, y0 = d.interior[0], d.interior[1], d.interior[2]
        half = d.half[0]
        # Internal (mm at the line ends) to the scale and angle of the formula.
        values = [line[0], line[1], line[2] / half, line[3] / half, line[4], line[5]]
        x, y = calibrated_focal_plane(d.x_line[0], d.y_offset[0], d.eta[0], half, values, ca.cos, ca.sin)
        predicted = collinearity_sx(pose_vector_sx(position, rotation), ca.vertcat(f + sensor[0], x0, y0), point)
        return predicted - ca.vertcat(x, y)

    name = "linescan_collinearity_cal_" + "_".join(str(k).replace("-", "m") for k in model.key)
    return residual_kind(("linescan_collinearity_cal", model.key), lambda: ResidualKind(
        name, [*trajectory_manifolds, Euclidean(N_LINE), Euclidean(1), Euclidean(3)], layout.size, residual))
