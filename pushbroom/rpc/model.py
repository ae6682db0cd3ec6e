"""The rational polynomial camera model RPC00B: projection, localization and their Jacobians.

Ground coordinates are geodetic longitude and latitude in degrees and the ellipsoidal height
in metres (WGS 84).  They are normalised by the model's offsets and scales,

    L = (lon - lon_off) / lon_scale,  P = (lat - lat_off) / lat_scale,  H = (h - height_off) / height_scale,

and the image coordinates are ratios of two cubic polynomials in (L, P, H),

    col = samp_off + samp_scale * N_samp(L, P, H) / D_samp(L, P, H)
    row = line_off + line_scale * N_line(L, P, H) / D_line(L, P, H),

each polynomial being ``c . m(L, P, H)`` with the 20 monomials of RPC00B in this order:

    1, L, P, H, LP, LH, PH, L^2, P^2, H^2, PLH, L^3, LP^2, LH^2, L^2P, P^3, PH^2, L^2H, P^2H, H^3.

Pixel convention: (col, row) are those of docs/project-format.md, (0, 0) being the centre of the top-left
pixel, which is also the convention of RPC00B itself.  GDAL's RPC transformer counts pixel and
line from the top-left corner of the top-left pixel: GDAL (pixel, line) = (col + 0.5, row + 0.5)
for the same coefficients.  Formats that count the first pixel as (1, 1) (DIMAP) are shifted to
this convention when they are read.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from frame.errors import InputError, ProjectFormatError

__all__ = ["RPC", "Localization", "monomial_terms", "monomials", "polynomial", "GDAL_PIXEL_SHIFT",
           "COEFFICIENT_LIMIT", "OFFSET_LIMITS", "SCALE_LIMITS", "DOMAIN_LIMIT", "STATUS_NAMES", "STATUS_OK",
           "STATUS_OUTSIDE_DOMAIN", "STATUS_NOT_FINITE", "STATUS_NOT_CONVERGED"]

#: GDAL pixel/line minus RPC00B (= docs/project-format.md) col/row, for the same coefficients.
GDAL_PIXEL_SHIFT = 0.5

#: Largest |coefficient| accepted.  NITF RPC00B stores a coefficient as +-d.dddddd E+-d, so a
#: real model stays below 1e10; larger values only come from corrupt files and overflow the cubic.
COEFFICIENT_LIMIT = 1e10
#: Largest |offset| accepted, per offset (pixels, degrees, metres): image sizes of any sensor,
#: longitudes of either convention (-180..180 or 0..360), heights of the Earth's surface.
OFFSET_LIMITS = {"line_off": 1e8, "samp_off": 1e8, "lat_off": 90.0, "lon_off": 360.0, "height_off": 1e5}
#: (smallest, largest) |scale| accepted (pixels, degrees, metres).  Below the smallest a scale is
#: zero in effect (1e-3 px, 1e-8 deg = 1 mm, 1e-3 m) and its normalisation overflows; above the
#: largest it is not an image or a place on the Earth.
SCALE_LIMITS = {"line_scale": (1e-3, 1e8), "samp_scale": (1e-3, 1e8), "lat_scale": (1e-8, 90.0),
                "lon_scale": (1e-8, 360.0), "height_scale": (1e-3, 1e5)}
#: |L|, |P|, |H| beyond which a ground point lies far outside the model's normalised domain
#: [-1, 1]^3: the cubic has no meaning left there (ten times its half-extent).
DOMAIN_LIMIT = 10.0

#: Per-point status of :meth:`RPC.project_status` and :meth:`RPC.localize_status`.
STATUS_OK, STATUS_OUTSIDE_DOMAIN, STATUS_NOT_FINITE, STATUS_NOT_CONVERGED = 0, 1, 2, 3
#: Their names in CSV output (docs/rpc.md, "Status").
STATUS_NAMES = {STATUS_OK: "ok", STATUS_OUTSIDE_DOMAIN: "outside_domain", STATUS_NOT_FINITE: "not_finite",
                STATUS_NOT_CONVERGED: "not_converged"}

#: The keys of the RPC files (GDAL's RPC metadata domain) for the attributes, for messages.
_GDAL_KEYS = {
    "line_num": "LINE_NUM_COEFF", "line_den": "LINE_DEN_COEFF", "samp_num": "SAMP_NUM_COEFF",
    "samp_den": "SAMP_DEN_COEFF", "line_off": "LINE_OFF", "samp_off": "SAMP_OFF", "lat_off": "LAT_OFF",
    "lon_off": "LONG_OFF", "height_off": "HEIGHT_OFF", "line_scale": "LINE_SCALE", "samp_scale": "SAMP_SCALE",
    "lat_scale": "LAT_SCALE", "lon_scale": "LONG_SCALE", "height_scale": "HEIGHT_SCALE",
    "err_bias": "ERR_BIAS", "err_rand": "ERR_RAND", "width": "width", "height": "height",
    "satellite_id": "satId",
}  # fmt: skip

_COEFFICIENT_NAMES = ("line_num", "line_den", "samp_num", "samp_den")
_SCALAR_NAMES = (
    "line_off", "samp_off", "lat_off", "lon_off", "height_off",
    "line_scale", "samp_scale", "lat_scale", "lon_scale", "height_scale",
)  # fmt: skip


def monomial_terms(L, P, H) -> list:
    """The 20 RPC00B monomials of normalised (L, P, H) in the order of the standard, as a list.

    1, L, P, H, LP, LH, PH, L^2, P^2, H^2, PLH, L^3, LP^2, LH^2, L^2P, P^3, PH^2, L^2H, P^2H, H^3.
    Only * on its arguments: the same list for numpy arrays and for CasADi SX; the one place
    that states the order.
    """
    return [1.0 + 0.0 * L, L, P, H, L * P, L * H, P * H, L * L, P * P, H * H,
            P * L * H, L * L * L, L * P * P, L * H * H, L * L * P, P * P * P, P * H * H, L * L * H, P * P * H,
            H * H * H]  # fmt: skip


def monomials(L, P, H) -> np.ndarray:
    """The 20 RPC00B monomials of normalised (L, P, H), shape ``L.shape + (20,)``."""
    L, P, H = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (L, P, H)))
    return np.stack(monomial_terms(L, P, H), axis=-1)


def polynomial(c, L, P, H):
    """c . m(L, P, H) of the monomials of :func:`monomial_terms`.

    Only + and * on its arguments: the same code evaluates numpy arrays and builds the CasADi SX
    of :func:`pushbroom.rpc.residuals.rpc_projection_sx`.
    """
    terms = monomial_terms(L, P, H)
    total = c[0] * terms[0]
    for k in range(1, 20):
        total = total + c[k] * terms[k]
    return total


class Localization(NamedTuple):
    """Result of :meth:`RPC.localize`: arrays of the input's shape.

    ``lon``, ``lat`` (degrees) are NaN where ``converged`` is False.
    """

    lon: np.ndarray
    lat: np.ndarray
    converged: np.ndarray


def _refuse(name, message, source):
    """The error of an invalid value: naming the file and its key when the model was read from one."""
    key = _GDAL_KEYS.get(name, name.upper())
    if source is not None:
        return ProjectFormatError(message, path=source, column=key)
    return InputError(f"RPC {name} ({key}): {message}")


def _as_coefficients(name, value, source):
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _refuse(name, f"expected 20 numbers, found {value!r}", source) from None
    if array.shape != (20,):
        raise _refuse(name, f"expected 20 coefficients, found shape {array.shape}", source)
    bad = np.flatnonzero(~(np.abs(array) <= COEFFICIENT_LIMIT))
    if len(bad):
        raise _refuse(name, f"every coefficient must be a finite number of magnitude at most {COEFFICIENT_LIMIT:g}, "
                            f"found {float(array[bad[0]])!r} (coefficient {bad[0] + 1})", source)
    return array


def _as_scalar(name, value, source):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise _refuse(name, f"expected a number, found {value!r}", source) from None
    if name in OFFSET_LIMITS:
        limit = OFFSET_LIMITS[name]
        if not abs(value) <= limit:
            raise _refuse(name, f"expected a finite offset with |offset| <= {limit:g}, found {value!r}", source)
    else:
        low, high = SCALE_LIMITS[name]
        if not low <= abs(value) <= high:
            raise _refuse(name, f"expected a scale with {low:g} <= |scale| <= {high:g} (zero, subnormal and "
                                f"absurd scales break the normalisation), found {value!r}", source)
    return value


def _check_denominator(name, coefficients, source):
    """Refuse a denominator that vanishes identically (all 20 coefficients 0: no finite projection).

    The monomials are linearly independent, so that is the only way a cubic vanishes everywhere;
    a denominator that merely crosses zero somewhere (a fitted model that cannot follow its
    sensor) is a model with a pole, whose projections there are flagged ``not_finite`` or
    ``outside_domain`` by :meth:`RPC.project_status`.
    """
    if not np.any(coefficients):
        raise _refuse(name, "the denominator is identically zero (all 20 coefficients are 0): the model has "
                            "no finite projection anywhere", source)


@dataclass(frozen=True, eq=False)
class RPC:
    """An RPC00B model (see the module docstring for the formulas and the pixel convention).

    Attributes
    ----------
    line_num, line_den, samp_num, samp_den : ndarray, shape (20,)
        Coefficients in RPC00B monomial order.
    line_off, samp_off : float
        Pixels, in the convention of docs/project-format.md ((0, 0) = centre of the top-left pixel).
    lat_off, lon_off : float
        Degrees.
    height_off : float
        Metres above the WGS 84 ellipsoid.
    line_scale, samp_scale, lat_scale, lon_scale, height_scale : float
        Same units; non-zero.
    err_bias, err_rand : float
        RPC00B error estimates (metres), NaN when unknown.
    width, height : int or None
        Image size in pixels when the source file states it.
    satellite_id : str or None
        The satellite's name when the source file states it (RPB ``satId``, DigitalGlobe
        ``SATID``), written back by the writers that have a place for it.
    """

    line_num: np.ndarray
    line_den: np.ndarray
    samp_num: np.ndarray
    samp_den: np.ndarray
    line_off: float
    samp_off: float
    lat_off: float
    lon_off: float
    height_off: float
    line_scale: float
    samp_scale: float
    lat_scale: float
    lon_scale: float
    height_scale: float
    err_bias: float = float("nan")
    err_rand: float = float("nan")
    width: int | None = None
    height: int | None = None
    satellite_id: str | None = None
    source: str | None = field(default=None, compare=False)

    def __post_init__(self):
        # One validation for every reader and the API (docs/rpc.md, "Valid models"): finite
        # coefficients, offsets and scales in the stated ranges, denominators that do not vanish.
        for name in _COEFFICIENT_NAMES:
            array = _as_coefficients(name, getattr(self, name), self.source)
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        for name in ("line_den", "samp_den"):
            _check_denominator(name, getattr(self, name), self.source)
        for name in _SCALAR_NAMES:
            object.__setattr__(self, name, _as_scalar(name, getattr(self, name), self.source))
        for name in ("err_bias", "err_rand"):
            value = getattr(self, name)
            try:
                value = float("nan") if value is None else float(value)
            except (TypeError, ValueError):
                raise _refuse(name, f"expected a number (metres), found {value!r}", self.source) from None
            # Unknown (RPC00B writes -1) and non-finite estimates are both "not stated".
            object.__setattr__(self, name, value if np.isfinite(value) and value >= 0 else float("nan"))
        for name in ("width", "height"):
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, np.integer, float, np.floating)) \
                    or not (np.isfinite(value) and value == int(value) and 1 <= value <= OFFSET_LIMITS["line_off"]):
                raise _refuse(name, f"expected the image {name} as a positive whole number of pixels, found {value!r}",
                              self.source)
            object.__setattr__(self, name, int(value))
        if self.satellite_id is not None:
            text = str(self.satellite_id).strip()
            if not text or any(c in text for c in '";\n\r'):
                raise _refuse("satellite_id", f"expected a name without quotes, semicolons or line breaks, found "
                                              f"{self.satellite_id!r}", self.source)
            object.__setattr__(self, "satellite_id", text)

    # -- construction ---------------------------------------------------------------------------
    @classmethod
    def from_file(cls, path) -> "RPC":
        """Read an RPC from any supported file; see :func:`pushbroom.rpc.readers.read_rpc`."""
        from .readers import read_rpc

        return read_rpc(path)

    @classmethod
    def from_gdal(cls, metadata: dict, source=None, width=None, height=None) -> "RPC":
        """From GDAL's RPC metadata domain (keys ``LINE_OFF``, ..., ``LINE_NUM_COEFF``).

        The values may be strings (as GDAL stores them) or numbers; coefficient values are
        20 numbers separated by blanks or a sequence of 20 numbers.  GDAL's RPC metadata holds
        raw RPC00B coefficients, so no pixel shift is applied.
        """
        from .readers import rpc_from_mapping

        return rpc_from_mapping(metadata, source=source, width=width, height=height)

    def to_gdal(self) -> dict:
        """GDAL RPC metadata domain as a dict of strings (17 significant digits)."""
        out = {
            "LINE_OFF": self.line_off, "SAMP_OFF": self.samp_off, "LAT_OFF": self.lat_off,
            "LONG_OFF": self.lon_off, "HEIGHT_OFF": self.height_off, "LINE_SCALE": self.line_scale,
            "SAMP_SCALE": self.samp_scale, "LAT_SCALE": self.lat_scale, "LONG_SCALE": self.lon_scale,
            "HEIGHT_SCALE": self.height_scale,
        }  # fmt: skip
        text = {key: repr(float(value)) for key, value in out.items()}
        for name in _COEFFICIENT_NAMES:
            key = name.upper().replace("_NUM", "_NUM_COEFF").replace("_DEN", "_DEN_COEFF")
            text[key] = " ".join(repr(float(v)) for v in getattr(self, name))
        for name in ("err_bias", "err_rand"):
            value = getattr(self, name)
            text[name.upper()] = repr(float(value)) if np.isfinite(value) else "-1"
        return text

    def to_rasterio(self):
        """The same model as a :class:`rasterio.rpc.RPC` (for rasterio's RPC transformer)."""
        from rasterio.rpc import RPC as RasterioRPC

        return RasterioRPC.from_gdal(self.to_gdal())

    def replace(self, **changes) -> "RPC":
        """A copy with some attributes changed."""
        return replace(self, **changes)

    def __eq__(self, other):
        if not isinstance(other, RPC):
            return NotImplemented
        return all(np.array_equal(getattr(self, n), getattr(other, n)) for n in _COEFFICIENT_NAMES) and all(
            getattr(self, n) == getattr(other, n) for n in _SCALAR_NAMES
        )

    __hash__ = None

    def as_vector(self) -> np.ndarray:
        """The 90 numbers of the model: 4 x 20 coefficients, then the 10 offsets and scales.

        Order: line_num, line_den, samp_num, samp_den, line_off, samp_off, lat_off, lon_off,
        height_off, line_scale, samp_scale, lat_scale, lon_scale, height_scale (the layout the
        adjustment's residual kind reads, :mod:`pushbroom.rpc.residuals`).
        """
        return np.concatenate([*(getattr(self, n) for n in _COEFFICIENT_NAMES), [getattr(self, n) for n in _SCALAR_NAMES]])

    # -- evaluation -----------------------------------------------------------------------------
    def normalize(self, lon, lat, h):
        """Normalised (L, P, H) of ground coordinates (degrees, degrees, metres)."""
        lon, lat, h = _float_arrays(lon=lon, lat=lat, h=h)
        return (
            (lon - self.lon_off) / self.lon_scale,
            (lat - self.lat_off) / self.lat_scale,
            (h - self.height_off) / self.height_scale,
        )

    def project(self, lon, lat, h):
        """Image coordinates of ground points.

        Parameters
        ----------
        lon, lat : array_like
            Geodetic longitude and latitude, degrees (broadcast together with ``h``).
        h : array_like
            Ellipsoidal height, metres.

        Returns
        -------
        col, row : ndarray (float for scalar input)
            Pixels, (0, 0) = centre of the top-left pixel.  Points where a denominator vanishes
            give inf or NaN (no exception in the middle of a batch).
        """
        scalar = all(np.ndim(v) == 0 for v in (lon, lat, h))
        L, P, H = self.normalize(lon, lat, h)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            col = self.samp_off + self.samp_scale * polynomial(self.samp_num, L, P, H) / polynomial(self.samp_den, L, P, H)
            row = self.line_off + self.line_scale * polynomial(self.line_num, L, P, H) / polynomial(self.line_den, L, P, H)
        if scalar:
            return float(col), float(row)
        return col, row

    def project_jacobian(self, lon, lat, h) -> np.ndarray:
        """d(col, row) / d(lon, lat, h), shape ``broadcast shape + (2, 3)``, px/deg and px/m.

        Generated by differentiating the symbolic projection
        (:func:`pushbroom.rpc.residuals.rpc_projection_sx`: the quotient rule on each ratio and
        the chain rule through the normalisation) and evaluated by the core's generated code.
        """
        from .residuals import projection_jacobian  # residuals builds on this module

        lon, lat, h = _float_arrays(lon=lon, lat=lat, h=h)
        return projection_jacobian(self.as_vector(), lon, lat, h)

    def localize(self, col, row, h, tolerance_px: float = 1e-8, max_iterations: int = 20) -> Localization:
        """Ground coordinates (lon, lat) of image points at given ellipsoidal heights.

        Newton's method on  project(lon, lat, h) - (col, row) = 0  in (lon, lat), with the
        analytic 2x2 Jacobian of :meth:`project_jacobian`, for all points at once.  The start is
        the solution of the affine approximation of the model about the centre of its ground
        domain at height ``h``.  A point converges when the image residual falls below
        ``tolerance_px`` within ``max_iterations``; points that diverge, leave the model's
        domain (|L|, |P| > :data:`DOMAIN_LIMIT` = 10, where the cubic has no meaning left) or meet a singular
        Jacobian are reported with ``converged = False`` and NaN coordinates.

        Parameters
        ----------
        col, row : array_like
            Pixels, (0, 0) = centre of the top-left pixel.
        h : array_like
            Ellipsoidal height, metres; broadcast with ``col`` and ``row``.

        Returns
        -------
        Localization
            ``(lon, lat, converged)`` of the broadcast shape (floats and a bool for scalars).
        """
        if not (isinstance(tolerance_px, (int, float, np.floating)) and np.isfinite(tolerance_px) and tolerance_px > 0):
            raise InputError(f"tolerance_px: expected a finite positive number, found {tolerance_px!r}")
        if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) or max_iterations < 1:
            raise InputError(f"max_iterations: expected an integer >= 1, found {max_iterations!r}")
        scalar = all(np.ndim(v) == 0 for v in (col, row, h))
        col, row, h = _float_arrays(col=col, row=row, h=h)
        shape = col.shape
        col, row, h = col.ravel(), row.ravel(), h.ravel()
        lon, lat = self._affine_start(col, row, h)
        converged = np.zeros(col.shape, dtype=bool)
        active = np.isfinite(lon) & np.isfinite(lat)
        # max_iterations Newton steps, each followed by the convergence test (the first test is
        # of the start itself).
        for iteration in range(max_iterations + 1):
            if not np.any(active):
                break
            index = np.flatnonzero(active)
            c, r = self.project(lon[index], lat[index], h[index])
            residual = np.stack([c - col[index], r - row[index]], axis=-1)
            done = np.all(np.abs(residual) < tolerance_px, axis=-1)
            converged[index[done]] = True
            active[index[done]] = False
            index, residual = index[~done], residual[~done]
            if len(index) == 0 or iteration == max_iterations:
                break
            jacobian = self.project_jacobian(lon[index], lat[index], h[index])[..., :2]
            det = jacobian[:, 0, 0] * jacobian[:, 1, 1] - jacobian[:, 0, 1] * jacobian[:, 1, 0]
            ok = np.isfinite(det) & (det != 0) & np.all(np.isfinite(residual), axis=-1)
            with np.errstate(divide="ignore", invalid="ignore"):
                d_lon = -(jacobian[:, 1, 1] * residual[:, 0] - jacobian[:, 0, 1] * residual[:, 1]) / det
                d_lat = -(-jacobian[:, 1, 0] * residual[:, 0] + jacobian[:, 0, 0] * residual[:, 1]) / det
            lon[index] += np.where(ok, d_lon, 0.0)
            lat[index] += np.where(ok, d_lat, 0.0)
            inside = (np.abs((lon[index] - self.lon_off) / self.lon_scale) < DOMAIN_LIMIT) & (
                np.abs((lat[index] - self.lat_off) / self.lat_scale) < DOMAIN_LIMIT
            )
            active[index[~(ok & inside)]] = False
        lon = np.where(converged, lon, np.nan).reshape(shape)
        lat = np.where(converged, lat, np.nan).reshape(shape)
        converged = converged.reshape(shape)
        if scalar:
            return Localization(float(lon), float(lat), bool(converged))
        return Localization(lon, lat, converged)

    def project_status(self, lon, lat, h):
        """:meth:`project` with a per-point status (:data:`STATUS_NAMES`); NaN where it is not ok.

        ``outside_domain`` where |L|, |P| or |H| exceeds :data:`DOMAIN_LIMIT` (the point is far
        outside the ground the model was made for), ``not_finite`` where the projection is not a
        finite number (a vanishing denominator, an overflow), else ``ok``.

        Returns
        -------
        col, row : ndarray of float, the broadcast shape
        status : ndarray of int, the same shape
        """
        lon, lat, h = _float_arrays(lon=lon, lat=lat, h=h)
        with np.errstate(over="ignore", invalid="ignore"):
            normalised = np.stack(self.normalize(lon, lat, h))
        inside = np.all(np.abs(normalised) <= DOMAIN_LIMIT, axis=0)
        col, row = (np.asarray(v, dtype=float) for v in self.project(lon, lat, h))
        finite = np.isfinite(col) & np.isfinite(row)
        status = np.where(~inside, STATUS_OUTSIDE_DOMAIN, np.where(finite, STATUS_OK, STATUS_NOT_FINITE))
        ok = status == STATUS_OK
        return np.where(ok, col, np.nan), np.where(ok, row, np.nan), status

    def localize_status(self, col, row, h, **options):
        """:meth:`localize` with a per-point status (:data:`STATUS_NAMES`); NaN where it is not ok.

        ``outside_domain`` where the height is beyond :data:`DOMAIN_LIMIT` in H, ``not_converged``
        where Newton's method did not reach the tolerance inside the domain, else ``ok``.
        ``options`` are those of :meth:`localize`.

        Returns
        -------
        lon, lat : ndarray of float, the broadcast shape
        status : ndarray of int, the same shape
        """
        col, row, h = _float_arrays(col=col, row=row, h=h)
        with np.errstate(over="ignore", invalid="ignore"):
            inside = np.abs((h - self.height_off) / self.height_scale) <= DOMAIN_LIMIT
        lon, lat, converged = self.localize(col, row, np.where(inside, h, self.height_off), **options)
        status = np.where(~inside, STATUS_OUTSIDE_DOMAIN, np.where(converged, STATUS_OK, STATUS_NOT_CONVERGED))
        ok = status == STATUS_OK
        return np.where(ok, lon, np.nan), np.where(ok, lat, np.nan), status

    def _affine_start(self, col, row, h):
        """Solve the model's affine approximation about (lon_off, lat_off, h) for (lon, lat).

        The approximation depends on the height only: it is formed once per distinct height.
        """
        heights, inverse = np.unique(h, return_inverse=True)
        lon0 = np.full(heights.shape, self.lon_off)
        lat0 = np.full(heights.shape, self.lat_off)
        c0, r0 = self.project(lon0, lat0, heights)
        jacobian = self.project_jacobian(lon0, lat0, heights)[..., :2][inverse]
        rhs = np.stack([col - c0[inverse], row - r0[inverse]], axis=-1)
        with np.errstate(all="ignore"):
            det = jacobian[:, 0, 0] * jacobian[:, 1, 1] - jacobian[:, 0, 1] * jacobian[:, 1, 0]
            d_lon = (jacobian[:, 1, 1] * rhs[:, 0] - jacobian[:, 0, 1] * rhs[:, 1]) / det
            d_lat = (-jacobian[:, 1, 0] * rhs[:, 0] + jacobian[:, 0, 0] * rhs[:, 1]) / det
        return self.lon_off + d_lon, self.lat_off + d_lat

    # -- convenience ----------------------------------------------------------------------------
    def ground_domain(self):
        """(lon_min, lon_max, lat_min, lat_max, h_min, h_max): the normalised cube [-1, 1]^3."""
        return (
            self.lon_off - abs(self.lon_scale), self.lon_off + abs(self.lon_scale),
            self.lat_off - abs(self.lat_scale), self.lat_off + abs(self.lat_scale),
            self.height_off - abs(self.height_scale), self.height_off + abs(self.height_scale),
        )  # fmt: skip

    def to_geotiff(self, path, width=None, height=None, image=None):
        """Write the model into a new GeoTIFF, a copy of ``image`` or a carrier without pixels; see
        :func:`pushbroom.rpc.writers.write_geotiff`."""
        from .writers import write_geotiff

        return write_geotiff(self, path, width=width, height=height, image=image)

    def to_rpb(self, path):
        """Write the model as a DigitalGlobe RPB file; see :func:`pushbroom.rpc.writers.write_rpb`."""
        from .writers import write_rpb

        return write_rpb(self, path)

    def __repr__(self):
        where = f" from {self.source!r}" if self.source else ""
        return (
            f"RPC(lon {self.lon_off:.6f} +- {self.lon_scale:.6f}, lat {self.lat_off:.6f} +- {self.lat_scale:.6f}, "
            f"h {self.height_off:.1f} +- {self.height_scale:.1f} m, col {self.samp_off:.2f} +- {self.samp_scale:.2f}, "
            f"row {self.line_off:.2f} +- {self.line_scale:.2f}{where})"
        )


def _float_arrays(**named):
    """Broadcast named numeric inputs to float arrays; refuse non-numeric and NaN input by name."""
    arrays = []
    for name, value in named.items():
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{name}: expected numbers, found {value!r}") from None
        if np.any(np.isnan(array)):
            raise InputError(f"{name}: NaN at {np.argwhere(np.isnan(array)).ravel()[:5].tolist()} (expected numbers)")
        arrays.append(array)
    try:
        return np.broadcast_arrays(*arrays)
    except ValueError:
        shapes = ", ".join(f"{n} {a.shape}" for n, a in zip(named, arrays))
        raise InputError(f"shapes do not broadcast: {shapes}") from None
