"""The accuracy fields of RPC00B, ERR_BIAS and ERR_RAND, of a model refined with control points.

RPC00B (the NITF tagged record extension) states two error estimates of the ground position,
both in metres per horizontal axis, -1 when unknown:

- ERR_BIAS: the RMS *bias* error, common to all points of the image (what a refinement with
  control points removes, and its uncertainty leaves);
- ERR_RAND: the RMS *random* error of each point about that bias.

After a refinement (:func:`pushbroom.rpc.refine.refine`) with n control points, u free
coefficients of the correction and the redundancy 2n - u, in pixels:

    s_rand = sqrt( sum_i (v_col,i^2 + v_row,i^2) / (2n - u) )      (the residuals v after the fit),

    s_bias = sqrt( (s_a0^2 + (s_a1^2 + s_a2^2) / 3 + s_b0^2 + (s_b1^2 + s_b2^2) / 3) / 2 ),

where s_a0 ... s_b2 are the posterior standard deviations of the correction's coefficients
(:mod:`pushbroom.rpc.correction`): s_bias^2 is the variance of the estimated correction
a0 + a1 c + a2 r (and b0 + b1 c + b2 r) averaged over the image, c and r uniform on [-1, 1]
(mean c^2 = mean r^2 = 1/3; the cross terms average to zero), per axis.  Both are turned into
metres by the ground sample distance g of :func:`ground_sample_distance_m`:

    ERR_RAND = g s_rand,     ERR_BIAS = g s_bias.

ERR_RAND includes the measurement error of the control points' image coordinates (the residuals
cannot tell it from the model's); the control's ground coordinates are taken as errorless.
Without redundancy (2n = u) ERR_RAND is unknown (NaN, written -1) and ERR_BIAS comes from the a
priori sigmas of the measurements.
"""

from __future__ import annotations

import numpy as np

from .intersection import metres_per_degree
from .correction import image_frame
from .model import RPC

__all__ = ["ground_sample_distance_m", "random_error_px", "bias_error_px", "rpc00b_errors_m"]


def ground_sample_distance_m(rpc: RPC) -> float:
    """The ground sample distance g (m per pixel) at the image centre, at the height offset.

    g = sqrt(trace(G G^T) / 2) with G = J^-1 the 2 x 2 ground displacement (east, north; m) of a
    unit image displacement (col, row; px), J = d(col, row) / d(east, north) of the model at the
    localized image centre: the RMS per horizontal axis of the ground error of an isotropic image
    error of 1 px (the pixel size for square pixels seen at nadir).  Degrees become metres on
    WGS 84: d east = (N + h) cos(lat) d lon, d north = (M + h) d lat (radians), N and M the radii of
    curvature in the prime vertical and the meridian.
    """
    col, _, row, _ = image_frame(rpc)
    h = rpc.height_off
    lon, lat, converged = rpc.localize(col, row, h)
    if not converged:  # the centre of the normalised domain is as good a place for a scale
        lon, lat = rpc.lon_off, rpc.lat_off
    jacobian = np.asarray(rpc.project_jacobian(lon, lat, h), dtype=float)[:, :2]  # px per degree
    g = np.linalg.inv(jacobian / np.array(metres_per_degree(lat, h)))  # m per px
    return float(np.sqrt(np.sum(g**2) / 2.0))


def random_error_px(residuals_px, redundancy: int) -> float:
    """s_rand (px per axis) of the residuals (n, 2) after a fit with ``redundancy`` (NaN when 0)."""
    residuals_px = np.asarray(residuals_px, dtype=float).reshape(-1, 2)
    if redundancy <= 0:
        return float("nan")
    return float(np.sqrt(np.sum(residuals_px**2) / redundancy))


def bias_error_px(correction_sigma) -> float:
    """s_bias (px per axis) of the posterior sigmas (a0, a1, a2, b0, b1, b2) of a correction."""
    s = np.asarray(correction_sigma, dtype=float)
    return float(np.sqrt((s[0] ** 2 + (s[1] ** 2 + s[2] ** 2) / 3.0 + s[3] ** 2 + (s[4] ** 2 + s[5] ** 2) / 3.0) / 2.0))


def rpc00b_errors_m(rpc: RPC, residuals_px, redundancy: int, correction_sigma):
    """(ERR_BIAS, ERR_RAND, g) in metres of a refinement of ``rpc`` (module docstring)."""
    g = ground_sample_distance_m(rpc)
    return g * bias_error_px(correction_sigma), g * random_error_px(residuals_px, redundancy), g
