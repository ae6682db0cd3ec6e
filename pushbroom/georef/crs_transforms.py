"""The CRS of the sensor interface, the DEM and the orthoimage, and cached transforms between them.

What :mod:`pushbroom.georef` sensors, :mod:`pushbroom.dem` and :mod:`pushbroom.ortho` (and
their commands) are given: ground coordinates and raster grids in a ``"local"`` Cartesian frame
or in any CRS pyproj accepts, transformed point by point between them.  (The project CRS of an
adjustment and its Cartesian computation frames are :mod:`pushbroom.geodesy.crs`.)

A CRS is either ``None`` (the string ``"local"`` means the same): a right-handed Cartesian frame,
Z up, metres, whose x, y are also the map coordinates of rasters (a DEM or an orthoimage without
a CRS); or a :class:`pyproj.CRS`.  Coordinates are always in (x, y) = (easting, northing) or
(longitude, latitude) order (``always_xy``), heights in metres.

Transformers are built once per (source, target) pair and process, and never pickled: objects
that cross process boundaries (Dask workers) carry the CRS, not the transformer.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from pyproj import CRS, Transformer
from pyproj.exceptions import CRSError

from frame.errors import InputError

__all__ = ["as_crs", "crs_label", "same_crs", "transform_xy", "transform_xyz"]


def as_crs(value, name: str = "crs"):
    """Return ``None`` for a local Cartesian frame (``None`` or ``"local"``), else a :class:`pyproj.CRS`.

    Raises
    ------
    InputError
        If pyproj does not accept ``value``; the message names the argument ``name``.
    """
    if value is None or (isinstance(value, str) and value.strip().lower() == "local"):
        return None
    if isinstance(value, CRS):
        return value
    try:
        return CRS.from_user_input(value)
    except (CRSError, TypeError) as exc:
        raise InputError(f"argument {name!r} must be 'local' or a CRS that pyproj accepts, found {value!r} ({exc})") from None


def crs_label(crs) -> str:
    """A short human-readable name: ``"local"`` or ``"EPSG:32632"`` (else the CRS name)."""
    if crs is None:
        return "local"
    epsg = crs.to_epsg()
    return f"EPSG:{epsg}" if epsg else crs.name


def same_crs(a, b) -> bool:
    """Whether two CRS (``None`` = local) are the same system."""
    if a is None or b is None:
        return a is None and b is None
    return a == b


@lru_cache(maxsize=64)
def _transformer(src_wkt: str, dst_wkt: str, three_d: bool) -> Transformer:
    src, dst = CRS.from_wkt(src_wkt), CRS.from_wkt(dst_wkt)
    if three_d:
        # a 2D projected/geographic CRS carries ellipsoidal heights once promoted to 3D
        src, dst = src.to_3d(), dst.to_3d()
    return Transformer.from_crs(src, dst, always_xy=True)


def _check_pair(src, dst, what: str):
    if (src is None) != (dst is None):
        raise InputError(
            f"{what}: cannot transform between a local Cartesian frame and a CRS "
            f"(found {crs_label(src)} and {crs_label(dst)}); give both as 'local' or both as CRS"
        )


def transform_xy(src, dst, x, y):
    """Transform map coordinates from ``src`` to ``dst`` (identity when they are the same).

    Parameters
    ----------
    src, dst : pyproj.CRS or None
    x, y : ndarray, same shape

    Returns
    -------
    (x, y) : ndarrays of the input shape, in ``dst``.
    """
    _check_pair(src, dst, "transform_xy")
    if same_crs(src, dst):
        return np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    t = _transformer(src.to_wkt(), dst.to_wkt(), False)
    xo, yo = t.transform(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return np.asarray(xo), np.asarray(yo)


def transform_xyz(src, dst, x, y, z):
    """Transform 3D coordinates (heights ellipsoidal for geographic/projected CRS) from ``src`` to ``dst``.

    Returns
    -------
    (x, y, z) : ndarrays of the input shape, in ``dst``.
    """
    _check_pair(src, dst, "transform_xyz")
    if same_crs(src, dst):
        return (np.asarray(x, dtype=float), np.asarray(y, dtype=float), np.asarray(z, dtype=float))
    t = _transformer(src.to_wkt(), dst.to_wkt(), True)
    xo, yo, zo = t.transform(np.asarray(x, dtype=float), np.asarray(y, dtype=float), np.asarray(z, dtype=float))
    return np.asarray(xo), np.asarray(yo), np.asarray(zo)
