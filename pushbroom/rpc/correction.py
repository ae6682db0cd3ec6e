"""Image-space corrections of an RPC and their export as a plain RPC00B model.

A correction (a0, a1, a2, b0, b1, b2) in pixels acts on the RPC's image coordinates
(:mod:`pushbroom.rpc.residuals`):

    col' = col + a0 + a1 c + a2 r,    row' = row + b0 + b1 c + b2 r,
    c = (col - col_centre) / col_half,   r = (row - row_centre) / row_half

about the image centre (:func:`image_frame`).  As a map of image coordinates this is
(col', row') = M (col, row) + t with M = I + [[a1 / col_half, a2 / row_half],
[b1 / col_half, b2 / row_half]]; the RPC's own coordinates are col = samp_off + samp_scale N_s / D_s,
row = line_off + line_scale N_l / D_l.

Models (which of the six are free):

- ``shift``: a0, b0 (bias compensation, Fraser & Hanley 2003);
- ``shift_drift``: a0, a2, b0, b2 (offsets plus a drift linear in the line, i.e. in time,
  Grodecki & Dial 2003);
- ``affine``: all six (Grodecki & Dial 2003; Fraser & Hanley 2005).

Export to RPC00B, exactly where the algebra allows it:

- no cross terms (a2 = b1 = 0): col' = (M00 samp_off + t0) + M00 samp_scale N_s / D_s, new
  offsets and scales;
- equal denominators (D_s = D_l = D): col' = (M00 samp_off + M01 line_off + t0)
  + (M00 samp_scale N_s + M01 line_scale N_l) / D, new offsets and numerators;
- otherwise the corrected model is a ratio with denominator D_s D_l, outside RPC00B: a new RPC is
  fitted to it over the image (:func:`pushbroom.rpc.fit.fit_rpc`) and the fit error reported.
"""

from __future__ import annotations

import numpy as np

from frame.errors import InputError

from .fit import fit_rpc
from .model import RPC

__all__ = ["MODELS", "correction_mask", "image_frame", "apply_correction", "corrected_rpc", "image_ground_bounds"]

#: Free coefficients of each correction model, as indices into (a0, a1, a2, b0, b1, b2).
MODELS = {"shift": (0, 3), "shift_drift": (0, 2, 3, 5), "affine": (0, 1, 2, 3, 4, 5)}


def correction_mask(model: str) -> np.ndarray:
    """Free mask (6,) of a correction model name."""
    if model not in MODELS:
        raise InputError(f"model: expected one of {sorted(MODELS)}, found {model!r}")
    mask = np.zeros(6, dtype=bool)
    mask[list(MODELS[model])] = True
    return mask


def image_frame(rpc: RPC) -> np.ndarray:
    """(col_centre, col_half, row_centre, row_half) px normalising the correction's c and r.

    The image centre and half size when the RPC states its size (width, height), else the
    RPC's image offsets and scales.
    """
    if rpc.width and rpc.height:
        return np.array([(rpc.width - 1) / 2.0, rpc.width / 2.0, (rpc.height - 1) / 2.0, rpc.height / 2.0])
    return np.array([rpc.samp_off, abs(rpc.samp_scale), rpc.line_off, abs(rpc.line_scale)])


def _affine_map(rpc: RPC, correction):
    a0, a1, a2, b0, b1, b2 = (float(v) for v in np.asarray(correction, dtype=float))
    cc, ch, rc, rh = image_frame(rpc)
    m = np.array([[1.0 + a1 / ch, a2 / rh], [b1 / ch, 1.0 + b2 / rh]])
    t = np.array([a0 - a1 * cc / ch - a2 * rc / rh, b0 - b1 * cc / ch - b2 * rc / rh])
    return m, t


def apply_correction(rpc: RPC, correction, lon, lat, h):
    """Corrected (col, row) of ground points (the observation equation, in numpy)."""
    a0, a1, a2, b0, b1, b2 = np.asarray(correction, dtype=float)
    cc, ch, rc, rh = image_frame(rpc)
    col, row = rpc.project(lon, lat, h)
    c = (col - cc) / ch
    r = (row - rc) / rh
    return col + a0 + a1 * c + a2 * r, row + b0 + b1 * c + b2 * r


def image_ground_bounds(rpc: RPC, n: int = 9):
    """Ground box (lon_min, lon_max, lat_min, lat_max, h_min, h_max) of the image.

    The image is the RPC's stated size, else its offset +- scale; its border is localised at the
    lowest and highest height of the model's height domain.
    """
    width = rpc.width if rpc.width else rpc.samp_off + abs(rpc.samp_scale) + 1
    height = rpc.height if rpc.height else rpc.line_off + abs(rpc.line_scale) + 1
    t = np.linspace(0.0, 1.0, n)
    col = np.concatenate([t * (width - 1), t * (width - 1), np.zeros(n), np.full(n, width - 1.0)])
    row = np.concatenate([np.zeros(n), np.full(n, height - 1.0), t * (height - 1), t * (height - 1)])
    h_low, h_high = rpc.height_off - abs(rpc.height_scale), rpc.height_off + abs(rpc.height_scale)
    lon, lat, ok = rpc.localize(np.r_[col, col], np.r_[row, row], np.r_[np.full(4 * n, h_low), np.full(4 * n, h_high)])
    if not ok.any():
        raise InputError(f"{rpc!r}: the image border cannot be localised, no ground box for the fit")
    return (np.nanmin(lon), np.nanmax(lon), np.nanmin(lat), np.nanmax(lat), h_low, h_high)


def corrected_rpc(rpc: RPC, correction, **fit_options):
    """A plain RPC00B equal to ``rpc`` with the image-space ``correction`` applied.

    Returns
    -------
    rpc : RPC
    max_error_px : float
        0 for the exact cases; else the fit's maximum error on its check grid.
    """
    m, t = _affine_map(rpc, correction)
    if m[0, 1] == 0.0 and m[1, 0] == 0.0:
        return rpc.replace(
            samp_off=m[0, 0] * rpc.samp_off + t[0], samp_scale=m[0, 0] * rpc.samp_scale,
            line_off=m[1, 1] * rpc.line_off + t[1], line_scale=m[1, 1] * rpc.line_scale,
        ), 0.0  # fmt: skip
    if np.array_equal(rpc.line_den, rpc.samp_den):
        samp_num = (m[0, 0] * rpc.samp_scale * rpc.samp_num + m[0, 1] * rpc.line_scale * rpc.line_num) / rpc.samp_scale
        line_num = (m[1, 0] * rpc.samp_scale * rpc.samp_num + m[1, 1] * rpc.line_scale * rpc.line_num) / rpc.line_scale
        return rpc.replace(
            samp_num=samp_num, line_num=line_num,
            samp_off=m[0, 0] * rpc.samp_off + m[0, 1] * rpc.line_off + t[0],
            line_off=m[1, 0] * rpc.samp_off + m[1, 1] * rpc.line_off + t[1],
        ), 0.0  # fmt: skip
    bounds = image_ground_bounds(rpc)
    fitted, report = fit_rpc(
        lambda lon, lat, h: apply_correction(rpc, correction, lon, lat, h),
        bounds, width=rpc.width, height=rpc.height, **fit_options,
    )  # fmt: skip
    return fitted.replace(satellite_id=rpc.satellite_id), report.max_error_px
