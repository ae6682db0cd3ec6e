"""The image to orthorectify: a raster file read by windows, or an in-memory array.

Shape conventions: bands first, ``(bands, rows, cols)``; a 2D array is one band.  Only the
window a tile needs is read, so memory follows the tile, not the image.
"""

from __future__ import annotations

import warnings

from pathlib import Path

import numpy as np
import rasterio
from rasterio.windows import Window

from frame.errors import InputError

__all__ = ["SourceImage"]


class SourceImage:
    """Window reads of the source image.

    Attributes
    ----------
    width, height, count : int
    dtype : numpy.dtype
    nodata : float or None
    """

    def __init__(self, image):
        self.path = None
        self._array = None
        self._dataset = None
        if isinstance(image, (str, Path)):
            self.path = str(image)
            if not Path(self.path).exists():
                raise InputError(f"{self.path}: source image not found")
            try:
                with open_source_image(self.path) as ds:
                    self.width, self.height, self.count = ds.width, ds.height, ds.count
                    self.dtype = np.dtype(ds.dtypes[0])
                    self.nodata = ds.nodata
            except rasterio.errors.RasterioError as exc:
                raise InputError(f"{self.path}: cannot open the source image as a raster ({exc})") from None
        else:
            arr = np.asarray(image)
            if arr.ndim == 2:
                arr = arr[None]
            if arr.ndim != 3 or arr.size == 0:
                raise InputError(f"orthorectify: argument 'image' must be a path or an array (rows, cols) or (bands, rows, cols), found shape {np.shape(image)}")
            if not (np.issubdtype(arr.dtype, np.number) and not np.issubdtype(arr.dtype, np.complexfloating)):
                raise InputError(f"orthorectify: argument 'image' must hold real numbers, found dtype {arr.dtype}")
            self._array = arr
            self.count, self.height, self.width = arr.shape
            self.dtype = arr.dtype
            self.nodata = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_dataset"] = None
        return state

    def read(self, row0: int, row1: int, col0: int, col1: int) -> np.ndarray:
        """Pixels of rows [row0, row1) and cols [col0, col1), all bands, native dtype, shape (bands, r, c)."""
        if self._array is not None:
            return self._array[:, row0:row1, col0:col1]
        try:
            if self._dataset is None:
                self._dataset = open_source_image(self.path)
            return self._dataset.read(window=Window(col0, row0, col1 - col0, row1 - row0))
        except rasterio.errors.RasterioError as exc:  # a truncated or corrupt file: bad input, named
            raise InputError(f"{self.path}: cannot read the source image (rows {row0}..{row1 - 1}, cols "
                             f"{col0}..{col1 - 1}): {exc}") from None


def open_source_image(path):
    """Open a source image for reading.

    A source image is in pixel space: it has no georeference of its own (the sensor model
    supplies it), so rasterio's warning about a missing geotransform is expected and silenced.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
        return rasterio.open(path)
