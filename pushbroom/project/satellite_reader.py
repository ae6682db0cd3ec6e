"""The satellite part of a project (docs/project-format.md, "Satellite and RPC blocks").

A plugin of :func:`pushbroom.project.read_project`: ``[[sensors]]`` of type ``"rpc"`` (an image's
RPC00B, corrected in image space) or ``"satellite"`` (the rigorous model of vendor metadata or a
CSM ISD, corrected in orbit), and ``satellite_images.csv`` (``image,sensor,model``).  Each image's
model is loaded here, at the door, so that a bad model file is refused naming it: an RPC through
:func:`pushbroom.rpc.read_rpc` (any format it reads), rigorous metadata through
:func:`pushbroom.satellite.read_satellite_metadata`.  A satellite model maps geodetic
coordinates, so the project needs a real ``crs``; the ground points stay in the block's ENU
computation frame like those of every CRS project.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.block import ImageObservationTable

from ..satellite.block import SatelliteImages, SatelliteImageTable, SatelliteSensorSpec
from .parts import ImagePart
from .schema import RPC_SENSOR, SATELLITE_IMAGES, SATELLITE_SENSOR

__all__ = ["SatellitePart", "read_satellite_part"]

_SENSOR_TABLES = {"rpc": RPC_SENSOR, "satellite": SATELLITE_SENSOR}
#: The switches of a satellite sensor's physical corrections (None: the model file's own).
PHYSICAL_CORRECTIONS = ("aberration", "light_time", "refraction")


@dataclass
class SatellitePart(ImagePart):
    """The satellite sensors and images of a project; :meth:`block_part` adds their image points."""

    sensors: dict
    images: SatelliteImageTable
    lines: np.ndarray  # line of each image in satellite_images.csv
    file: str = SATELLITE_IMAGES.file

    def image_sizes(self) -> np.ndarray:
        """(n, 2) columns and rows of each image; ``nan`` where the model states no size (an RPC
        without it)."""
        sizes = np.full((len(self.images), 2), np.nan)
        for k, model in enumerate(self.images.models):  # one model per image: few
            size = (getattr(model, "n_cols", None), getattr(model, "n_rows", None))
            if size[0] is None:
                size = (getattr(model, "width", None), getattr(model, "height", None))
            if size[0] is not None and size[1] is not None:
                sizes[k] = size
        return sizes

    def observations(self, points, rows: np.ndarray) -> ImageObservationTable:
        """The image points ``rows`` of ``points`` (all of satellite images), checked inside their
        images: -0.5 .. size - 0.5, the upper bound only where the model gives the size."""
        points.check_inside(rows, self.image_sizes()[points.index_in(self.images.ids, rows)],
                            lambda k: f"satellite image {str(points.image_ids[rows[k]])!r}")
        return points.take(rows)

    def block_part(self, observations: ImageObservationTable) -> SatelliteImages:
        return SatelliteImages(sensors=self.sensors, images=self.images, observations=observations)


def read_satellite_part(context) -> SatellitePart:
    """The ``rpc`` and ``satellite`` sensors of ``[[sensors]]`` and ``satellite_images.csv`` with the models."""
    at = context.at
    if context.parsed_crs is None:
        raise at.key("crs").error(
            'expected a crs that places points on the Earth (e.g. "EPSG:4979" or "EPSG:32632") for a project with '
            'satellite images: a satellite or RPC model maps geodetic coordinates; found crs = "local"')
    if context.object_space == "map_projection":
        raise at.key("adjustment").key("object_space").error(
            'expected object_space = "cartesian" for a project with satellite images: their models map geodetic '
            'coordinates, which the reader converts rigorously; found "map_projection"')
    sensors = _read_sensors(context.sensor_entries("satellite", '"rpc" or "satellite"', SATELLITE_IMAGES.file))
    return _read_images(context.folder, sensors)


def _read_sensors(entries: list) -> dict:
    """``[[sensors]]`` tables of type "rpc" or "satellite" (``entries``: (key path, table) pairs)."""
    result = {}
    for where, table in entries:
        kind = table["type"]
        misplaced = [k for k in PHYSICAL_CORRECTIONS if kind == "rpc" and k in table]
        if misplaced:
            raise where.key(misplaced[0]).error(
                f'expected {misplaced[0]} only in a sensor of type = "satellite" (a correction of the rigorous '
                f'model), found it in a sensor of type = "rpc"')
        values = _SENSOR_TABLES[kind].read(table, where)
        result[values["id"]] = SatelliteSensorSpec(
            id=values["id"], type=kind, correction=values["correction"],
            **({k: values[k] for k in PHYSICAL_CORRECTIONS} if kind == "satellite" else {}))
    return result


def _read_images(folder, sensors: dict) -> SatellitePart:
    table = SATELLITE_IMAGES.read(folder)
    if len(table) == 0:
        raise table.error("expected at least one satellite image, found none")
    table.check_unique("image", what="image id")
    ids = SATELLITE_IMAGES.values(table, "image")
    sensor_ids = SATELLITE_IMAGES.values(table, "sensor")
    unknown = np.flatnonzero(~np.isin(sensor_ids, list(sensors)))
    if unknown.size:
        row = unknown[0]
        raise table.error(f"expected a sensor id of an rpc or satellite [[sensors]] table of project.toml "
                          f"({', '.join(map(repr, sensors))}), found {str(sensor_ids[row])!r}", row, "sensor")
    names = SATELLITE_IMAGES.values(table, "model")
    paths, models = [], []
    for row, (name, sensor_id) in enumerate(zip(names.tolist(), sensor_ids.tolist())):  # one per image: few
        path = folder / name
        if not path.is_file():
            raise table.error(f"expected the path of a model file, relative to the project folder, found {name!r} "
                              f"({path} is {'a directory' if path.is_dir() else 'not there'})", row, "model")
        models.append(_load_model(table, row, path, sensors[sensor_id].type))
        paths.append(path.resolve())
    images = SatelliteImageTable(ids=ids, sensor_ids=sensor_ids, model_paths=paths, models=models)
    return SatellitePart(sensors, images, table.line_numbers)


def _load_model(table, row: int, path, kind: str):
    """The RPC (``rpc``) or the rigorous metadata (``satellite``) of one image, refused naming the file."""
    from ..rpc import read_rpc
    from ..satellite import read_satellite_metadata

    reader, what = (read_rpc, "an RPC file") if kind == "rpc" else (
        read_satellite_metadata, "satellite metadata (WorldView, DIMAP or CSM ISD)")
    try:
        return reader(path)
    except (ValueError, OSError, SyntaxError) as exc:  # InputError and ProjectFormatError are ValueErrors;
        # OSError: unreadable files (rasterio's I/O errors too); SyntaxError: XML parse errors.
        raise table.error(f"expected {what} for the {kind} sensor, found a model file that is refused: {exc}",
                          row, "model") from None
