"""One CCD-line image of a pushbroom strip (:mod:`pushbroom.linescan`) through the sensor interface.

Row r is recorded at t(r) (time0 + r * line_period, or the image's table of row times), when the
perspective centre is X_c(t) and the object-to-image rotation M(t) (any trajectory with
``pose(t)`` and ``time_span``: GNSS/IMU samples, an adjusted model's strip view).  The image is
the line-sensor model of :func:`pushbroom.linescan.line_image_model` in the strip's frame;
``project``, ``line_of_sight`` and ``localize`` (planes Z = h) are that model's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from frame.errors import InputError

from ...linescan.image_model import line_image_model
from ...linescan.sensor import LineSensor
from ..crs_transforms import as_crs
from .line_sensor import LineSensorAdapter

__all__ = ["LineScanSensor"]


class LineScanSensor(LineSensorAdapter):
    """A line image of a strip: sensor + CCD line + timing + trajectory.

    Parameters
    ----------
    sensor : pushbroom.linescan.LineSensor
    line_id : str
        CCD line of the image.
    timing : float or LineDatation
        time0 (s) of row 0, or the image's datation.
    trajectory : object
        ``pose(t) -> (positions (n, 3) m, rotations M (n, 3, 3))`` and ``time_span``.
    rows : int
        Number of rows of the image (its height in pixels).
    crs : pyproj.CRS, str or None
        Ground CRS of the trajectory and the points (``None``/``"local"``: a local Cartesian
        frame); a projected CRS is used as a mapping frame with heights as Z.
    """

    def __init__(self, sensor: LineSensor, line_id: str, timing, trajectory, rows: int, crs=None):
        if not isinstance(sensor, LineSensor):
            raise InputError(f"LineScanSensor: argument 'sensor' must be a LineSensor, found {type(sensor).__name__}")
        if not (hasattr(trajectory, "pose") and hasattr(trajectory, "time_span")):
            raise InputError("LineScanSensor: argument 'trajectory' must have pose(t) and time_span, "
                             f"found {type(trajectory).__name__}")
        if isinstance(rows, bool) or int(rows) != rows or rows < 1:
            raise InputError(f"LineScanSensor: argument 'rows' must be a positive integer, found {rows!r}")
        self.sensor, self.line_id, self.timing, self.trajectory = sensor, str(line_id), timing, trajectory
        crs = as_crs(crs, "crs")
        super().__init__(line_image_model(sensor, line_id, timing, trajectory, int(rows)), crs, crs)


class BoresightTrajectory:
    """A trajectory with a boresight rotation dM on the left: M(t) = dM M_base(t) (docs/project-format.md)."""

    def __init__(self, base, boresight_rotation):
        self.base = base
        self.dm = np.asarray(boresight_rotation, dtype=float)
        if self.dm.shape != (3, 3):
            raise InputError(f"BoresightTrajectory: expected a 3x3 rotation, found shape {self.dm.shape}")

    @property
    def time_span(self):
        return self.base.time_span

    def pose(self, t):
        position, rotation = self.base.pose(t)
        return position, self.dm @ rotation


def read_trajectory_samples(path, strip=None, degree=3, frame=None):
    """A :class:`~pushbroom.linescan.SampledTrajectory` from a trajectory CSV (docs/project-format.md).

    Columns ``time,x,y,z,omega,phi,kappa`` (s, m, degrees; optional ``strip`` and sigma columns,
    ignored here): the input ``trajectory.csv`` of a project or the adjusted one that
    ``pushbroom adjust`` writes to ``out/trajectory.csv`` (camera attitude, boresight applied).
    With ``frame`` (a :class:`~pushbroom.geodesy.crs.ComputationFrame`), the rows are in its
    CRS (positions, attitude relative to the map's axes at each sample, as the writer gives
    them) and are converted into the frame sample by sample.

    Parameters
    ----------
    path : str or Path
    strip : str, optional
        Keep the rows of this strip (needs the ``strip`` column).
    degree : int
        Degree of the Lagrange interpolation (the model file's ``interpolation_order``).

    Raises
    ------
    ProjectFormatError
        Naming the file, line and column (missing strip, times not increasing, too few samples).
    """
    from frame.errors import ProjectFormatError

    from ...linescan.interpolation import SampledTrajectory
    from ...project.schema import EO_COLUMNS, TRAJECTORY_SAMPLES

    table = TRAJECTORY_SAMPLES.read(path)
    rows = np.arange(len(table))
    if strip is not None:
        if not table.has("strip"):
            raise ProjectFormatError(f"expected a 'strip' column to select strip {strip!r}", path=path, column="strip")
        rows = np.flatnonzero(table.text("strip") == str(strip))
        if rows.size == 0:
            raise ProjectFormatError(f"strip {strip!r} has no samples in this file", path=path, column="strip")
    times = TRAJECTORY_SAMPLES.values(table, "time")[rows]
    bad = np.flatnonzero(np.diff(times) <= 0)
    if bad.size:
        raise table.error(f"expected the sample times to increase strictly, found {times[bad[0] + 1]!r} after "
                          f"{times[bad[0]]!r}", rows[bad[0] + 1], "time")
    if len(rows) < degree + 1:
        raise ProjectFormatError(f"expected at least {degree + 1} samples (Lagrange degree {degree}), found {len(rows)}",
                                 path=path)
    eo = np.column_stack([TRAJECTORY_SAMPLES.values(table, c)[rows] for c in EO_COLUMNS])
    position, opk = eo[:, :3], np.radians(eo[:, 3:])
    if frame is not None:
        from ...geodesy.attitude import enu_opk_from_map_opk

        position, opk = frame.to_frame(eo[:, :3]), enu_opk_from_map_opk(frame, eo[:, :3], opk)
    return SampledTrajectory.from_opk(times, position, opk, degree)


def in_computation_frame(block):
    """The block's ComputationFrame when its EO lives in one (a CRS project), else None."""
    frame = getattr(block, "computation_frame", None)
    return frame if frame is not None and getattr(frame, "crs", None) is not None else None


def strip_image_from_project(folder, image_id: str, eo: str = "auto", rows=None, block=None):
    """The :class:`LineScanSensor` of a line image of a pushbroom project folder.

    The sensor and CCD line from ``project.toml``, the timing from ``strips.csv`` (and
    ``line_times.csv``); the trajectory from the adjusted ``out/trajectory.csv`` (the EO that
    ``pushbroom adjust`` computed at the sample times, camera attitude with the boresight
    applied) when it exists, else from the input GNSS/IMU samples of ``trajectory.csv``; both
    interpolated with the project's Lagrange degree; with the adjusted trajectory also the
    adjusted focal length and line calibration of ``out/cameras.toml`` (self-calibration).  A project in a CRS is oriented in its ENU
    computation frame: the adjusted samples (written in the CRS) are converted back into it and
    the sensor is an :class:`~.computation_frame.InFrameSensor` (geographic ground, geocentric rays).

    Parameters
    ----------
    folder : str or Path
    image_id : str
        An image id of ``strips.csv``.
    eo : {"auto", "adjusted", "input"}
    rows : int, optional
        Image height, needed when ``strips.csv`` has no ``rows`` for the image.
    block : LinescanBlock, optional
        The project as :func:`pushbroom.project.read_project` read it (read here when not given).

    Returns
    -------
    sensor : LineScanSensor
    source : str
        The trajectory file used.
    """
    from ...linescan.block import LinescanBlock
    from ...project import read_project

    folder = Path(folder)
    if eo not in ("auto", "adjusted", "input"):
        raise InputError(f"--eo: expected auto, adjusted or input, found {eo!r}")
    block = read_project(folder) if block is None else block
    if not isinstance(block, LinescanBlock):
        raise InputError(f"{folder}: not a pushbroom project (no [[sensors]] / strips.csv)")
    ids = [str(v) for v in block.images.ids]
    if image_id not in ids:
        raise InputError(f"--image: expected an image id of {folder / 'strips.csv'} or images.csv, found {image_id!r} "
                         f"(the strips have {', '.join(map(repr, ids[:5]))}{', ...' if len(ids) > 5 else ''})")
    k = ids.index(image_id)
    strip_id = str(block.images.strip_ids[k])
    strip = next(s for s in block.strips if s.id == strip_id)
    known_rows = int(block.images.rows[k])
    if known_rows < 1:
        if rows is None:
            raise InputError(f"image {image_id!r}: strips.csv gives no 'rows'; the image height is needed")
        known_rows = int(rows)
    adjusted = folder / "out" / "trajectory.csv"
    if eo == "adjusted" and not adjusted.exists():
        raise InputError(f"--eo adjusted: {adjusted} does not exist; run `pushbroom adjust {folder}` first")
    frame = in_computation_frame(block)
    if eo != "input" and adjusted.exists():
        trajectory = read_trajectory_samples(adjusted, strip=strip_id, degree=strip.samples.degree, frame=frame)
        used = str(adjusted)
    else:
        trajectory, used = strip.samples, str(folder / "trajectory.csv")
    sensor = block.sensors[str(block.images.sensor_ids[k])]
    cameras = folder / "out" / "cameras.toml"
    if eo != "input" and adjusted.exists() and cameras.exists():
        sensor = adjusted_line_sensor(cameras, sensor, str(block.images.line_ids[k]))
    line = LineScanSensor(sensor, str(block.images.line_ids[k]), block.images.timing(k), trajectory, known_rows,
                          crs=None if frame is not None else block.crs)
    if frame is not None:
        # a CRS project: the EO is in its ENU computation frame (pushbroom.geodesy)
        from .computation_frame import InFrameSensor

        return InFrameSensor(line, frame), used
    return line, used


def adjusted_line_sensor(path, sensor: LineSensor, line_id: str) -> LineSensor:
    """``sensor`` with the focal length and the line's calibration that ``pushbroom adjust`` wrote
    to ``out/cameras.toml`` (self-calibration; unchanged values otherwise).  The boresight listed
    there is already part of the adjusted attitude of ``out/trajectory.csv``, so it is not read.
    """
    from frame.errors import ProjectFormatError

    from ...linescan.calibration import LineCalibration
    from ...project.toml_file import load_toml

    config = load_toml(path)
    entry = next((t for t in config.get("sensors", []) if isinstance(t, dict) and t.get("id") == sensor.id), None)
    if entry is None:
        return sensor
    line = next((t for t in entry.get("lines", []) if isinstance(t, dict) and t.get("id") == line_id), {})
    values = line.get("calibration_values")
    try:
        calibration = {line_id: LineCalibration.from_file_units(values)} if isinstance(values, dict) else {}
        return sensor.with_calibration(float(entry.get("focal_length", sensor.focal_length_mm)), calibration)
    except (InputError, TypeError, ValueError) as exc:
        raise ProjectFormatError(f"sensor {sensor.id!r}: {exc}", path=path, column="sensors") from None
