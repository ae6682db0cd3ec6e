"""Conversions between a frame project and the exchange formats: what ``pushbroom convert`` runs.

Every conversion has a project folder on one side (docs/exchange-formats.md):

==================  =========================================  ===========================================
from \\ to           project folder                             exchange files
==================  =========================================  ===========================================
``colmap-text``,    project.toml, images.csv, image_points.csv,
``colmap-binary``   ground_points.csv (tie points, or the
                    control of ``ground_points``)
``opk``             images.csv (and project.toml with cameras)
``patb``            images.csv (.ori), image_points.csv (.im),
                    ground_points.csv (.con), project.toml
``project``                                                    COLMAP model (+ project_ids.csv), an OPK
                                                               text file, or the three PAT-B files
==================  =========================================  ===========================================

:func:`convert` reads and checks everything and returns the files to write (nothing is written);
:func:`write_conversion` writes them all or nothing (:func:`pushbroom.project.write_files_atomically`)
and refuses to replace an existing file unless asked to.  Formats are detected from the files
where that is unambiguous (:func:`detect_source`, :func:`detect_target`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from frame.block import AdjustmentSettings, FrameBlock, GroundPointTable, ImageObservationTable, ImageTable
from frame.errors import InputError, ProjectFormatError

from .colmap_binary import BINARY_FILES, binary_model_files, read_binary_model
from .colmap_model import check_model
from .colmap_project import IDS_FILE, ColmapReading, block_from_model, lookup, model_from_block
from .colmap_text import TEXT_FILES, read_text_model, text_model_files
from .opk_text import OpkLayout, opk_text, read_opk
from .patb import (control_points_text, image_coordinates_text, orientations_text, read_control_points,
                   read_image_coordinates, read_orientations)

__all__ = ["FORMATS", "ConvertOptions", "Conversion", "convert", "write_conversion", "detect_source", "detect_target",
           "PATB_FILES"]

FORMATS = ("project", "colmap-text", "colmap-binary", "opk", "patb")
#: The names of the PAT-B files written into a folder.
PATB_FILES = {"im": "image_points.im", "con": "control_points.con", "ori": "orientation.ori"}
_OPK_SUFFIXES = (".opk", ".txt", ".csv")


@dataclass
class ConvertOptions:
    """The options of ``pushbroom convert`` (docs/exchange-formats.md).

    adjusted : bool
        From a project: the adjusted results of ``out/`` instead of the input.
    pixel_size_mm, image_sigma_px, free, name
        COLMAP to project (:class:`.colmap_project.ColmapReading`); ``pixel_size_mm`` None: 0.001 mm
        (a note says so).
    ground_points : path or None
        COLMAP to project: a ground_points.csv whose control and check points join the block (by point id).
    layout : OpkLayout
        OPK files, both ways.
    camera : str or None
        OPK and PAT-B to project: the camera id of every image (default: the only camera).
    cameras_file : path or None
        OPK and PAT-B to project: a TOML file with ``[[cameras]]`` tables (the keys of project.toml),
        for a target folder without project.toml (it is then written with them).
    gnss_sigma_m, imu_sigma_deg : float or None
        OPK to project: sigmas of every image's position and attitude (GNSS/IMU observations).
    control_sigma_m : (float, float)
        PAT-B to project: sigma of the control coordinates, (XY, Z).
    patb_matrix : str
        PAT-B orientations: ``object_from_image`` (A = M^T) or ``image_from_object`` (A = M).
    """

    adjusted: bool = False
    pixel_size_mm: float | None = None
    image_sigma_px: float = 0.5
    free: tuple = ()
    name: str | None = None
    ground_points: Path | None = None
    layout: OpkLayout = field(default_factory=OpkLayout)
    camera: str | None = None
    cameras_file: Path | None = None
    gnss_sigma_m: float | None = None
    imu_sigma_deg: float | None = None
    control_sigma_m: tuple = (0.01, 0.01)
    patb_matrix: str = "object_from_image"


@dataclass
class Conversion:
    """Files to write into ``folder`` (name -> text or bytes) and notes for the user."""

    folder: Path
    files: dict
    notes: list = field(default_factory=list)
    source_format: str = ""
    target_format: str = ""


# --------------------------------------------------------------------------------------------- detection


def detect_source(path) -> str:
    """The format of ``path``: a project folder, a COLMAP model (binary preferred when both are there,
    as COLMAP does), a folder of PAT-B files or a PAT-B file (.im, .con, .ori), else an OPK text file."""
    path = Path(path)
    if path.is_dir():
        if (path / "project.toml").exists():
            return "project"
        if all((path / f).exists() for f in BINARY_FILES):
            return "colmap-binary"
        if all((path / f).exists() for f in TEXT_FILES):
            return "colmap-text"
        if any(path.glob("*.im")) or any(path.glob("*.ori")):
            return "patb"
        raise InputError(f"FROM {path}: expected a project folder (project.toml), a COLMAP model (cameras, images and "
                         "points3D .bin or .txt) or PAT-B files (*.im, *.con, *.ori), found none of them; give "
                         "--from-format")
    if path.is_file():
        return "patb" if path.suffix.lower() in (".im", ".con", ".ori") else "opk"
    raise InputError(f"FROM {path}: expected a file or folder, found nothing")


def detect_target(path, source_format: str) -> str:
    """The format to write: a project from any exchange format; from a project, what the target shows
    (an existing COLMAP model or PAT-B folder, a file name ending in .opk, .txt or .csv), else refused."""
    if source_format != "project":
        return "project"
    path = Path(path)
    if path.is_dir():
        if all((path / f).exists() for f in BINARY_FILES):
            return "colmap-binary"
        if all((path / f).exists() for f in TEXT_FILES):
            return "colmap-text"
        if any(path.glob("*.im")):
            return "patb"
    elif path.suffix.lower() in _OPK_SUFFIXES:
        return "opk"
    raise InputError(f"TO {path}: cannot tell which format to write; give --to-format "
                     f"({', '.join(f for f in FORMATS if f != 'project')})")


# --------------------------------------------------------------------------------------------- entry


def convert(source, target, source_format: str | None = None, target_format: str | None = None,
            options: ConvertOptions | None = None) -> Conversion:
    """Read ``source`` and return the files of ``target`` (module docstring); nothing is written."""
    options = options or ConvertOptions()
    source, target = Path(source), Path(target)
    for name, value in (("--from-format", source_format), ("--to-format", target_format)):
        if value is not None and value not in FORMATS:
            raise InputError(f"{name}: expected one of {', '.join(FORMATS)}, found {value!r}")
    source_format = source_format or detect_source(source)
    target_format = target_format or detect_target(target, source_format)
    if (source_format == "project") == (target_format == "project"):
        raise InputError(f"expected a project folder on exactly one side, found {source_format} to {target_format}")
    if options.adjusted and source_format != "project":
        raise InputError("--adjusted: expected a project as FROM (its out/ results), found " + source_format)
    if source_format == "project":
        writer = {"colmap-text": _project_to_colmap, "colmap-binary": _project_to_colmap, "opk": _project_to_opk,
                  "patb": _project_to_patb}[target_format]
        conversion = writer(source, target, target_format, options)
    else:
        reader = {"colmap-text": _colmap_to_project, "colmap-binary": _colmap_to_project, "opk": _opk_to_project,
                  "patb": _patb_to_project}[source_format]
        conversion = reader(source, target, source_format, options)
    conversion.source_format, conversion.target_format = source_format, target_format
    return conversion


def write_conversion(conversion: Conversion, overwrite: bool = False) -> list:
    """Write the files all or nothing; an existing file is replaced only with ``overwrite``."""
    from ..project import write_files_atomically

    existing = [name for name in conversion.files if (conversion.folder / name).exists()]
    if existing and not overwrite:
        raise InputError(f"{conversion.folder / existing[0]} exists; give --overwrite to replace "
                         f"{'it' if len(existing) == 1 else 'the ' + str(len(existing)) + ' files'}")
    return write_files_atomically(conversion.folder, conversion.files)


# --------------------------------------------------------------------------------------------- COLMAP


def _colmap_to_project(source: Path, target: Path, kind: str, options: ConvertOptions) -> Conversion:
    from ..project.frame_writer import frame_project_files

    _check_free(options.free)
    model = read_binary_model(source) if kind == "colmap-binary" else read_text_model(source)
    check_model(model)
    notes = []
    if options.pixel_size_mm is None:
        notes.append("the pixel size is not in a COLMAP model: 0.001 mm assumed (--pixel-size); it scales the focal "
                     "length and principal point in mm, not the adjustment")
    reading = ColmapReading(pixel_size_mm=options.pixel_size_mm or 0.001, image_sigma_px=options.image_sigma_px,
                            free=tuple(options.free), name=options.name or f"COLMAP model {source.resolve().name}")
    ground = _ground_points(options.ground_points) if options.ground_points is not None else None
    block = block_from_model(model, reading, ground)
    if (source / IDS_FILE).exists():
        notes.append(f"camera and point ids from {source / IDS_FILE}")
    notes.append('crs = "local": a COLMAP model has no CRS and no metric scale; control points give the block its '
                 "datum")
    files = frame_project_files(block, "Frame block converted from a COLMAP sparse model by pushbroom convert "
                                       "(docs/exchange-formats.md)")
    return Conversion(target, files, notes)


def _check_free(names) -> None:
    """``--free``: the interior parameters a COLMAP camera can have (the frame camera's and radial_tangential's)."""
    from frame.self_calibration import model_for

    from ..project.schema import FRAME_FREE

    allowed = FRAME_FREE + ("self_calibration",) + model_for("radial_tangential").parameter_names
    unknown = [n for n in names if n not in allowed]
    if unknown:
        raise InputError(f"--free: expected names of {', '.join(allowed)}, found {unknown[0]!r}")


def _ground_points(path) -> GroundPointTable:
    """A ground_points.csv named on the command line, read as the project reads it (local coordinates)."""
    from ..project.reader import read_ground_points

    path = Path(path)
    if not path.is_file():
        raise ProjectFormatError("expected a ground_points.csv file, found none", path=path)
    return read_ground_points(path, None)


def _project_to_colmap(source: Path, target: Path, kind: str, options: ConvertOptions) -> Conversion:
    from .project_source import project_for_export

    export = project_for_export(source, adjusted=options.adjusted)
    where = str(source / "out" / "cameras.toml") if options.adjusted else str(source / "project.toml")
    model, ids = model_from_block(export.block, export.point_ids, export.point_xyz, export.point_error_px, where)
    files = binary_model_files(model) if kind == "colmap-binary" else text_model_files(model)
    files[IDS_FILE] = ids
    notes = _recorded_note(export.block, options)
    if export.block.computation_frame is not None:
        notes.append(f"the project's crs is {export.block.crs!r}: the model holds the east-north-up computation frame "
                     "at the block centre (docs/geodesy.md), a COLMAP model being Cartesian")
    dropped = len(export.block.observations) - int(np.sum(model.images.point3d_ids >= 0))
    if dropped:
        notes.append(f"{dropped} image observation(s) of points without 3D coordinates (seen once) written as 2D "
                     "points without a 3D point")
    return Conversion(target, files, notes)


def _recorded_note(block, options: ConvertOptions) -> list:
    """A note when the EO of images.csv is GNSS/IMU as recorded ([gnss_imu]): antenna and IMU, not the camera."""
    if options.adjusted or getattr(block, "gnss_imu", None) is None:
        return []
    return ["images.csv holds GNSS antenna positions and IMU attitudes ([gnss_imu]): they are written as the "
            "images' approximate orientation; --adjusted writes the adjusted camera orientation"]


# --------------------------------------------------------------------------------------------- cameras of a target


def _target_cameras(target: Path, options: ConvertOptions):
    """(cameras by id, crs or None, whether project.toml must be written) for OPK and PAT-B targets."""
    from ..project.frame_reader import read_cameras
    from ..project.schema import PROJECT
    from ..project.toml_file import load_toml
    from ..project.validation import KeyPath

    existing = target / "project.toml"
    if existing.exists() and options.cameras_file is not None:
        raise InputError(f"--cameras: {existing} exists and has its cameras; give --cameras only for a new project")
    if existing.exists():
        config = load_toml(existing)
        return read_cameras(config, KeyPath(existing)), PROJECT.get(config, "crs", KeyPath(existing)), False
    if options.cameras_file is not None:
        path = Path(options.cameras_file)
        return read_cameras(load_toml(path, missing="expected a TOML file of [[cameras]] tables, found none"),
                           KeyPath(path)), None, True
    return None, None, False


def _camera_of_images(cameras, options: ConvertOptions, what: str) -> str:
    if options.camera is not None:
        if cameras is not None and options.camera not in cameras:
            raise InputError(f"--camera: expected a camera id of the project ({', '.join(map(repr, cameras))}), found "
                             f"{options.camera!r}")
        return options.camera
    if cameras is None:
        raise InputError(f"{what}: give --camera ID, or --cameras FILE.toml (or convert into a project folder with its "
                         "project.toml)")
    if len(cameras) != 1:
        raise InputError(f"{what}: the project has {len(cameras)} cameras ({', '.join(map(repr, cameras))}); give "
                         "--camera ID")
    return next(iter(cameras))


def _new_project_toml(cameras: dict, crs: str, name: str) -> str:
    from ..project.frame_writer import frame_project_toml

    empty = np.zeros(0, dtype=str)
    block = FrameBlock(name=name, crs=crs, cameras=cameras,
                       images=ImageTable(empty, empty, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
                                         np.zeros((0, 3))),
                       ground_points=GroundPointTable(empty, np.zeros((0, 3)), np.zeros((0, 3)), empty),
                       observations=ImageObservationTable(empty, empty, np.zeros((0, 2)), np.zeros(0)),
                       settings=AdjustmentSettings())
    return frame_project_toml(block, "Frame block written by pushbroom convert (docs/exchange-formats.md)")


# --------------------------------------------------------------------------------------------- OPK


def _opk_to_project(source: Path, target: Path, kind: str, options: ConvertOptions) -> Conversion:
    from ..geodesy.block_frame import validate_crs
    from ..project.frame_writer import images_csv

    opk = read_opk(source, options.layout, gnss_sigma_m=options.gnss_sigma_m, imu_sigma_deg=options.imu_sigma_deg)
    cameras, crs, write_toml = _target_cameras(target, options)
    notes = []
    if opk.crs is not None and crs is not None and not _same_crs(opk.crs, crs):
        raise ProjectFormatError(f"expected the CRS of {target / 'project.toml'} (crs = {crs!r}), found {opk.crs} named in "
                                 "the file: convert the coordinates first, or fix the project's crs", path=source)
    if "camera" in options.layout.columns:
        camera_ids = opk.cameras
        if cameras is not None:
            unknown = np.flatnonzero(~np.isin(camera_ids, list(cameras)))
            if unknown.size:
                raise ProjectFormatError(f"expected a camera id of the project ({', '.join(map(repr, cameras))}), found "
                                         f"{camera_ids[unknown[0]]!r}", path=source, line=int(opk.lines[unknown[0]]),
                                         column="camera")
    else:
        camera_ids = np.full(len(opk.ids), _camera_of_images(cameras, options, "OPK images"), dtype=object).astype(str)
    _refuse_repeated(opk.ids, opk.lines, source, "image")
    table = ImageTable(opk.ids, camera_ids, opk.position, opk.opk_rad, opk.sigma[:, :3], opk.sigma[:, 3:])
    files = {"images.csv": images_csv(table)}
    if write_toml:
        crs_value = crs or opk.crs or "local"
        validate_crs(crs_value)
        files["project.toml"] = _new_project_toml(cameras, crs_value, options.name or target.resolve().name)
        notes.append(f"project.toml written with crs = {crs_value!r}")
    elif crs is None:
        notes.append(f"{target / 'project.toml'} does not exist: images.csv refers to camera "
                     f"{', '.join(sorted(set(camera_ids.tolist())))!r}, which the project's [[cameras]] must define"
                     + (f"; the file names {opk.crs}, the project's crs" if opk.crs else ""))
    return Conversion(target, files, notes)


def _same_crs(a: str, b: str) -> bool:
    """Whether two crs values of the project format name the same CRS (``"local"`` only itself)."""
    from ..geodesy.block_frame import validate_crs

    parsed_a, parsed_b = validate_crs(a), validate_crs(b)
    if parsed_a is None or parsed_b is None:
        return parsed_a is None and parsed_b is None
    return parsed_a == parsed_b


def _refuse_repeated(ids: np.ndarray, lines: np.ndarray, path: Path, what: str) -> None:
    order = np.argsort(ids, kind="stable")
    same = np.flatnonzero(ids[order][1:] == ids[order][:-1])
    if same.size:
        first, again = order[same[0]], order[same[0] + 1]
        raise ProjectFormatError(f"expected each {what} once, found {str(ids[again])!r} again (first on line "
                                 f"{int(lines[first])})", path=path, line=int(lines[again]), column=what)


def _project_to_opk(source: Path, target: Path, kind: str, options: ConvertOptions) -> Conversion:
    from ..geodesy.block_frame import eo_to_user
    from .project_source import project_block

    block = project_block(source, adjusted=options.adjusted)
    position, opk = eo_to_user(block, block.images.position, block.images.opk_rad)
    sigma = np.column_stack([block.images.position_sigma, block.images.opk_sigma_rad])
    if options.adjusted:
        sigma = _adjusted_sigmas(source, block.images.ids)
    text = opk_text(block.images.ids, block.images.camera_ids, position, opk, sigma, options.layout,
                    None if block.crs == "local" else block.crs)
    target = target if target.suffix else target / "images.opk"
    return Conversion(target.parent, {target.name: text}, _recorded_note(block, options))


def _adjusted_sigmas(source: Path, image_ids) -> np.ndarray:
    """The posterior sigmas of out/images.csv (m, rad), in the order of ``image_ids``."""
    from ..project.schema import ADJUSTED_IMAGES, EO_COLUMNS

    table = ADJUSTED_IMAGES.read_file(source / "out" / "images.csv")
    at = lookup(np.asarray(ADJUSTED_IMAGES.values(table, "image"), dtype=str), np.asarray(image_ids, dtype=str))
    sigma = np.column_stack([ADJUSTED_IMAGES.values(table, f"sigma_{c}") for c in EO_COLUMNS])[at]
    sigma[:, 3:] = np.radians(sigma[:, 3:])
    return sigma


# --------------------------------------------------------------------------------------------- PAT-B


def _patb_paths(source: Path) -> dict:
    """The .im, .con and .ori files of a PAT-B folder (at most one of each), or the one file given."""
    if source.is_file():
        return {source.suffix.lower().lstrip("."): source}
    found = {}
    for suffix in ("im", "con", "ori"):
        paths = sorted(source.glob(f"*.{suffix}"))
        if len(paths) > 1:
            raise InputError(f"FROM {source}: expected at most one *.{suffix} file, found {len(paths)} "
                             f"({', '.join(p.name for p in paths)}); give the file itself")
        if paths:
            found[suffix] = paths[0]
    return found


def _patb_to_project(source: Path, target: Path, kind: str, options: ConvertOptions) -> Conversion:
    from ..project.frame_writer import ground_points_csv, image_points_csv, images_csv

    paths = _patb_paths(source)
    cameras, crs, write_toml = _target_cameras(target, options)
    files, notes = {}, []
    camera_id = None
    if "im" in paths or "ori" in paths:
        camera_id = _camera_of_images(cameras, options, "PAT-B photos")
    if "ori" in paths:
        ids, centre, opk, lines = read_orientations(paths["ori"], options.patb_matrix)
        n = len(ids)
        files["images.csv"] = images_csv(ImageTable(ids, np.full(n, camera_id).astype(str), centre, opk,
                                                    np.full((n, 3), np.nan), np.full((n, 3), np.nan)))
    if "im" in paths:
        if cameras is None:
            raise InputError("PAT-B image coordinates are in mm: give --cameras FILE.toml (pixel size and image size), "
                             "or convert into a project folder with its project.toml")
        photos = read_image_coordinates(paths["im"])
        spec = cameras[camera_id]
        xy = photos.xy_mm + np.asarray(spec.principal_point_mm)
        col = xy[:, 0] / spec.pixel_size_mm + (spec.width - 1) / 2.0
        row = (spec.height - 1) / 2.0 - xy[:, 1] / spec.pixel_size_mm
        outside = np.flatnonzero((col < -0.5) | (col > spec.width - 0.5) | (row < -0.5) | (row > spec.height - 0.5))
        if outside.size:
            k = outside[0]
            raise ProjectFormatError(f"expected the point inside the {spec.width} x {spec.height} px image of camera "
                                     f"{camera_id!r}, found x = {photos.xy_mm[k][0]!r}, y = {photos.xy_mm[k][1]!r} mm "
                                     f"(col {col[k]:.3f}, row {row[k]:.3f})", path=photos.path,
                                     line=int(photos.lines[k]), column="x")
        differs = np.flatnonzero(np.isfinite(photos.camera_constant_mm)
                                 & (np.abs(photos.camera_constant_mm - spec.focal_length_mm) > 1e-6))
        if differs.size:
            notes.append(f"{len(differs)} photo(s) of {photos.path.name} give a camera constant other than the "
                         f"focal length of camera {camera_id!r} ({spec.focal_length_mm} mm), first on line "
                         f"{int(photos.header_lines[differs[0]])}: the camera's is used")
        observations = ImageObservationTable(photos.point_ids, photos.ids[photos.photo], np.column_stack([col, row]),
                                             np.full(len(col), np.nan))
        files["image_points.csv"] = image_points_csv(observations, np.nan)
    if "con" in paths:
        ids, xyz, lines = read_control_points(paths["con"])
        xy_sigma, z_sigma = options.control_sigma_m
        sigma = np.tile([xy_sigma, xy_sigma, z_sigma], (len(ids), 1))
        files["ground_points.csv"] = ground_points_csv(GroundPointTable(ids, xyz, sigma, np.full(len(ids), "control")))
        notes.append(f"control points weighted with sigmas {xy_sigma} m (X, Y) and {z_sigma} m (Z) (--control-sigma)")
    if write_toml:
        files["project.toml"] = _new_project_toml(cameras, "local", options.name or target.resolve().name)
        notes.append('project.toml written with crs = "local" (PAT-B files name no CRS; edit it if the coordinates '
                     "are in one)")
    if not files:
        raise InputError(f"FROM {source}: expected PAT-B files (*.im, *.con, *.ori), found none")
    return Conversion(target, files, notes)


def _project_to_patb(source: Path, target: Path, kind: str, options: ConvertOptions) -> Conversion:
    from frame.camera import FrameCamera

    from ..geodesy.block_frame import eo_to_user, points_to_user
    from .project_source import project_block

    block = project_block(source, adjusted=options.adjusted)
    images, obs = block.images, block.observations
    position, opk = eo_to_user(block, images.position, images.opk_rad)
    image_index = lookup(np.asarray(images.ids, dtype=str), np.asarray(obs.image_ids, dtype=str))
    xy = np.zeros((len(obs), 2))
    constants = np.zeros(len(images))
    for camera_id, spec in block.cameras.items():  # per camera: its images' points in bulk
        mine = np.asarray(images.camera_ids, dtype=str)[image_index] == camera_id
        measured = FrameCamera.from_spec(spec).pixel_to_focal_plane(obs.col_row[mine])
        model = spec.additional_parameter_model()
        if model is not None:  # refined coordinates: the camera's own corrections applied
            values, _ = spec.additional_parameters()
            geometry = spec.focal_plane_geometry
            measured = measured + model.correction(measured, spec.interior_mm, model.to_internal(values, geometry),
                                                   geometry)
        xy[mine] = measured - np.asarray(spec.principal_point_mm)
        constants[np.asarray(images.camera_ids, dtype=str) == camera_id] = spec.focal_length_mm
    gp = block.ground_points
    control = np.flatnonzero(gp.role == "control")
    files = {
        PATB_FILES["im"]: image_coordinates_text(images.ids, constants, obs.point_ids, image_index, xy),
        PATB_FILES["con"]: control_points_text(gp.ids[control], points_to_user(block, gp.xyz[control])),
        PATB_FILES["ori"]: orientations_text(images.ids, position, opk, options.patb_matrix),
    }
    notes = _recorded_note(block, options) + [f"{len(control)} control point(s) written with their given coordinates; "
                                              "check points are not PAT-B control"]
    return Conversion(target, files, notes)
