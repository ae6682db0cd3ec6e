"""Reader of a project folder (docs/project-format.md, version 1): frame, pushbroom and satellite images.

Everything is validated here, at the door: every problem raises
:class:`~frame.errors.ProjectFormatError` naming the file, the line (CSV) and the column (CSV) or
key path (TOML, e.g. ``cameras[0].focal_length``), what was expected and what was found; the keys
and columns, their types and ranges are declared once in :mod:`.schema`.

:func:`read_project` reads what every block has (``format``, ``name``, ``crs``, ``[defaults]``,
``[adjustment]``, ``[navigation]``, ``ground_points.csv``, ``image_points.csv``) and hands the
rest to one plugin per kind of image, each a small module:

- :mod:`.frame_reader`: ``[[cameras]]`` and ``images.csv``;
- :mod:`.linescan_reader`: ``[[sensors]]`` of type ``"linescan"``, ``[trajectory]``,
  ``strips.csv``, ``trajectory.csv``, ``line_times.csv``;
- :mod:`.satellite_reader`: ``[[sensors]]`` of type ``"rpc"`` or ``"satellite"`` and
  ``satellite_images.csv``.

Image ids are unique across ``images.csv``, ``strips.csv`` and ``satellite_images.csv``; each
row of ``image_points.csv`` goes to the part that holds its image, which checks it inside that
image.  A project with line images is a :class:`pushbroom.linescan.block.LinescanBlock` (its
frame images the ``frame`` part); any other a :class:`~frame.block.FrameBlock` (with empty
cameras and images when it has satellite images only); the satellite images are the ``satellite``
part of either.  With a ``crs`` other than ``"local"`` positions, ground points and map attitudes
go into the east-north-up frame at the block centre (:mod:`pushbroom.geodesy.block_frame`,
:mod:`pushbroom.geodesy.linescan_frame`); a frame project with ``[adjustment] object_space =
"map_projection"`` keeps its map coordinates (``FrameBlock.object_space``).  The pushbroom parts
without their line sensors (``[trajectory]``, ``trajectory.csv``, ``line_times.csv``) are refused.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from frame.block import AdjustmentSettings, FrameBlock, GroundPointTable
from frame.errors import ProjectFormatError

from ..geodesy.block_frame import to_computation_frame, validate_crs
from .correlations import covariance_of_rows
from .frame_reader import PUSHBROOM_REFUSAL, empty_frame_part, read_frame_part
from .navigation import read_navigation
from .parts import ImagePoints, ProjectContext
from .schema import (
    FORMAT_VERSION,
    GROUND_POINTS,
    IMAGE_POINTS,
    LINE_TIMES,
    PROJECT,
    SENSOR_KIND,
    SENSOR_KIND_KEYS,
    STRIPS,
    TRAJECTORY_CSV,
    SATELLITE_IMAGES,
    coordinate_cells,
    sigma_range,
)
from .toml_file import load_toml
from .validation import KeyPath, SigmaCells, describe

__all__ = ["read_project", "read_ground_points", "FORMAT_VERSION"]

PROJECT_FILE = "project.toml"


def read_project(folder):
    """Read and validate a project folder.

    Parameters
    ----------
    folder : str or Path
        Folder holding ``project.toml`` and the CSV files of docs/project-format.md (version 1).

    Returns
    -------
    FrameBlock or LinescanBlock
        A LinescanBlock when the project has line sensors ([[sensors]] of type "linescan" or
        strips.csv); satellite images are the ``satellite`` part of either.  Angles converted from
        degrees to radians; sigma arrays follow the block's convention (``nan`` free, ``0``
        fixed, ``> 0`` weighted); image points without their own sigma get ``[defaults] image_sigma``.

    Raises
    ------
    ProjectFormatError
        (also a ``ValueError``) for any problem in any file, naming the file, the line and the
        column or key, what was expected and what was found.
    """
    folder = Path(folder)
    if not folder.is_dir():
        found = "a file" if folder.exists() else "nothing"
        raise ProjectFormatError(f"expected a project folder, found {found}", path=folder)
    toml_path = folder / PROJECT_FILE
    config = load_toml(toml_path, missing="expected project.toml in the project folder, found none")
    at = KeyPath(toml_path)
    _check_format_version(config, at)
    PROJECT.check(config, at)
    crs = PROJECT.get(config, "crs", at)
    parsed_crs = validate_crs(crs, toml_path)
    name = PROJECT.get(config, "name", at)
    image_sigma = PROJECT.get(config, "defaults", at)["image_sigma"]
    adjustment = PROJECT.get(config, "adjustment", at)
    settings = AdjustmentSettings(**{k: v for k, v in adjustment.items() if v is not None and k != "object_space"})
    object_space = _object_space(adjustment["object_space"], crs, parsed_crs, at)
    context = ProjectContext(folder, config, at, crs, parsed_crs, object_space, read_navigation(config, at),
                             _sensors_by_plugin(config, at))
    linescan, frame, satellite = _parts(context)
    parts = [p for p in (linescan, frame, satellite) if p is not None]
    _check_unique_image_ids(parts, folder)
    ground_points = read_ground_points(folder, parsed_crs)
    points = _read_image_points(folder, image_sigma)
    observations = _split_observations(points, parts)
    satellite_part = None if satellite is None else satellite.block_part(observations[satellite.file])
    name = folder.resolve().name if name is None else name
    if linescan is not None:
        return _linescan_block(context, name, settings, image_sigma, linescan, frame, satellite_part,
                               ground_points, observations)
    frame = frame or empty_frame_part()
    block = FrameBlock(name=name, crs=crs, cameras=frame.cameras, images=frame.images, ground_points=ground_points,
                       observations=observations.get(frame.file, points.take(np.zeros(0, dtype=np.int64))),
                       settings=settings, default_image_sigma_px=image_sigma,
                       object_space=object_space, satellite=satellite_part, gnss_imu=frame.gnss_imu)
    if block.object_space == "map_projection":
        return block  # map coordinates kept, computed as if Cartesian (with the known corrections)
    return to_computation_frame(block, folder=folder)


def _linescan_block(context, name, settings, image_sigma, linescan, frame, satellite, ground_points, observations):
    """A LinescanBlock (frame images as its ``frame`` part) in the ENU frame of a CRS project."""
    from ..geodesy.linescan_frame import linescan_to_computation_frame
    from ..linescan.block import LinescanBlock

    frame_block = None
    if frame is not None:
        empty = GroundPointTable(np.zeros(0, str), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, str))
        frame_block = FrameBlock(name, context.crs, frame.cameras, frame.images, empty, observations[frame.file],
                                 settings, image_sigma, gnss_imu=frame.gnss_imu)
    block = LinescanBlock(name=name, crs=context.crs, sensors=linescan.sensors, strips=linescan.strips,
                          images=linescan.images, ground_points=ground_points, observations=observations[linescan.file],
                          trajectory=linescan.trajectory, settings=settings, default_image_sigma_px=image_sigma,
                          frame=frame_block, satellite=satellite)
    # Trajectory samples, points and frame images from the user's CRS into the ENU frame at the centre.
    return linescan_to_computation_frame(block, folder=context.folder)


# ---------------------------------------------------------------------------------------------
# project.toml


def _check_format_version(config: dict, at: KeyPath) -> None:
    if "format" not in config:
        raise at.key("format").error(f"missing required key 'format': expected format = {FORMAT_VERSION}")
    value = config["format"]
    if isinstance(value, bool) or not isinstance(value, int):
        raise at.key("format").error(f"expected the integer {FORMAT_VERSION}, found {describe(value)}")
    if value != FORMAT_VERSION:
        raise at.key("format").error(f"expected format = {FORMAT_VERSION} (the version this reader implements), "
                                     f"found {describe(value).removeprefix('the integer ')}")


def _object_space(value: str, crs: str, parsed, at: KeyPath) -> str:
    """``[adjustment] object_space``: "cartesian" (default) or "map_projection".

    "map_projection" says the user computes in the map projection's easting, northing and
    height as if they were Cartesian: the block is not moved to the ENU frame and the cameras'
    earth-curvature and refraction corrections apply.  Only a projected crs (or a compound CRS
    whose horizontal part is projected) can be such a map.
    """
    if value == "map_projection":
        horizontal = None if parsed is None else (parsed.sub_crs_list[0] if parsed.is_compound else parsed)
        if horizontal is None or not horizontal.is_projected:
            kind = '"local"' if parsed is None else f"{crs!r}, a {parsed.type_name}"
            raise at.key("adjustment").key("object_space").error(
                f'expected object_space = "map_projection" only with a projected crs (easting, '
                f'northing, height, e.g. "EPSG:32632"), found crs = {kind}')
    return value


def _sensors_by_plugin(config: dict, at: KeyPath) -> dict:
    """The ``[[sensors]]`` tables as (key path, table) pairs by plugin; ``id`` and ``type`` checked, ids unique."""
    out = {"linescan": [], "satellite": []}
    if "sensors" not in config:
        return out
    first = {}
    for index, table in enumerate(PROJECT.get(config, "sensors", at)):
        where = at.key("sensors").index(index)
        sensor_id = SENSOR_KIND_KEYS.get(table, "id", where)
        kind = SENSOR_KIND_KEYS.get(table, "type", where)
        if sensor_id in first:
            raise where.key("id").error(f"expected each sensor id once, found {sensor_id!r} again "
                                        f"(first at sensors[{first[sensor_id]}].id)")
        first[sensor_id] = index
        out[SENSOR_KIND[kind]].append((where, table))
    return out


def _parts(context: ProjectContext) -> tuple:
    """The line-scanner, frame and satellite parts the project has (None for those it has not).

    A project has line images with ``[[sensors]]`` of type "linescan" or ``strips.csv``,
    satellite images with rpc or satellite sensors or ``satellite_images.csv``, and frame images
    with ``[[cameras]]`` or ``images.csv``, or when it has no other images (then ``[[cameras]]``
    is required).
    """
    from .linescan_reader import read_linescan_part
    from .satellite_reader import read_satellite_part

    folder, config = context.folder, context.config
    has_linescan = bool(context.sensors["linescan"]) or (folder / STRIPS.file).exists()
    has_satellite = bool(context.sensors["satellite"]) or (folder / SATELLITE_IMAGES.file).exists()
    has_frame = "cameras" in config or (folder / "images.csv").exists() or not (has_linescan or has_satellite)
    if not has_linescan:
        if "trajectory" in config:
            raise context.at.key("trajectory").error(f"found [trajectory]: {PUSHBROOM_REFUSAL}")
        for schema in (TRAJECTORY_CSV, LINE_TIMES):
            if (folder / schema.file).exists():
                raise ProjectFormatError(f"found {schema.file}: {PUSHBROOM_REFUSAL}", path=folder / schema.file)
    return (read_linescan_part(context) if has_linescan else None,
            read_frame_part(context) if has_frame else None,
            read_satellite_part(context) if has_satellite else None)


# ---------------------------------------------------------------------------------------------
# CSV files every block has


def _check_unique_image_ids(parts: list, folder: Path) -> None:
    """An image id names one image of one file: images.csv, strips.csv and satellite_images.csv share none."""
    for i, earlier in enumerate(parts):
        for later in parts[i + 1:]:
            clash = np.flatnonzero(np.isin(later.image_ids, earlier.image_ids))
            if clash.size:
                k = clash[0]
                raise ProjectFormatError(
                    f"expected image ids not used in {earlier.file}, found {str(later.image_ids[k])!r} in both",
                    path=folder / later.file, line=int(later.lines[k]), column="image")


def read_ground_points(folder: Path, parsed_crs) -> GroundPointTable:
    """``ground_points.csv`` of the project ``folder`` (or that file itself), in the CRS ``parsed_crs``
    (None: ``"local"``), with the covariances of correlated rows."""
    table = GROUND_POINTS.read(folder)
    ids = GROUND_POINTS.values(table, "point")
    table.check_unique("point", what="ground point id")
    cells = coordinate_cells(parsed_crs)
    xyz = np.column_stack([GROUND_POINTS.values(table, c, cell) for c, cell in zip("xyz", cells)]).reshape(-1, 3)
    sigma = np.column_stack([GROUND_POINTS.values(table, f"sigma_{c}") for c in "xyz"]).reshape(-1, 3)
    return GroundPointTable(ids=ids, xyz=xyz, sigma=sigma, role=GROUND_POINTS.values(table, "role"),
                            covariance=covariance_of_rows(table, GROUND_POINTS, sigma))


def _read_image_points(folder: Path, default_sigma: float) -> ImagePoints:
    table = IMAGE_POINTS.read(folder)
    point_ids = IMAGE_POINTS.values(table, "point")
    image_ids = IMAGE_POINTS.values(table, "image")
    table.check_unique("point", "image", what="(point, image) pair")
    col_row = np.column_stack([IMAGE_POINTS.values(table, "col"), IMAGE_POINTS.values(table, "row")]).reshape(-1, 2)
    cells = SigmaCells(sigma_range("px", fixed=False),
                       f"a positive sigma in px {{span}} (or an empty cell for the default {default_sigma})")
    given = IMAGE_POINTS.values(table, "sigma", cells)
    return ImagePoints(table, point_ids, image_ids, col_row, np.where(np.isnan(given), default_sigma, given))


def _split_observations(points: ImagePoints, parts: list) -> dict:
    """The image points of each part (by the part's file), checked by it; an unknown image refused."""
    owner = np.full(len(points.image_ids), -1)
    for k, part in enumerate(parts):
        owner[np.isin(points.image_ids, part.image_ids)] = k
    unknown = np.flatnonzero(owner < 0)
    if unknown.size:
        row = unknown[0]
        files = " or ".join(p.file for p in parts)
        raise points.error(f"expected an image id listed in {files}, found {str(points.image_ids[row])!r}",
                           row, "image")
    return {part.file: part.observations(points, np.flatnonzero(owner == k)) for k, part in enumerate(parts)}
