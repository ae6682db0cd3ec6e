"""RPC observation equations as residual kinds of the adjustment core (CasADi).

Unknowns of an RPC adjustment:

- a ground point, stored as (lon deg, lat deg, h m) and updated by metric increments
  (east, north, up) in metres (:class:`GeodeticPoint`), so that the normal equations of a
  point are in m and px whatever its latitude;
- an image-space correction of an RPC (Grodecki & Dial 2003; Fraser & Hanley 2003), six numbers
  ``(a0, a1, a2, b0, b1, b2)`` in pixels:

      col = col_rpc + a0 + a1 c + a2 r,     row = row_rpc + b0 + b1 c + b2 r,

  with image coordinates normalised about the image centre, c = (col_rpc - col_centre) /
  col_half and r = (row_rpc - row_centre) / row_half
  (:func:`pushbroom.rpc.correction.image_frame`), so that a1, a2, b1, b2 are pixels at the image
  edge and uncorrelated with the shifts a0, b0.  (The RPC's own offsets need not sit at the
  image centre: cropped images keep the offsets of the full scene.)

Residual of an image point (px): r = (col, row)_predicted - (col, row)_measured.  The data of
each observation are the measured (col, row) only; the 90 numbers of its RPC
(:meth:`pushbroom.rpc.RPC.as_vector`) and its image frame (col_centre, col_half, row_centre,
row_half) are one row per image of a constant set (:data:`RPC_MODEL_ROW`,
:class:`frame.adjustment.problem.ConstantSet`) that the observations index like a parameter set,
and the computation frame of a block one row of another (:data:`COMPUTATION_FRAME_ROW`): one
compiled function serves every image, and 94 (or 106) numbers are no longer copied into every
observation.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from frame.adjustment.codegen import generated_function
from frame.adjustment.data_layout import DataLayout
from frame.adjustment.manifolds import Euclidean, Manifold
from frame.adjustment.problem import ResidualKind, residual_kind
from frame.rotation import rotation_from_elements_sx

from .model import polynomial

__all__ = [
    "GeodeticPoint",
    "rpc_projection_sx",
    "projection_jacobian",
    "RPC_MODEL_ROW",
    "COMPUTATION_FRAME_ROW",
    "RPC_POINT_DATA",
    "rpc_model_rows",
    "rpc_image_point_kind",
    "rpc_frame_point_kind",
    "geodetic_prior_kind",
    "correction_prior_kind",
    "metres_per_degree",
    "N_CORRECTION",
]

N_CORRECTION = 6
_A = 6378137.0
_E2 = 6.69437999014e-3  # WGS 84 first eccentricity squared


def metres_per_degree(lat_deg, h_m, module=np):
    """(east, north) metres per degree of longitude and latitude on WGS 84 at (lat, h).

    east = (N + h) cos(lat) pi/180, north = (M + h) pi/180 with the prime-vertical radius
    N = a / sqrt(1 - e^2 sin^2 lat) and the meridian radius M = a (1 - e^2) / (1 - e^2 sin^2 lat)^1.5.
    ``module`` is numpy or casadi.
    """
    lat = lat_deg * np.pi / 180.0
    w = 1.0 - _E2 * module.sin(lat) ** 2
    prime = _A / module.sqrt(w)
    meridian = _A * (1.0 - _E2) / (w * module.sqrt(w))
    return (prime + h_m) * module.cos(lat) * np.pi / 180.0, (meridian + h_m) * np.pi / 180.0


class GeodeticPoint(Manifold):
    """Ground point: ambient (lon deg, lat deg, h m), tangent (east, north, up) metres."""

    ambient_dim = 3
    tangent_dim = 3

    def plus_sx(self, x, d):
        east, north = metres_per_degree(x[1], x[2], ca)
        return ca.vertcat(x[0] + d[0] / east, x[1] + d[1] / north, x[2] + d[2])

    def plus(self, x, d):
        east, north = metres_per_degree(x[:, 1], x[:, 2])
        return np.stack([x[:, 0] + d[:, 0] / east, x[:, 1] + d[:, 1] / north, x[:, 2] + d[:, 2]], axis=1)


def rpc_projection_sx(rpc, lon, lat, h):
    """(col, row, c, r) as SX: image coordinates and normalised image coordinates.

    ``rpc`` is the SX 90-vector of :meth:`pushbroom.rpc.RPC.as_vector`; the polynomials are
    :func:`pushbroom.rpc.model.polynomial` (term by term, the same code for numpy and SX).  The one
    symbolic form of the projection: the adjustment's residual kind and
    :meth:`pushbroom.rpc.RPC.project_jacobian` (through :func:`projection_jacobian`) use it.
    """
    line_off, samp_off, lat_off, lon_off, height_off = (rpc[80 + i] for i in range(5))
    line_scale, samp_scale, lat_scale, lon_scale, height_scale = (rpc[85 + i] for i in range(5))
    L = (lon - lon_off) / lon_scale
    P = (lat - lat_off) / lat_scale
    H = (h - height_off) / height_scale
    r = polynomial(rpc[0:20], L, P, H) / polynomial(rpc[20:40], L, P, H)
    c = polynomial(rpc[40:60], L, P, H) / polynomial(rpc[60:80], L, P, H)
    return samp_off + samp_scale * c, line_off + line_scale * r, c, r


def _projection_jacobian_function():
    rpc, ground = ca.SX.sym("rpc", 90), ca.SX.sym("lon_lat_h", 3)
    col, row, _, _ = rpc_projection_sx(rpc, ground[0], ground[1], ground[2])
    return ca.Function("rpc_projection_jacobian", [rpc, ground],
                       [ca.densify(ca.jacobian(ca.vertcat(col, row), ground))])


def projection_jacobian(rpc_vector, lon, lat, h) -> np.ndarray:
    """d(col, row)/d(lon, lat, h) of :func:`rpc_projection_sx`, shape ``broadcast shape + (2, 3)``.

    Generated by differentiating the symbolic projection (the core's generated code), evaluated
    for all points at once; ``rpc_vector`` is :meth:`pushbroom.rpc.RPC.as_vector`.  A vanishing
    denominator gives inf or NaN, not an exception.
    """
    ground = np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (lon, lat, h))), axis=-1)
    (jacobian,) = generated_function("rpc_projection_jacobian", _projection_jacobian_function).broadcast(
        np.asarray(rpc_vector, dtype=float), ground)
    return jacobian


def corrected_projection_sx(correction, rpc, frame, point):
    """Corrected (col, row) as SX of a correction 6-vector, an RPC 90-vector, the image frame
    (col_centre, col_half, row_centre, row_half) and (lon, lat, h)."""
    col, row, _, _ = rpc_projection_sx(rpc, point[0], point[1], point[2])
    c = (col - frame[0]) / frame[1]
    r = (row - frame[2]) / frame[3]
    a0, a1, a2, b0, b1, b2 = (correction[i] for i in range(6))
    return ca.vertcat(col + a0 + a1 * c + a2 * r, row + b0 + b1 * c + b2 * r)


#: One row per image of the constant set the RPC image-point kinds read.
RPC_MODEL_ROW = DataLayout([
    ("rpc", 90),                 # RPC.as_vector()
    ("image_frame", 4),          # correction.image_frame(rpc): col_centre, col_half, row_centre, row_half
])

#: The one row of a block's computation frame (the rotation row-major).
COMPUTATION_FRAME_ROW = DataLayout([
    ("frame_from_ecef", 9),      # R_fe of the computation frame
    ("frame_origin", 3),         # o, ECEF, m
])

#: Data of one observation of the RPC image-point kinds.
RPC_POINT_DATA = DataLayout([("observed", 2)])  # measured (col, row), px


def rpc_model_rows(rpcs) -> np.ndarray:
    """The constant rows (len(rpcs), :data:`RPC_MODEL_ROW`.size) of RPCs: coefficients and image frame."""
    from .correction import image_frame

    return RPC_MODEL_ROW.pack(len(rpcs), rpc=np.stack([r.as_vector() for r in rpcs]).reshape(len(rpcs), 90),
                              image_frame=np.array([image_frame(r) for r in rpcs], dtype=float).reshape(len(rpcs), 4))


def rpc_image_point_kind() -> ResidualKind:
    """Kind ``rpc_image_point``: inputs (correction 6, ground point), constant row :data:`RPC_MODEL_ROW`
    of the image, data :data:`RPC_POINT_DATA`."""

    def residual(blocks, data, constants):
        model = RPC_MODEL_ROW.fields(constants[0])
        return corrected_projection_sx(blocks[0], model.rpc, model.image_frame, blocks[1]) - RPC_POINT_DATA.fields(data).observed

    return residual_kind(
        ("rpc_image_point", "model_row"),
        lambda: ResidualKind("rpc_image_point", [Euclidean(N_CORRECTION), GeodeticPoint()], RPC_POINT_DATA.size,
                             residual, constants=[RPC_MODEL_ROW.size]),
    )


def rpc_frame_point_kind() -> ResidualKind:
    """Kind ``rpc_frame_point``: an RPC image point whose ground point lives in a computation frame.

    Inputs (correction 6, point p (3) in the block's east-north-up frame), constant rows
    :data:`RPC_MODEL_ROW` (of the image) and :data:`COMPUTATION_FRAME_ROW` (of the block), data
    :data:`RPC_POINT_DATA`.  The point goes to ECEF, X = R_fe^T p + o, to WGS 84 (lon, lat,
    h) by :func:`pushbroom.geodesy.crs.geodetic_from_ecef_sx` (the RPC's own datum), the longitude
    taken within 180 degrees of the RPC's longitude offset (images across the antimeridian), and
    then through the corrected RPC: r = corrected (col, row) - measured (col, row), px.
    """
    from ..geodesy.crs import geodetic_from_ecef_sx

    def residual(blocks, data, constants):
        model, frame = RPC_MODEL_ROW.fields(constants[0]), COMPUTATION_FRAME_ROW.fields(constants[1])
        x = ca.mtimes(rotation_from_elements_sx(frame.frame_from_ecef).T, blocks[1]) + frame.frame_origin  # X = R^T p + o
        lon, lat, h = geodetic_from_ecef_sx(x[0], x[1], x[2])
        lon_off = model.rpc[83]
        lon = lon_off + ca.fmod(lon - lon_off + 540.0, 360.0) - 180.0
        observed = RPC_POINT_DATA.fields(data).observed
        return corrected_projection_sx(blocks[0], model.rpc, model.image_frame, ca.vertcat(lon, lat, h)) - observed

    return residual_kind(("rpc_frame_point", "model_row"), lambda: ResidualKind(
        "rpc_frame_point", [Euclidean(N_CORRECTION), Euclidean(3)], RPC_POINT_DATA.size, residual,
        constants=[RPC_MODEL_ROW.size, COMPUTATION_FRAME_ROW.size]))


def geodetic_prior_kind() -> ResidualKind:
    """Kind ``rpc_ground_prior``: metric offset (east, north, up) in m of a point from (lon, lat, h)."""

    def residual(blocks, data):
        point = blocks[0]
        east, north = metres_per_degree(data[1], data[2], ca)
        return ca.vertcat((point[0] - data[0]) * east, (point[1] - data[1]) * north, point[2] - data[2])

    return residual_kind(("rpc_ground_prior",), lambda: ResidualKind("rpc_ground_prior", [GeodeticPoint()], 3, residual))


def correction_prior_kind() -> ResidualKind:
    """Kind ``rpc_correction_prior``: r = correction - data (px), to weight or hold corrections."""
    return residual_kind(
        ("rpc_correction_prior",),
        lambda: ResidualKind("rpc_correction_prior", [Euclidean(N_CORRECTION)], N_CORRECTION, lambda b, d: b[0] - d),
    )
