"""Lines of sight: the direction, in the camera frame, in which each detector of a line looks.

A line of sight is anything with ``n_cols`` (detectors of the line, the image width) and
``directions(col) -> (n, 3)``: a (not necessarily unit) camera-frame direction for every
fractional detector column ``col`` (pixel centres at integers, docs/project-format.md),
defined smoothly a few pixels beyond both ends.  ``derivatives(col)`` (d direction / d col)
is optional: :class:`LineOfSight` gives central differences.  Everything else (the inverse
map from a direction to its column, the detector's plane) is derived from these by
:class:`.tables.DetectorTable`, so a new sensor only says where its detectors look:

- :class:`FocalPlaneLine`: CCD lines of an aerial focal plane, direction (x - x0, y - y0, -f) of
  the detector's (calibrated) focal-plane position (x, y) (:mod:`pushbroom.linescan.sensor`);
- :class:`DetectorArray`: a straight detector array with offsets, pitch, rotation and the
  optical distortion polynomials of WorldView metadata, direction (x, y, PD);
- :class:`LookAngles`: the look-angle polynomials of DIMAP products, (tan psi_y, -tan psi_x, 1);
- :class:`CsmFocalPlane`: the detector affine, summing and distortion of a CSM line-scan ISD,
  direction (-x, -y, -f) of the undistorted focal-plane point.
"""

from __future__ import annotations

import numpy as np

from frame.errors import InputError

__all__ = ["LineOfSight", "FocalPlaneLine", "DetectorArray", "FocalPlanePolynomials", "LookAngles",
           "CsmFocalPlane", "RadialDistortion", "TransverseDistortion"]


class LineOfSight:
    """Base of the line-of-sight models: ``n_cols``, ``directions(col)``, ``derivatives(col)``."""

    n_cols: int

    def directions(self, col) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def derivatives(self, col) -> np.ndarray:
        """d directions / d col (n, 3) by central differences of +-1e-3 px."""
        col = np.atleast_1d(np.asarray(col, dtype=float))
        h = 1e-3
        return (self.directions(col + h) - self.directions(col - h)) / (2 * h)


def _columns(col):
    col = np.atleast_1d(np.asarray(col, dtype=float))
    if col.ndim != 1:
        raise InputError(f"line of sight: columns must be a 1-D array, found shape {col.shape}")
    return col


def _check_positive(owner, **values):
    for name, value in values.items():
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"{owner}: {name} must be a finite positive number, found {value!r}")


class FocalPlaneLine(LineOfSight):
    """A CCD line of an aerial focal plane: direction (x(col) - x0, y(col) - y0, -f) (mm).

    Parameters
    ----------
    n_cols : int
    focal_plane : callable
        col (n,) -> focal-plane positions (n, 2) in mm, e.g. ``LineSensor.focal_plane(line_id, col)``.
    focal_length_mm : float
    principal_point_mm : (2,)
    """

    def __init__(self, n_cols: int, focal_plane, focal_length_mm: float, principal_point_mm=(0.0, 0.0)):
        _check_positive("FocalPlaneLine", focal_length_mm=focal_length_mm, n_cols=n_cols)
        self.n_cols = int(n_cols)
        self.focal_plane = focal_plane
        self.focal_length_mm = float(focal_length_mm)
        self.principal_point_mm = np.asarray(principal_point_mm, dtype=float).reshape(2)

    @classmethod
    def of(cls, sensor, line_id: str) -> "FocalPlaneLine":
        """The line ``line_id`` of a :class:`pushbroom.linescan.LineSensor` (with its calibration)."""
        sensor.line(line_id)  # a clear error for an unknown line
        return cls(sensor.detectors, _SensorLine(sensor, str(line_id)), sensor.focal_length_mm,
                   sensor.principal_point_mm)

    def directions(self, col):
        xy = self.focal_plane(_columns(col)).reshape(-1, 2) - self.principal_point_mm
        return np.column_stack([xy, np.full(len(xy), -self.focal_length_mm)])


