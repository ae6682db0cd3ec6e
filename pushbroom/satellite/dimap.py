"""Reader of the rigorous model in Pleiades / SPOT 6-7 DIMAP v2 metadata (``DIM_*.XML``).

Read from ``Geometric_Data/Refined_Model`` (element names as in the DIMAP v2 documentation):

- ``Time/Time_Range/START`` and ``Time/Time_Stamp/LINE_PERIOD`` (milliseconds); when
  ``Time_Stamp`` holds ``REFERENCE_TIME`` and ``REFERENCE_LINE`` (1-based) these anchor the
  timing instead: t(row) = REFERENCE_TIME + (row + 1 - REFERENCE_LINE) * LINE_PERIOD.
  Otherwise t(row) = START + row * LINE_PERIOD.  Rows here count from 0 (docs/project-format.md).
- ``Ephemeris/Point_List/Point``: ``LOCATION_XYZ`` (m), ``VELOCITY_XYZ`` (m/s), ECEF, ``TIME``.
- ``Attitudes/Quaternion_List/Quaternion``: ``TIME``, ``Q0`` (scalar), ``Q1``, ``Q2``, ``Q3``,
  rotating the body frame to ECEF.
- ``Geometric_Calibration/Instrument_Calibration``: ``Swath_Range/FIRST_COL`` (1-based, default
  1) and ``Polynomial_Look_Angles`` ``XLOS_0..XLOS_3``, ``YLOS_0..YLOS_3`` (radians; missing
  terms are zero), found directly there or in ``Band_Calibration`` (first band).  With
  c = col + 1 - FIRST_COL (DIMAP counts columns from 1):

      psi_x(c) = sum_k XLOS_k c^k,   psi_y(c) = sum_k YLOS_k c^k,
      look vector in the body frame = (tan psi_y, -tan psi_x, 1).

- ``Raster_Data/Raster_Dimensions/NROWS, NCOLS`` for the image size.

The line-sensor model (:class:`pushbroom.linesensor.LineSensorModel`) looks along the body
frame's look vectors (:class:`~pushbroom.linesensor.LookAngles`) with the ephemeris (Lagrange of
degree 7) and the attitude (degree 3) of :class:`~pushbroom.linesensor.OrbitTrajectory`, and
applies velocity aberration and atmospheric refraction.

``Instrument_Biases`` (YAW, PITCH, ROLL) other than zero are refused: their rotation convention
is not given by the structure alone, and a guessed convention would misplace the image by
kilometres without any warning.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from frame.errors import InputError, ProjectFormatError

from ..linesensor.body import EARTH
from ..linesensor.corrections import Corrections
from ..linesensor.datation import LineDatation
from ..linesensor.lines_of_sight import LookAngles
from ..linesensor.model import LineSensorModel
from ..linesensor.trajectories import OrbitTrajectory
from .worldview import DEFAULT_CORRECTIONS, parse_utc, seconds_between
from .xml_file import parse_xml

__all__ = ["DimapMetadata", "read_dimap"]


@dataclass
class DimapMetadata:
    """The rigorous-model content of a DIMAP file; times are seconds from ``epoch``."""

    n_rows: int
    n_cols: int
    epoch: np.datetime64
    first_line_time_s: float
    line_period_s: float
    trajectory: OrbitTrajectory
    look: LookAngles
    path: Path

    def sensor(self, corrections: Corrections = DEFAULT_CORRECTIONS) -> LineSensorModel:
        """The rigorous line-sensor model."""
        datation = LineDatation.constant_rate(self.first_line_time_s, self.line_period_s, self.n_rows)
        return LineSensorModel(datation, self.look, self.trajectory, body=EARTH, corrections=corrections)


def _find(element, path, file_path, where):
    found = element.find(path)
    if found is None:
        raise ProjectFormatError(f"missing element <{where}/{path}>", path=file_path,
                                 column=f"{where}/{path}")
    return found


def _number(element, tag, file_path, where, default=None):
    found = element.find(tag)
    if found is None:
        if default is not None:
            return default
        raise ProjectFormatError(f"missing element <{where}/{tag}>", path=file_path,
                                 column=f"{where}/{tag}")
    try:
        return float(found.text)
    except (TypeError, ValueError):
        raise ProjectFormatError(f"expected a number, found {found.text!r}", path=file_path,
                                 column=f"{where}/{tag}") from None


def _vector(element, tag, file_path, where):
    text = _find(element, tag, file_path, where).text or ""
    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        values = []
    if len(values) != 3:
        raise ProjectFormatError(f"expected three numbers, found {text!r}", path=file_path,
                                 column=f"{where}/{tag}")
    return values


def read_dimap(path) -> DimapMetadata:
    """Read the rigorous model of a Pleiades / SPOT 6-7 DIMAP v2 file.

    Raises
    ------
    ProjectFormatError
        Naming the file and the element when something is missing or malformed (an RPC-only
        file has no ``Refined_Model`` and is refused with that message).
    """
    path = Path(path)
    root = parse_xml(path)
    model = root.find(".//Geometric_Data/Refined_Model")
    if model is None:
        raise ProjectFormatError(
            "no rigorous model: expected <Geometric_Data/Refined_Model> (an RPC_*.XML file holds "
            "the RPC only; give the DIM_*.XML file)", path=path,
            column="Geometric_Data/Refined_Model")
    where = "Refined_Model"
    dims = root.find(".//Raster_Data/Raster_Dimensions")
    if dims is None:
        raise ProjectFormatError("missing element <Raster_Data/Raster_Dimensions>", path=path,
                                 column="Raster_Data/Raster_Dimensions")
    n_rows = int(_number(dims, "NROWS", path, "Raster_Dimensions"))
    n_cols = int(_number(dims, "NCOLS", path, "Raster_Dimensions"))

    time = _find(model, "Time", path, where)
    start = parse_utc(_find(time, "Time_Range/START", path, f"{where}/Time").text, path=path,
                      tag="Time_Range/START")
    stamp = _find(time, "Time_Stamp", path, f"{where}/Time")
    period_s = _number(stamp, "LINE_PERIOD", path, f"{where}/Time/Time_Stamp") * 1e-3
    if not period_s > 0:
        raise ProjectFormatError(f"expected a positive line period, found {period_s * 1e3} ms",
                                 path=path, column="Time_Stamp/LINE_PERIOD")
    epoch = start
    first_line_time = 0.0
    if stamp.find("REFERENCE_TIME") is not None and stamp.find("REFERENCE_LINE") is not None:
        reference = parse_utc(stamp.find("REFERENCE_TIME").text, path=path,
                              tag="Time_Stamp/REFERENCE_TIME")
        reference_line = _number(stamp, "REFERENCE_LINE", path, f"{where}/Time/Time_Stamp")
        first_line_time = seconds_between(reference, epoch) + (1.0 - reference_line) * period_s

    points = _find(model, "Ephemeris/Point_List", path, where).findall("Point")
    if len(points) < 2:
        raise ProjectFormatError(f"expected at least 2 <Point> in the ephemeris, found "
                                 f"{len(points)}", path=path, column="Ephemeris/Point_List")
    w = f"{where}/Ephemeris/Point_List/Point"
    eph_t = [seconds_between(parse_utc(_find(p, "TIME", path, w).text, path=path, tag="TIME"),
                             epoch) for p in points]
    positions = [_vector(p, "LOCATION_XYZ", path, w) for p in points]

    quats = _find(model, "Attitudes/Quaternion_List", path, where).findall("Quaternion")
    if len(quats) < 2:
        raise ProjectFormatError(f"expected at least 2 <Quaternion>, found {len(quats)}",
                                 path=path, column="Attitudes/Quaternion_List")
    w = f"{where}/Attitudes/Quaternion_List/Quaternion"
    att_t = [seconds_between(parse_utc(_find(q, "TIME", path, w).text, path=path, tag="TIME"),
                             epoch) for q in quats]
    # DIMAP: Q0 is the scalar part; the tables here keep the scalar last.
    att_q = [[_number(q, f"Q{i}", path, w) for i in (1, 2, 3, 0)] for q in quats]
    try:
        trajectory = OrbitTrajectory(eph_t, positions, att_t, att_q, position_degree=min(7, len(eph_t) - 1),
                                     attitude_degree=min(3, len(att_t) - 1))
    except InputError as exc:
        raise ProjectFormatError(str(exc), path=path, column="Refined_Model/Ephemeris") from None

    calibration = _find(model, "Geometric_Calibration/Instrument_Calibration", path, where)
    looks = calibration.find("Polynomial_Look_Angles")
    if looks is None:
        looks = calibration.find(".//Band_Calibration/Polynomial_Look_Angles")
    if looks is None:
        raise ProjectFormatError("missing element <Instrument_Calibration/"
                                 "Polynomial_Look_Angles>", path=path,
                                 column="Instrument_Calibration/Polynomial_Look_Angles")
    w = "Polynomial_Look_Angles"
    xlos = tuple(_number(looks, f"XLOS_{k}", path, w, default=0.0) for k in range(4))
    ylos = tuple(_number(looks, f"YLOS_{k}", path, w, default=0.0) for k in range(4))
    if xlos[1] == 0.0:
        raise ProjectFormatError("expected XLOS_1 != 0 (look angle varying along the line)",
                                 path=path, column="Polynomial_Look_Angles/XLOS_1")
    swath = calibration.find("Swath_Range")
    first_col = 1.0 if swath is None else _number(swath, "FIRST_COL", path, "Swath_Range",
                                                  default=1.0)
    biases = model.find("Geometric_Calibration/Instrument/Instrument_Biases")
    if biases is not None:
        values = {t: _number(biases, t, path, "Instrument_Biases", default=0.0)
                  for t in ("YAW", "PITCH", "ROLL")}
        if any(v != 0.0 for v in values.values()):
            raise ProjectFormatError(
                f"non-zero instrument biases {values} are not supported (their rotation "
                "convention is not defined by the file)", path=path,
                column="Instrument/Instrument_Biases")
    return DimapMetadata(n_rows=n_rows, n_cols=n_cols, epoch=epoch,
                         first_line_time_s=first_line_time, line_period_s=period_s, trajectory=trajectory,
                         look=LookAngles(n_cols, xlos, ylos, first_col), path=path)
