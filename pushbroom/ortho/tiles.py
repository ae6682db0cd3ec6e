"""One output tile of an orthoimage, by the indirect method (a pure function, run anywhere).

For every output pixel centre (x, y) of the tile, in the output CRS:

1. (x, y) -> the DEM's CRS -> ellipsoidal height h = H_dem + N (``pushbroom.dem.DEM``);
2. (x, y, h) -> the sensor's CRS -> ``sensor.project`` -> (col, row);
3. the source window that covers those (col, row) plus the kernel's margin is read (only it);
4. the source is resampled there; pixels off the image, behind the sensor, off the DEM or on
   source nodata get the output nodata value.

A tile whose source window would exceed ``max_source_pixels`` (a coarse output of a large image,
a steep view) is split in four and each quarter done in turn, so memory stays bounded whatever
the image and output sizes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..dem import DEM
from ..georef.crs_transforms import transform_xy, transform_xyz
from .resample import MARGIN, resample
from .source import SourceImage

__all__ = ["TileContext", "compute_tile"]


@dataclass
class TileContext:
    """Everything a tile needs; picklable (datasets reopen per process)."""

    sensor: object
    source: SourceImage
    dem: DEM
    crs: object                 # output CRS (pyproj.CRS or None)
    transform: object           # output affine (corner-based)
    resampling: str
    out_dtype: np.dtype
    out_nodata: float
    max_source_pixels: int = 4_000_000


def _cast(values: np.ndarray, dtype: np.dtype) -> np.ndarray:
    if np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        return np.clip(np.rint(values), info.min, info.max).astype(dtype)
    return values.astype(dtype)


def _source_coords(ctx: TileContext, row0, col0, rows, cols):
    t = ctx.transform
    cc, rr = np.meshgrid(col0 + np.arange(cols) + 0.5, row0 + np.arange(rows) + 0.5)
    x = t.a * cc + t.b * rr + t.c
    y = t.d * cc + t.e * rr + t.f
    dx, dy = transform_xy(ctx.crs, ctx.dem.crs, x.ravel(), y.ravel())
    h = ctx.dem.heights(dx, dy)
    sx, sy, sz = transform_xyz(ctx.dem.crs, ctx.sensor.crs, dx, dy, h)
    col, row, status = ctx.sensor.project(sx, sy, sz)
    col, row = np.asarray(col, float), np.asarray(row, float)
    s = ctx.source
    ok = (np.asarray(status, bool) & np.isfinite(h) & np.isfinite(col) & np.isfinite(row)
          & (col >= -0.5) & (col <= s.width - 0.5) & (row >= -0.5) & (row <= s.height - 0.5))
    return col, row, ok


def compute_tile(ctx: TileContext, window) -> np.ndarray:
    """Orthoimage pixels of ``window = (row0, col0, rows, cols)`` of the output grid.

    Returns
    -------
    ndarray, shape (bands, rows, cols), dtype ``ctx.out_dtype``
    """
    row0, col0, rows, cols = (int(v) for v in window)
    out = np.full((ctx.source.count, rows, cols), ctx.out_nodata, dtype=ctx.out_dtype)
    col, row, ok = _source_coords(ctx, row0, col0, rows, cols)
    if not ok.any():
        return out
    m = MARGIN[ctx.resampling]
    s = ctx.source
    c0 = max(0, int(math.floor(col[ok].min())) - m)
    c1 = min(s.width, int(math.floor(col[ok].max())) + 2 + m)
    r0 = max(0, int(math.floor(row[ok].min())) - m)
    r1 = min(s.height, int(math.floor(row[ok].max())) + 2 + m)
    if (c1 - c0) * (r1 - r0) > ctx.max_source_pixels and rows * cols > 64:
        del col, row, ok
        h2, w2 = (rows + 1) // 2, (cols + 1) // 2
        for dr, nr in ((0, h2), (h2, rows - h2)):
            for dc, nc in ((0, w2), (w2, cols - w2)):
                if nr > 0 and nc > 0:
                    out[:, dr:dr + nr, dc:dc + nc] = compute_tile(ctx, (row0 + dr, col0 + dc, nr, nc))
        return out
    window_px = s.read(r0, r1, c0, c1)
    idx = np.flatnonzero(ok)
    values, valid = resample(window_px, col[idx] - c0, row[idx] - r0, ctx.resampling, s.nodata)
    flat = out.reshape(out.shape[0], -1)
    keep = idx[valid]
    flat[:, keep] = _cast(values[:, valid], ctx.out_dtype)
    return out
