"""COLMAP sparse models mapped onto frame blocks and back (docs/exchange-formats.md, "COLMAP").

Conventions, exactly:

- **Pose.**  COLMAP stores the world-to-camera rotation R (unit quaternion QW, QX, QY, QZ,
  Hamilton) and translation t with x_cam = R X + t, the camera looking along its +z axis, x right,
  y down.  The project's image system looks along -z with y up, x = λ M (X - X_c).  The two
  camera systems differ by F = diag(1, -1, -1), so

      M = F R,     X_c = -R^T t          and back       R = F M,     t = -R X_c.

- **Pixels.**  COLMAP's (X, Y) count from the top-left *corner* (the centre of the top-left
  pixel is (0.5, 0.5)); the project's (col, row) from the centre of the top-left pixel:
  col = X - 0.5, row = Y - 0.5.
- **Camera.**  With the pixel size p (mm, not in the format: ``pixel_size_mm``), f = f_y p,
  x0 = (c_x - W/2) p, y0 = (H/2 - c_y) p.  SIMPLE_PINHOLE and PINHOLE with f_x = f_y are the
  plain frame camera; PINHOLE with f_x != f_y, SIMPLE_RADIAL, RADIAL and OPENCV are the set
  ``radial_tangential`` (:mod:`frame.self_calibration.radial_tangential`) with aspect =
  f_x / f_y - 1 and the model's k1, k2, p1, p2 (SIMPLE_RADIAL's k is k1): the same projection,
  nothing fitted.  Any other model is refused.  Writing takes the smallest of these models that
  holds the camera exactly; a camera with another set is written only when all its values are 0
  (a pinhole): those sets correct the measured point, COLMAP's models distort the ideal one, and
  neither can be written as the other.
- **Scale and datum.**  A COLMAP model has no metric scale and no CRS: the block is
  ``crs = "local"`` in the model's own units, and only control points (``ground_points``) can
  give it a datum.
- **Ids.**  Image ids are the NAMEs; camera and point ids are the CAMERA_ID and POINT3D_ID as
  text, unless a table of :data:`IDS_FILE` (written beside a model exported from a project)
  maps them back to the project's ids; a point's row also holds one of its observations (image,
  col, row), and a table whose observations the model does not have (a model triangulated anew,
  its points renumbered) is refused rather than applied to the wrong points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.block import (AdjustmentSettings, FrameBlock, FrameCameraSpec, GroundPointTable, ImageObservationTable,
                         ImageTable)
from frame.components import positions_of
from frame.errors import InputError
from frame.rotation import opk_from_rotation, quaternion_from_rotation, rotation_from_quaternion, rotation_matrix
from frame.self_calibration import model_for

from .colmap_model import (CAMERA_MODELS, INVALID_POINT3D_ID, ColmapCameras, ColmapImages, ColmapModel, ColmapPoints,
                           RecordSource, points2d_error)

__all__ = ["FLIP", "IDS_FILE", "ColmapReading", "block_from_model", "model_from_block", "ids_table",
           "world_from_colmap_pose", "colmap_pose_from_world", "camera_spec", "colmap_camera"]

#: The project's image axes in COLMAP's camera axes (and back): y and z reversed.
FLIP = np.diag([1.0, -1.0, -1.0])
#: The table of project ids written beside an exported model.
IDS_FILE = "project_ids.csv"
#: Observations of the ids table must match the model's to this many pixels.
ID_CHECK_PX = 1e-6


@dataclass
class ColmapReading:
    """How a COLMAP model becomes a frame block (the options of ``pushbroom convert``).

    pixel_size_mm : float
        The sensor's pixel size; COLMAP has none.  It scales f, x0, y0 in mm and nothing else (the
        adjustment works in pixels through it).
    image_sigma_px : float
        ``[defaults] image_sigma`` of the project.
    free : tuple of str
        ``free`` of every camera: names of :data:`pushbroom.project.schema.FRAME_FREE` and of the
        camera's set (a name a camera's set does not have is left out for that camera).
    name : str
        The block's name.
    """

    pixel_size_mm: float = 0.001
    image_sigma_px: float = 0.5
    free: tuple = ()
    name: str = "COLMAP model"


# --------------------------------------------------------------------------------------------- poses


def world_from_colmap_pose(quaternion_wxyz, translation):
    """(X_c (n, 3), M (n, 3, 3)) of COLMAP poses: M = F R, X_c = -R^T t (R from the normalised quaternion)."""
    r = rotation_from_quaternion(np.asarray(quaternion_wxyz, dtype=float), scalar_first=True)
    centre = -np.einsum("nji,nj->ni", r, np.asarray(translation, dtype=float))
    return centre, FLIP @ r


def colmap_pose_from_world(position, m):
    """(quaternion (n, 4) as QW QX QY QZ, t (n, 3)) of project poses: R = F M, t = -R X_c."""
    r = FLIP @ np.asarray(m, dtype=float)
    return quaternion_from_rotation(r, scalar_first=True), -np.einsum("nij,nj->ni", r, np.asarray(position, float))


def _check_quaternions(images: ColmapImages) -> None:
    with np.errstate(over="ignore", invalid="ignore"):
        norm = np.linalg.norm(images.quaternion_wxyz, axis=1)
    bad = np.flatnonzero(~(np.abs(norm - 1.0) < 1e-6))
    if bad.size:
        i = bad[0]
        raise images.source.error(f"expected a unit quaternion QW QX QY QZ, found one of norm {norm[i]:.9g} (the pose "
                                  "of this image is not a rotation)", i, "QW")


# --------------------------------------------------------------------------------------------- cameras


def camera_spec(cameras: ColmapCameras, k: int, camera_id: str, reading: ColmapReading) -> FrameCameraSpec:
    """The frame camera of COLMAP camera ``k`` (module docstring), or a refusal naming its line and model."""
    model = str(cameras.models[k])
    if model not in CAMERA_MODELS:
        raise cameras.source.error(f"expected a camera model this package maps exactly ({', '.join(CAMERA_MODELS)}), "
                                   f"found {model}: its projection is not a frame camera with a set of "
                                   "docs/self-calibration.md", k, "MODEL")
    values = dict(zip(CAMERA_MODELS[model][1], np.asarray(cameras.params[k], dtype=float)))
    fx = values.get("fx", values.get("f"))
    fy = values.get("fy", values.get("f"))
    if not (fx > 0 and fy > 0):
        raise cameras.source.error(f"expected positive focal lengths, found {fx!r} and {fy!r} px", k, "PARAMS")
    width, height = int(cameras.width[k]), int(cameras.height[k])
    p = reading.pixel_size_mm
    distortion = np.array([fx / fy - 1.0, values.get("k1", values.get("k", 0.0)), values.get("k2", 0.0),
                           values.get("p1", 0.0), values.get("p2", 0.0)])
    plain = model == "SIMPLE_PINHOLE" or (model == "PINHOLE" and fx == fy)
    set_name = "none" if plain else "radial_tangential"
    ap = model_for(set_name)
    names = ("focal_length", "principal_point") + (() if ap is None else ap.parameter_names)
    free = [n for n in reading.free if n in names or n == "self_calibration" and ap is not None]
    interior_sigma = np.array([np.nan if "focal_length" in free else 0.0] + [np.nan if "principal_point" in free
                                                                             else 0.0] * 2)
    spec = FrameCameraSpec(id=camera_id, focal_length_mm=fy * p, pixel_size_mm=p, width=width, height=height,
                           principal_point_mm=((values["cx"] - width / 2.0) * p, (height / 2.0 - values["cy"]) * p),
                           self_calibration=set_name, interior_sigma_mm=interior_sigma)
    if ap is not None:
        spec.self_calibration_values = distortion
        spec.self_calibration_sigma = np.array([np.nan if n in free or "self_calibration" in free else 0.0
                                                for n in ap.parameter_names])
        reason = ap.check_values(distortion, spec.interior_mm, spec.focal_plane_geometry)
        if reason is not None:
            raise cameras.source.error(f"expected a {model} camera whose distortion can be inverted exactly over "
                                       f"the image, found {reason}", k, "PARAMS")
    return spec


def colmap_camera(spec: FrameCameraSpec, where: str):
    """(model name, params) of a frame camera: the smallest model that holds it exactly.

    Raises
    ------
    InputError
        A set other than ``radial_tangential`` with a value other than 0 (module docstring).
    """
    p = spec.pixel_size_mm
    fy = spec.focal_length_mm / p
    x0, y0 = spec.principal_point_mm
    cx, cy = x0 / p + spec.width / 2.0, spec.height / 2.0 - y0 / p
    model = spec.additional_parameter_model()
    values = np.zeros(5) if model is None else spec.additional_parameters()[0]
    if model is not None and model.name != "radial_tangential":
        if np.any(values != 0):
            raise InputError(
                f"{where}: expected a camera COLMAP can hold (no self-calibration, the set radial_tangential, or a set "
                f"whose values are all 0), found self_calibration = {model.name!r} with values "
                f"{dict(zip(model.parameter_names, values.tolist()))}: that set corrects the measured point, COLMAP's "
                "camera models distort the ideal one, and neither is exactly the other")
        values = np.zeros(5)
    aspect, k1, k2, p1, p2 = (float(v) for v in values)
    fx = fy * (1.0 + aspect)
    if aspect == 0 and k1 == k2 == p1 == p2 == 0:
        return "SIMPLE_PINHOLE", [fy, cx, cy]
    if aspect == 0 and k2 == p1 == p2 == 0:
        return "SIMPLE_RADIAL", [fy, cx, cy, k1]
    if aspect == 0 and p1 == p2 == 0:
        return "RADIAL", [fy, cx, cy, k1, k2]
    if k1 == k2 == p1 == p2 == 0:
        return "PINHOLE", [fx, fy, cx, cy]
    return "OPENCV", [fx, fy, cx, cy, k1, k2, p1, p2]


# --------------------------------------------------------------------------------------------- ids


@dataclass
class _IdMap:
    """Project ids of COLMAP ids: cameras (CAMERA_ID -> id) and points (POINT3D_IDs, their ids)."""

    cameras: dict
    point3d_ids: np.ndarray
    point_names: np.ndarray

    def point_name(self, point3d_ids: np.ndarray) -> np.ndarray:
        """The project id of every POINT3D_ID: from the table, else the number as text."""
        k = lookup(self.point3d_ids, point3d_ids)
        return np.where(k >= 0, self.point_names[np.maximum(k, 0)] if len(self.point_names) else "",
                        point3d_ids.astype(str))


def lookup(haystack, needles) -> np.ndarray:
    """Index into ``haystack`` (unique values) of every entry of ``needles``, -1 where absent (one sorted search)."""
    haystack, needles = np.asarray(haystack), np.asarray(needles)
    order = np.argsort(haystack, kind="stable")
    at = np.minimum(np.searchsorted(haystack[order], needles), max(len(haystack) - 1, 0))
    found = (haystack[order][at] == needles) if len(haystack) else np.zeros(len(needles), dtype=bool)
    return np.where(found, order[at], -1).astype(np.int64)


def _read_ids(folder, model: ColmapModel) -> _IdMap | None:
    """The ids table beside the model, checked against the model's observations; None without one."""
    from ..project.schema import EXCHANGE_IDS

    path = None if folder is None else folder / IDS_FILE
    if path is None or not path.exists():
        return None
    table = EXCHANGE_IDS.read_file(path)
    kind = EXCHANGE_IDS.values(table, "kind")
    colmap = EXCHANGE_IDS.values(table, "colmap_id")
    project = EXCHANGE_IDS.values(table, "project_id")
    cameras = {int(c): str(p) for k, c, p in zip(kind, colmap, project) if k == "camera"}
    rows = np.flatnonzero(kind == "point")
    point_ids = colmap[rows].astype(np.int64)
    images, points = model.images, model.points
    unknown = np.flatnonzero(lookup(points.ids, point_ids) < 0)
    if unknown.size:
        k = unknown[0]
        raise table.error(f"expected a POINT3D_ID of the model in {points.source.path}, found {point_ids[k]}: the table "
                          "belongs to another model", int(rows[k]), "colmap_id")
    # One observation per mapped point must be in the model: image NAME, POINT3D_ID and (X, Y).
    image_name = EXCHANGE_IDS.values(table, "image")[rows]
    col, row = EXCHANGE_IDS.values(table, "col")[rows], EXCHANGE_IDS.values(table, "row")[rows]
    image = lookup(images.names.astype(str), image_name.astype(str))
    observed = np.rec.fromarrays([images.point2d_image, images.point3d_ids])
    wanted = np.rec.fromarrays([image, point_ids])
    j = lookup(observed, wanted)
    xy = images.xy[np.maximum(j, 0)] - 0.5 if len(images.xy) else np.zeros((len(j), 2))
    bad = np.flatnonzero((j < 0) | (image < 0) | (np.max(np.abs(xy - np.column_stack([col, row])), axis=1)
                                                  > ID_CHECK_PX))
    if bad.size:
        k = bad[0]
        found = ("no such observation" if j[k] < 0 or image[k] < 0 else
                 f"col {xy[k][0]!r}, row {xy[k][1]!r}")
        raise table.error(f"expected the model to observe point {point_ids[k]} in image {str(image_name[k])!r} at "
                          f"col {col[k]!r}, row {row[k]!r}, found {found}: the model's points were renumbered since "
                          "the table was written; remove the table to use the POINT3D_IDs", int(rows[k]), "colmap_id")
    return _IdMap(cameras, point_ids, project[rows].astype(str))


