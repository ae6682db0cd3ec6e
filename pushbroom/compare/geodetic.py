"""Block coordinates <-> geodetic longitude, latitude and height, for models that need them (RPC).

RPC00B models take longitude, latitude (degrees) and ellipsoidal height (metres).  The blocks
``pushbroom compare`` works on are Cartesian:

- a block read with a map CRS runs in the east-north-up frame at its centre
  (:class:`pushbroom.geodesy.ComputationFrame`, kind ``"enu"``): its own frame gives the true
  geodetic coordinates, ``(lon, lat, h) = geodetic(R^T xyz + X0)``;
- a ``crs = "local"`` block (every pushbroom project) has no geodetic position.  Its
  coordinates are taken as an east-north-up tangent frame (WGS 84) with its origin (0, 0, 0) at
  an assumed geodetic point, :data:`DEFAULT_LOCAL_ORIGIN` = (lon 0, lat 45 deg, h 0 m) unless
  given.  The mapping is exact in both directions (a rigid motion into ECEF, then the closed-form
  geodetic conversion), so the RPC models a sensor in exactly the geometry of the block; the
  origin only places the block on the ellipsoid.  Over a block of a few kilometres the choice
  changes nothing measurable: the Earth's curvature (h = Z + d^2 / 2R, 0.3 m at 2 km from the
  origin) is a smooth function of position that the cubic RPC absorbs (tested: two origins give
  the same check-point errors to 1e-3 px and 1e-3 m).

A sensor oriented in the coordinates of a projected CRS itself (a sensor model file with
``crs = "EPSG:32632"``: easting, northing and the CRS's height taken as a Cartesian mapping
frame) maps through that CRS: :meth:`GeodeticMapping.for_map_crs`.
"""

from __future__ import annotations

import numpy as np

from frame.errors import InputError

from ..geodesy.crs import ComputationFrame, geodetic_from_ecef, ecef_from_geodetic

__all__ = ["DEFAULT_LOCAL_ORIGIN", "GeodeticMapping"]

#: Assumed geodetic position (lon deg, lat deg, ellipsoidal h m) of the origin of a local block.
DEFAULT_LOCAL_ORIGIN = (0.0, 45.0, 0.0)


class GeodeticMapping:
    """Exact mapping between a block's Cartesian frame and WGS 84 / the CRS datum's geodetic coordinates.

    Parameters
    ----------
    frame : ComputationFrame
        Of kind ``"enu"`` or ``"ecef"`` (a frame with a CRS).
    description : str
        How the mapping was chosen, for reports.
    in_crs : bool
        The coordinates are those of ``frame.crs`` itself (a map grid and its heights), not of
        the frame (:meth:`for_map_crs`).
    """

    def __init__(self, frame: ComputationFrame, description: str, in_crs: bool = False):
        if frame.kind not in ("enu", "ecef"):
            raise InputError(f"GeodeticMapping: expected an 'enu' or 'ecef' computation frame, found {frame.kind!r}")
        self.frame = frame
        self.description = description
        if in_crs:
            self._ecef_from, self._from_ecef = frame.ecef_from_crs, frame.crs_from_ecef
        else:
            self._ecef_from, self._from_ecef = frame.ecef_from_frame, frame.frame_from_ecef_points

    @classmethod
    def for_block(cls, block, local_origin=None) -> "GeodeticMapping":
        """The block's own geodetic frame, or the assumed tangent frame of a local block.

        ``local_origin`` = (lon deg, lat deg, h m) of a local block's origin (default
        :data:`DEFAULT_LOCAL_ORIGIN`); ignored for blocks with a CRS.
        """
        frame = getattr(block, "computation_frame", None)
        if frame is not None and frame.kind in ("enu", "ecef"):
            return cls(frame, f"the block's {frame.kind.upper()} frame of {frame.crs.name}")
        return cls.for_local(local_origin)

    @classmethod
    def for_local(cls, local_origin=None) -> "GeodeticMapping":
        """Local coordinates taken as east-north-up (WGS 84) at ``local_origin`` (default :data:`DEFAULT_LOCAL_ORIGIN`)."""
        origin = DEFAULT_LOCAL_ORIGIN if local_origin is None else tuple(float(v) for v in local_origin)
        if len(origin) != 3 or not all(np.isfinite(origin)) or not -89.0 <= origin[1] <= 89.0:
            raise InputError(f"local origin: expected lon, lat (|lat| <= 89 deg), h, found {local_origin!r}")
        frame = ComputationFrame.enu_at("EPSG:4979", *origin)
        return cls(frame, f"local coordinates as east-north-up at lon {origin[0]:g}, lat {origin[1]:g} deg, "
                          f"h {origin[2]:g} m (WGS 84)")

    @classmethod
    def for_map_crs(cls, crs) -> "GeodeticMapping":
        """Coordinates of a projected CRS (easting, northing, its height), through pyproj and the datum's ellipsoid."""
        frame = ComputationFrame.ecef(crs)
        if not (frame.crs.is_projected or (frame.crs.is_compound and frame.crs.sub_crs_list[0].is_projected)):
            raise InputError(f"crs: a sensor's Cartesian mapping frame needs a projected CRS (or 'local'), found "
                             f"{frame.crs.name!r}")
        return cls(frame, f"map coordinates of {frame.crs.name} ({frame.height_kind} heights)", in_crs=True)

    def to_geodetic(self, xyz):
        """(lon deg, lat deg, h m), each (n,), of block points (n, 3)."""
        ecef = self._ecef_from(np.asarray(xyz, dtype=float).reshape(-1, 3))
        return geodetic_from_ecef(ecef, self.frame.ellipsoid)

    def from_geodetic(self, lon, lat, h):
        """Block coordinates (n, 3) of geodetic points."""
        ecef = ecef_from_geodetic(np.ravel(lon), np.ravel(lat), np.ravel(h), self.frame.ellipsoid)
        return self._from_ecef(ecef.reshape(-1, 3))
