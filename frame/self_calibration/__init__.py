"""Self-calibration: additional-parameter sets for the corrections dx, dy of the collinearity.

The course chapter: "Self calibration is designed to correct for unknown systematic errors in
the images.  Modelled by appropriate parameters in the terms dx_ij and dy_ij in the collinearity
equations."  Each set is one module giving CasADi SX expressions of (dx, dy) from the
focal-plane x, y (mm), the interior orientation (f, x0, y0) and its parameter vector, with the
parameter names and their conditioning (:mod:`frame.self_calibration.base`):

==============  ==========================================================  ============
name            set                                                         parameters
==============  ==========================================================  ============
``none``        no corrections                                              0
``brown``       radial K1, K2, K3 and decentring P1, P2                     5
``gruen``       the chapter's set for digital images                        10
``ebner12``     Ebner's orthogonal set on a 3 x 3 grid                      12
``gruen44``     Gruen's orthogonal set on a 5 x 5 grid                      44
``legendre``    Legendre polynomials of degree N (Tang et al.)              2 (N+1)^2 - 6
``fourier``     Fourier series of degree N (Tang et al.)                    8 N^2 + 8 N
``radial_       radial-tangential distortion of the ideal normalised        5
tangential``    point (the camera models of COLMAP sparse models)
==============  ==========================================================  ============
"""

from __future__ import annotations

from ..errors import InputError
from .base import AdditionalParameterModel, FocalPlaneGeometry, selected_correction_sx
from .brown import BrownModel
from .ebner12 import Ebner12Model
from .fourier import FourierModel
from .gruen44 import Gruen44Model
from .gruen_digital import GruenDigitalModel
from .legendre import LegendreModel
from .radial_tangential import RadialTangentialModel

__all__ = [
    "AdditionalParameterModel",
    "FocalPlaneGeometry",
    "SET_NAMES",
    "DEGREE_SETS",
    "DEFAULT_DEGREE",
    "model_for",
    "selected_correction_sx",
]

#: Every value of ``self_calibration`` (``"none"`` first).
SET_NAMES = ("none", "brown", "gruen", "ebner12", "gruen44", "legendre", "fourier", "radial_tangential")
#: Sets with a selectable degree, and their default and smallest degree.
DEFAULT_DEGREE = {"legendre": 3, "fourier": 1}
MIN_DEGREE = {"legendre": 2, "fourier": 1}
DEGREE_SETS = tuple(DEFAULT_DEGREE)

_FIXED = {"brown": BrownModel, "gruen": GruenDigitalModel, "ebner12": Ebner12Model, "gruen44": Gruen44Model,
          "radial_tangential": RadialTangentialModel}
_CACHE: dict = {}


def model_for(name: str, degree: int | None = None) -> AdditionalParameterModel | None:
    """The set called ``name`` (``None`` for ``"none"``), built once per (name, degree).

    Raises
    ------
    InputError
        Unknown name, a degree for a set without one, or a degree out of range.
    """
    if name not in SET_NAMES:
        raise InputError(f"self-calibration set: expected one of {', '.join(SET_NAMES)}, found {name!r}")
    if name == "none":
        if degree is not None:
            raise InputError("self-calibration set 'none' takes no degree")
        return None
    if name in _FIXED:
        if degree is not None:
            raise InputError(f"self-calibration set {name!r} has no selectable degree, found degree {degree!r}")
        key = (name, None)
        if key not in _CACHE:
            _CACHE[key] = _FIXED[name]()
        return _CACHE[key]
    degree = DEFAULT_DEGREE[name] if degree is None else degree
    key = (name, degree)
    if key not in _CACHE:
        _CACHE[key] = (LegendreModel if name == "legendre" else FourierModel)(degree)
    return _CACHE[key]