def ids_table(camera_ids: list, point_rows: dict) -> str:
    """The ids table of an exported model: ``kind,colmap_id,project_id,image,col,row`` (docs/exchange-formats.md)."""
    from ..project.frame_writer import csv_field

    lines = ["kind,colmap_id,project_id,image,col,row"]
    lines += [f"camera,{k + 1},{csv_field(c)},,," for k, c in enumerate(camera_ids)]
    lines += [f"point,{colmap_id},{csv_field(p)},{csv_field(image)},{col!r},{row!r}"
              for colmap_id, (p, image, col, row) in point_rows.items()]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------- model -> block


def block_from_model(model: ColmapModel, reading: ColmapReading | None = None,
                     ground_points: GroundPointTable | None = None) -> FrameBlock:
    """The frame block of a checked COLMAP model (:func:`.colmap_model.check_model`), ``crs = "local"``.

    Images: NAME as id, the pose by the module's formulas, free (no sigmas).  Image points: every
    2D point with a 3D point, col = X - 0.5, row = Y - 0.5, the default sigma.  Ground points:
    ``ground_points`` (control and check points by their ids) or none: the 3D points are tie
    points, intersected afresh by the adjustment.
    """
    reading = reading or ColmapReading()
    cameras, images = model.cameras, model.images
    ids = _read_ids(model.folder, model)
    camera_names = {int(c): (ids.cameras.get(int(c), str(int(c))) if ids else str(int(c))) for c in cameras.ids}
    specs = {}
    for k, c in enumerate(cameras.ids):
        spec = camera_spec(cameras, k, camera_names[int(c)], reading)
        specs[spec.id] = spec
    _check_quaternions(images)
    centre, m = world_from_colmap_pose(images.quaternion_wxyz, images.translation)
    omega, phi, kappa = opk_from_rotation(m)
    n = len(images)
    table = ImageTable(ids=images.names.astype(str), camera_ids=np.array([camera_names[int(c)] for c in images.camera_ids],
                                                                           dtype=str),
                       position=centre, opk_rad=np.column_stack([omega, phi, kappa]),
                       position_sigma=np.full((n, 3), np.nan), opk_sigma_rad=np.full((n, 3), np.nan))
    used = images.point3d_ids != INVALID_POINT3D_ID
    image_of = images.point2d_image[used]
    point3d = images.point3d_ids[used]
    point_names = ids.point_name(point3d) if ids else point3d.astype(str)
    col_row = images.xy[used] - 0.5
    _check_inside(images, cameras, np.flatnonzero(used), col_row)
    _check_single_observations(images, image_of, point3d, np.flatnonzero(used))
    observations = ImageObservationTable(point_ids=point_names, image_ids=table.ids[image_of], col_row=col_row,
                                         sigma_px=np.full(len(col_row), float(reading.image_sigma_px)))
    empty = GroundPointTable(np.zeros(0, str), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, str))
    return FrameBlock(name=reading.name, crs="local", cameras=specs, images=table,
                      ground_points=empty if ground_points is None else ground_points, observations=observations,
                      settings=AdjustmentSettings(), default_image_sigma_px=float(reading.image_sigma_px))


