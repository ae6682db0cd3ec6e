"""The physical line sensor: row -> time, detector -> focal-plane position.

A pushbroom image is one CCD line of a focal plane recorded over time (docs/project-format.md):

    t(row) = time0 + row * line_period_s      (s; or a table of row times: :func:`image_datation`)
    x(line) = x_mm of the CCD line                                     (mm, along track)
    y(col)  = (col - (detectors - 1) / 2) * pixel_size_mm + y_offset_mm (mm, across track)

Several CCD lines share one focal plane, one focal length and one principal point (an ADS40/80
has panchromatic lines looking about 27-28 deg forward, near nadir and 14 deg backward).  Each
scan line is a one-row central projection with the exterior orientation of its own time, so the
frame collinearity applies to every row: x = x0 - f U / W, y = y0 - f V / W with
(U, V, W) = M(t) (X - X_c(t)).

A CCD line may carry a calibration (:mod:`.calibration`: offsets, across-track scale, rotation
in the focal plane and an along-track bending); every focal-plane position here is the
calibrated one, so ``project``, ``localize`` and the adjustment all use it.  With the default
zero calibration the formulas above hold exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from frame.errors import InputError

from ..linesensor.datation import LineDatation
from .calibration import N_LINE, LineCalibration, calibrated_focal_plane, detector_from_y

__all__ = ["CcdLine", "LineSensor", "LineTimeTable", "image_datation", "row_to_time", "ads_sensor"]


@dataclass(frozen=True)
class CcdLine:
    """One CCD line of a focal plane: along-track position ``x_mm`` and across-track ``y_offset_mm``.

    ``calibration`` (:class:`.calibration.LineCalibration`) holds the line's calibration values;
    ``calibration_sigma`` (6, SI-like units mm, mm, 1, rad, mm, mm) says, for sensors with
    ``self_calibration``, which are free (nan), weighted observations of their value (> 0) or
    fixed (0, the default).
    """

    id: str
    x_mm: float
    y_offset_mm: float = 0.0
    calibration: LineCalibration = LineCalibration()
    calibration_sigma: tuple = (0.0,) * N_LINE

    def __post_init__(self):
        sigma = tuple(float(v) for v in np.asarray(self.calibration_sigma, dtype=float).ravel())
        if len(sigma) != N_LINE or any(v < 0 for v in sigma if not np.isnan(v)):
            raise InputError(f"CcdLine {self.id!r}: calibration_sigma must hold {N_LINE} values >= 0 or nan, "
                             f"found {self.calibration_sigma!r}")
        object.__setattr__(self, "calibration_sigma", sigma)


@dataclass
class LineSensor:
    """A pushbroom line scanner (one focal plane, one or more CCD lines).

    Attributes
    ----------
    id : str
    focal_length_mm : float
    pixel_size_mm : float
    detectors : int
        Detectors per CCD line (columns of each line image).
    line_period_s : float
        Time between two rows.
    lines : dict of str -> CcdLine
    principal_point_mm : tuple of float
        (x0, y0) of the focal plane.
    self_calibration : bool
        Estimate the calibration of this sensor in the adjustment (which parameters: the lines'
        ``calibration_sigma`` and ``focal_length_sigma_mm``).
    focal_length_sigma_mm : float
        For ``self_calibration``: nan free, > 0 weighted observation of the given focal length, 0 fixed.
    """

    id: str
    focal_length_mm: float
    pixel_size_mm: float
    detectors: int
    line_period_s: float
    lines: dict = field(default_factory=dict)
    principal_point_mm: tuple = (0.0, 0.0)
    self_calibration: bool = False
    focal_length_sigma_mm: float = 0.0

    def __post_init__(self):
        for name in ("focal_length_mm", "pixel_size_mm", "line_period_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.floating)) and np.isfinite(value) and value > 0):
                raise InputError(f"LineSensor.{name}: expected a finite positive number, found {value!r}")
        if int(self.detectors) != self.detectors or self.detectors < 1:
            raise InputError(f"LineSensor.detectors: expected a positive integer, found {self.detectors!r}")
        self.detectors = int(self.detectors)
        if isinstance(self.lines, (list, tuple)):
            self.lines = {line.id: line for line in self.lines}
        if not self.lines:
            raise InputError(f"LineSensor {self.id!r}: at least one CCD line is needed")
        sigma = float(self.focal_length_sigma_mm)
        if not (np.isnan(sigma) or sigma >= 0):
            raise InputError(f"LineSensor.focal_length_sigma_mm: expected nan (free) or a number >= 0, found {sigma!r}")

    def line(self, line_id: str) -> CcdLine:
        try:
            return self.lines[line_id]
        except KeyError:
            raise InputError(
                f"sensor {self.id!r} has no CCD line {line_id!r}; it has {sorted(self.lines)}"
            ) from None

    def interior(self) -> np.ndarray:
        """Interior orientation (f, x0, y0) in mm, the layout of the core's ``interior`` block."""
        return np.array([self.focal_length_mm, *self.principal_point_mm], dtype=float)

    @property
    def half_length_mm(self) -> float:
        """b = detectors * pixel_size / 2: half the length of a CCD line (normalises the bending)."""
        return self.detectors * self.pixel_size_mm / 2.0

    def detector_mm(self, col):
        """Nominal detector position on its line, eta = (col - (detectors - 1)/2) * pixel_size (mm)."""
        return (np.asarray(col, dtype=float) - (self.detectors - 1) / 2.0) * self.pixel_size_mm

    def col_to_y_mm(self, line_id: str, col):
        """Across-track y (mm) of detectors ``col``: eta + y_offset without calibration."""
        return self.focal_plane(line_id, col)[..., 1].reshape(np.shape(col))

    def y_mm_to_col(self, line_id: str, y_mm):
        """Inverse of :meth:`col_to_y_mm`: the (fractional) detector at across-track y."""
        line = self.line(line_id)
        if line.calibration.is_zero:
            eta = np.asarray(y_mm, dtype=float) - line.y_offset_mm
        else:
            eta = detector_from_y(y_mm, line.y_offset_mm, self.half_length_mm, line.calibration.as_array())
        return eta / self.pixel_size_mm + (self.detectors - 1) / 2.0

    def x_of_y_mm(self, line_id: str, y_mm):
        """Along-track x (mm) of the detector of line ``line_id`` that sits at across-track y.

        The constant x_line without calibration; with a rotated or bent line it varies along it,
        which is what ``project`` solves for: the time at which the point's image crosses the line.
        """
        target = self.line_target(line_id)
        if target is None:
            return np.full(np.shape(y_mm), self.line(line_id).x_mm)
        return target(np.asarray(y_mm, dtype=float))

    def line_target(self, line_id: str):
        """None for an uncalibrated line, else a fast vectorised y (mm) -> x (mm) of :meth:`x_of_y_mm`.

        eta from one fixed-point step of :func:`.calibration.detector_from_y` after the rotation-free
        start (the step's contraction rate sin(theta) dc/deta is below 1e-6 for any real line, so the
        error left is below 1e-12 mm), then x of :func:`.calibration.calibrated_focal_plane`.
        """
        constants = self.line_target_constants(line_id)
        if constants is None:
            return None
        x_base, y_base, inv_scale, inv_b, k2a, k2b, k3a, k3b, ct, st, st_scale = constants

        def bend(eta):
            u = eta * inv_b
            u2 = u * u
            return k2a * u2 + k2b + u * (k3a * u2 + k3b)

        def target(y_mm):
            base = y_mm - y_base
            eta = base * inv_scale
            along = bend(eta)
            if st != 0.0:
                eta = (base - st * along) * inv_scale
                along = bend(eta)
            return x_base + ct * along - st_scale * eta

        return target

    def line_target_constants(self, line_id: str):
        """None for an uncalibrated line, else the 11 floats of :meth:`line_target`'s formula.

        (x_base, y_base, 1 / (cos(theta) (1 + s)), 1 / b, 1.5 c2, -0.5 c2, 2.5 c3, -1.5 c3,
        cos(theta), sin(theta), sin(theta) (1 + s)): the compiled search of ``project``
        evaluates the same formula with them.
        """
        line = self.line(line_id)
        if line.calibration.is_zero:
            return None
        dx, dy, s, theta, c2, c3 = (float(v) for v in line.calibration.as_array())
        ct, st = float(np.cos(theta)), float(np.sin(theta))
        return (line.x_mm + dx, line.y_offset_mm + dy, 1.0 / (ct * (1.0 + s)), 1.0 / self.half_length_mm,
                1.5 * c2, -0.5 * c2, 2.5 * c3, -1.5 * c3, ct, st, st * (1.0 + s))

    def focal_plane(self, line_id: str, col):
        """Calibrated focal-plane coordinates (n, 2) mm of detectors ``col`` of CCD line ``line_id``."""
        line = self.line(line_id)
        eta = np.atleast_1d(self.detector_mm(col))
        if line.calibration.is_zero:
            return np.stack([np.full(eta.shape, line.x_mm), eta + line.y_offset_mm], axis=-1)
        x, y = calibrated_focal_plane(line.x_mm, line.y_offset_mm, eta, self.half_length_mm,
                                      line.calibration.as_array())
        return np.stack([x, y], axis=-1)

    def with_calibration(self, focal_length_mm: float, line_calibrations: dict) -> "LineSensor":
        """A copy with another focal length and the given {line id: LineCalibration} (e.g. adjusted ones)."""
        from dataclasses import replace

        lines = {k: replace(line, calibration=line_calibrations.get(k, line.calibration)) for k, line in self.lines.items()}
        return replace(self, focal_length_mm=float(focal_length_mm), lines=lines)

    def gsd_m(self, height_above_ground_m: float) -> float:
        """Ground sample distance at nadir: height * pixel_size / f (m)."""
        return float(height_above_ground_m) * self.pixel_size_mm / self.focal_length_mm


