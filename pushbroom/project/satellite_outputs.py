"""The result files of the satellite images of a block (docs/project-format.md, "Satellite and RPC blocks").

From the satellite part of an adjustment (:class:`pushbroom.satellite.adjustment.SatelliteResult`):

- ``satellite_images.csv``: every image's corrections with posterior sigmas, one row per
  parameter (``image,sensor,type,correction,parameter,unit,value,sigma``; sigma 0 where the
  correction does not estimate it); units as in every file of the project: px for RPC
  corrections, degrees and degrees per second for attitude, m for positions;
- ``models/IMAGE.rpb``: the refined model of each image as an RPC00B that GDAL reads (the
  corrected RPC, or the RPC fitted to the refined rigorous model);
- the extension key ``satellite`` of report.json (per image the correction, the RPC file and the
  export's maximum error on its check grid, 0 when exact);
- their rows of residuals.csv and their section of report.txt.
"""

from __future__ import annotations

import io
import re

import numpy as np

from ..rpc.writers import rpb_text

__all__ = ["satellite_result", "model_file_name", "satellite_files", "satellite_report", "satellite_text",
           "satellite_counts", "satellite_residual_columns", "with_satellite_rows"]

#: (unit, factor from the adjustment's unit) of each correction parameter in the files
_UNITS = {"a": ("px", 1.0), "b": ("px", 1.0), "attitude_bias": ("deg", np.degrees(1.0)),
          "attitude_rate": ("deg/s", np.degrees(1.0)), "position_offset": ("m", 1.0)}


def satellite_result(result):
    """The satellite part of a block's result, or None."""
    return getattr(result, "components", {}).get("satellite")


def _unit(name: str):
    return _UNITS[name[0] if name[0] in "ab" and len(name) == 2 else name.rsplit("_", 1)[0]]


def model_file_name(image_id: str) -> str:
    """``models/IMAGE.rpb``; characters a file name cannot hold become ``_``."""
    safe = re.sub(r"[^A-Za-z0-9._+-]", "_", image_id)
    return f"models/{safe if safe.strip('.') else '_'}.rpb"


def satellite_images_csv(part) -> str:
    out = io.StringIO()
    out.write("image,sensor,type,correction,parameter,unit,value,sigma\n")
    for image in part.images:
        for name, value, sigma in zip(image.names, image.values, image.sigma):
            unit, factor = _unit(name)
            sigma_text = "" if not np.isfinite(sigma) else f"{sigma * factor:.9g}"
            out.write(f"{image.id},{image.sensor_id},{image.kind},{image.correction},{name},{unit},"
                      f"{value * factor:.9g},{sigma_text}\n")
    return out.getvalue()


def satellite_files(result) -> dict:
    """``satellite_images.csv`` and ``models/IMAGE.rpb`` of every image ({} without satellite images)."""
    part = satellite_result(result)
    if part is None:
        return {}
    files = {"satellite_images.csv": satellite_images_csv(part)}
    for image in part.images:
        files[model_file_name(image.id)] = rpb_text(image.rpc)
    return files


def satellite_report(result) -> dict:
    """The extension key ``satellite`` of report.json ({} without satellite images)."""
    part = satellite_result(result)
    if part is None:
        return {}
    return {"satellite": {"images": [
        {"image": image.id, "sensor": image.sensor_id, "type": image.kind, "correction": image.correction,
         "model": model_file_name(image.id),
         # three significant digits: a fitted export is often within 1e-6 px, and 0 must mean exact
         "rpc_fit_error_px": float(f"{image.rpc_error_px:.3g}") if np.isfinite(image.rpc_error_px) else None}
        for image in part.images]}}


def satellite_counts(result) -> tuple:
    """(images, active image observations) of the satellite part, (0, 0) without one."""
    part = satellite_result(result)
    if part is None:
        return 0, 0
    return len(part.images), int(part.active.sum())


def satellite_text(result) -> str:
    """report.txt: each image's corrections with sigmas and its RPC export."""
    part = satellite_result(result)
    if part is None:
        return ""
    out = io.StringIO()
    out.write("\n  Satellite images: the estimated corrections +- posterior sigma\n")
    for image in part.images:
        export = ("exact" if image.rpc_error_px == 0 else f"fitted, max error {image.rpc_error_px:.3g} px")
        out.write(f"  {image.id} ({image.kind}, {image.correction}): RPC00B {model_file_name(image.id)} ({export})\n")
        for name, value, sigma, free in zip(image.names, image.values, image.sigma, image.free):
            if not free:
                continue
            unit, factor = _unit(name)
            sigma_text = f"{sigma * factor:.4g}" if np.isfinite(sigma) else "n/a"
            out.write(f"    {name:20s}{value * factor:+14.6g} {unit:6s} +- {sigma_text}\n")
    return out.getvalue()


def satellite_residual_columns(result, with_snooping: bool):
    """Columns (point, image, v_col, v_row[, w, redundancy]) of the satellite observations for residuals.csv."""
    part = satellite_result(result)
    if part is None:
        return None
    v = np.where(part.active[:, None], part.residuals_px, np.nan)
    columns = [np.asarray(part.point_ids, dtype=str), np.asarray(part.image_ids, dtype=str), v[:, 0], v[:, 1]]
    if with_snooping:
        if part.w is not None:
            w = part.w[np.arange(len(part.w)), np.nanargmax(np.abs(np.nan_to_num(part.w, nan=0.0)), axis=1)]
            columns += [np.where(part.active, w, np.nan), np.nanmean(part.redundancy_numbers, axis=1)]
        else:
            columns += [np.full(len(v), np.nan), np.full(len(v), np.nan)]
    return columns


def with_satellite_rows(result, header: list, columns: list) -> list:
    """``columns`` of residuals.csv (``header``) followed by the satellite observations' rows.

    Columns the satellite part has no value for (a robust weight) are left empty.
    """
    extra = satellite_residual_columns(result, "w" in header)
    if extra is None:
        return columns
    n = len(extra[0])
    extra = extra + [np.full(n, np.nan)] * (len(header) - len(extra))
    return [np.concatenate([c, e]) if len(c) and len(e) else (c if len(c) else e) for c, e in zip(columns, extra)]
