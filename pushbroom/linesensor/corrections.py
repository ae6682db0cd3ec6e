"""Physical corrections of a satellite's line of sight: aberration, light time, refraction.

Directions are unit vectors in the body-fixed world frame at the reception time t, when the
sensor is at C with body-fixed velocity v; the body spins with angular velocity omega.

- light time: the light seen at t left the ground point tau = |X - C| / c earlier, when the
  point, at rest on the spinning body, was at X - (omega x X) tau in the inertial frame aligned
  with the body frame at t.  The true direction is that of X - (omega x X) tau - C.
- velocity aberration: an observer moving with inertial velocity V = v + omega x C sees light
  of true direction d along u = (d + V / c) / |d + V / c| (first order in V / c, 1e-5 for a
  low orbit); the inverse is d = s u - V / c with s the root making |d| = 1.
- atmospheric refraction (the Earth): the ray bends toward the vertical in a horizontally
  layered atmosphere (Snell, n sin z = const); to first order in n - 1 the ground point moves
  toward the satellite's nadir by

      delta = tan(z) / cos^2(z) * K_gd * p(h) / g

  where z is the zenith angle of the ray at the ground, K_gd the Gladstone-Dale constant of air
  (2.26e-4 m^3/kg for visible light), p(h) the ICAO standard pressure at the ground height and
  g = 9.80665 m/s^2 (the column integral of refractivity is K_gd times the column mass p / g,
  whatever the temperature profile).  The straight line of sight meets X - delta t_hat (t_hat
  the horizontal unit vector toward the satellite) when the bent ray reaches X.

:class:`Corrections` says which apply; vendor readers switch on what their products assume
(aberration and refraction for WorldView and DIMAP; nothing for a CSM ISD, whose ephemeris is
already corrected for light time and aberration).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geodesy.crs import WGS84, Ellipsoid, enu_from_ecef_rotation, geodetic_from_ecef

__all__ = ["Corrections", "SPEED_OF_LIGHT_M_S", "standard_pressure_pa", "refraction_displacement_m",
           "zenith_and_toward", "refraction_column_m", "apparent_from_true", "apparent_from_true_sx",
           "true_from_apparent"]

SPEED_OF_LIGHT_M_S = 299_792_458.0
GLADSTONE_DALE_M3_KG = 2.26e-4
STANDARD_GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class Corrections:
    """Which physical corrections the line of sight applies (none by default)."""

    aberration: bool = False
    light_time: bool = False
    refraction: bool = False

    @property
    def any(self) -> bool:
        return self.aberration or self.light_time or self.refraction


#: Lowest height (m) at which the standard atmosphere is evaluated: below any land surface (the
#: Dead Sea shore is at -430 m); deeper points (heights asked for far inside the body) get the
#: refraction of this height instead of an exploding pressure.
LOWEST_ATMOSPHERE_HEIGHT_M = -1000.0


def standard_pressure_pa(h_m):
    """Pressure of the ICAO standard atmosphere (troposphere), p = 101325 (1 - 2.25577e-5 h)^5.25588.

    Heights below :data:`LOWEST_ATMOSPHERE_HEIGHT_M` are taken at that height.
    """
    h = np.maximum(np.asarray(h_m, dtype=float), LOWEST_ATMOSPHERE_HEIGHT_M)
    return 101325.0 * np.clip(1.0 - 2.25577e-5 * h, 1e-6, None) ** 5.25588


def refraction_column_m(height_m):
    """K_gd p(h) / g (m): the column integral of refractivity above ground height ``height_m``."""
    return GLADSTONE_DALE_M3_KG * standard_pressure_pa(height_m) / STANDARD_GRAVITY_M_S2


def refraction_displacement_m(zenith_rad, height_m):
    """Horizontal displacement (m) of the ground point by refraction: tan(z) / cos^2(z) K_gd p(h) / g."""
    z = np.asarray(zenith_rad, dtype=float)
    return np.tan(z) / np.cos(z) ** 2 * refraction_column_m(height_m)


def zenith_and_toward(ground_world, centre_world, ellipsoid: Ellipsoid = WGS84):
    """Zenith angle of the satellite seen from ground points, the way to its nadir, and the height.

    Returns
    -------
    zenith_rad : (n,) angle between the ellipsoid normal at the point and the line to the satellite;
    toward : (n, 3) horizontal unit vector toward the satellite (zero at the zenith);
    h_m : (n,) ellipsoidal height of the points.
    """
    lon, lat, h = geodetic_from_ecef(ground_world, ellipsoid)
    up = enu_from_ecef_rotation(lon, lat)[:, 2, :]
    los = centre_world - ground_world
    los = los / np.linalg.norm(los, axis=1, keepdims=True)
    cos_z = np.clip(np.sum(los * up, axis=1), -1.0, 1.0)
    horizontal = los - cos_z[:, None] * up
    norm = np.linalg.norm(horizontal, axis=1, keepdims=True)
    horizontal = np.divide(horizontal, norm, out=np.zeros_like(horizontal), where=norm > 0)
    return np.arccos(cos_z), horizontal, h


def apparent_from_true(true_unit, inertial_velocity):
    """u = (d + V / c) / |d + V / c| for true unit directions d (n, 3) and velocities V (n, 3)."""
    u = true_unit + inertial_velocity / SPEED_OF_LIGHT_M_S
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def true_from_apparent(apparent_unit, inertial_velocity):
    """d = s u - V / c with s = u.b + sqrt((u.b)^2 - |b|^2 + 1), b = V / c: the inverse of aberration."""
    beta = inertial_velocity / SPEED_OF_LIGHT_M_S
    ub = np.sum(apparent_unit * beta, axis=1, keepdims=True)
    s = ub + np.sqrt(ub ** 2 - np.sum(beta * beta, axis=1, keepdims=True) + 1.0)
    return s * apparent_unit - beta


def apparent_from_true_sx(true_unit, inertial_velocity):
    """CasADi form of :func:`apparent_from_true` for one SX direction (3,) and velocity (3,)."""
    import casadi as ca

    u = true_unit + inertial_velocity / SPEED_OF_LIGHT_M_S
    return u / ca.norm_2(u)
