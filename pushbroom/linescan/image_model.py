"""One CCD-line image of a strip as a line-sensor model: its ``project`` and ``localize``.

A line image is the CCD line ``line_id`` of a :class:`.sensor.LineSensor` (its focal plane,
calibrated or not: :class:`pushbroom.linesensor.FocalPlaneLine`), the image's datation (time0
and the sensor's line period, or a table of row times) and the strip's trajectory (GNSS/IMU
samples, or an adjusted model's strip view); the model is
:class:`pushbroom.linesensor.LineSensorModel` in the strip's local frame, whose ``project``
gives (col, row, time, status) and ``localize(col, row, z)`` the points on the planes Z = z,
both with the status vocabulary of :mod:`pushbroom.linesensor.status`.
"""

from __future__ import annotations

from ..linesensor.lines_of_sight import FocalPlaneLine
from ..linesensor.model import LineSensorModel
from .sensor import LineSensor, image_datation

__all__ = ["line_image_model"]


def line_image_model(sensor: LineSensor, line_id: str, timing, trajectory, rows: int | None = None,
                     **options) -> LineSensorModel:
    """The line-sensor model of one line image.

    Parameters
    ----------
    sensor : LineSensor
    line_id : str
        CCD line of the image.
    timing : float or LineDatation
        time0 (s) of row 0, or the image's datation (:func:`.sensor.image_datation`).
    trajectory : object
        ``pose(t) -> (positions (n, 3), rotations M (n, 3, 3))`` and ``time_span``.
    rows : int, optional
        The image height: points imaged outside rows -0.5 .. rows - 0.5 are ``outside_time``.
    **options
        Passed to :class:`pushbroom.linesensor.LineSensorModel` (e.g. ``tolerance_px``).
    """
    return LineSensorModel(image_datation(sensor, timing, rows), FocalPlaneLine.of(sensor, line_id), trajectory,
                           **options)
