"""The project CRS and the Cartesian computation frames.

Users give coordinates in their CRS (any CRS that pyproj accepts: projected, geographic,
geocentric, or compound with a geoid); the adjustment runs in a Cartesian frame:

- ``"local"``: the coordinates already are Cartesian (right-handed, Z up, metres);
- ``"enu"``: the local east-north-up tangent frame at a centre point (aerial blocks);
- ``"ecef"``: the Earth-centred Earth-fixed frame of the CRS's own geodetic datum (satellites).

The chain is ``user CRS --pyproj--> geodetic (lon, lat, ellipsoidal h) of the same datum -->
ECEF --rotation--> ENU``.  pyproj does the map projection and, for a compound CRS, the geoid
(orthometric to ellipsoidal heights); the last two steps are closed-form on the datum's
ellipsoid, so no datum shift is ever applied behind the user's back.

Heights.  A 2D projected or geographic CRS (``EPSG:32632``, ``EPSG:4326``) is promoted to 3D
with *ellipsoidal* heights; a compound CRS with a vertical CRS (``EPSG:32632+5773``) means
*orthometric* heights, converted with the geoid grid.  If the grid is not installed, PROJ would
silently use a "ballpark" transformation that ignores the geoid; this is refused with an
:class:`~frame.errors.InputError`.  :attr:`ComputationFrame.height_kind` says which it is.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pyproj
from pyproj.transformer import TransformerGroup

from frame.errors import InputError

__all__ = [
    "parse_crs",
    "height_kind",
    "Ellipsoid",
    "WGS84",
    "ecef_from_geodetic",
    "geodetic_from_ecef",
    "geodetic_from_ecef_sx",
    "enu_from_ecef_rotation",
    "ComputationFrame",
    "BODY_FIXED",
    "body_fixed_converter",
]


def parse_crs(value):
    """Parse a project ``crs`` value.

    Parameters
    ----------
    value : str or pyproj.CRS
        ``"local"`` or anything :class:`pyproj.CRS` accepts (``"EPSG:32632"``, WKT, PROJJSON,
        ``"EPSG:32632+5773"``).

    Returns
    -------
    pyproj.CRS or None
        ``None`` for ``"local"``; otherwise the CRS promoted to 3D (2D CRS get ellipsoidal
        heights).

    Raises
    ------
    InputError
        If pyproj does not accept the value, or it is a purely vertical or engineering CRS
        that cannot place points on the Earth.
    """
    if isinstance(value, str) and value.strip() == "local":
        return None
    try:
        crs = pyproj.CRS.from_user_input(value)
    except pyproj.exceptions.CRSError as exc:
        raise InputError(
            f'crs: expected "local" or a CRS that pyproj accepts (e.g. "EPSG:32632"), '
            f"found {value!r} ({exc})") from None
    if crs.geodetic_crs is None or crs.is_vertical and not crs.is_compound:
        raise InputError(
            f"crs: expected a CRS that places points on the Earth (projected, geographic, "
            f"geocentric or compound), found {value!r}, a {crs.type_name} ({crs.name!r})")
    return crs.to_3d()


def height_kind(crs) -> str:
    """``"ellipsoidal"``, ``"orthometric"`` (compound CRS with a vertical CRS) or ``"geocentric"``."""
    if crs.is_geocentric:
        return "geocentric"
    if crs.is_compound and any(sub.is_vertical for sub in crs.sub_crs_list):
        return "orthometric"
    return "ellipsoidal"


@dataclass(frozen=True)
class Ellipsoid:
    """A reference ellipsoid: semi-major axis ``a_m`` (m) and flattening ``f``."""

    a_m: float
    f: float

    @property
    def b_m(self) -> float:
        return self.a_m * (1.0 - self.f)

    @property
    def e2(self) -> float:
        """First eccentricity squared, e^2 = f (2 - f)."""
        return self.f * (2.0 - self.f)

    @classmethod
    def from_crs(cls, crs) -> "Ellipsoid":
        ell = crs.ellipsoid
        return cls(float(ell.semi_major_metre), 1.0 / float(ell.inverse_flattening)
                   if ell.inverse_flattening else 0.0)


WGS84 = Ellipsoid(6378137.0, 1.0 / 298.257223563)


def ecef_from_geodetic(lon_deg, lat_deg, h_m, ellipsoid: Ellipsoid = WGS84):
    """ECEF coordinates of geodetic points.

    X = (N + h) cos(lat) cos(lon), Y = (N + h) cos(lat) sin(lon), Z = (N (1 - e^2) + h) sin(lat),
    N = a / sqrt(1 - e^2 sin^2(lat)).

    Parameters
    ----------
    lon_deg, lat_deg, h_m : array_like
        Longitude and latitude (degrees) and ellipsoidal height (m), broadcast to shape ``S``.

    Returns
    -------
    ndarray, shape ``S + (3,)``
        X, Y, Z in metres.
    """
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    h = np.asarray(h_m, dtype=float)
    lon, lat, h = np.broadcast_arrays(lon, lat, h)
    e2 = ellipsoid.e2
    n = ellipsoid.a_m / np.sqrt(1.0 - e2 * np.sin(lat) ** 2)
    return np.stack([(n + h) * np.cos(lat) * np.cos(lon),
                     (n + h) * np.cos(lat) * np.sin(lon),
                     (n * (1.0 - e2) + h) * np.sin(lat)], axis=-1)


def geodetic_from_ecef(xyz_m, ellipsoid: Ellipsoid = WGS84):
    """Geodetic longitude, latitude (degrees) and ellipsoidal height (m) of ECEF points.

    Latitude by fixed-point iteration of tan(lat) = (Z + e^2 N sin(lat)) / p started from
    Bowring's parametric latitude; five iterations reach 1e-15 rad from the surface to
    geostationary height.  Height h = p / cos(lat) - N, or Z / sin(lat) - N (1 - e^2) near
    the poles.  :func:`geodetic_from_ecef_sx` is the same formula for CasADi.

    Parameters
    ----------
    xyz_m : array_like, shape ``(..., 3)``

    Returns
    -------
    lon_deg, lat_deg, h_m : ndarray, shape ``(...)``
    """
    xyz = np.asarray(xyz_m, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return _geodetic(xyz[..., 0], xyz[..., 1], xyz[..., 2], ellipsoid, _NUMPY_MATH)


def geodetic_from_ecef_sx(x, y, z, ellipsoid: Ellipsoid = WGS84):
    """CasADi form of :func:`geodetic_from_ecef`: (lon deg, lat deg, h m) of SX coordinates."""
    import casadi as ca

    return _geodetic(x, y, z, ellipsoid, SimpleNamespace(atan2=ca.atan2, sqrt=ca.sqrt, sin=ca.sin, cos=ca.cos,
                                                         fabs=ca.fabs, where=ca.if_else))


_NUMPY_MATH = SimpleNamespace(atan2=np.arctan2, sqrt=np.sqrt, sin=np.sin, cos=np.cos, fabs=np.abs, where=np.where)


def _geodetic(x, y, z, ellipsoid: Ellipsoid, m):
    """The formula of :func:`geodetic_from_ecef` on the functions of ``m`` (numpy or CasADi)."""
    a, b, e2 = ellipsoid.a_m, ellipsoid.b_m, ellipsoid.e2
    ep2 = e2 / (1.0 - e2)
    p = m.sqrt(x * x + y * y)
    beta = m.atan2(a * z, b * p)
    lat = m.atan2(z + ep2 * b * m.sin(beta) ** 3, p - e2 * a * m.cos(beta) ** 3)
    for _ in range(5):
        n = a / m.sqrt(1.0 - e2 * m.sin(lat) ** 2)
        lat = m.atan2(z + e2 * n * m.sin(lat), p)
    n = a / m.sqrt(1.0 - e2 * m.sin(lat) ** 2)
    cos_lat, sin_lat = m.cos(lat), m.sin(lat)
    h = m.where(m.fabs(cos_lat) > 0.1, p / cos_lat - n, z / sin_lat - n * (1.0 - e2))
    return m.atan2(y, x) * (180.0 / np.pi), lat * (180.0 / np.pi), h


def enu_from_ecef_rotation(lon_deg, lat_deg):
    """Rotation R taking ECEF vectors into the east-north-up frame at (lon, lat).

    R = [[-sin(lon), cos(lon), 0],
         [-sin(lat) cos(lon), -sin(lat) sin(lon), cos(lat)],
         [cos(lat) cos(lon), cos(lat) sin(lon), sin(lat)]]

    Returns
    -------
    ndarray, shape ``S + (3, 3)`` for inputs of shape ``S``; its rows are the east, north and
    up unit vectors in ECEF.
    """
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon, lat = np.broadcast_arrays(lon, lat)
    so, co, sa, ca = np.sin(lon), np.cos(lon), np.sin(lat), np.cos(lat)
    r = np.empty(lon.shape + (3, 3))
    r[..., 0, :] = np.stack([-so, co, np.zeros_like(so)], axis=-1)
    r[..., 1, :] = np.stack([-sa * co, -sa * so, ca], axis=-1)
    r[..., 2, :] = np.stack([ca * co, ca * so, sa], axis=-1)
    return r


def _geodetic_transformer(crs):
    """pyproj transformer user CRS (3D) -> (lon, lat, h) of the same datum, refusing ballpark geoids."""
    geodetic = crs.geodetic_crs.to_3d()
    with warnings.catch_warnings():
        # pyproj warns when the best operation needs a missing grid; the refusal below says it.
        warnings.simplefilter("ignore", UserWarning)
        group = TransformerGroup(crs, geodetic, always_xy=True)
    if not group.transformers:
        raise InputError(f"crs: pyproj finds no transformation from {crs.name!r} to "
                         f"{geodetic.name!r}")
    best = group.transformers[0]
    if height_kind(crs) == "orthometric" and ("ballpark" in best.description.lower()
                                               or not group.best_available):
        missing = ", ".join(op.name for op in group.unavailable_operations) or "the geoid grid"
        raise InputError(
            f"crs: {crs.name!r} has orthometric heights but the geoid model it needs is not "
            f"installed ({missing}); PROJ would ignore the geoid. Install the grid (projsync, "
            f"or PROJ_NETWORK=ON) or give ellipsoidal heights with a 2D CRS such as "
            f"{crs.sub_crs_list[0].name!r}")
    return best


class ComputationFrame:
    """A Cartesian frame for the adjustment and its link to the user's CRS.

    ``xyz_frame = R_frame_from_ecef (X_ecef - origin_ecef)``; for ``"ecef"`` R is the identity
    and the origin zero, for ``"local"`` there is no CRS and both transforms are identities.

    Use the named constructors :meth:`local`, :meth:`enu_at_centre`, :meth:`enu_at` and
    :meth:`ecef`.  Transforms are vectorised over points, shape ``(n, 3)``; user-CRS
    coordinates are in the CRS's axis order *with* ``always_xy`` (easting/longitude first),
    angles in degrees, heights in metres.
    """

    def __init__(self, kind, crs=None, origin_ecef_m=None, frame_from_ecef=None):
        self.kind = kind
        self.crs = crs
        self.origin_ecef_m = (np.zeros(3) if origin_ecef_m is None
                              else np.asarray(origin_ecef_m, dtype=float))
        self.frame_from_ecef = (np.eye(3) if frame_from_ecef is None
                                else np.asarray(frame_from_ecef, dtype=float))
        if crs is not None:
            self.ellipsoid = Ellipsoid.from_crs(crs)
            if crs.is_geocentric:
                self._to_geodetic = None
            else:
                self._to_geodetic = _geodetic_transformer(crs)
                self._from_geodetic = pyproj.Transformer.from_crs(
                    crs.geodetic_crs.to_3d(), crs, always_xy=True)

    # -- constructors -----------------------------------------------------------------------
    @classmethod
    def local(cls) -> "ComputationFrame":
        """Coordinates already Cartesian (``crs = "local"``)."""
        return cls("local")

    @classmethod
    def ecef(cls, crs) -> "ComputationFrame":
        """The ECEF frame of ``crs``'s geodetic datum."""
        return cls("ecef", _as_crs(crs))

    @classmethod
    def enu_at(cls, crs, lon_deg, lat_deg, h_m=0.0) -> "ComputationFrame":
        """East-north-up frame with origin at the geodetic point (lon, lat, h) of ``crs``'s datum."""
        crs = _as_crs(crs)
        ell = Ellipsoid.from_crs(crs)
        origin = ecef_from_geodetic(lon_deg, lat_deg, h_m, ell)
        return cls("enu", crs, origin, enu_from_ecef_rotation(lon_deg, lat_deg))

    @classmethod
    def enu_at_centre(cls, crs, coords) -> "ComputationFrame":
        """East-north-up frame at the centre of ``coords`` (n, 3) given in ``crs``.

        The origin is the geodetic point below the mean of the points' ECEF coordinates, at the
        mean ellipsoidal height.
        """
        crs = _as_crs(crs)
        probe = cls("ecef", crs)
        ecef = probe.to_frame(coords)
        lon, lat, _ = geodetic_from_ecef(ecef.mean(axis=0), probe.ellipsoid)
        _, _, h = geodetic_from_ecef(ecef, probe.ellipsoid)
        return cls.enu_at(crs, float(lon), float(lat), float(np.mean(h)))

    # -- user CRS <-> ECEF ----------------------------------------------------------------
    def ecef_from_crs(self, coords):
        """ECEF (n, 3) of points (n, 3) given in the user CRS."""
        c = as_triples(coords, "coords")
        if self.crs.is_geocentric:
            return c.copy()
        lon, lat, h = self._to_geodetic.transform(c[:, 0], c[:, 1], c[:, 2])
        out = ecef_from_geodetic(lon, lat, h, self.ellipsoid)
        valid = np.all(np.isfinite(out), axis=1)
        if _is_projected(self.crs):
            # Inverse projections wrap silently far outside their domain: check the round trip.
            back = np.column_stack(self._from_geodetic.transform(lon, lat, h))
            valid &= np.all(np.abs(back - c) < 1e-3, axis=1)
        if not np.all(valid):
            bad = int(np.flatnonzero(~valid)[0])
            raise InputError(f"coords: point {bad} {c[bad].tolist()} lies outside the domain of "
                             f"{self.crs.name!r}")
        return out

    def crs_from_ecef(self, xyz_ecef_m):
        """User-CRS coordinates (n, 3) of ECEF points (n, 3)."""
        x = as_triples(xyz_ecef_m, "xyz_ecef_m")
        if self.crs.is_geocentric:
            return x.copy()
        lon, lat, h = geodetic_from_ecef(x, self.ellipsoid)
        a, b, c = self._from_geodetic.transform(lon, lat, h)
        return np.stack([a, b, c], axis=-1)

    # -- user CRS <-> computation frame -----------------------------------------------------
    def to_frame(self, coords):
        """Computation-frame coordinates (n, 3) of points (n, 3) given in the user CRS."""
        if self.kind == "local":
            return as_triples(coords, "coords").copy()
        ecef = self.ecef_from_crs(coords)
        return (ecef - self.origin_ecef_m) @ self.frame_from_ecef.T

    def from_frame(self, xyz_m):
        """User-CRS coordinates (n, 3) of computation-frame points (n, 3)."""
        x = as_triples(xyz_m, "xyz_m")
        if self.kind == "local":
            return x.copy()
        return self.crs_from_ecef(x @ self.frame_from_ecef + self.origin_ecef_m)

    def ecef_from_frame(self, xyz_m):
        """ECEF (n, 3) of computation-frame points."""
        return as_triples(xyz_m, "xyz_m") @ self.frame_from_ecef + self.origin_ecef_m

    def frame_from_ecef_points(self, xyz_ecef_m):
        """Computation-frame coordinates of ECEF points."""
        return (as_triples(xyz_ecef_m, "xyz_ecef_m") - self.origin_ecef_m) @ self.frame_from_ecef.T

    @property
    def height_kind(self) -> str:
        """What the third user coordinate is: ``"ellipsoidal"``, ``"orthometric"``, ``"geocentric"``
        or ``"cartesian"`` (``local``)."""
        return "cartesian" if self.crs is None else height_kind(self.crs)

    # -- local axes of the user's map at given points ---------------------------------------
    def map_axes_ecef(self, coords, step_m=1.0):
        """Unit vectors of the map's grid east, grid north and the local vertical, in ECEF.

        For a projected CRS the grid axes are the derivatives of the inverse projection
        d X_ecef / d E and d X_ecef / d N (central differences of ``step_m``), made orthonormal
        with the ellipsoid normal as third axis (the projection is conformal, so the grid axes
        are orthogonal already; the orthonormalisation only removes the finite-difference
        error).  For a geographic CRS they are east and north.  This rotation carries both the
        meridian convergence and the tilt of the local vertical.

        Returns
        -------
        ndarray, shape ``(n, 3, 3)``: rows east, north, up of each point, in ECEF.
        """
        c = as_triples(coords, "coords")
        if self.crs.is_geocentric:  # the "map" axes are the ECEF axes themselves
            return np.broadcast_to(np.eye(3), (c.shape[0], 3, 3)).copy()
        ecef = self.ecef_from_crs(c)
        lon, lat, _ = geodetic_from_ecef(ecef, self.ellipsoid)
        enu = enu_from_ecef_rotation(lon, lat)
        if not _is_projected(self.crs):
            return enu
        de = np.zeros_like(c)
        de[:, 0] = step_m
        dn = np.zeros_like(c)
        dn[:, 1] = step_m
        east = self.ecef_from_crs(c + de) - self.ecef_from_crs(c - de)
        north = self.ecef_from_crs(c + dn) - self.ecef_from_crs(c - dn)
        up = enu[:, 2, :]
        # Project out the vertical (the grid axes are tangent to h = const), then orthonormalise.
        east -= np.sum(east * up, axis=1)[:, None] * up
        north -= np.sum(north * up, axis=1)[:, None] * up
        east /= np.linalg.norm(east, axis=1)[:, None]
        north -= np.sum(north * east, axis=1)[:, None] * east
        north /= np.linalg.norm(north, axis=1)[:, None]
        return np.stack([east, north, up], axis=1)

    def __repr__(self):
        name = None if self.crs is None else self.crs.name
        return f"ComputationFrame(kind={self.kind!r}, crs={name!r})"


