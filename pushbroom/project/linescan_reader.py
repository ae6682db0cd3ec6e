"""The pushbroom part of a project folder (docs/project-format.md): ``[[sensors]]`` of type
``"linescan"``, ``[trajectory]``, ``strips.csv``, ``trajectory.csv``, and image points of line images.

A plugin of :func:`pushbroom.project.read_project` (used when a project has line sensors):
the keys and columns are read through the declarations of :mod:`.schema` (every refusal a
:class:`~frame.errors.ProjectFormatError` naming the file, the line and the column or key);
what needs context is checked here (a sensor and line of ``strips.csv`` that ``project.toml``
defines, times that increase, an image point on its line image and within its trajectory).

Keys of ``[[sensors]]``: ``id``, ``type = "linescan"``, ``focal_length`` (mm), ``pixel_size``
(mm), ``detectors``, ``line_period`` (s), optional ``principal_point`` (mm), and
``[[sensors.lines]]`` with ``id``, ``x`` (mm), optional ``y_offset`` (mm).  Self-calibration
(docs/linescan.md): ``calibration`` (bool), ``free``, ``focal_length_sigma`` (mm) and
``[sensors.calibration_sigma]`` per sensor; ``free``, ``[sensors.lines.calibration_values]`` and
``[sensors.lines.calibration_sigma]`` per line (file units: mm, ppm for scale, deg for rotation).

Keys of ``[trajectory]``: ``model``, ``degree``, ``position_degree``, ``attitude_degree``,
``boresight``, ``fix_interval`` (s), ``interpolation_order``, and for orientation fixes
``fix_position_sigma`` (m), ``fix_attitude_sigma`` (deg), ``smoothness_position_sigma`` (m),
``smoothness_attitude_sigma`` (deg).

Any ``crs`` pyproj accepts: the block is moved into the ENU frame at its centre
(:mod:`pushbroom.geodesy.linescan_frame`); ``trajectory.csv`` may give ``roll,pitch,heading``
instead of ``omega,phi,kappa`` (:mod:`.navigation`).

``strips.csv`` may carry an optional ``rows`` column (rows of each line image); the optional
``line_times.csv`` (``image,row,time``) gives the row times of images whose line period is not
constant (linear between the listed rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.block import ImageObservationTable
from frame.errors import InputError, ProjectFormatError

from ..linescan.block import LineImageTable, TrajectorySettings
from ..linescan.calibration import LINE_PARAMETERS, LineCalibration, file_units_factor
from ..linescan.sensor import CcdLine, LineSensor, LineTimeTable, row_to_time
from ..linescan.trajectory import Strip
from .navigation import read_attitudes
from .parts import ImagePart
from .schema import LINE, LINE_TIMES, LINESCAN_SENSOR, PROJECT, STRIPS, TRAJECTORY_CSV, coordinate_cells

__all__ = ["LinescanPart", "read_linescan_part"]


@dataclass
class LinescanPart(ImagePart):
    """The line sensors, trajectory settings, line images and strips of a project."""

    sensors: dict
    trajectory: TrajectorySettings
    images: LineImageTable
    strips: list
    lines: np.ndarray  # line of each image in strips.csv
    file: str = STRIPS.file

    def observations(self, points, rows: np.ndarray) -> ImageObservationTable:
        """The image points ``rows`` of ``points`` (all of line images): col on the detectors, row
        inside the image (``rows`` of strips.csv) and recorded within the strip's trajectory."""
        images, sensors = self.images, self.sensors
        index = points.index_in(images.ids, rows)
        size = np.column_stack([[sensors[str(s)].detectors for s in images.sensor_ids],
                                np.where(images.rows > 0, images.rows, np.nan)]).reshape(-1, 2)[index]
        points.check_inside(rows, size, lambda k: f"line image {str(images.ids[index[k]])!r}")
        row = points.col_row[rows, 1]
        t = np.empty(len(row))
        for k in np.unique(index):  # loop over images (few), vectorised inside
            sel = index == k
            t[sel] = row_to_time(sensors[str(images.sensor_ids[k])], images.timing(k), row[sel])
        strip_of = {s.id: s for s in self.strips}
        span = np.array([strip_of[str(s)].time_span for s in images.strip_ids]).reshape(-1, 2)[index]
        outside = np.flatnonzero((t < span[:, 0]) | (t > span[:, 1]))
        if outside.size:
            k = outside[0]
            raise points.error(f"expected a row recorded within the trajectory samples of strip "
                               f"{str(images.strip_ids[index[k]])!r} ({span[k, 0]!r} .. {span[k, 1]!r} s), found row "
                               f"{points.table.cell('row', rows[k])} at t = {t[k]!r} s", rows[k], "row")
        return points.take(rows)