class _SensorLine:
    """col -> focal-plane (x, y) mm of one CCD line of a LineSensor (a picklable callable)."""

    def __init__(self, sensor, line_id):
        self.sensor, self.line_id = sensor, line_id

    def __call__(self, col):
        return self.sensor.focal_plane(self.line_id, col)


class FocalPlanePolynomials:
    """Distortion polynomials of a focal plane: x' = x + dx(x, y), y' = y + dy(x, y) (mm).

    dx = sum_k a_k m_k(x, y), dy = sum_k b_k m_k(x, y) over the monomials of total degree
    0..``degree`` in graded order: 1; x, y; x^2, x y, y^2; x^3, x^2 y, x y^2, y^3; ...
    ((degree + 1)(degree + 2) / 2 coefficients each).  ``degree = -1`` means no distortion.
    """

    def __init__(self, degree: int, a=(), b=()):
        if isinstance(degree, bool) or int(degree) != degree or degree < -1:
            raise InputError(f"FocalPlanePolynomials: degree must be an integer >= -1, found {degree!r}")
        self.degree = int(degree)
        count = (self.degree + 1) * (self.degree + 2) // 2
        self.a = np.asarray(a, dtype=float).ravel()
        self.b = np.asarray(b, dtype=float).ravel()
        if len(self.a) != count or len(self.b) != count:
            raise InputError(f"FocalPlanePolynomials: degree {self.degree} needs {count} coefficients per axis, "
                             f"found {len(self.a)} and {len(self.b)}")
        if not (np.all(np.isfinite(self.a)) and np.all(np.isfinite(self.b))):
            raise InputError("FocalPlanePolynomials: coefficients must be finite")

    def monomials(self, x, y):
        """(n, count) monomials x^(d-j) y^j for d = 0..degree, j = 0..d."""
        return np.stack([x ** (d - j) * y ** j for d in range(self.degree + 1) for j in range(d + 1)], axis=-1)

    def apply(self, x, y):
        if self.degree < 0:
            return x, y
        m = self.monomials(x, y)
        return x + m @ self.a, y + m @ self.b


class DetectorArray(LineOfSight):
    """A straight detector array (WorldView GEO): direction (x', y', PD) in mm.

    Detector ``col`` sits at p(col) = origin + col * pitch * (sin(rot), -cos(rot)), which with
    ``rotation_rad = 0`` is (origin_x, origin_y - col * pitch); (x', y') is p corrected by the
    optical distortion polynomials (:class:`FocalPlanePolynomials`).
    """

    def __init__(self, n_cols: int, origin_x_mm: float, origin_y_mm: float, pitch_mm: float,
                 principal_distance_mm: float, rotation_rad: float = 0.0, distortion: FocalPlanePolynomials = None):
        _check_positive("DetectorArray", n_cols=n_cols, pitch_mm=pitch_mm, principal_distance_mm=principal_distance_mm)
        for name, value in (("origin_x_mm", origin_x_mm), ("origin_y_mm", origin_y_mm), ("rotation_rad", rotation_rad)):
            if not np.isfinite(value):
                raise InputError(f"DetectorArray: {name} must be finite, found {value!r}")
        self.n_cols = int(n_cols)
        self.origin_mm = np.array([origin_x_mm, origin_y_mm], dtype=float)
        self.pitch_mm = float(pitch_mm)
        self.principal_distance_mm = float(principal_distance_mm)
        self.rotation_rad = float(rotation_rad)
        self.distortion = distortion if distortion is not None else FocalPlanePolynomials(-1)

    def directions(self, col):
        col = _columns(col)
        step = self.pitch_mm * np.array([np.sin(self.rotation_rad), -np.cos(self.rotation_rad)])
        xy = self.origin_mm + col[:, None] * step
        x, y = self.distortion.apply(xy[:, 0], xy[:, 1])
        return np.column_stack([x, y, np.full(len(col), self.principal_distance_mm)])