def LineTimeTable(rows, times_s) -> LineDatation:
    """The datation of an image whose rows are not equally spaced in time (``line_times.csv``).

    t(row) is linear between the tabulated rows and extrapolated with the first and last
    intervals: :meth:`pushbroom.linesensor.LineDatation.from_time_table`.
    """
    return LineDatation.from_time_table(rows, times_s)


def image_datation(sensor: LineSensor, timing, rows: int | None = None) -> LineDatation:
    """The datation of one line image: ``timing`` is its time0 (s; t = time0 + row * line_period) or a
    :class:`~pushbroom.linesensor.LineDatation` (a time table); ``rows`` its height (None: unknown)."""
    if isinstance(timing, LineDatation):
        return timing if rows is None or timing.n_rows == rows else replace(timing, n_rows=rows)
    try:
        time0 = float(timing)
    except (TypeError, ValueError):
        raise InputError(f"line image timing: expected time0 in s or a LineDatation, found {timing!r}") from None
    return LineDatation.constant_rate(time0, sensor.line_period_s, rows)


def row_to_time(sensor: LineSensor, timing, row):
    """t(row) of an image with ``timing`` (:func:`image_datation`)."""
    return image_datation(sensor, timing).time(row)


def ads_sensor(sensor_id: str = "ads", angles_deg=(27.0, 2.0, -14.0), names=("F27", "N02", "B14")) -> LineSensor:
    """An ADS40/80-like panchromatic three-line sensor.

    f = 62.5 mm, 6.5 um pixels, 12,000 detectors per line, 1.25 ms line period; the lines sit at
    x = f tan(angle) (forward positive, along the flight direction).
    """
    f = 62.5
    lines = [CcdLine(n, float(f * np.tan(np.radians(a)))) for n, a in zip(names, angles_deg)]
    return LineSensor(sensor_id, f, 0.0065, 12000, 0.00125, lines)
