"""The BAL camera as a residual kind of the adjustment core.

BAL (Snavely) camera, with rotation R = exp([a]x) of the angle-axis vector a and translation t:

    P = R X + t,    p = -P[:2] / P[2],    r = 1 + k1 |p|^2 + k2 |p|^4,    predicted = f r p

The camera looks down its -z axis, as the photogrammetric camera of the course chapter does, so
the BAL pose is the core's exterior orientation (:class:`frame.adjustment.manifolds.PositionRotation`)
with

    M = R,    X_c = -R^T t        (P = R X + t = M (X - X_c)),

and p = -(U, V) / W is the collinearity ratio with unit principal distance and the principal
point at the origin.  The BAL image axes are the photogrammetric ones (x right, y up); the
residual is predicted - measured in pixels.  Inputs: pose (PositionRotation, 12 ambient / 6 tangent),
intrinsics (f in px, k1, k2) and the point (X, Y, Z); data: the measured (x, y) in px.
"""

from __future__ import annotations

from ..adjustment.data_layout import DataLayout
from ..adjustment.manifolds import Euclidean, PositionRotation, rotation_sx
from ..adjustment.problem import ResidualKind, residual_kind

__all__ = ["bal_projection_sx", "bal_projection_kind", "BAL_OBSERVATION_DATA"]

#: Data of one observation of :func:`bal_projection_kind`: the measured image point, px.
BAL_OBSERVATION_DATA = DataLayout([("observed", 2)])


def bal_projection_sx(pose, intrinsics, point):
    """Predicted BAL image coordinates (px) as SX from pose (12), intrinsics (3), point (3)."""
    rotation = rotation_sx(pose)
    camera_point = rotation @ (point - pose[0:3])
    p = -camera_point[0:2] / camera_point[2]
    f, k1, k2 = intrinsics[0], intrinsics[1], intrinsics[2]
    p2 = p[0] * p[0] + p[1] * p[1]
    radial = 1 + k1 * p2 + k2 * p2 * p2
    return f * radial * p


def bal_projection_kind() -> ResidualKind:
    """Residual kind ``bal_projection``: inputs (pose, intrinsics, point), data :data:`BAL_OBSERVATION_DATA`."""

    def residual(blocks, data):
        return bal_projection_sx(blocks[0], blocks[1], blocks[2]) - BAL_OBSERVATION_DATA.fields(data).observed

    return residual_kind(
        ("bal_projection",),
        lambda: ResidualKind("bal_projection", [PositionRotation(), Euclidean(3), Euclidean(3)], BAL_OBSERVATION_DATA.size,
                             residual),
    )
