"""A single-band raster grid (file through rasterio, or an in-memory array) sampled bilinearly.

Grid convention: the raster's affine ``transform`` maps (col + 0.5, row + 0.5) to the map
coordinates of the centre of pixel (col, row) (GDAL's corner-based convention).  Sampling at a
map point (x, y):

    (c, r) = ~transform * (x, y) - (0.5, 0.5)         pixel-centre coordinates
    v = (1-a)(1-b) v[r0, c0] + a(1-b) v[r0, c0+1] + (1-a) b v[r0+1, c0] + a b v[r0+1, c0+1]

with c0 = floor(c), a = c - c0, r0 = floor(r), b = r - r0.  Points up to half a pixel beyond the
outer pixel centres take the edge values (the raster's footprint is covered); points further
out, and every point whose four neighbours include a nodata value, give nan.

A file-backed grid reads only the window that covers the queried points, so memory follows the
query, not the file.  The open dataset is per process and is not pickled (Dask workers reopen
the file).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import rasterio
from affine import Affine
from rasterio.windows import Window

from frame.errors import InputError

from ..georef.crs_transforms import as_crs

__all__ = ["RasterGrid"]


class RasterGrid:
    """Bilinear sampling of one band of a georeferenced raster.

    Use :meth:`from_file` or :meth:`from_array`.

    Attributes
    ----------
    crs : pyproj.CRS or None
        ``None`` when the raster has no CRS (a local frame).
    transform : affine.Affine
    width, height : int
    nodata : float or None
    """

    def __init__(self, *, path=None, array=None, transform=None, crs=None, nodata=None, band=1, what="raster"):
        self.path = None if path is None else str(path)
        self.band = int(band)
        self.what = what
        self._array = None if array is None else np.asarray(array, dtype=float)
        self._dataset = None
        self._range = None
        if self.path is not None:
            try:
                with rasterio.open(self.path) as ds:
                    self.transform = ds.transform
                    self.width, self.height = ds.width, ds.height
                    file_crs = ds.crs
                    self.nodata = ds.nodatavals[self.band - 1] if self.band <= ds.count else None
                    if self.band > ds.count:
                        raise InputError(f"{self.path}: {what} has {ds.count} band(s), band {self.band} requested")
            except rasterio.errors.RasterioError as exc:
                raise InputError(f"{self.path}: cannot open the {what} as a raster ({exc})") from None
            self.crs = as_crs(file_crs.to_wkt() if file_crs else None) if crs is None else as_crs(crs)
        else:
            if self._array is None or self._array.ndim != 2:
                raise InputError(f"RasterGrid: argument 'array' must be a 2D array, found shape {np.shape(array)}")
            if not isinstance(transform, Affine):
                raise InputError(f"RasterGrid: argument 'transform' must be an affine.Affine, found {transform!r}")
            self.transform = transform
            self.height, self.width = self._array.shape
            self.crs = as_crs(crs)
            self.nodata = None if nodata is None else float(nodata)
        if self.transform.b != 0.0 or self.transform.d != 0.0:
            raise InputError(f"{self.path or what}: rotated rasters are not supported (transform {tuple(self.transform)[:6]})")
        self._inverse = ~self.transform

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_file(cls, path, band=1, crs=None, what="raster") -> "RasterGrid":
        """Open a raster file (GeoTIFF or anything GDAL reads); ``crs`` overrides the file's."""
        if not Path(path).exists():
            raise InputError(f"{path}: {what} file not found")
        return cls(path=path, band=band, crs=crs, what=what)

    @classmethod
    def from_array(cls, values, transform, crs=None, nodata=None, what="raster") -> "RasterGrid":
        """Wrap a 2D array ``values[row, col]`` with its affine ``transform`` (corner-based)."""
        return cls(array=values, transform=transform, crs=crs, nodata=nodata, what=what)

    # ------------------------------------------------------------------ pickling (per-process dataset)
    def __getstate__(self):
        state = self.__dict__.copy()
        state["_dataset"] = None
        return state

    def _ds(self):
        if self._dataset is None:
            self._dataset = rasterio.open(self.path)
        return self._dataset

    # ------------------------------------------------------------------ geometry
    @property
    def resolution(self) -> tuple:
        """Pixel size (|a|, |e|) in map units."""
        return (abs(self.transform.a), abs(self.transform.e))

    @property
    def bounds(self) -> tuple:
        """(xmin, ymin, xmax, ymax) of the raster's footprint (outer pixel edges)."""
        x0, y0 = self.transform * (0, 0)
        x1, y1 = self.transform * (self.width, self.height)
        return (min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1))

    def pixel_centre_coords(self, x, y):
        """Map (x, y) to pixel-centre coordinates (c, r): (0, 0) is the centre of the top-left pixel."""
        inv = self._inverse
        c = inv.a * x + inv.b * y + inv.c - 0.5
        r = inv.d * x + inv.e * y + inv.f - 0.5
        return c, r

    # ------------------------------------------------------------------ reading
    def read_window(self, row0: int, row1: int, col0: int, col1: int) -> np.ndarray:
        """Values of rows [row0, row1) and cols [col0, col1) as float, nodata as nan."""
        if self._array is not None:
            block = np.array(self._array[row0:row1, col0:col1], dtype=float)
        else:
            try:
                block = self._ds().read(self.band, window=Window(col0, row0, col1 - col0, row1 - row0)).astype(float)
            except rasterio.errors.RasterioError as exc:  # a truncated or corrupt file: bad input, named
                raise InputError(f"{self.path}: cannot read the {self.what} (rows {row0}..{row1 - 1}, cols "
                                 f"{col0}..{col1 - 1}): {exc}") from None
        if self.nodata is not None and not np.isnan(self.nodata):
            block[block == self.nodata] = np.nan
        return block

    def value_range(self) -> tuple:
        """(min, max) of the valid values (nan-aware), read block by block once and cached."""
        if self._range is None:
            lo, hi = math.inf, -math.inf
            step = max(1, 4_000_000 // max(self.width, 1))
            for r0 in range(0, self.height, step):
                block = self.read_window(r0, min(self.height, r0 + step), 0, self.width)
                if np.any(np.isfinite(block)):
                    lo, hi = min(lo, float(np.nanmin(block))), max(hi, float(np.nanmax(block)))
            if not math.isfinite(lo):
                raise InputError(f"{self.path or self.what}: the {self.what} holds no valid value")
            self._range = (lo, hi)
        return self._range

    def max_slopes(self) -> tuple:
        """(L_x, L_y): the largest |dv/dx|, |dv/dy| of the bilinear surface, per map unit.

        Inside a cell the bilinear gradient interpolates the differences of the cell's edges,
        so these maxima over neighbouring differences bound it everywhere.  Known for in-memory
        grids; (inf, inf) for a file-backed grid (not read whole on purpose).
        """
        if self._array is None:
            return (np.inf, np.inf)
        if getattr(self, "_slopes", None) is None:
            v = self.read_window(0, self.height, 0, self.width)
            with np.errstate(invalid="ignore"):
                dx = np.abs(np.diff(v, axis=1)) if self.width > 1 else np.zeros(1)
                dy = np.abs(np.diff(v, axis=0)) if self.height > 1 else np.zeros(1)
            lx = float(np.nanmax(dx)) if np.any(np.isfinite(dx)) else 0.0
            ly = float(np.nanmax(dy)) if np.any(np.isfinite(dy)) else 0.0
            self._slopes = (lx / self.resolution[0], ly / self.resolution[1])
        return self._slopes

    def sample(self, x, y) -> np.ndarray:
        """Bilinear values at map points (x, y) (module docstring); nan outside or at nodata.

        Parameters
        ----------
        x, y : array_like, one shape
            Map coordinates in the grid's CRS.

        Returns
        -------
        ndarray of float, the shape of x
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        shape = np.broadcast_shapes(x.shape, y.shape)
        x, y = np.broadcast_to(x, shape).ravel(), np.broadcast_to(y, shape).ravel()
        c, r = self.pixel_centre_coords(x, y)
        inside = (c >= -0.5) & (c <= self.width - 0.5) & (r >= -0.5) & (r <= self.height - 0.5)
        out = np.full(x.shape, np.nan)
        if not np.any(inside):
            return out.reshape(shape)
        c, r = c[inside], r[inside]
        # clamp to the grid of centres: the outer half pixel takes the edge values
        c = np.clip(c, 0.0, self.width - 1.0)
        r = np.clip(r, 0.0, self.height - 1.0)
        c0 = np.minimum(np.floor(c).astype(np.int64), max(self.width - 2, 0))
        r0 = np.minimum(np.floor(r).astype(np.int64), max(self.height - 2, 0))
        a, b = c - c0, r - r0
        wc0, wr0 = int(c0.min()), int(r0.min())
        wc1, wr1 = min(int(c0.max()) + 2, self.width), min(int(r0.max()) + 2, self.height)
        block = self.read_window(wr0, wr1, wc0, wc1)
        i, j = r0 - wr0, c0 - wc0
        j1 = np.minimum(j + 1, block.shape[1] - 1)
        i1 = np.minimum(i + 1, block.shape[0] - 1)
        out[inside] = ((1 - a) * (1 - b) * block[i, j] + a * (1 - b) * block[i, j1]
                       + (1 - a) * b * block[i1, j] + a * b * block[i1, j1])
        return out.reshape(shape)

    def subset(self, xmin, ymin, xmax, ymax, margin_px: int = 2) -> "RasterGrid":
        """An in-memory grid of the pixels covering the box (plus ``margin_px``), same sampling inside it."""
        cs, rs = self.pixel_centre_coords(np.array([xmin, xmax, xmin, xmax]), np.array([ymin, ymin, ymax, ymax]))
        c0 = max(0, int(math.floor(np.nanmin(cs))) - margin_px)
        r0 = max(0, int(math.floor(np.nanmin(rs))) - margin_px)
        c1 = min(self.width, int(math.ceil(np.nanmax(cs))) + 1 + margin_px)
        r1 = min(self.height, int(math.ceil(np.nanmax(rs))) + 1 + margin_px)
        if c0 >= c1 or r0 >= r1:
            raise InputError(
                f"{self.path or self.what}: the area ({xmin:.3f}, {ymin:.3f}, {xmax:.3f}, {ymax:.3f}) lies outside "
                f"the {self.what} (bounds {tuple(round(v, 3) for v in self.bounds)})"
            )
        block = self.read_window(r0, r1, c0, c1)
        sub = RasterGrid.from_array(block, self.transform @ Affine.translation(c0, r0), crs=self.crs, what=self.what)
        sub.path_hint = self.path
        return sub
