"""A blank GeoTIFF for the tests that need a raster for GDAL to find side-car files (RPB, _RPC.TXT) beside."""

from __future__ import annotations

import warnings

import rasterio


def blank_geotiff(path, width: int = 8, height: int = 8):
    """Write a one-band 8-bit GeoTIFF of ``width`` x ``height`` pixels without georeferencing; returns ``path``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # NotGeoreferencedWarning: it is meant to have none
        with rasterio.open(path, "w", driver="GTiff", width=width, height=height, count=1, dtype="uint8"):
            pass
    return path
