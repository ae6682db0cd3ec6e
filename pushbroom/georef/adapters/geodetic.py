"""A sensor of a Cartesian frame seen in geodetic coordinates: what an RPC of it is written in.

RPC00B models take longitude, latitude (degrees) and the height above the ellipsoid (metres).
A line image of an aerial strip, or a frame image, is oriented in a Cartesian frame (a local
block, a project's ENU computation frame, the map grid of a projected CRS); a mapping
(:class:`pushbroom.compare.geodetic.GeodeticMapping`) links that frame with lon, lat, h, and
:class:`GeodeticSensor` gives the sensor the geodetic interface of :class:`.SatelliteSensor`:

    project(lon, lat, h)  = inner.project(from_geodetic(lon, lat, h))
    localize(col, row, h) = the point of the pixel's ray whose *ellipsoidal* height is h

The inner sensor localises on planes Z = z of its frame; the ellipsoid height of the point found
differs from z by the Earth's curvature (d^2 / 2R: 8 cm at 1 km from a local origin) and the
tilt of the vertical, so z is corrected, z <- z + (h - h(z)), until |h - h(z)| is below
``tolerance_m`` (3 passes over a block of kilometres: dh/dz differs from 1 by the slope of the
ray times the tilt of the vertical, 1e-4 or less, and each pass shrinks the miss by that much).
"""

from __future__ import annotations

import numpy as np

from ._shapes import flatten, reshape

__all__ = ["GeodeticSensor"]


class GeodeticSensor:
    """``inner`` (a Cartesian sensor) with geodetic ground coordinates through ``mapping``.

    Parameters
    ----------
    inner : sensor
        ``width``, ``height``, ``project(x, y, z) -> (col, row, ok)`` and ``localize(col, row,
        z) -> (x, y, ok)`` on the planes Z = z of its frame (:class:`.LineScanSensor`,
        :class:`~pushbroom.georef.FrameSensor`).
    mapping : GeodeticMapping
        ``to_geodetic(xyz) -> (lon, lat, h)``, ``from_geodetic(lon, lat, h) -> xyz`` and a
        ``description`` for reports.
    tolerance_m : float
        Bound on |h - h(z)| of a localised point; a point whose height does not reach it in
        ``iterations`` passes is not ok.
    """

    def __init__(self, inner, mapping, tolerance_m: float = 1e-7, iterations: int = 8):
        self.inner, self.mapping = inner, mapping
        self.width, self.height = inner.width, inner.height
        #: geographic 3D CRS of the mapping's datum (lon, lat, ellipsoidal h)
        self.crs = mapping.frame.crs.geodetic_crs.to_3d()
        self.tolerance_m, self.iterations = float(tolerance_m), int(iterations)

    def project(self, lon, lat, h):
        """(lon, lat, ellipsoidal h) to (col, row, ok) through the inner sensor."""
        shape, (lon, lat, h) = flatten(lon, lat, h)
        xyz = self.mapping.from_geodetic(lon, lat, h)
        col, row, ok = self.inner.project(xyz[:, 0], xyz[:, 1], xyz[:, 2])
        return reshape(shape, col, row, ok)

    def localize(self, col, row, h):
        """Pixels at ellipsoidal heights h to (lon, lat, ok) (module docstring)."""
        shape, (col, row, h) = flatten(col, row, h)
        z = h.copy()
        lon, lat = np.full(h.shape, np.nan), np.full(h.shape, np.nan)
        miss = np.full(h.shape, np.inf)
        for _ in range(self.iterations):
            x, y, ok = self.inner.localize(col, row, z)
            ok = np.asarray(ok, dtype=bool) & np.isfinite(x) & np.isfinite(y)
            if not ok.any():
                break
            lon[ok], lat[ok], height = self.mapping.to_geodetic(np.column_stack([x[ok], y[ok], z[ok]]))
            miss[:] = np.inf
            miss[ok] = h[ok] - height
            if np.all(np.abs(miss[ok]) <= self.tolerance_m):
                break
            z[ok] += miss[ok]
        ok = np.abs(miss) <= self.tolerance_m
        return reshape(shape, np.where(ok, lon, np.nan), np.where(ok, lat, np.nan), ok)