def read_linescan_part(context) -> LinescanPart:
    """The line sensors of ``[[sensors]]``, ``[trajectory]``, strips.csv, line_times.csv, trajectory.csv."""
    if context.object_space == "map_projection":
        raise context.at.key("adjustment").key("object_space").error(
            'expected object_space = "cartesian" for a pushbroom project: the line-sensor model has no earth-'
            'curvature or refraction corrections, and trajectories in a map CRS are converted to the ENU frame '
            'rigorously; found "map_projection"')
    sensors = _read_sensors(context.sensor_entries("linescan", '"linescan"', STRIPS.file))
    trajectory = _read_trajectory_settings(context.config, context.at)
    images, lines = _read_strips(context.folder, sensors)
    if (context.folder / LINE_TIMES.file).exists():
        images.time_tables = _read_line_times(context.folder, images)
    strips = _read_trajectory(context, images, trajectory.interpolation_degree)
    return LinescanPart(sensors, trajectory, images, strips, lines)


def _read_sensors(entries: list) -> dict:
    """``[[sensors]]`` tables of type "linescan" (``entries``: (key path, table) pairs)."""
    result = {}
    for where, table in entries:
        values = LINESCAN_SENSOR.read(table, where)
        calibrate = values["calibration"]
        if not calibrate:
            _refuse_without_calibration(table, ("free", "focal_length_sigma", "calibration_sigma"), where)
        sensor_free, sensor_sigma = values["free"], values["calibration_sigma"]
        focal_sigma = np.nan if ("focal_length" in sensor_free or "calibration" in sensor_free) else 0.0
        if values["focal_length_sigma"] is not None:
            focal_sigma = values["focal_length_sigma"]
        lines = {}
        for k, line_table in enumerate(values["lines"]):
            lp = where.key("lines").index(k)
            line = LINE.read(line_table, lp)
            if not calibrate:
                _refuse_without_calibration(line_table, ("free", "calibration_sigma"), lp)
            # Sensor level first (free, then its sigma table), then the line's own (free, then sigma).
            sigma = [np.nan if (n in sensor_free or "calibration" in sensor_free) else 0.0 for n in LINE_PARAMETERS]
            sigma = [sensor_sigma.get(n, v) for n, v in zip(LINE_PARAMETERS, sigma)]
            sigma = [np.nan if (n in line["free"] or "calibration" in line["free"]) else v
                     for n, v in zip(LINE_PARAMETERS, sigma)]
            sigma = [line["calibration_sigma"].get(n, v) for n, v in zip(LINE_PARAMETERS, sigma)]
            si_sigma = tuple(np.asarray(sigma) / file_units_factor())
            if line["id"] in lines:
                raise lp.key("id").error(f"expected each line id once per sensor, found {line['id']!r} again")
            lines[line["id"]] = CcdLine(line["id"], line["x"], line["y_offset"],
                                        LineCalibration.from_file_units(line["calibration_values"]), si_sigma)
        result[values["id"]] = LineSensor(values["id"], values["focal_length"], values["pixel_size"],
                                          values["detectors"], values["line_period"], lines,
                                          tuple(values["principal_point"]), self_calibration=calibrate,
                                          focal_length_sigma_mm=focal_sigma)
    return result


def _refuse_without_calibration(table: dict, keys, at) -> None:
    for key in keys:
        if key in table:
            raise at.key(key).error(f"expected calibration = true in the sensor to estimate its calibration, found "
                                    f"{key!r} without it")


def _read_trajectory_settings(config: dict, at) -> TrajectorySettings:
    """``[trajectory]``: an absent key keeps the default of :class:`TrajectorySettings`; angle sigmas deg -> rad."""
    values = {k: v for k, v in PROJECT.get(config, "trajectory", at).items() if v is not None}
    for key in ("fix_attitude_sigma", "smoothness_attitude_sigma"):
        if key in values:
            values[key + "_rad"] = float(np.radians(values.pop(key)))
    if "interpolation_order" in values:  # the file's name of the Lagrange degree
        values["interpolation_degree"] = values.pop("interpolation_order")
    return TrajectorySettings(**values)


def _read_strips(folder, sensors: dict):
    """strips.csv: the line images (a LineImageTable) and the line of each in the file."""
    table = STRIPS.read(folder)
    if len(table) == 0:
        raise table.error("expected at least one pushbroom image, found none")
    table.check_unique("image", what="image id")
    sensor_ids, line_ids, strip_ids = (STRIPS.values(table, c) for c in ("sensor", "line", "strip"))
    for row in range(len(table)):  # one row per line image: few
        sensor = sensors.get(str(sensor_ids[row]))
        if sensor is None:
            raise table.error(f"expected a sensor id of project.toml ({', '.join(map(repr, sensors))}), found "
                              f"{str(sensor_ids[row])!r}", row, "sensor")
        if str(line_ids[row]) not in sensor.lines:
            raise table.error(f"expected a line of sensor {sensor.id!r} ({', '.join(map(repr, sensor.lines))}), "
                              f"found {str(line_ids[row])!r}", row, "line")
    for strip in np.unique(strip_ids):
        rows = np.flatnonzero(strip_ids == strip)
        other = rows[sensor_ids[rows] != sensor_ids[rows[0]]]
        if other.size:
            raise table.error(f"expected one sensor per strip: strip {str(strip)!r} has sensor "
                              f"{str(sensor_ids[rows[0]])!r} above, found {str(sensor_ids[other[0]])!r}", other[0], "sensor")
    rows = STRIPS.values(table, "rows") if table.has("rows") else None
    images = LineImageTable(STRIPS.values(table, "image"), strip_ids, sensor_ids, line_ids,
                            STRIPS.values(table, "time0"), rows)
    return images, table.line_numbers


