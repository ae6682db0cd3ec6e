"""The sensor interface every geometric model offers to DEM localisation and orthorectification.

A sensor model (frame camera with its EO, line scanner, RPC, empirical model) is usable by
:mod:`pushbroom.dem` and :mod:`pushbroom.ortho` when it has:

``crs``
    The ground CRS of its object coordinates (``None`` = a local Cartesian frame, Z up, metres;
    see :mod:`pushbroom.georef.crs_transforms`).  Heights are ellipsoidal (or the frame's Z).
``width``, ``height``
    Image size in pixels; ``(col, row) = (0, 0)`` is the centre of the top-left pixel.
``project(x, y, z) -> (col, row, status)``
    Ground to image, vectorised: arrays of any one shape in, the same shape out; ``status`` is
    True where the projection is valid (converged, point in front of the sensor).  Points
    outside the image still get their (col, row); callers test the image bounds themselves.

and, for localisation on a DEM, one of

``line_of_sight(col, row) -> (origin, direction)``  (:class:`LineOfSightSensor`)
    Rays in a Cartesian frame ``cartesian_crs`` (``None`` = the local frame of ``crs``, else
    e.g. geocentric EPSG:4978): origin ``(..., 3)`` metres and unit direction ``(..., 3)``;
    ground points are ``origin + s * direction`` with ``s > 0``.
``localize(col, row, h) -> (x, y, status)``  (:class:`HeightLocalizingSensor`)
    Image to ground at the given height in ``crs`` (the RPC inverse, empirical models).

:class:`FrameSensor` is the adapter of the frame camera (``frame.camera.FrameCamera``) with
its exterior orientation; :mod:`pushbroom.georef.adapters` holds those of the line scanner of a
strip, RPC, DLT/affine and the satellite rigorous model.  A sensor with rays may also offer
``ray_shift(ground, col, row)``, the displacement of the point seen from the straight ray's
point (atmospheric refraction), which :func:`pushbroom.dem.localize_on_dem` iterates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from frame.camera import FrameCamera
from frame.collinearity import image_ray, project_to_focal_plane
from frame.errors import InputError
from frame.rotation import rotation_matrix

from .crs_transforms import as_crs

__all__ = ["GroundSensor", "LineOfSightSensor", "HeightLocalizingSensor", "FrameSensor"]


@runtime_checkable
class GroundSensor(Protocol):
    """Any sensor model that projects ground points into its image (see the module docstring)."""

    crs: object
    width: int
    height: int

    def project(self, x, y, z):  # pragma: no cover - protocol
        """Ground (x, y, z) in ``crs`` to image (col, row, status), vectorised."""


@runtime_checkable
class LineOfSightSensor(GroundSensor, Protocol):
    """A sensor that gives the ray of each pixel in the Cartesian frame ``cartesian_crs``."""

    cartesian_crs: object

    def line_of_sight(self, col, row):  # pragma: no cover - protocol
        """(origin (..., 3) m, unit direction (..., 3)) of the rays through (col, row)."""


@runtime_checkable
class HeightLocalizingSensor(GroundSensor, Protocol):
    """A sensor that localizes image points at a given height."""

    def localize(self, col, row, h):  # pragma: no cover - protocol
        """Image (col, row) at height h to ground (x, y, status) in ``crs``."""


def _as_same_shape(*arrays):
    out = np.broadcast_arrays(*[np.asarray(a, dtype=float) for a in arrays])
    return [np.array(a) for a in out]


@dataclass(frozen=True)
class FrameSensor:
    """A frame image: camera + exterior orientation, through the sensor interface.

    x = x0 - f U / W,  y = y0 - f V / W  with (U, V, W) = M (X - X_c) (``frame.collinearity``),
    then the pixel conversion of ``frame.camera``.

    Parameters
    ----------
    camera : frame.camera.FrameCamera
    position : array_like, shape (3,)
        Perspective centre X_c in metres, in ``crs``.
    rotation : array_like, shape (3, 3)
        Object-to-image rotation M = M_kappa M_phi M_omega.
    crs : pyproj.CRS, str or None
        Ground CRS of ``position`` and of the points; ``None``/``"local"``: a local Cartesian
        frame.  A projected CRS with ellipsoidal heights is the usual mapping-frame approximation
        of aerial photogrammetry (earth curvature neglected).
    """

    camera: FrameCamera
    position: np.ndarray
    rotation: np.ndarray
    crs: object = None
    cartesian_crs: object = field(init=False, default=None)

    def __post_init__(self):
        if not isinstance(self.camera, FrameCamera):
            raise InputError(f"FrameSensor: argument 'camera' must be a FrameCamera, found {type(self.camera).__name__}")
        pos = np.asarray(self.position, dtype=float)
        rot = np.asarray(self.rotation, dtype=float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise InputError(f"FrameSensor: argument 'position' must be 3 finite numbers, found {self.position!r}")
        if rot.shape != (3, 3) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-9):
            raise InputError(f"FrameSensor: argument 'rotation' must be a 3x3 rotation matrix, found {self.rotation!r}")
        crs = as_crs(self.crs, "crs")
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "crs", crs)
        # the rays of a frame camera live in its own object space
        object.__setattr__(self, "cartesian_crs", crs)

    @classmethod
    def from_opk(cls, camera, position, omega_phi_kappa_rad, crs=None) -> "FrameSensor":
        """Build from omega, phi, kappa in radians (M = M_kappa M_phi M_omega)."""
        opk = np.asarray(omega_phi_kappa_rad, dtype=float)
        if opk.shape != (3,):
            raise InputError(f"FrameSensor.from_opk: argument 'omega_phi_kappa_rad' must be 3 numbers, found {omega_phi_kappa_rad!r}")
        return cls(camera, position, rotation_matrix(*opk), crs)

    @property
    def width(self) -> int:
        return self.camera.width

    @property
    def height(self) -> int:
        return self.camera.height

    def project(self, x, y, z):
        """Ground points to pixels.

        Parameters
        ----------
        x, y, z : array_like, one shape (broadcast)
            Object coordinates in metres, in ``crs``.

        Returns
        -------
        col, row : ndarray
            Pixel coordinates (nan where W = 0).
        status : ndarray of bool
            True where the point is in front of the camera (W < 0).
        """
        x, y, z = _as_same_shape(x, y, z)
        xy, in_front, _ = project_to_focal_plane(np.stack([x, y, z], axis=-1), self.position, self.rotation,
                                                 self.camera.focal_length_mm, self.camera.principal_point)
        cr = self.camera.focal_plane_to_pixel(xy)
        return cr[..., 0], cr[..., 1], in_front & np.all(np.isfinite(cr), axis=-1)

    def line_of_sight(self, col, row):
        """Rays through pixels: origin X_c and unit direction d = M^T (x - x0, y - y0, -f) / |.|.

        Returns
        -------
        origin, direction : ndarray, shape (..., 3)
        """
        col, row = _as_same_shape(col, row)
        xy = self.camera.pixel_to_focal_plane(np.stack([col, row], axis=-1))
        d = image_ray(xy, self.rotation, self.camera.focal_length_mm, self.camera.principal_point)
        return np.broadcast_to(self.position, d.shape).copy(), d

    def localize(self, col, row, h):
        """Pixels to the ground at height Z = h: X = X_c + s d with s = (h - Z_c) / d_z.

        Returns
        -------
        x, y : ndarray
        status : ndarray of bool
            False where the ray does not reach the height in front of the camera.
        """
        col, row, h = _as_same_shape(col, row, h)
        origin, d = self.line_of_sight(col, row)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (h - origin[..., 2]) / d[..., 2]
        ok = np.isfinite(s) & (s > 0.0)
        s = np.where(ok, s, np.nan)
        return origin[..., 0] + s * d[..., 0], origin[..., 1] + s * d[..., 1], ok
