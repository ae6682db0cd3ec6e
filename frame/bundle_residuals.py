"""The frame camera's observation equation as a residual kind of the adjustment core.

Collinearity (course chapter), with the camera looking along -z of the image system:

    (U, V, W) = M (X - X_c)
    x = x0 - f U / W - dx,    y = y0 - f V / W - dy

Residual (mm in the focal plane): r = (x, y)_predicted - (x, y)_measured.  The corrections
dx, dy are zero for ``self_calibration = "none"`` (kind ``frame_collinearity``: inputs pose,
interior, point).  With additional parameters (kind ``frame_collinearity_ap``) the inputs are
pose, interior, the camera's additional-parameter block and point, and dx, dy are the set's
expression (:mod:`frame.self_calibration`) at the measured coordinates.  One kind serves a block
whose cameras use different sets: the data of each observation carry its camera's format
(b_x, b_y) and a one-hot selector of its set, so dx = sum_k s_k dx_k(p[:n_k]).  Inputs: the
exterior orientation (:class:`frame.adjustment.manifolds.PositionRotation`), the interior orientation
(f, x0, y0) in mm, the additional parameters (internal, padded to the largest set) and the
point (X, Y, Z) in metres.
"""

from __future__ import annotations

from . import collinearity
from .adjustment.data_layout import DataLayout
from .adjustment.manifolds import Euclidean, PositionRotation, rotation_sx
from .adjustment.problem import ResidualKind, residual_kind
from .self_calibration.base import GEOMETRY_SIZE, selected_correction_sx

__all__ = ["frame_collinearity_kind", "frame_collinearity_ap_kind", "collinearity_sx", "ap_data", "COLLINEARITY_DATA"]


def collinearity_sx(pose, interior, point):
    """Predicted focal-plane (x, y) in mm as SX, from SX pose (12), interior (f, x0, y0), point (3).

    :func:`frame.collinearity.collinearity_sx` on the blocks of the adjustment.
    """
    xy, _ = collinearity.collinearity_sx(point, pose[0:3], rotation_sx(pose), interior[0], interior[1:3])
    return xy


#: Data of one observation of :func:`frame_collinearity_kind`: the measured focal-plane point.
COLLINEARITY_DATA = DataLayout([("xy", 2)])  # x_mm, y_mm


def frame_collinearity_kind() -> ResidualKind:
    """Residual kind ``frame_collinearity``: inputs (pose, interior, point), data :data:`COLLINEARITY_DATA`."""

    def residual(blocks, data):
        return collinearity_sx(blocks[0], blocks[1], blocks[2]) - COLLINEARITY_DATA.fields(data).xy

    return residual_kind(
        ("frame_collinearity",),
        lambda: ResidualKind("frame_collinearity", [PositionRotation(), Euclidean(3), Euclidean(3)], COLLINEARITY_DATA.size,
                             residual),
    )


def ap_data(models) -> DataLayout:
    """Data of one observation of :func:`frame_collinearity_ap_kind`: x, y (mm), the focal-plane
    geometry (b_x, b_y) and one selector per set."""
    return DataLayout([("xy", 2), ("geometry", GEOMETRY_SIZE), ("selector", len(models))])


def frame_collinearity_ap_kind(models, n_parameters: int) -> ResidualKind:
    """Residual kind with additional parameters: inputs (pose, interior, ap, point).

    Parameters
    ----------
    models : tuple of AdditionalParameterModel
        The distinct sets of the block; observation data select one with a one-hot column.
    n_parameters : int
        Size of the additional-parameter block (at least the largest set's count).

    Data per observation (:func:`ap_data`): x_mm, y_mm, b_x, b_y, then one selector per model (1
    for its camera's set, 0 otherwise).
    """
    models = tuple(models)
    layout = ap_data(models)

    def residual(blocks, data):
        pose, interior, ap, point = blocks
        f = layout.fields(data)
        correction = selected_correction_sx(models, f.xy, interior, ap, f.geometry, f.selector)
        return collinearity_sx(pose, interior, point) - correction - f.xy

    key = ("frame_collinearity_ap", tuple(m.key for m in models), int(n_parameters))
    name = "frame_collinearity_ap_" + "_".join(f"{m.name}{m.degree or ''}" for m in models)
    return residual_kind(
        key,
        lambda: ResidualKind(
            name, [PositionRotation(), Euclidean(3), Euclidean(int(n_parameters)), Euclidean(3)], layout.size, residual
        ),
    )
