"""Surfaces the rays of ``localize`` meet: a plane of a local block, a height above an ellipsoid, a DEM.

Every surface has ``intersect(origin (n, 3), direction (n, 3) unit) -> (xyz (n, 3), status (n,))``
in the world frame of the sensor and ``take(index)``, the surface of a subset of the rays (heights
given per ray are taken with them), with the vocabulary of :mod:`.status`: ``MISSED`` where the ray
does not meet the surface (parallel to a plane, above the horizon, off the DEM), ``BEHIND``
where it meets it only backwards (s <= 0).

- :class:`Plane`: Z = z of a local Cartesian frame, X = O + s d with s = (z - O_z) / d_z.
- :class:`EllipsoidHeight`: the geodetic height h above an ellipsoid: the near root of the ray
  and the ellipsoid of semi-axes (a + h, b + h) (``behind`` for a height above a sensor whose ray
  falls: it reaches it only backwards), refined by Newton steps
  ds = (h - h(s)) / (d . up) on the true geodetic height.
- :class:`DemSurface`: the first intersection with a DEM (:func:`pushbroom.dem.intersect_rays`).
"""

from __future__ import annotations

import numpy as np

from frame.errors import InputError

from ..geodesy.crs import Ellipsoid, enu_from_ecef_rotation, geodetic_from_ecef
from .status import BEHIND, MISSED, NOT_CONVERGED, OK

__all__ = ["Plane", "EllipsoidHeight", "DemSurface"]


def _heights(value, n, what):
    h = np.broadcast_to(np.asarray(value, dtype=float), (n,))
    if not np.all(np.isfinite(h)):
        raise InputError(f"{what}: heights must be finite numbers")
    return h


class Plane:
    """The horizontal plane(s) Z = z (m) of a local frame; ``z`` a number or one per ray."""

    def __init__(self, z_m):
        self.z_m = z_m

    def take(self, index):
        z = np.asarray(self.z_m, dtype=float)
        return self if z.ndim == 0 else Plane(z[index])

    def intersect(self, origin, direction):
        n = len(origin)
        z = _heights(self.z_m, n, "Plane")
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (z - origin[:, 2]) / direction[:, 2]
        status = np.where(np.isfinite(s), np.where(s > 0, OK, BEHIND), MISSED).astype(np.int8)
        xyz = origin + np.where(status == OK, s, np.nan)[:, None] * direction
        return xyz, status


#: How close to the height asked for (m) a point of :class:`EllipsoidHeight` must be to be ``ok``.
HEIGHT_TOLERANCE_M = 1e-4


class EllipsoidHeight:
    """Geodetic height(s) ``h_m`` above ``ellipsoid`` (a number or one per ray)."""

    def __init__(self, ellipsoid: Ellipsoid, h_m, newton_steps: int = 4):
        if ellipsoid is None:
            raise InputError("EllipsoidHeight: this sensor's world has no ellipsoid (a local frame): use Plane")
        self.ellipsoid = ellipsoid
        self.h_m = h_m
        self.newton_steps = int(newton_steps)

    def take(self, index):
        h = np.asarray(self.h_m, dtype=float)
        return self if h.ndim == 0 else EllipsoidHeight(self.ellipsoid, h[index], self.newton_steps)

    def intersect(self, origin, direction):
        n = len(origin)
        h = _heights(self.h_m, n, "EllipsoidHeight")
        a, b = self.ellipsoid.a_m + h, self.ellipsoid.b_m + h
        w = np.stack([1 / a ** 2, 1 / a ** 2, 1 / b ** 2], axis=1)
        qa = np.sum(direction * direction * w, axis=1)
        qb = 2 * np.sum(origin * direction * w, axis=1)
        qc = np.sum(origin * origin * w, axis=1) - 1.0
        disc = qb ** 2 - 4 * qa * qc
        root = np.sqrt(np.clip(disc, 0, None))
        near = (-qb - root) / (2 * qa)
        far = (-qb + root) / (2 * qa)
        # From outside (qc > 0) the near root is the visible one.  From inside (a sensor below the
        # height asked for) the positive root is the visible one only for a ray that rises; a
        # falling ray reaches that height behind the sensor (its forward root lies beyond the
        # body, through it).
        s = np.where(near > 0, near, far)
        falling_inside = (qc < 0) & (qb < 0)  # qb / 2 = the ray's rate along the surface normal at the origin
        status = np.where(disc < 0, MISSED, np.where((s > 0) & ~falling_inside, OK, BEHIND)).astype(np.int8)
        for _ in range(self.newton_steps):
            x = origin + s[:, None] * direction
            lon, lat, hk = geodetic_from_ecef(x, self.ellipsoid)
            up = enu_from_ecef_rotation(lon, lat)[:, 2, :]
            with np.errstate(divide="ignore", invalid="ignore"):
                s = s + (h - hk) / np.sum(direction * up, axis=1)
        status[~np.isfinite(s) & (status == OK)] = MISSED
        # Verified: the point lies ahead of the sensor at the height asked for (Newton steps on the
        # geodetic height diverge for heights near the body's centre, where it is ill-defined).
        x = origin + np.where(np.isfinite(s), s, 0.0)[:, None] * direction
        with np.errstate(invalid="ignore"):
            wrong = ~(np.abs(geodetic_from_ecef(x, self.ellipsoid)[2] - h) <= HEIGHT_TOLERANCE_M) | ~(s > 0)
        status[(status == OK) & wrong] = NOT_CONVERGED
        xyz = origin + np.where(status != OK, np.nan, s)[:, None] * direction
        return xyz, status


class DemSurface:
    """The first intersection with a DEM whose CRS the rays' world frame transforms into.

    ``world_crs``: the pyproj CRS of the world frame (EPSG:4978 for ECEF; None for a local frame
    matching a local DEM).
    """

    def __init__(self, dem, world_crs=None, tolerance_m: float = 1e-4):
        self.dem = dem
        self.world_crs = world_crs
        self.tolerance_m = float(tolerance_m)

    def take(self, index):
        return self

    def intersect(self, origin, direction):
        from ..dem.intersect import intersect_rays

        hits = intersect_rays(origin, direction, self.dem, cartesian_crs=self.world_crs, tolerance_m=self.tolerance_m)
        status = np.where(hits.status, OK, MISSED).astype(np.int8)
        return np.where(hits.status[:, None], hits.xyz, np.nan), status
