"""One line-sensor model for aerial and satellite line scanners (docs/line-sensor.md).

A line-scanner image is line datation (row -> time), a line of sight (detector -> camera-frame
direction), a trajectory (time -> pose), corrections and the body it images; vendor readers
(WorldView, DIMAP, CSM ISD) and the aerial project reader only build these pieces, and
:class:`LineSensorModel` has the two verbs ``project`` and ``localize`` with one status
vocabulary (:mod:`.status`).
"""

from .body import EARTH, LOCAL, Body, body_from_radii
from .corrections import Corrections
from .datation import LineDatation
from .lines_of_sight import (CsmFocalPlane, DetectorArray, FocalPlaneLine, FocalPlanePolynomials, LineOfSight,
                             LookAngles, RadialDistortion, TransverseDistortion)
from .model import LineSensorModel, LocalizationResult, ProjectionResult
from .status import BEHIND, MISSED, NOT_CONVERGED, OK, OUTSIDE_DETECTOR, OUTSIDE_TIME, STATUS_NAMES, status_names
from .surfaces import DemSurface, EllipsoidHeight, Plane
from .trajectories import OrbitCorrections, OrbitTrajectory, velocity_of

__all__ = [
    "Body", "EARTH", "LOCAL", "body_from_radii", "Corrections", "LineDatation", "LineOfSight", "FocalPlaneLine",
    "DetectorArray", "FocalPlanePolynomials", "LookAngles", "CsmFocalPlane", "RadialDistortion",
    "TransverseDistortion", "LineSensorModel", "ProjectionResult", "LocalizationResult", "OK", "OUTSIDE_TIME",
    "OUTSIDE_DETECTOR", "BEHIND", "MISSED", "NOT_CONVERGED", "STATUS_NAMES", "status_names", "Plane",
    "EllipsoidHeight", "DemSurface", "OrbitCorrections", "OrbitTrajectory", "velocity_of",
]
