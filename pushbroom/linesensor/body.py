"""The body a sensor images: its ellipsoid, its rotation and its coordinate systems.

World coordinates of satellite and planetary models are Cartesian and fixed to the body (ECEF
for the Earth).  The ellipsoid gives geodetic heights and the surface of ``localize``; the
rotation rate (about the body's z axis) gives the light-time and aberration corrections their
inertial terms (:mod:`.corrections`).  Aerial blocks use :data:`LOCAL`, a Cartesian frame of
their own without an ellipsoid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.errors import InputError

from ..geodesy.crs import WGS84, Ellipsoid

__all__ = ["Body", "EARTH", "LOCAL", "body_from_radii"]


@dataclass(frozen=True)
class Body:
    """A body: name, reference ellipsoid (None for a local frame), spin rate (rad/s about z).

    ``geodetic_crs`` / ``geocentric_crs``: pyproj-readable names of the body's geographic
    (lon, lat, h) and body-fixed Cartesian systems, where pyproj knows them (the Earth's
    EPSG:4979 and EPSG:4978); None otherwise.
    """

    name: str
    ellipsoid: Ellipsoid | None
    rotation_rate_rad_s: float = 0.0
    geodetic_crs: str | None = None
    geocentric_crs: str | None = None

    @property
    def angular_velocity(self) -> np.ndarray:
        """omega (3,) rad/s in the body-fixed frame."""
        return np.array([0.0, 0.0, self.rotation_rate_rad_s])

    @property
    def is_earth(self) -> bool:
        return self.name == "Earth"


#: The Earth: WGS 84 and its mean rotation rate (IERS), EPSG:4979 / EPSG:4978.
EARTH = Body("Earth", WGS84, 7.2921150e-5, "EPSG:4979", "EPSG:4978")

#: A local Cartesian frame (aerial blocks): no ellipsoid, no rotation.
LOCAL = Body("local", None)


def body_from_radii(name: str, semi_major_m: float, semi_minor_m: float, rotation_rate_rad_s: float = 0.0) -> Body:
    """A body of semi-axes a >= b > 0 (an Earth-sized one is taken for the Earth's WGS 84 only by name)."""
    for what, value in (("semi_major_m", semi_major_m), ("semi_minor_m", semi_minor_m)):
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"body {name!r}: {what} must be a finite positive number, found {value!r}")
    if semi_minor_m > semi_major_m:
        raise InputError(f"body {name!r}: the semi-minor axis {semi_minor_m} exceeds the semi-major axis "
                         f"{semi_major_m}")
    return Body(name, Ellipsoid(float(semi_major_m), 1.0 - float(semi_minor_m) / float(semi_major_m)),
                float(rotation_rate_rad_s))
