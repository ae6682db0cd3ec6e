"""What the readers of the kinds of images share (:mod:`.reader` and its plugins).

:class:`ProjectContext` is what every plugin gets; :class:`ImagePart` is the base of what it
returns (the images of one file: ids and their lines); :class:`ImagePoints` holds the rows of
``image_points.csv`` before they go to the part that holds their image, which checks them inside
it with :meth:`ImagePoints.check_inside`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from frame.block import ImageObservationTable
from frame.errors import ProjectFormatError

from .csv_table import CsvTable
from .navigation import NavigationMounting
from .validation import KeyPath

__all__ = ["ProjectContext", "ImagePart", "ImagePoints"]


@dataclass(frozen=True)
class ProjectContext:
    """What every part reader gets: the folder, the parsed ``project.toml`` and the block-wide settings.

    ``sensors`` holds the ``[[sensors]]`` tables by plugin (``"linescan"``, ``"satellite"``) as
    (key path, table) pairs, their ``id`` and ``type`` already checked and the ids unique.
    """

    folder: Path
    config: dict
    at: KeyPath
    crs: str
    parsed_crs: object
    object_space: str
    mounting: NavigationMounting
    sensors: dict

    def sensor_entries(self, plugin: str, types: str, used_by: str) -> list:
        """The (key path, table) pairs of the plugin's sensors; none is refused (the project has
        a file, ``used_by``, that names such sensors)."""
        entries = self.sensors.get(plugin, [])
        if not entries:
            raise self.at.key("sensors").error(
                f"missing required key 'sensors': expected at least one [[sensors]] table with type = {types} "
                f"(the sensors that {used_by} names)")
        return entries


@dataclass
class ImagePart:
    """The images of one file of a project (``images.csv``, ``strips.csv``, ``satellite_images.csv``).

    Subclasses hold ``images`` (a table with ``ids``) and ``lines`` (the line of each image in the
    file), and check their image points in ``observations(points, rows)``.
    """

    @property
    def image_ids(self) -> np.ndarray:
        return self.images.ids


@dataclass(frozen=True)
class ImagePoints:
    """The rows of ``image_points.csv`` before they go to the parts that hold their images."""

    table: CsvTable
    point_ids: np.ndarray
    image_ids: np.ndarray
    col_row: np.ndarray
    sigma_px: np.ndarray

    def error(self, message: str, row: int, column: str) -> ProjectFormatError:
        return self.table.error(message, row, column)

    def index_in(self, ids: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Position in ``ids`` (unique) of the image of each of ``rows`` (all of them in ``ids``)."""
        order = np.argsort(ids)
        return order[np.searchsorted(ids[order], self.image_ids[rows])]

    def check_inside(self, rows: np.ndarray, size: np.ndarray, label) -> None:
        """Refuse a point of ``rows`` outside its image: -0.5 <= col <= size[:, 0] - 0.5, the same
        for row with size[:, 1]; a ``nan`` size leaves that upper bound unchecked.  ``label(k)``
        names the image of the k-th of ``rows`` in the message."""
        col_row = self.col_row[rows]
        outside = (col_row < -0.5) | (col_row > size - 0.5)
        bad = np.flatnonzero(outside.any(axis=1))
        if bad.size:
            k = int(bad[0])
            axis = 0 if outside[k, 0] else 1
            name, upper = ("col", "row")[axis], size[k, axis] - 0.5
            limit = f" <= {upper:g}" if np.isfinite(upper) else ""
            raise self.error(f"expected {name} inside the {label(k)} (-0.5 <= {name}{limit}), found "
                             f"{self.table.cell(name, rows[k])!r}", rows[k], name)

    def take(self, rows: np.ndarray) -> ImageObservationTable:
        """The observations ``rows`` (increasing indices); all of them without a copy."""
        if len(rows) == len(self.point_ids):  # increasing and unique: every row in file order
            return ImageObservationTable(self.point_ids, self.image_ids, self.col_row.reshape(-1, 2), self.sigma_px)
        return ImageObservationTable(self.point_ids[rows], self.image_ids[rows], self.col_row[rows].reshape(-1, 2),
                                     self.sigma_px[rows])
