"""What every additional-parameter (self-calibration) set provides, and its numeric evaluation.

A set models the chapter's corrections of the image coordinates, added to the measured
coordinates in the collinearity equations (``frame.collinearity``)::

    x - x0 + dx = -f U / W,        y - y0 + dy = -f V / W

as a function ``(dx, dy) = g(x, y; f, x0, y0; p)`` of the focal-plane coordinates (x, y) in mm
(the measured point), the interior orientation and the parameter vector p.  Nothing in a set
knows about a frame camera: any focal-plane model (a frame, or one CCD line of a line scanner)
can attach one by adding ``-dx, -dy`` to its predicted focal-plane coordinates.

Conditioning.  The parameter vector the adjustment estimates (the *internal* parameters) holds
image displacements in mm at a reference distance of the format, so that every unknown has the
same order of magnitude.  Each set says how an internal value converts to the *conventional*
value users read and write (``K1`` in mm^-2 and so on): ``conventional = internal * factor``,
with ``factor`` a power of the format's half-diagonal or 1 (see :meth:`conventional_factor`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import InputError

__all__ = ["FocalPlaneGeometry", "AdditionalParameterModel", "GEOMETRY_SIZE", "selected_correction_sx"]

#: Numbers of per-camera geometry passed to a set's expression: (b_x, b_y) in mm.
GEOMETRY_SIZE = 2


@dataclass(frozen=True)
class FocalPlaneGeometry:
    """The format of the focal plane that normalises a set's coordinates.

    Attributes
    ----------
    half_width_mm : float
        b_x = width * pixel_size / 2: the image half-width along x.
    half_height_mm : float
        b_y = height * pixel_size / 2: the image half-height along y.
    """

    half_width_mm: float
    half_height_mm: float

    def __post_init__(self):
        for name in ("half_width_mm", "half_height_mm"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value) and value > 0):
                raise InputError(f"FocalPlaneGeometry: argument {name!r} must be a positive number (mm), found {value!r}")

    @classmethod
    def from_format(cls, width_px: int, height_px: int, pixel_size_mm: float) -> "FocalPlaneGeometry":
        """Half-width and half-height of a pixel array of ``width_px`` x ``height_px`` pixels."""
        return cls(float(width_px) * pixel_size_mm / 2.0, float(height_px) * pixel_size_mm / 2.0)

    @property
    def half_diagonal_mm(self) -> float:
        """b_d = sqrt(b_x^2 + b_y^2): the largest radius on the format (image corner)."""
        return math.hypot(self.half_width_mm, self.half_height_mm)

    def as_array(self) -> np.ndarray:
        """(b_x, b_y) as the per-observation data of a residual."""
        return np.array([self.half_width_mm, self.half_height_mm])


class AdditionalParameterModel:
    """Interface of an additional-parameter set.

    Attributes
    ----------
    name : str
        The ``self_calibration`` value of ``project.toml`` (``"brown"``, ``"ebner12"``, ...).
    degree : int or None
        For sets with a selectable degree (``legendre``, ``fourier``).
    parameter_names : tuple of str
        Names of the parameters, in the order of the parameter vector.
    parameter_units : tuple of str
        Unit of each conventional value (``"mm"``, ``"mm^-2"``, ``"1"``).
    """

    name: str = ""
    degree: int | None = None
    parameter_names: tuple = ()
    parameter_units: tuple = ()

    @property
    def n_parameters(self) -> int:
        return len(self.parameter_names)

    @property
    def key(self) -> tuple:
        """Identifies the expression (residual kinds are cached by it)."""
        return (self.name, self.degree)

    # --------------------------------------------------------------------------- maths
    def correction_sx(self, xy, interior, params, geometry):
        """(dx, dy) in mm as a CasADi SX column of 2.

        Parameters
        ----------
        xy : SX (2,)
            Focal-plane coordinates (x, y) of the measured point, mm.
        interior : SX (3,)
            (f, x0, y0) in mm (``f`` is the chapter's c).
        params : SX (n_parameters,)
            Internal parameters (mm displacements, see the module docstring).
        geometry : SX (2,)
            (b_x, b_y) in mm, :meth:`FocalPlaneGeometry.as_array`.
        """
        raise NotImplementedError

    def check_values(self, conventional, interior_mm, geometry: FocalPlaneGeometry) -> str | None:
        """Why the given conventional values cannot be used with this interior orientation and
        format (a sentence for the error message), or None.  Every set's corrections are defined
        for any values except where a set says otherwise (``radial_tangential`` inverts a
        polynomial and checks that the inversion holds over the format)."""
        return None

    def conventional_exponents(self) -> np.ndarray:
        """e_i with conventional = internal * b_d^(-e_i) (b_d the half-diagonal); 0 for mm amplitudes."""
        return np.zeros(self.n_parameters)

    def conventional_factor(self, geometry: FocalPlaneGeometry) -> np.ndarray:
        """factor_i (n_parameters,) with conventional = internal * factor."""
        return geometry.half_diagonal_mm ** (-self.conventional_exponents())

    def to_internal(self, conventional, geometry: FocalPlaneGeometry) -> np.ndarray:
        return np.asarray(conventional, dtype=float) / self.conventional_factor(geometry)

    def to_conventional(self, internal, geometry: FocalPlaneGeometry) -> np.ndarray:
        return np.asarray(internal, dtype=float) * self.conventional_factor(geometry)

    # --------------------------------------------------------------------------- numbers
    def _batch(self):
        batch = getattr(self, "_batch_function", None)
        if batch is None:
            from ..adjustment.codegen import BatchFunction

            xy = ca.SX.sym("xy", 2)
            interior = ca.SX.sym("interior", 3)
            params = ca.SX.sym("p", max(self.n_parameters, 1))
            geometry = ca.SX.sym("geometry", GEOMETRY_SIZE)
            out = ca.SX(self.correction_sx(xy, interior, params[: self.n_parameters], geometry))
            function = ca.Function(f"ap_{self.name}_{self.degree or 0}", [xy, interior, params, geometry], [out])
            batch = BatchFunction(function, backend="vm")
            self._batch_function = batch
        return batch

    def correction(self, xy_mm, interior_mm, internal_params, geometry: FocalPlaneGeometry) -> np.ndarray:
        """(dx, dy) in mm, shape (n, 2), for focal-plane points ``xy_mm`` (n, 2).

        ``interior_mm`` is (f, x0, y0); ``internal_params`` the internal parameter vector.
        """
        xy = np.ascontiguousarray(np.asarray(xy_mm, dtype=float).reshape(-1, 2))
        n = len(xy)
        params = np.asarray(internal_params, dtype=float).reshape(-1)
        if params.size != self.n_parameters:
            raise InputError(
                f"{self.name}: argument 'internal_params' must hold {self.n_parameters} values "
                f"({', '.join(self.parameter_names)}), found {params.size}"
            )
        if n == 0:
            return np.zeros((0, 2))
        rows = lambda a: np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=float).reshape(1, -1), (n, np.size(a))))
        p = params if self.n_parameters else np.zeros(1)
        out = self._batch()(xy, rows(interior_mm), rows(p), rows(geometry.as_array()))[0]
        return out.reshape(n, 2)

    def distort(self, xy_ideal_mm, interior_mm, internal_params, geometry: FocalPlaneGeometry,
                tolerance_mm: float = 1e-10, max_iterations: int = 50) -> np.ndarray:
        """Measured coordinates x whose correction brings them to the ideal ones: x + dx(x) = x_ideal.

        Solved by the fixed-point iteration x <- x_ideal - dx(x) (a contraction for any realistic
        distortion, whose derivative is far below 1), all points at once.

        Returns
        -------
        ndarray (n, 2)
            The distorted (measured) focal-plane coordinates in mm.
        """
        ideal = np.asarray(xy_ideal_mm, dtype=float).reshape(-1, 2)
        xy = ideal.copy()
        for _ in range(max_iterations):
            new = ideal - self.correction(xy, interior_mm, internal_params, geometry)
            step = np.max(np.abs(new - xy)) if len(xy) else 0.0
            xy = new
            if step < tolerance_mm:
                return xy
        raise InputError(f"{self.name}: the distortion could not be applied (no convergence); the parameters are too large")


def reduced_coordinates(xy, interior):
    """SX (x - x0, y - y0)."""
    return xy[0] - interior[1], xy[1] - interior[2]


def selected_correction_sx(models, xy, interior, params, geometry, selector):
    """(dx, dy) SX of one of several sets, chosen per observation by a one-hot ``selector``.

    dx = sum_k selector_k dx_k(xy; interior, params[:n_k], geometry): how one residual kind serves
    cameras (or sensor lines) with different sets.  ``params`` is padded to the largest set; the
    entries a set does not use have zero derivatives for it.  Any focal-plane model attaches
    additional parameters by subtracting this from its predicted focal-plane coordinates.
    """
    correction = ca.SX.zeros(2)
    for k, model in enumerate(models):
        correction += selector[k] * model.correction_sx(xy, interior, params[0:model.n_parameters], geometry)
    return correction
