"""Georeferencing: the sensor interface shared by every model, and coordinate-system helpers."""

from .crs_transforms import as_crs, crs_label, transform_xy, transform_xyz
from .sensor import FrameSensor, GroundSensor, LineOfSightSensor, HeightLocalizingSensor

__all__ = [
    "FrameSensor",
    "GroundSensor",
    "HeightLocalizingSensor",
    "LineOfSightSensor",
    "as_crs",
    "crs_label",
    "transform_xy",
    "transform_xyz",
]
