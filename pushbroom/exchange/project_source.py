"""A frame project to be exported: as given, or as ``pushbroom adjust`` left it in ``out/``.

:func:`project_for_export` reads the project (:func:`pushbroom.project.read_project`, every check
included) and returns its block with the 3D points an exchange format needs:

- **as given**: the EO of ``images.csv`` and the approximate points of the adjustment (control
  points at their given coordinates, every other point intersected from the approximate EO,
  exactly the start values ``pushbroom adjust`` uses);
- **adjusted** (``adjusted=True``): the EO of ``out/images.csv``, the focal length, principal
  point and self-calibration values of ``out/cameras.toml``, the points of ``out/points.csv``
  and, per point, the mean length of its image residuals in ``out/residuals.csv`` (COLMAP's
  ERROR).

A project in a CRS is held in its ENU computation frame (docs/geodesy.md), the adjusted values
moved into it the same way; the block's ``computation_frame`` says which.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from frame.block import FrameBlock
from frame.errors import InputError, ProjectFormatError

__all__ = ["ProjectExport", "project_for_export", "project_block", "frame_block_of"]


@dataclass
class ProjectExport:
    """A block and its points, ready for a writer.

    Attributes
    ----------
    block : FrameBlock
        In its computation frame (Cartesian; the ENU frame of a CRS project).
    point_ids : ndarray (k,)
    point_xyz : ndarray (k, 3)
        Same frame as the block.
    point_error_px : ndarray (k,) or None
        Mean image residual of each point (adjusted only).
    adjusted : bool
    """

    block: FrameBlock
    point_ids: np.ndarray
    point_xyz: np.ndarray
    point_error_px: np.ndarray | None
    adjusted: bool


def frame_block_of(folder) -> FrameBlock:
    """The frame block of a project folder; pushbroom strips and satellite images are refused (the
    exchange formats hold frame images)."""
    from ..linescan.block import LinescanBlock
    from ..project import read_project

    block = read_project(folder)
    if isinstance(block, LinescanBlock) or getattr(block, "satellite", None) is not None:
        kind = "pushbroom strips" if isinstance(block, LinescanBlock) else "satellite images"
        raise ProjectFormatError(f"expected a project of frame images, found one with {kind}: the exchange formats "
                                 "hold frame cameras and their images only", path=Path(folder) / "project.toml")
    if not len(block.images):
        raise ProjectFormatError("expected frame images, found none", path=Path(folder) / "images.csv")
    return block


def project_block(folder, adjusted: bool = False) -> FrameBlock:
    """The frame block of ``folder`` with, when ``adjusted``, the EO of ``out/images.csv`` and the
    interior orientation and self-calibration values of ``out/cameras.toml``."""
    folder = Path(folder)
    block = frame_block_of(folder)
    if not adjusted:
        return block
    out = folder / "out"
    if not (out / "images.csv").exists():
        raise InputError(f"--adjusted: {out / 'images.csv'} does not exist; run `pushbroom adjust {folder}` first")
    block = _with_adjusted_images(block, out / "images.csv")
    return _with_adjusted_cameras(block, out / "cameras.toml")


def project_for_export(folder, adjusted: bool = False) -> ProjectExport:
    """The block and points of the project ``folder`` (module docstring)."""
    from frame.bundle import build_bundle

    folder = Path(folder)
    block = project_block(folder, adjusted)
    if not adjusted:
        bundle = build_bundle(block)
        return ProjectExport(block, np.asarray(bundle.point_ids, dtype=str),
                             bundle.problem.parameter_sets["points"].values.copy(), None, False)
    ids, xyz = _adjusted_points(block, folder / "out" / "points.csv")
    return ProjectExport(block, ids, xyz, _point_errors(folder / "out" / "residuals.csv", ids), True)


def _with_adjusted_images(block: FrameBlock, path: Path) -> FrameBlock:
    from ..geodesy.attitude import enu_opk_from_map_opk
    from ..project.schema import ADJUSTED_IMAGES, EO_COLUMNS, coordinate_cells

    table = ADJUSTED_IMAGES.read_file(path)
    frame = block.computation_frame
    cells = coordinate_cells(None if frame is None else frame.crs)
    ids = ADJUSTED_IMAGES.values(table, "image")
    position = np.column_stack([ADJUSTED_IMAGES.values(table, c, cell) for c, cell in zip("xyz", cells)])
    opk = np.radians(np.column_stack([ADJUSTED_IMAGES.values(table, c) for c in EO_COLUMNS[3:]]))
    at = _rows_of(ids, block.images.ids, table, "image", "image")
    position, opk = position[at], opk[at]
    if frame is not None:
        position, opk = frame.to_frame(position), enu_opk_from_map_opk(frame, position, opk)
    return replace(block, images=replace(block.images, position=position, opk_rad=opk))


def _rows_of(found_ids, wanted_ids, table, column: str, what: str) -> np.ndarray:
    """Row of ``found_ids`` for every id of ``wanted_ids``; an id missing from the file is refused."""
    from .colmap_project import lookup

    at = lookup(np.asarray(found_ids, dtype=str), np.asarray(wanted_ids, dtype=str))
    missing = np.flatnonzero(at < 0)
    if missing.size:
        raise table.error(f"expected every {what} of the project, found no row for {str(wanted_ids[missing[0]])!r} "
                          "(the results are of another run; adjust again)", None, column)
    return at


def _with_adjusted_cameras(block: FrameBlock, path: Path) -> FrameBlock:
    """The adjusted focal length, principal point and self-calibration values of ``cameras.toml``."""
    from ..project.schema import CAMERA, SELF_CALIBRATION_VALUE
    from ..project.toml_file import load_toml
    from ..project.validation import KeyPath, ParameterTable

    document = load_toml(path, missing="expected the adjusted cameras of pushbroom adjust, found none")
    at = KeyPath(path)
    tables = document.get("cameras", [])
    cameras = dict(block.cameras)
    for index, table in enumerate(tables if isinstance(tables, list) else []):
        where = at.key("cameras").index(index)
        camera_id = CAMERA.get(table, "id", where)
        if camera_id not in cameras:
            continue
        spec = cameras[camera_id]
        values = {"focal_length_mm": CAMERA.get(table, "focal_length", where),
                  "principal_point_mm": tuple(CAMERA.get(table, "principal_point", where))}
        model = spec.additional_parameter_model()
        if model is not None and "self_calibration_values" in table:
            given = ParameterTable(model.parameter_names, SELF_CALIBRATION_VALUE,
                                   f"parameter {{name}} of the set {model.name!r}").read(
                table["self_calibration_values"], where.key("self_calibration_values"))
            values["self_calibration_values"] = np.array([given.get(n, 0.0) for n in model.parameter_names])
        cameras[camera_id] = replace(spec, **values)
    missing = [c for c in block.cameras if c not in {t.get("id") for t in tables if isinstance(t, dict)}]
    if missing:
        raise ProjectFormatError(f"expected every camera of the project, found none for {missing[0]!r} (the results "
                                 "are of another run; adjust again)", path=path, column="cameras")
    return replace(block, cameras=cameras)


def _adjusted_points(block: FrameBlock, path: Path):
    from ..project.schema import ADJUSTED_POINTS, coordinate_cells

    table = ADJUSTED_POINTS.read_file(path)
    frame = block.computation_frame
    cells = coordinate_cells(None if frame is None else frame.crs)
    ids = ADJUSTED_POINTS.values(table, "point")
    xyz = np.column_stack([ADJUSTED_POINTS.values(table, c, cell) for c, cell in zip("xyz", cells)]).reshape(-1, 3)
    if frame is not None and len(xyz):
        xyz = frame.to_frame(xyz)
    return np.asarray(ids, dtype=str), xyz


def _point_errors(path: Path, point_ids: np.ndarray) -> np.ndarray | None:
    """Mean |v| (px) of each point's active image residuals (residuals.csv), -1 for none; None without the file."""
    from ..project.csv_table import read_csv
    from .colmap_project import lookup

    if not path.exists():
        return None
    table = read_csv(path, required=("point", "image", "v_col", "v_row"), optional=("w", "redundancy", "weight"))
    v = np.column_stack([table.numbers("v_col", allow_empty=True), table.numbers("v_row", allow_empty=True)])
    owner = lookup(point_ids, table.text("point"))
    active = (owner >= 0) & np.all(np.isfinite(v), axis=1)
    total = np.bincount(owner[active], weights=np.hypot(v[active, 0], v[active, 1]), minlength=len(point_ids))
    count = np.bincount(owner[active], minlength=len(point_ids))
    return np.where(count > 0, total / np.maximum(count, 1), -1.0)
