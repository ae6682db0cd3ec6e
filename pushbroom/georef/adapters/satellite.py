"""A satellite line-sensor model of the Earth (:mod:`pushbroom.satellite` readers) through the sensor interface.

Ground coordinates are geodetic longitude, latitude (degrees) and ellipsoidal height (m),
EPSG:4979; rays are geocentric (EPSG:4978): the perspective centre S(t) and the true (aberration
removed) unit direction of each pixel.  Light time and atmospheric refraction move the point
seen from the straight ray's point (:meth:`pushbroom.linesensor.LineSensorModel.ground_shift`),
which :meth:`~.line_sensor.LineSensorAdapter.ray_shift` gives to
:func:`pushbroom.dem.localize_on_dem`, so that DEM localisation and ``project`` describe the
same ray.

:class:`BodyGeodeticSensor` is the same for a model of any body (a CSM ISD of Mars): the body's
own geodetic coordinates on its ellipsoid, for RPC fitting (``pushbroom rpc fit``).
"""

from __future__ import annotations

from frame.errors import InputError

from ...geodesy.crs import ecef_from_geodetic, geodetic_from_ecef
from ...linesensor.model import LineSensorModel
from ..crs_transforms import as_crs
from .line_sensor import LineSensorAdapter

__all__ = ["BodyGeodeticSensor", "SatelliteSensor"]


class BodyGeodeticSensor(LineSensorAdapter):
    """A line-sensor model of any body with the body's own geodetic ground coordinates.

    Longitude east and geodetic latitude (degrees, the ellipsoid's normal: planetographic on a
    planet) and the height above the model's ellipsoid (m); rays in the body-fixed frame.
    ``crs``/``cartesian_crs`` are the body's CRSs where pyproj knows them
    (:attr:`pushbroom.linesensor.Body.geodetic_crs`), else None: such a sensor serves RPC
    fitting, not the DEM and orthorectification of :mod:`pushbroom.georef`, whose None means a
    local frame.

    Parameters
    ----------
    model : pushbroom.linesensor.LineSensorModel
        With an ellipsoid (a satellite or planetary image, not a local aerial frame).
    crs, cartesian_crs : str or pyproj.CRS, optional
        The geographic and body-fixed CRSs (default: the body's).
    """

    def __init__(self, model: LineSensorModel, crs=None, cartesian_crs=None):
        if not isinstance(model, LineSensorModel):
            raise InputError(f"{type(self).__name__}: argument 'model' must be a LineSensorModel, found "
                             f"{type(model).__name__}")
        if model.body.ellipsoid is None:
            raise InputError(f"{type(self).__name__}: the model images a local frame without an ellipsoid; geodetic "
                             "coordinates need a body")
        crs = crs or model.body.geodetic_crs
        cartesian_crs = cartesian_crs or model.body.geocentric_crs
        super().__init__(model, as_crs(crs) if crs else None, as_crs(cartesian_crs) if cartesian_crs else None)

    def to_world(self, lon, lat, h):
        """Geodetic (degrees, m above the ellipsoid) -> body-fixed (n, 3)."""
        return ecef_from_geodetic(lon, lat, h, self.model.body.ellipsoid)

    def from_world(self, xyz):
        """Body-fixed (n, 3) -> lon, lat (degrees), h (m)."""
        return geodetic_from_ecef(xyz, self.model.body.ellipsoid)


class SatelliteSensor(BodyGeodeticSensor):
    """A satellite image of the Earth with its rigorous line-sensor model.

    Parameters
    ----------
    model : pushbroom.linesensor.LineSensorModel
        E.g. ``read_worldview(path).sensor()``; its body must be the Earth.
    """

    def __init__(self, model: LineSensorModel):
        if isinstance(model, LineSensorModel) and not model.body.is_earth:
            raise InputError(f"SatelliteSensor: the model images {model.body.name!r}; geographic coordinates of "
                             "EPSG:4979 need the Earth")
        super().__init__(model, "EPSG:4979", "EPSG:4978")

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
