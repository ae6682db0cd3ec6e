"""The frame camera: interior orientation and the pixel <-> focal-plane conversion.

Pixel convention (docs/project-format.md, binding): ``(col, row) = (0, 0)`` is the CENTRE of the top-left
pixel, ``col`` grows to the right and ``row`` grows downwards.  Focal-plane coordinates are in
millimetres, x to the right and y up, with the origin at the centre of the pixel array:

    x = (col - (width - 1) / 2) * pixel_size
    y = ((height - 1) / 2 - row) * pixel_size

and inversely

    col = x / pixel_size + (width - 1) / 2
    row = (height - 1) / 2 - y / pixel_size.

The principal point (x0, y0) is given in this focal-plane system (it is *not* subtracted by the
pixel conversion; the collinearity equations take it as a separate argument).  The image covers
``-0.5 <= col <= width - 0.5`` and ``-0.5 <= row <= height - 0.5`` (the outer pixel edges).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from . import arguments
from .block import FrameCameraSpec
from .errors import InputError

__all__ = ["FrameCamera"]


def _positive_float(name: str, value) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InputError(f"FrameCamera: argument {name!r} must be a positive number, found {value!r}") from None
    if not (math.isfinite(out) and out > 0.0):
        raise InputError(f"FrameCamera: argument {name!r} must be a positive finite number, found {value!r}")
    return out


def _positive_int(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, float, np.floating)):
        raise InputError(f"FrameCamera: argument {name!r} must be a positive integer (pixels), found {value!r}")
    if isinstance(value, (float, np.floating)) and not float(value).is_integer():
        raise InputError(f"FrameCamera: argument {name!r} must be a positive integer (pixels), found {value!r}")
    out = int(value)
    if out <= 0:
        raise InputError(f"FrameCamera: argument {name!r} must be a positive integer (pixels), found {value!r}")
    return out


@dataclass(frozen=True)
class FrameCamera:
    """Interior orientation of a digital frame camera.

    Parameters
    ----------
    focal_length_mm : float
        Principal distance f in millimetres, > 0.
    pixel_size_mm : float
        Edge length of one (square) pixel in millimetres, > 0.
    width, height : int
        Image size in pixels (columns, rows), > 0.
    principal_point_mm : tuple of float, optional
        Principal point (x0, y0) in millimetres, in the focal-plane system of the module
        docstring.  Default (0, 0).
    id : str, optional
        Identifier of the camera (``project.toml`` ``[[cameras]] id``).

    Raises
    ------
    InputError
        If an argument is not positive / finite / integral as required; the message names it.

    Examples
    --------
    >>> cam = FrameCamera(focal_length_mm=100.0, pixel_size_mm=0.01, width=1000, height=800)
    >>> cam.pixel_to_focal_plane([0.0, 0.0])
    array([-4.995,  3.995])
    >>> cam.focal_plane_to_pixel([0.0, 0.0])
    array([499.5, 399.5])
    """

    focal_length_mm: float
    pixel_size_mm: float
    width: int
    height: int
    principal_point_mm: tuple = (0.0, 0.0)
    id: str = ""

    def __post_init__(self):
        object.__setattr__(self, "focal_length_mm", _positive_float("focal_length_mm", self.focal_length_mm))
        object.__setattr__(self, "pixel_size_mm", _positive_float("pixel_size_mm", self.pixel_size_mm))
        object.__setattr__(self, "width", _positive_int("width", self.width))
        object.__setattr__(self, "height", _positive_int("height", self.height))
        pp = np.asarray(self.principal_point_mm, dtype=float) if self.principal_point_mm is not None else None
        if pp is None or pp.shape != (2,) or not np.all(np.isfinite(pp)):
            raise InputError(
                "FrameCamera: argument 'principal_point_mm' must be two finite numbers (x0, y0) in mm, "
                f"found {self.principal_point_mm!r}"
            )
        object.__setattr__(self, "principal_point_mm", (float(pp[0]), float(pp[1])))
        object.__setattr__(self, "id", "" if self.id is None else str(self.id))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_spec(cls, spec: FrameCameraSpec) -> "FrameCamera":
        """Build the camera from a :class:`frame.block.FrameCameraSpec` (``project.toml`` entry).

        Self-calibration terms of the spec are not part of this object (they are parameters of
        the adjustment); only f, pixel size, image size and the principal point are taken.
        """
        if not isinstance(spec, FrameCameraSpec):
            raise InputError(
                f"FrameCamera.from_spec: argument 'spec' must be a FrameCameraSpec, found {type(spec).__name__}"
            )
        return cls(
            focal_length_mm=spec.focal_length_mm,
            pixel_size_mm=spec.pixel_size_mm,
            width=spec.width,
            height=spec.height,
            principal_point_mm=tuple(spec.principal_point_mm),
            id=spec.id,
        )

    # ------------------------------------------------------------------ derived quantities
    @property
    def principal_point(self) -> np.ndarray:
        """(x0, y0) in mm as an array of shape (2,)."""
        return np.array(self.principal_point_mm, dtype=float)

    @property
    def focal_length_px(self) -> float:
        """Principal distance in pixels, f / pixel_size."""
        return self.focal_length_mm / self.pixel_size_mm

    @property
    def size_mm(self) -> tuple:
        """Extent of the sensor (width * pixel_size, height * pixel_size) in mm."""
        return (self.width * self.pixel_size_mm, self.height * self.pixel_size_mm)

    @property
    def centre_px(self) -> np.ndarray:
        """(col, row) of the image centre, ((width - 1)/2, (height - 1)/2); maps to (0, 0) mm."""
        return np.array([(self.width - 1) / 2.0, (self.height - 1) / 2.0])

    def sigma_px_to_mm(self, sigma_px):
        """Convert an image-coordinate standard deviation from pixels to mm (times pixel_size)."""
        return np.asarray(sigma_px, dtype=float) * self.pixel_size_mm

    # ------------------------------------------------------------------ conversions
    def pixel_to_focal_plane(self, col_row):
        """Pixel coordinates (col, row) to focal-plane coordinates (x, y) in mm.

        x = (col - (width - 1)/2) * pixel_size,  y = ((height - 1)/2 - row) * pixel_size.

        Parameters
        ----------
        col_row : array_like, shape (..., 2)
            Column and row in pixels, (0, 0) the centre of the top-left pixel.

        Returns
        -------
        ndarray, shape (..., 2)
            x, y in mm.
        """
        cr = arguments.vectors("FrameCamera", "col_row", col_row, 2)
        out = np.empty(cr.shape)
        out[..., 0] = (cr[..., 0] - (self.width - 1) / 2.0) * self.pixel_size_mm
        out[..., 1] = ((self.height - 1) / 2.0 - cr[..., 1]) * self.pixel_size_mm
        return out

    def focal_plane_to_pixel(self, xy_mm):
        """Focal-plane coordinates (x, y) in mm to pixel coordinates (col, row).

        col = x / pixel_size + (width - 1)/2,  row = (height - 1)/2 - y / pixel_size.

        Parameters
        ----------
        xy_mm : array_like, shape (..., 2)

        Returns
        -------
        ndarray, shape (..., 2)
            col, row in pixels.
        """
        xy = arguments.vectors("FrameCamera", "xy_mm", xy_mm, 2)
        out = np.empty(xy.shape)
        out[..., 0] = xy[..., 0] / self.pixel_size_mm + (self.width - 1) / 2.0
        out[..., 1] = (self.height - 1) / 2.0 - xy[..., 1] / self.pixel_size_mm
        return out

    def contains(self, col_row):
        """Whether pixel coordinates fall on the image: -0.5 <= col <= width - 0.5 and
        -0.5 <= row <= height - 0.5 (edges included; nan gives False).

        Parameters
        ----------
        col_row : array_like, shape (..., 2)

        Returns
        -------
        ndarray of bool, shape (...)
        """
        cr = arguments.vectors("FrameCamera", "col_row", col_row, 2)
        col, row = cr[..., 0], cr[..., 1]
        return (col >= -0.5) & (col <= self.width - 0.5) & (row >= -0.5) & (row <= self.height - 0.5)

    def contains_focal_plane(self, xy_mm):
        """:meth:`contains` for focal-plane coordinates in mm, shape (..., 2) -> (...)."""
        return self.contains(self.focal_plane_to_pixel(xy_mm))
