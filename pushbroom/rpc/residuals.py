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
each observation are the measured (col, row), the 90 numbers of its RPC
(:meth:`pushbroom.rpc.RPC.as_vector`) and its image frame (col_centre, col_half, row_centre,
row_half): one compiled function serves every image.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from frame.adjustment.data_layout import DataLayout
from frame.adjustment.manifolds import Euclidean, Manifold
from frame.adjustment.problem import ResidualKind, residual_kind

__all__ = [
    "GeodeticPoint",
    "rpc_projection_sx",
    "rpc_image_point_kind",
    "RPC_FRAME_POINT_DATA",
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


def _polynomial_sx(c, L, P, H):
    terms = [1, L, P, H, L * P, L * H, P * H, L * L, P * P, H * H,
             P * L * H, L ** 3, L * P * P, L * H * H, L * L * P, P ** 3, P * H * H, L * L * H, P * P * H, H ** 3]  # fmt: skip
    return sum(c[i] * t for i, t in enumerate(terms))


def rpc_projection_sx(rpc, lon, lat, h):
    """(col, row, c, r) as SX: image coordinates and normalised image coordinates.

    ``rpc`` is the SX 90-vector of :meth:`pushbroom.rpc.RPC.as_vector`.
    """
    line_off, samp_off, lat_off, lon_off, height_off = (rpc[80 + i] for i in range(5))
    line_scale, samp_scale, lat_scale, lon_scale, height_scale = (rpc[85 + i] for i in range(5))
    L = (lon - lon_off) / lon_scale
    P = (lat - lat_off) / lat_scale
    H = (h - height_off) / height_scale
    r = _polynomial_sx(rpc[0:20], L, P, H) / _polynomial_sx(rpc[20:40], L, P, H)
    c = _polynomial_sx(rpc[40:60], L, P, H) / _polynomial_sx(rpc[60:80], L, P, H)
    return samp_off + samp_scale * c, line_off + line_scale * r, c, r


def corrected_projection_sx(correction, rpc, frame, point):
    """Corrected (col, row) as SX of a correction 6-vector, an RPC 90-vector, the image frame
    (col_centre, col_half, row_centre, row_half) and (lon, lat, h)."""
    col, row, _, _ = rpc_projection_sx(rpc, point[0], point[1], point[2])
    c = (col - frame[0]) / frame[1]
    r = (row - frame[2]) / frame[3]
    a0, a1, a2, b0, b1, b2 = (correction[i] for i in range(6))
    return ca.vertcat(col + a0 + a1 * c + a2 * r, row + b0 + b1 * c + b2 * r)


def rpc_image_point_kind() -> ResidualKind:
    """Kind ``rpc_image_point``: inputs (correction 6, ground point), data (col, row, rpc 90, frame 4)."""

    def residual(blocks, data):
        return corrected_projection_sx(blocks[0], data[2:92], data[92:96], blocks[1]) - data[0:2]

    return residual_kind(
        ("rpc_image_point", 2),
        lambda: ResidualKind("rpc_image_point", [Euclidean(N_CORRECTION), GeodeticPoint()], 96, residual),
    )


#: Data of one observation of :func:`rpc_frame_point_kind` (the rotation row-major).
RPC_FRAME_POINT_DATA = DataLayout([
    ("observed", 2),             # measured (col, row), px
    ("rpc", 90),                 # RPC.as_vector()
    ("image_frame", 4),          # correction.image_frame(rpc)
    ("frame_from_ecef", 9),      # R_fe of the computation frame
    ("frame_origin", 3),         # o, ECEF, m
])


def rpc_frame_point_kind() -> ResidualKind:
    """Kind ``rpc_frame_point``: an RPC image point whose ground point lives in a computation frame.

    Inputs (correction 6, point p (3) in the block's east-north-up frame), data
    :data:`RPC_FRAME_POINT_DATA`.  The point goes to ECEF, X = R_fe^T p + o, to WGS 84 (lon, lat,
    h) by :func:`pushbroom.geodesy.crs.geodetic_from_ecef_sx` (the RPC's own datum), the longitude
    taken within 180 degrees of the RPC's longitude offset (images across the antimeridian), and
    then through the corrected RPC: r = corrected (col, row) - measured (col, row), px.
    """
    from ..geodesy.crs import geodetic_from_ecef_sx

    def residual(blocks, data):
        f = RPC_FRAME_POINT_DATA.fields(data)
        x = ca.mtimes(ca.reshape(f.frame_from_ecef, 3, 3), blocks[1]) + f.frame_origin  # R^T p: reshape is column-major
        lon, lat, h = geodetic_from_ecef_sx(x[0], x[1], x[2])
        lon_off = f.rpc[83]
        lon = lon_off + ca.fmod(lon - lon_off + 540.0, 360.0) - 180.0
        return corrected_projection_sx(blocks[0], f.rpc, f.image_frame, ca.vertcat(lon, lat, h)) - f.observed

    return residual_kind(("rpc_frame_point",), lambda: ResidualKind(
        "rpc_frame_point", [Euclidean(N_CORRECTION), Euclidean(3)], RPC_FRAME_POINT_DATA.size, residual))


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
