"""Digital elevation model: heights from a raster, with explicit geoid handling.

A DEM gives **ellipsoidal** heights h (the heights of the sensor models; in a local frame, its Z)
at map points of its own CRS.  A raster of orthometric heights H needs the geoid undulation N:

    h = H + N

given either as a raster of N (metres; any CRS, usually geographic, sampled bilinearly at the DEM
point transformed into it) or as one constant (a small area).  Without a geoid the raster's
values are taken as ellipsoidal heights, which is exactly what they are for most satellite DEMs
referred to the ellipsoid, and wrong by tens of metres for orthometric ones: say which you have.
"""

from __future__ import annotations

import numbers

import numpy as np

from frame.errors import InputError

from ..georef.crs_transforms import transform_xy
from .grid import RasterGrid

__all__ = ["DEM"]


class DEM:
    """Heights at map points: bilinear in a raster, plus the geoid undulation when given.

    Build with :meth:`from_file` or :meth:`from_array`.

    Attributes
    ----------
    grid : RasterGrid
        The height raster (H, or h when no geoid is given).
    geoid : RasterGrid, float or None
        Undulation N in metres.
    crs : pyproj.CRS or None
        CRS of the map points (the raster's).
    """

    def __init__(self, grid: RasterGrid, geoid=None):
        if not isinstance(grid, RasterGrid):
            raise InputError(f"DEM: argument 'grid' must be a RasterGrid, found {type(grid).__name__}")
        if geoid is not None and not isinstance(geoid, RasterGrid):
            if isinstance(geoid, bool) or not isinstance(geoid, numbers.Real) or not np.isfinite(geoid):
                raise InputError(f"DEM: argument 'geoid' must be a raster of undulations, a number (m) or None, found {geoid!r}")
            geoid = float(geoid)
        if isinstance(geoid, RasterGrid) and (geoid.crs is None) != (grid.crs is None):
            raise InputError(
                "DEM: the geoid raster and the DEM must both have a CRS or both be local; "
                f"found DEM crs {grid.crs} and geoid crs {geoid.crs}"
            )
        self.grid = grid
        self.geoid = geoid

    @classmethod
    def from_file(cls, path, geoid=None, band=1, crs=None) -> "DEM":
        """Open a DEM raster.

        Parameters
        ----------
        path : str or Path
            GeoTIFF (or any raster GDAL reads) of heights in metres.
        geoid : str, Path, float or None
            Raster of geoid undulations N (m), or a constant N, turning the raster's orthometric
            heights into ellipsoidal ones (h = H + N).  None: the raster holds ellipsoidal heights.
        band : int
        crs : optional
            Overrides the raster's CRS (``"local"`` for a raster in a local frame).
        """
        grid = RasterGrid.from_file(path, band=band, crs=crs, what="DEM")
        if isinstance(geoid, (str, bytes)) or hasattr(geoid, "__fspath__"):
            geoid = RasterGrid.from_file(geoid, what="geoid undulation raster")
        return cls(grid, geoid)

    @classmethod
    def from_array(cls, heights, transform, crs=None, nodata=None, geoid=None) -> "DEM":
        """An in-memory DEM: ``heights[row, col]`` (m) with its corner-based affine ``transform``."""
        return cls(RasterGrid.from_array(heights, transform, crs=crs, nodata=nodata, what="DEM"), geoid)

    @property
    def crs(self):
        return self.grid.crs

    @property
    def resolution(self) -> float:
        """The finer pixel size of the raster, in map units."""
        return float(min(self.grid.resolution))

    @property
    def bounds(self) -> tuple:
        return self.grid.bounds

    def _undulation(self, x, y):
        if self.geoid is None:
            return 0.0
        if isinstance(self.geoid, float):
            return self.geoid
        gx, gy = transform_xy(self.grid.crs, self.geoid.crs, x, y)
        n = self.geoid.sample(gx, gy)
        return n

    def heights(self, x, y) -> np.ndarray:
        """Ellipsoidal heights h = H + N at map points (x, y) in :attr:`crs`; nan outside or at nodata.

        Parameters
        ----------
        x, y : array_like, one shape

        Returns
        -------
        ndarray, the shape of x (metres)
        """
        return self.grid.sample(x, y) + self._undulation(np.asarray(x, dtype=float), np.asarray(y, dtype=float))

    def height_range(self) -> tuple:
        """(min, max) ellipsoidal height over the DEM (geoid range included, conservatively)."""
        lo, hi = self.grid.value_range()
        if isinstance(self.geoid, float):
            return lo + self.geoid, hi + self.geoid
        if isinstance(self.geoid, RasterGrid):
            nlo, nhi = self.geoid.value_range()
            return lo + nlo, hi + nhi
        return lo, hi

    def subset(self, xmin, ymin, xmax, ymax, margin_px: int = 2) -> "DEM":
        """An in-memory DEM over the box (plus a margin), with the same geoid."""
        return DEM(self.grid.subset(xmin, ymin, xmax, ymax, margin_px), self.geoid)