class LookAngles(LineOfSight):
    """DIMAP look-angle polynomials: direction (tan psi_y(c), -tan psi_x(c), 1) in the body frame.

    psi_x(c) = sum_k xlos_k c^k, psi_y(c) = sum_k ylos_k c^k (radians), c = col + 1 - first_col
    (DIMAP counts columns from 1).
    """

    def __init__(self, n_cols: int, xlos, ylos, first_col: float = 1.0):
        _check_positive("LookAngles", n_cols=n_cols)
        self.n_cols = int(n_cols)
        self.xlos = np.asarray(xlos, dtype=float).ravel()
        self.ylos = np.asarray(ylos, dtype=float).ravel()
        self.first_col = float(first_col)
        if not (np.all(np.isfinite(self.xlos)) and np.all(np.isfinite(self.ylos))) or not np.any(self.xlos[1:]):
            raise InputError("LookAngles: the coefficients must be finite and psi_x must vary along the line")

    def directions(self, col):
        c = _columns(col) + 1.0 - self.first_col
        px = np.polynomial.polynomial.polyval(c, self.xlos)
        py = np.polynomial.polynomial.polyval(c, self.ylos)
        return np.column_stack([np.tan(py), -np.tan(px), np.ones_like(c)])


class RadialDistortion:
    """CSM ``radial``: undistorted = distorted (1 - (k0 + k1 r^2 + k2 r^4)), r^2 = x^2 + y^2 (mm)."""

    def __init__(self, coefficients):
        k = np.zeros(3)
        given = np.asarray(coefficients, dtype=float).ravel()
        if given.size > 3 or not np.all(np.isfinite(given)):
            raise InputError(f"RadialDistortion: expected up to 3 finite coefficients, found {coefficients!r}")
        k[: given.size] = given
        self.k = k

    def undistort(self, x, y):
        r2 = x * x + y * y
        scale = 1.0 - (self.k[0] + r2 * (self.k[1] + r2 * self.k[2]))
        return x * scale, y * scale


class TransverseDistortion:
    """CSM ``transverse``: distorted = (sum_i a_i m_i(u), sum_i b_i m_i(u)) of the undistorted u.

    m = (1, x, y, x^2, x y, y^2, x^3, x^2 y, x y^2, y^3); the undistorted point is found by
    Newton's method from the distorted one (the distortion is close to the identity).
    """

    def __init__(self, x_coefficients, y_coefficients):
        a = np.zeros(10)
        b = np.zeros(10)
        ax = np.asarray(x_coefficients, dtype=float).ravel()
        by = np.asarray(y_coefficients, dtype=float).ravel()
        if ax.size > 10 or by.size > 10 or not (np.all(np.isfinite(ax)) and np.all(np.isfinite(by))):
            raise InputError("TransverseDistortion: expected up to 10 finite coefficients per axis")
        a[: ax.size], b[: by.size] = ax, by
        self.a, self.b = a, b

    @staticmethod
    def _terms(x, y):
        one, zero = np.ones_like(x), np.zeros_like(x)
        m = np.stack([one, x, y, x * x, x * y, y * y, x ** 3, x * x * y, x * y * y, y ** 3], -1)
        mx = np.stack([zero, one, zero, 2 * x, y, zero, 3 * x * x, 2 * x * y, y * y, zero], -1)
        my = np.stack([zero, zero, one, zero, x, 2 * y, zero, x * x, 2 * x * y, 3 * y * y], -1)
        return m, mx, my

    def distort(self, x, y):
        m, _, _ = self._terms(x, y)
        return m @ self.a, m @ self.b

    def undistort(self, xd, yd, iterations: int = 20):
        x, y = np.array(xd, dtype=float), np.array(yd, dtype=float)
        for _ in range(iterations):
            m, mx, my = self._terms(x, y)
            fx, fy = m @ self.a - xd, m @ self.b - yd
            jxx, jxy, jyx, jyy = mx @ self.a, my @ self.a, mx @ self.b, my @ self.b
            det = jxx * jyy - jxy * jyx
            dx = (jyy * fx - jxy * fy) / det
            dy = (jxx * fy - jyx * fx) / det
            x, y = x - dx, y - dy
            if np.all(np.abs(dx) + np.abs(dy) < 1e-14 * (1.0 + np.abs(x) + np.abs(y))):
                break
        return x, y