def _read_line_times(folder, images: LineImageTable) -> dict:
    """Optional ``line_times.csv`` (``image,row,time``): row times of images without a constant period."""
    table = LINE_TIMES.read(folder)
    image_ids = LINE_TIMES.values(table, "image")
    unknown = np.flatnonzero(~np.isin(image_ids, images.ids))
    if unknown.size:
        raise table.error(f"expected an image id of strips.csv, found {str(image_ids[unknown[0]])!r}", unknown[0], "image")
    rows = LINE_TIMES.values(table, "row")
    times = LINE_TIMES.values(table, "time")
    out = {}
    for image in dict.fromkeys(image_ids.tolist()):
        sel = np.flatnonzero(image_ids == image)
        if len(sel) < 2:
            raise table.error(f"expected at least 2 rows of image {image!r}, found 1", sel[0], "row")
        for name, values in (("row", rows), ("time", times)):
            bad = np.flatnonzero(np.diff(values[sel]) <= 0)
            if bad.size:
                raise table.error(f"expected the {name}s of image {image!r} to increase strictly, found "
                                  f"{table.cell(name, sel[bad[0] + 1])} after {table.cell(name, sel[bad[0]])}",
                                  sel[bad[0] + 1], name)
        timing = LineTimeTable(rows[sel], times[sel])
        k = int(np.flatnonzero(images.ids == image)[0])
        if abs(float(timing.time(0.0)) - images.time0_s[k]) > 1e-6:
            raise table.error(f"expected the time of row 0 of image {image!r} to be its time0 of strips.csv "
                              f"({images.time0_s[k]!r} s), found {float(timing.time(0.0))!r} s", sel[0], "time")
        out[image] = timing
    return out


def _read_trajectory(context, images: LineImageTable, degree: int) -> list:
    """trajectory.csv; attitudes as omega,phi,kappa or roll,pitch,heading (:mod:`.navigation`)."""
    table = TRAJECTORY_CSV.read(context.folder)
    angle_names = TRAJECTORY_CSV.alternative(table)[:3]
    path = table.path
    strip_ids = TRAJECTORY_CSV.values(table, "strip")
    known = set(images.strip_ids.tolist())
    unknown = np.flatnonzero(~np.isin(strip_ids, list(known)))
    if unknown.size:
        raise table.error(f"expected a strip of strips.csv ({', '.join(map(repr, sorted(known)))}), found "
                          f"{str(strip_ids[unknown[0]])!r}", unknown[0], "strip")
    times = TRAJECTORY_CSV.values(table, "time")
    cells = coordinate_cells(context.parsed_crs)
    position = np.column_stack([TRAJECTORY_CSV.values(table, c, cell) for c, cell in zip("xyz", cells)]).reshape(-1, 3)
    sigma = np.zeros((len(table), 6))
    sigma[:, :3] = np.column_stack([TRAJECTORY_CSV.values(table, f"sigma_{c}") for c in "xyz"]).reshape(-1, 3)
    opk_rad, sigma[:, 3:] = read_attitudes(table, TRAJECTORY_CSV, angle_names, crs=context.crs, positions=position,
                                           ids=strip_ids, mounting=context.mounting, folder=context.folder)
    strips = []
    for strip_id in dict.fromkeys(images.strip_ids.tolist()):
        rows = np.flatnonzero(strip_ids == strip_id)
        needed = max(degree + 1, 2)
        if len(rows) < needed:
            raise ProjectFormatError(f"expected at least {needed} samples of strip {strip_id!r} (Lagrange degree "
                                     f"{degree}: interpolation_order), found {len(rows)}", path=path)
        not_increasing = np.flatnonzero(np.diff(times[rows]) <= 0)
        if not_increasing.size:
            row = rows[not_increasing[0] + 1]
            raise table.error(f"expected the times of strip {strip_id!r} to increase strictly, found "
                              f"{table.cell('time', row)} after {times[rows[not_increasing[0]]]!r}", row, "time")
        sel = images.strip_ids == strip_id
        line_images = {str(i): (str(line), float(t0), int(r) if r > 0 else None)
                       for i, line, t0, r in zip(images.ids[sel], images.line_ids[sel], images.time0_s[sel],
                                                  images.rows[sel])}
        sensor = str(images.sensor_ids[sel][0])
        try:
            strips.append(Strip(strip_id, sensor, times[rows], position[rows], opk_rad[rows], sigma[rows],
                                line_images, degree))
        except InputError as exc:
            raise ProjectFormatError(f"strip {strip_id!r}: {exc}", path=path) from None
    return strips