def _check_inside(images: ColmapImages, cameras: ColmapCameras, rows: np.ndarray, col_row: np.ndarray) -> None:
    """Every used 2D point on its image: 0 <= X <= WIDTH, 0 <= Y <= HEIGHT (the project's -0.5 .. W - 0.5)."""
    index = {int(c): k for k, c in enumerate(cameras.ids)}
    camera_of_image = np.array([index[int(c)] for c in images.camera_ids], dtype=np.int64)
    image_of = images.point2d_image[rows]
    size = np.column_stack([cameras.width, cameras.height])[camera_of_image[image_of]]
    outside = np.flatnonzero(np.any((col_row < -0.5) | (col_row > size - 0.5), axis=1))
    if outside.size:
        k = outside[0]
        i = int(image_of[k])
        raise points2d_error(images, i, f"expected the 2D points of image {str(images.names[i])!r} inside its "
                                        f"{size[k][0]} x {size[k][1]} camera, found X = {images.xy[rows[k]][0]!r}, "
                                        f"Y = {images.xy[rows[k]][1]!r} (2D point {int(images.point2d_index[rows[k]])}, "
                                        f"POINT3D_ID {int(images.point3d_ids[rows[k]])})")


def _check_single_observations(images: ColmapImages, image_of: np.ndarray, point3d: np.ndarray, rows: np.ndarray):
    """A 3D point is observed at most once per image (the project measures a point once per image)."""
    pair = np.column_stack([image_of, point3d])
    order = np.lexsort((point3d, image_of))
    repeated = np.flatnonzero(np.all(pair[order][1:] == pair[order][:-1], axis=1))
    if repeated.size:
        k = order[repeated[0] + 1]
        i = int(image_of[k])
        raise points2d_error(images, i, f"expected each 3D point once per image, found POINT3D_ID {int(point3d[k])} "
                                        f"twice in image {str(images.names[i])!r} (2D points "
                                        f"{int(images.point2d_index[rows[order[repeated[0]]]])} and "
                                        f"{int(images.point2d_index[rows[k]])}): the project measures a point once "
                                        "per image")


