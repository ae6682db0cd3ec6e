"""A satellite line-sensor model of the Earth (:mod:`pushbroom.satellite` readers) through the sensor interface.

Ground coordinates are geodetic longitude, latitude (degrees) and ellipsoidal height (m),
EPSG:4979; rays are geocentric (EPSG:4978): the perspective centre S(t) and the true (aberration
removed) unit direction of each pixel.  Light time and atmospheric refraction move the point
seen from the straight ray's point (:meth:`pushbroom.linesensor.LineSensorModel.ground_shift`),
which :meth:`~.line_sensor.LineSensorAdapter.ray_shift` gives to
:func:`pushbroom.dem.localize_on_dem`, so that DEM localisation and ``project`` describe the
same ray.
"""

from __future__ import annotations

from frame.errors import InputError

from ...geodesy.crs import ecef_from_geodetic, geodetic_from_ecef
from ...linesensor.model import LineSensorModel
from ..crs_transforms import as_crs
from .line_sensor import LineSensorAdapter

__all__ = ["SatelliteSensor"]


class SatelliteSensor(LineSensorAdapter):
    """A satellite image of the Earth with its rigorous line-sensor model.

    Parameters
    ----------
    model : pushbroom.linesensor.LineSensorModel
        E.g. ``read_worldview(path).sensor()``; its body must be the Earth.
    """

    def __init__(self, model: LineSensorModel):
        if not isinstance(model, LineSensorModel):
            raise InputError(f"SatelliteSensor: argument 'model' must be a LineSensorModel, found "
                             f"{type(model).__name__}")
        if not model.body.is_earth:
            raise InputError(f"SatelliteSensor: the model images {model.body.name!r}; geographic coordinates of "
                             "EPSG:4979 need the Earth")
        super().__init__(model, as_crs("EPSG:4979"), as_crs("EPSG:4978"))

    def to_world(self, lon, lat, h):
        """Geodetic (degrees, ellipsoidal m) -> ECEF (n, 3)."""
        return ecef_from_geodetic(lon, lat, h, self.model.body.ellipsoid)

    def from_world(self, xyz):
        """ECEF (n, 3) -> lon, lat (degrees), h (m)."""
        return geodetic_from_ecef(xyz, self.model.body.ellipsoid)

    @classmethod
    def from_metadata(cls, path, aberration=True, refraction=True, light_time=True) -> "SatelliteSensor":
        """From WorldView XML, DIMAP v2 metadata or an Earth CSM ISD (:func:`pushbroom.satellite.read_satellite_metadata`)."""
        from ...linesensor.corrections import Corrections
        from ...satellite import read_satellite_metadata
        from ...satellite.csm_isd import CsmIsd

        meta = read_satellite_metadata(path)
        if isinstance(meta, CsmIsd):
            return cls(meta.sensor())
        return cls(meta.sensor(Corrections(aberration=aberration, light_time=light_time, refraction=refraction)))
