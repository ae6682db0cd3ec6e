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
exterior orientation (:class:`frame.adjustment.manifolds.PoseOPK`), the interior orientation
(f, x0, y0) in mm, the additional parameters (internal, padded to the largest set) and the
point (X, Y, Z) in metres.
"""

from __future__ import annotations

from . import collinearity
from .adjustment.manifolds import Euclidean, PoseOPK, rotation_sx
from .adjustment.problem import ResidualKind, residual_kind
from .self_calibration.base import GEOMETRY_SIZE, selected_correction_sx

__all__ = ["frame_collinearity_kind", "frame_collinearity_ap_kind", "collinearity_sx", "ap_data_size"]


def collinearity_sx(pose, interior, point):
    """Predicted focal-plane (x, y) in mm as SX, from SX pose (12), interior (f, x0, y0), point (3).

    :func:`frame.collinearity.collinearity_sx` on the blocks of the adjustment.
    """
    xy, _ = collinearity.collinearity_sx(point, pose[0:3], rotation_sx(pose), interior[0], interior[1:3])
    return xy


def frame_collinearity_kind() -> ResidualKind:
    """Residual kind ``frame_collinearity``: inputs (pose, interior, point), data (x_mm, y_mm)."""

    def residual(blocks, data):
        return collinearity_sx(blocks[0], blocks[1], blocks[2]) - data[0:2]

    return residual_kind(
        ("frame_collinearity",),
        lambda: ResidualKind("frame_collinearity", [PoseOPK(), Euclidean(3), Euclidean(3)], 2, residual),
    )


def ap_data_size(models) -> int:
    """Data per observation of :func:`frame_collinearity_ap_kind`: x, y, (b_x, b_y), selectors."""
    return 2 + GEOMETRY_SIZE + len(models)


def frame_collinearity_ap_kind(models, n_parameters: int) -> ResidualKind:
    """Residual kind with additional parameters: inputs (pose, interior, ap, point).

    Parameters
    ----------
    models : tuple of AdditionalParameterModel
        The distinct sets of the block; observation data select one with a one-hot column.
    n_parameters : int
        Size of the additional-parameter block (at least the largest set's count).

    Data per observation: x_mm, y_mm, b_x, b_y, then one selector per model (1 for its camera's
    set, 0 otherwise).
    """
    models = tuple(models)

    def residual(blocks, data):
        pose, interior, ap, point = blocks
        xy = data[0:2]
        geometry = data[2:2 + GEOMETRY_SIZE]
        selector = data[2 + GEOMETRY_SIZE:]
        correction = selected_correction_sx(models, xy, interior, ap, geometry, selector)
        return collinearity_sx(pose, interior, point) - correction - xy

    key = ("frame_collinearity_ap", tuple(m.key for m in models), int(n_parameters))
    name = "frame_collinearity_ap_" + "_".join(f"{m.name}{m.degree or ''}" for m in models)
    return residual_kind(
        key,
        lambda: ResidualKind(
            name, [PoseOPK(), Euclidean(3), Euclidean(int(n_parameters)), Euclidean(3)], ap_data_size(models), residual
        ),
    )