# --------------------------------------------------------------------------------------------- block -> model


def _colmap_point_ids(point_ids: np.ndarray) -> np.ndarray:
    """POINT3D_IDs for the project's point ids: the ids themselves when every one is a plain
    non-negative integer (``17``, not ``017``), else 1, 2, ... in order."""
    texts = [str(p) for p in point_ids]
    if texts and all(t.isdigit() and t.isascii() and str(int(t)) == t and int(t) < 10 ** 15 for t in texts):
        return np.array([int(t) for t in texts], dtype=np.int64)
    return np.arange(1, len(texts) + 1, dtype=np.int64)


def model_from_block(block: FrameBlock, point_ids: np.ndarray, point_xyz: np.ndarray,
                     point_error_px: np.ndarray | None = None, where: str = "project.toml"):
    """The COLMAP model of a frame block, and the text of its ids table.

    Parameters
    ----------
    block : FrameBlock
        Cameras, images (EO) and observations; coordinates taken as they are (Cartesian).
    point_ids, point_xyz : ndarray (k,), (k, 3)
        The 3D points: adjusted, or the approximations of the adjustment.  Observations of other
        points are written as 2D points without a 3D point (POINT3D_ID -1).
    point_error_px : ndarray (k,) or None
        Mean reprojection error of each point (ERROR); -1 (unknown) when None.
    where : str
        Where the cameras were read (for the refusal of a camera COLMAP cannot hold).

    Returns
    -------
    (ColmapModel, str)
    """
    camera_ids = list(block.cameras)
    camera_number = {c: k + 1 for k, c in enumerate(camera_ids)}
    models, params = [], []
    for k, c in enumerate(camera_ids):
        name, values = colmap_camera(block.cameras[c], f"{where}, camera {c!r} (cameras[{k}])")
        models.append(name)
        params.append(np.array(values, dtype=float))
    specs = [block.cameras[c] for c in camera_ids]
    cameras = ColmapCameras(np.arange(1, len(camera_ids) + 1, dtype=np.int64), np.array(models, dtype=str),
                            np.array([s.width for s in specs], dtype=np.int64),
                            np.array([s.height for s in specs], dtype=np.int64), params, RecordSource(None))
    im = block.images
    m = rotation_matrix(im.opk_rad[:, 0], im.opk_rad[:, 1], im.opk_rad[:, 2]).reshape(-1, 3, 3)
    quaternion, translation = colmap_pose_from_world(im.position, m)
    obs = block.observations
    obs_image = positions_of(im.ids, obs.image_ids, "image")
    order = np.argsort(obs_image, kind="stable")  # grouped by image, each image's in file order
    counts = np.bincount(obs_image, minlength=len(im))
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    colmap_ids = _colmap_point_ids(point_ids)
    owner = lookup(np.asarray(point_ids, dtype=str), np.asarray(obs.point_ids, dtype=str)[order])
    obs_point3d = np.where(owner >= 0, colmap_ids[np.maximum(owner, 0)] if len(colmap_ids) else -1,
                           INVALID_POINT3D_ID).astype(np.int64)
    images = ColmapImages(np.arange(1, len(im) + 1, dtype=np.int64), quaternion, translation,
                          np.array([camera_number[str(c)] for c in im.camera_ids], dtype=np.int64),
                          np.asarray(im.ids, dtype=str), start, obs.col_row[order] + 0.5, obs_point3d,
                          RecordSource(None))
    # Tracks: every 2D point with a 3D point, grouped by point in the order of point_ids.
    with_point = np.flatnonzero(owner >= 0)
    by_point = with_point[np.argsort(owner[with_point], kind="stable")]
    length = np.bincount(owner[with_point], minlength=len(colmap_ids))
    track_start = np.concatenate([[0], np.cumsum(length)]).astype(np.int64)
    track_image = images.point2d_image[by_point] + 1
    track_point2d = images.point2d_index[by_point]
    error = np.full(len(colmap_ids), -1.0) if point_error_px is None else np.asarray(point_error_px, dtype=float)
    points = ColmapPoints(colmap_ids, np.asarray(point_xyz, dtype=float).reshape(-1, 3),
                          np.zeros((len(colmap_ids), 3), dtype=np.uint8), error, track_start, track_image,
                          track_point2d, RecordSource(None))
    first = {}
    for k in range(len(colmap_ids)):  # one verification observation per point (the first of its track)
        if length[k]:
            j = by_point[track_start[k]]
            col, row = (images.xy[j] - 0.5).tolist()
            first[int(colmap_ids[k])] = (str(point_ids[k]), str(im.ids[images.point2d_image[j]]), col, row)
    return ColmapModel(cameras, images, points), ids_table(camera_ids, first)