def _is_projected(crs) -> bool:
    return crs.is_projected or (crs.is_compound and crs.sub_crs_list[0].is_projected)


def _as_crs(crs):
    if isinstance(crs, pyproj.CRS):
        return crs.to_3d()
    parsed = parse_crs(crs)
    if parsed is None:
        raise InputError('crs: a geodetic computation frame needs a CRS, found "local"')
    return parsed


def as_triples(values, name):
    """``values`` as an (n, 3) float array (a single triple becomes one row); ``name`` is for the error."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name}: expected an array of shape (n, 3), found shape {arr.shape}")
    return arr


#: the ``--crs`` value that means Cartesian X, Y, Z (m) fixed to the image's own body
BODY_FIXED = "body-fixed"


def body_fixed_converter(crs, ellipsoid: Ellipsoid, body_name: str, is_earth: bool):
    """Conversions between ground coordinates in ``crs`` and the body-fixed Cartesian frame of a body.

    ``crs`` is :data:`BODY_FIXED` (the identity), any CRS pyproj accepts for the Earth (through
    :meth:`ComputationFrame.ecef`, geoids included), or a CRS of another body that pyproj knows
    (``"IAU_2015:49900"`` for Mars ...), whose ellipsoid must be the body's.

    Returns
    -------
    to_body, from_body : callables (n, 3) -> (n, 3)
    geographic : bool
        Whether the CRS's first two coordinates are angles (degrees).
    label : str
    """
    if isinstance(crs, str) and crs.strip().lower() == BODY_FIXED:
        identity = lambda xyz: as_triples(xyz, "coords").copy()  # noqa: E731
        return identity, identity, False, f"{body_name} body-fixed X, Y, Z (m)"
    parsed = parse_crs(crs)
    if parsed is None:
        raise InputError(f'crs: expected "{BODY_FIXED}" or a CRS of {body_name}, found "local"')
    if is_earth:
        frame = ComputationFrame.ecef(parsed)
        return frame.ecef_from_crs, frame.crs_from_ecef, parsed.is_geographic, parsed.name
    axes = (float(parsed.ellipsoid.semi_major_metre), float(parsed.ellipsoid.semi_minor_metre))
    if abs(axes[0] - ellipsoid.a_m) > 1.0 or abs(axes[1] - ellipsoid.b_m) > 1.0:
        raise InputError(f"crs: {parsed.name!r} has the ellipsoid {axes[0]:.1f} x {axes[1]:.1f} m, but the image's "
                         f"body {body_name!r} has {ellipsoid.a_m:.1f} x {ellipsoid.b_m:.1f} m; give a CRS of that "
                         f'body or "{BODY_FIXED}"')
    from pyproj.crs import GeocentricCRS

    geocentric = GeocentricCRS(name=f"{body_name} body-fixed", datum=parsed.datum)
    three_d = parsed.to_3d()
    forward = pyproj.Transformer.from_crs(three_d, geocentric, always_xy=True)
    backward = pyproj.Transformer.from_crs(geocentric, three_d, always_xy=True)
    angular = any("degree" in (axis.unit_name or "") for axis in three_d.axis_info)
    # pyproj's always_xy does not recognise every planetary axis name (planetocentric latitude
    # "U", longitude "V"): find the order from a point at longitude 90, latitude 0.
    probe = backward.transform(0.0, ellipsoid.a_m, 0.0)
    swap = angular and abs(probe[1] - 90.0) < abs(probe[0] - 90.0)

    def to_body(coords):
        c = as_triples(coords, "coords")
        a, b = (c[:, 1], c[:, 0]) if swap else (c[:, 0], c[:, 1])
        return np.column_stack(forward.transform(a, b, c[:, 2]))

    def from_body(xyz):
        x = as_triples(xyz, "xyz")
        a, b, h = backward.transform(x[:, 0], x[:, 1], x[:, 2])
        return np.column_stack([b, a, h] if swap else [a, b, h])

    return to_body, from_body, angular, parsed.name