class CsmFocalPlane(LineOfSight):
    """The focal plane of a CSM line-scan ISD (usgscsm conventions).

    Detector sample s_d = (col + 0.5) * summing + starting_sample (col + 0.5 is the CSM sample),
    detector line l_d = starting_line; the distorted focal-plane point (x, y) mm solves

        [l_d - line_origin - L0, s_d - sample_origin - S0] = [[L1, L2], [S1, S2]] [x, y]

    with ``focal2pixel_lines`` (L0, L1, L2) and ``focal2pixel_samples`` (S0, S1, S2); the
    distortion model gives the undistorted (u, v), and the direction is s (-u z, -v z, -f) with
    z = ``z_direction`` (+1 or -1) and ``look_sign`` s (+1, or -1 for a sensor frame whose boresight
    is +z: see :mod:`pushbroom.satellite.csm_isd`).
    """

    look_sign = 1.0

    def __init__(self, n_cols: int, focal_length_mm: float, focal2pixel_lines, focal2pixel_samples,
                 detector_center_line: float, detector_center_sample: float, starting_detector_line: float = 0.0,
                 starting_detector_sample: float = 0.0, sample_summing: float = 1.0, distortion=None,
                 z_direction: float = 1.0):
        _check_positive("CsmFocalPlane", n_cols=n_cols, focal_length_mm=focal_length_mm, sample_summing=sample_summing)
        self.n_cols = int(n_cols)
        self.focal_length_mm = float(focal_length_mm)
        lines = np.asarray(focal2pixel_lines, dtype=float).ravel()
        samples = np.asarray(focal2pixel_samples, dtype=float).ravel()
        if lines.shape != (3,) or samples.shape != (3,) or not (np.all(np.isfinite(lines)) and np.all(np.isfinite(samples))):
            raise InputError("CsmFocalPlane: focal2pixel_lines and focal2pixel_samples must hold 3 finite numbers each")
        matrix = np.array([[lines[1], lines[2]], [samples[1], samples[2]]])
        if abs(np.linalg.det(matrix)) < 1e-12 * max(np.abs(matrix).max(), 1e-300) ** 2:
            raise InputError(f"CsmFocalPlane: the focal2pixel affine is singular: {matrix.tolist()}")
        self.pixel_from_focal = matrix
        self.offsets = np.array([lines[0], samples[0]])
        self.detector_center = np.array([float(detector_center_line), float(detector_center_sample)])
        self.starting = np.array([float(starting_detector_line), float(starting_detector_sample)])
        self.sample_summing = float(sample_summing)
        self.distortion = distortion
        if z_direction not in (1.0, -1.0, 1, -1):
            raise InputError(f"CsmFocalPlane: z_direction must be +1 or -1, found {z_direction!r}")
        self.z_direction = float(z_direction)

    def distorted_focal_plane(self, col):
        """Distorted focal-plane (x, y) mm of detector columns (n,): shape (n, 2)."""
        col = _columns(col)
        detector = np.column_stack([np.full(len(col), self.starting[0]),
                                    (col + 0.5) * self.sample_summing + self.starting[1]])
        centred = detector - self.detector_center - self.offsets
        return np.linalg.solve(self.pixel_from_focal, centred.T).T

    def directions(self, col):
        xy = self.distorted_focal_plane(col)
        x, y = xy[:, 0], xy[:, 1]
        if self.distortion is not None:
            x, y = self.distortion.undistort(x, y)
        s = self.look_sign
        return s * np.column_stack([-x * self.z_direction, -y * self.z_direction, np.full(len(x), -self.focal_length_mm)])
