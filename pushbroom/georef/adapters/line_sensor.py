"""Any :class:`pushbroom.linesensor.LineSensorModel` through the sensor interface.

The adapter converts ground coordinates of its ``crs`` to the model's world frame and back;
``project`` and ``localize`` are the model's (statuses reduced to ok / not ok), ``line_of_sight``
its exact rays, and ``ray_shift`` the light-time and refraction displacement that
:func:`pushbroom.dem.localize_on_dem` applies to re-intersect a DEM.
"""

from __future__ import annotations

import numpy as np

from ...linesensor.model import LineSensorModel
from ...linesensor.status import OK
from ._shapes import flatten, project_in_chunks, reshape

__all__ = ["LineSensorAdapter"]


class LineSensorAdapter:
    """A line-sensor model with ground coordinates in ``crs``.

    Parameters
    ----------
    model : LineSensorModel
    crs, cartesian_crs : pyproj.CRS or None
        The ground CRS of ``project``/``localize`` and the CRS of the world frame (the rays).

    Subclasses whose ground coordinates are not the world frame's override :meth:`to_world` and
    :meth:`from_world`.
    """

    #: points per call of the search (its per-point arrays stay a few tens of MB)
    chunk = 262_144

    def __init__(self, model: LineSensorModel, crs=None, cartesian_crs=None):
        self.model = model
        self.crs, self.cartesian_crs = crs, cartesian_crs
        self.width = model.n_cols
        self.height = model.n_rows

    def to_world(self, x, y, z):
        """Ground coordinates (1-D arrays) in ``crs`` -> world points (n, 3)."""
        return np.stack([x, y, z], axis=1)

    def from_world(self, xyz):
        """World points (n, 3) -> (x, y, z) in ``crs``."""
        return xyz[:, 0], xyz[:, 1], xyz[:, 2]

    def project(self, x, y, z):
        """Ground (x, y, z) in ``crs`` to (col, row, status).

        As the sensor interface says, points imaged off the image keep their (verified) (col, row)
        (the model's ``extrapolate``) and status True; callers test the image bounds themselves.
        False (and nan) where there is no verified root: behind the sensor, not seen in the
        trajectory's time span, not converged.
        """
        def chunk(x, y, z):
            res = self.model.project(self.to_world(x, y, z), extrapolate=True)
            return res.col, res.row, np.isfinite(res.col)

        return project_in_chunks(chunk, x, y, z, self.chunk)

    def line_of_sight(self, col, row):
        """World-frame origins and unit directions (..., 3) of the pixels' rays (nan off the image)."""
        shape, (col, row) = flatten(col, row)
        origin, direction, _ = self.model.line_of_sight_world(col, row)
        return origin.reshape(shape + (3,)), direction.reshape(shape + (3,))

    def ray_shift(self, ground_world, col, row):
        """Displacement (..., 3) from the straight ray to the point seen at ``ground_world`` (light time, refraction)."""
        shape, (col, row) = flatten(col, row)
        g = np.asarray(ground_world, dtype=float).reshape(-1, 3)
        shift = np.zeros_like(g)
        ok = np.all(np.isfinite(g), axis=1)
        if self.model.corrections.light_time or self.model.corrections.refraction:
            origin, _, status = self.model.line_of_sight_world(col, row)
            ok &= status == OK
            if ok.any():
                shift[ok] = self.model.ground_shift(g[ok], origin[ok])
        return shift.reshape(shape + (3,))

    def localize(self, col, row, h):
        """Image (col, row) at height h (Z of a local frame, or ellipsoidal) to (x, y, status) in ``crs``."""
        shape, (col, row, h) = flatten(col, row, h)
        res = self.model.localize(col, row, h)
        x, y = np.full(col.size, np.nan), np.full(col.size, np.nan)
        ok = res.status == OK
        if ok.any():
            gx, gy, _ = self.from_world(res.xyz[ok])
            x[ok], y[ok] = gx, gy
        return reshape(shape, x, y, ok)
