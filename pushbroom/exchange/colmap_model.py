"""A COLMAP sparse model in memory: cameras, images with their 2D points, 3D points with their tracks.

The text (:mod:`.colmap_text`) and binary (:mod:`.colmap_binary`) readers build a
:class:`ColmapModel`, the writers take one, and :mod:`.colmap_project` maps it to and from a
frame project.  Arrays only (no object per point), in the file's order:

- :class:`ColmapCameras`: ``CAMERA_ID``, model name, width, height and the model's parameters;
- :class:`ColmapImages`: ``IMAGE_ID``, the world-to-camera rotation as a unit quaternion
  (QW, QX, QY, QZ, Hamilton convention) and translation (TX, TY, TZ), ``CAMERA_ID``, ``NAME``,
  and the 2D points of every image as one array (``X, Y`` pixels, corner-based; ``POINT3D_ID``,
  -1 for a keypoint without a 3D point) sliced by ``points2d_start``;
- :class:`ColmapPoints`: ``POINT3D_ID``, X, Y, Z, R, G, B, ERROR and the track of every point
  (``IMAGE_ID``, ``POINT2D_IDX``) as one array sliced by ``track_start``.

Every record remembers where it was read (:class:`RecordSource`: the file and the line of a text
record, the byte offset of a binary one), so that :func:`check_model` and the project mapping
name the file, line (or record) and field of whatever they refuse.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from frame.errors import ProjectFormatError

__all__ = ["CAMERA_MODELS", "CAMERA_MODEL_IDS", "RecordSource", "ColmapCameras", "ColmapImages", "ColmapPoints",
           "ColmapModel", "check_model", "points2d_error", "INVALID_POINT3D_ID"]

#: The perspective camera models of the format that this package maps exactly (name -> (model id,
#: parameter names in file order)); docs/exchange-formats.md.  Other models are refused by name.
CAMERA_MODELS = {
    "SIMPLE_PINHOLE": (0, ("f", "cx", "cy")),
    "PINHOLE": (1, ("fx", "fy", "cx", "cy")),
    "SIMPLE_RADIAL": (2, ("f", "cx", "cy", "k")),
    "RADIAL": (3, ("f", "cx", "cy", "k1", "k2")),
    "OPENCV": (4, ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")),
}
#: Every model id of the format and its name and number of parameters (to read a binary file past
#: the cameras this package does not map, and to name them when refusing them).
CAMERA_MODEL_IDS = {
    0: ("SIMPLE_PINHOLE", 3), 1: ("PINHOLE", 4), 2: ("SIMPLE_RADIAL", 4), 3: ("RADIAL", 5), 4: ("OPENCV", 8),
    5: ("OPENCV_FISHEYE", 8), 6: ("FULL_OPENCV", 12), 7: ("FOV", 5), 8: ("SIMPLE_RADIAL_FISHEYE", 4),
    9: ("RADIAL_FISHEYE", 5), 10: ("THIN_PRISM_FISHEYE", 12), 11: ("RAD_TAN_THIN_PRISM_FISHEYE", 16),
}
#: POINT3D_ID of a 2D point without a 3D point (-1 in text files, 2^64 - 1 in binary files).
INVALID_POINT3D_ID = -1


@dataclass(frozen=True)
class RecordSource:
    """Where the records of one file were read: the path and, per record, its 1-based line (text) or
    byte offset (binary)."""

    path: Path
    lines: np.ndarray | None = None
    offsets: np.ndarray | None = None

    def error(self, message: str, index: int | None = None, column: str | None = None) -> ProjectFormatError:
        """A ProjectFormatError at record ``index`` (0-based; None: the file) and ``column`` (a field name)."""
        if index is None:
            return ProjectFormatError(message, path=self.path, column=column)
        if self.lines is not None:
            return ProjectFormatError(message, path=self.path, line=int(self.lines[index]), column=column)
        offset = "" if self.offsets is None else f" at byte {int(self.offsets[index])}"
        return ProjectFormatError(f"record {index + 1}{offset}: {message}", path=self.path, column=column)

    def take(self, rows: np.ndarray) -> "RecordSource":
        pick = (lambda a: None if a is None else np.asarray(a)[rows])
        return RecordSource(self.path, pick(self.lines), pick(self.offsets))


@dataclass
class ColmapCameras:
    """``cameras.txt`` / ``cameras.bin``: ids (int64), model names, width, height (int64), params (list of float arrays)."""

    ids: np.ndarray
    models: np.ndarray
    width: np.ndarray
    height: np.ndarray
    params: list
    source: RecordSource = None

    def __len__(self) -> int:
        return len(self.ids)


@dataclass
class ColmapImages:
    """``images.txt`` / ``images.bin``.

    Attributes
    ----------
    ids, camera_ids : ndarray of int64, shape (n,)
    quaternion_wxyz : ndarray, shape (n, 4)
        World-to-camera rotation (QW, QX, QY, QZ) as read (normalised by the project mapping).
    translation : ndarray, shape (n, 3)
        (TX, TY, TZ): x_camera = R X + t.
    names : ndarray of str, shape (n,)
    points2d_start : ndarray of int64, shape (n + 1,)
        The 2D points of image i are ``xy[points2d_start[i]:points2d_start[i + 1]]``.
    xy : ndarray, shape (m, 2)
        Pixel coordinates with (0, 0) the top-left corner of the image (pixel centres at .5).
    point3d_ids : ndarray of int64, shape (m,)
        POINT3D_ID of each 2D point, :data:`INVALID_POINT3D_ID` for none.
    points2d_lines : ndarray of int64 or None
        Text files: the line of each image's POINTS2D list.
    """

    ids: np.ndarray
    quaternion_wxyz: np.ndarray
    translation: np.ndarray
    camera_ids: np.ndarray
    names: np.ndarray
    points2d_start: np.ndarray
    xy: np.ndarray
    point3d_ids: np.ndarray
    source: RecordSource = None
    points2d_lines: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def point2d_image(self) -> np.ndarray:
        """Index (into the image arrays) of the image of every 2D point, shape (m,)."""
        return np.repeat(np.arange(len(self.ids)), np.diff(self.points2d_start))

    @property
    def point2d_index(self) -> np.ndarray:
        """POINT2D_IDX of every 2D point: its 0-based position in its image's list, shape (m,)."""
        return np.arange(len(self.xy)) - np.repeat(self.points2d_start[:-1], np.diff(self.points2d_start))


@dataclass
class ColmapPoints:
    """``points3D.txt`` / ``points3D.bin``: ids (int64), xyz (k, 3), rgb (k, 3) uint8, error (k,), and the
    tracks: point i has the elements ``track_start[i]:track_start[i + 1]`` of ``track_image`` (IMAGE_ID)
    and ``track_point2d`` (POINT2D_IDX)."""

    ids: np.ndarray
    xyz: np.ndarray
    rgb: np.ndarray
    error: np.ndarray
    track_start: np.ndarray
    track_image: np.ndarray
    track_point2d: np.ndarray
    source: RecordSource = None

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def track_point(self) -> np.ndarray:
        """Index (into the point arrays) of the point of every track element."""
        return np.repeat(np.arange(len(self.ids)), np.diff(self.track_start))


@dataclass
class ColmapModel:
    """A sparse model: the three files' contents and the folder they came from (or go to)."""

    cameras: ColmapCameras
    images: ColmapImages
    points: ColmapPoints
    folder: Path | None = None
    notes: list = field(default_factory=list)


def _first_duplicate(ids: np.ndarray):
    """(index of the first repeated id, index of its first occurrence), or None."""
    if len(ids) < 2:
        return None
    order = np.argsort(ids, kind="stable")
    repeated = np.flatnonzero(ids[order][1:] == ids[order][:-1])
    if repeated.size == 0:
        return None
    pairs = [(order[k + 1], order[k]) for k in repeated]
    later, first = min(pairs)
    return int(later), int(first)


def _where(source: RecordSource, index: int) -> str:
    if source.lines is not None:
        return f"line {int(source.lines[index])}"
    return f"record {index + 1}"


def _check_unique(ids: np.ndarray, source: RecordSource, column: str, what: str) -> None:
    duplicate = _first_duplicate(ids)
    if duplicate is not None:
        later, first = duplicate
        raise source.error(f"expected each {what} once, found {ids[later]} again (first at {_where(source, first)})",
                           later, column)


def check_model(model: ColmapModel) -> None:
    """Refuse an inconsistent model, naming the file, line (or record) and field.

    Unique CAMERA_ID, IMAGE_ID, NAME and POINT3D_ID; every image's CAMERA_ID is a camera of
    the model; every POINT3D_ID of a 2D point is a point of points3D; every track element
    (IMAGE_ID, POINT2D_IDX) is a 2D point of that image that refers back to the point, and every
    2D point with a POINT3D_ID is in that point's track.
    """
    cameras, images, points = model.cameras, model.images, model.points
    _check_unique(cameras.ids, cameras.source, "CAMERA_ID", "CAMERA_ID")
    _check_unique(images.ids, images.source, "IMAGE_ID", "IMAGE_ID")
    duplicate = _first_duplicate(images.names)
    if duplicate is not None:
        later, first = duplicate
        raise images.source.error(f"expected each image NAME once (it becomes the image id), found "
                                  f"{str(images.names[later])!r} again (first at {_where(images.source, first)})",
                                  later, "NAME")
    _check_unique(points.ids, points.source, "POINT3D_ID", "POINT3D_ID")
    unknown = np.flatnonzero(~np.isin(images.camera_ids, cameras.ids))
    if unknown.size:
        i = unknown[0]
        raise images.source.error(f"expected a CAMERA_ID of {cameras.source.path.name}, found {images.camera_ids[i]}",
                                  i, "CAMERA_ID")
    referenced = images.point3d_ids != INVALID_POINT3D_ID
    missing = np.flatnonzero(referenced & ~np.isin(images.point3d_ids, points.ids))
    if missing.size:
        k = missing[0]
        i = int(images.point2d_image[k])
        raise points2d_error(images, i, f"expected a POINT3D_ID of {points.source.path.name} or -1, found "
                                         f"{images.point3d_ids[k]} (2D point {int(images.point2d_index[k])})")
    _check_tracks(images, points, referenced)


def points2d_error(images: ColmapImages, image: int, message: str) -> ProjectFormatError:
    """A refusal of a POINTS2D list: its line in images.txt, or the image record of images.bin."""
    if images.points2d_lines is not None:
        return ProjectFormatError(message, path=images.source.path, line=int(images.points2d_lines[image]),
                                  column="POINTS2D")
    return images.source.error(f"image {images.ids[image]}: {message}", image, "POINTS2D")


def _check_tracks(images: ColmapImages, points: ColmapPoints, referenced: np.ndarray) -> None:
    """Tracks and 2D points agree both ways (vectorised over all elements)."""
    order = np.argsort(images.ids)
    sorted_ids = images.ids[order]
    position = np.searchsorted(sorted_ids, points.track_image)
    position = np.minimum(position, max(len(sorted_ids) - 1, 0))
    known = (sorted_ids[position] == points.track_image) if len(sorted_ids) else np.zeros(len(position), bool)
    element_point = points.track_point
    bad = np.flatnonzero(~known)
    if bad.size:
        e = bad[0]
        raise points.source.error(f"expected track IMAGE_IDs of {images.source.path.name}, found {points.track_image[e]} "
                                  f"in the track of point {points.ids[element_point[e]]}", int(element_point[e]), "TRACK")
    image_index = order[position]
    count = np.diff(images.points2d_start)[image_index]
    inside = (points.track_point2d >= 0) & (points.track_point2d < count)
    bad = np.flatnonzero(~inside)
    if bad.size:
        e = bad[0]
        raise points.source.error(
            f"expected POINT2D_IDX below {count[e]} (the 2D points of image {points.track_image[e]}), found "
            f"{points.track_point2d[e]} in the track of point {points.ids[element_point[e]]}", int(element_point[e]),
            "TRACK")
    flat = images.points2d_start[image_index] + points.track_point2d
    back = images.point3d_ids[flat] != points.ids[element_point]
    bad = np.flatnonzero(back)
    if bad.size:
        e = bad[0]
        raise points.source.error(
            f"expected the 2D point {points.track_point2d[e]} of image {points.track_image[e]} to refer to point "
            f"{points.ids[element_point[e]]}, found POINT3D_ID {images.point3d_ids[flat[e]]} there",
            int(element_point[e]), "TRACK")
    in_track = np.zeros(len(images.point3d_ids), dtype=bool)
    in_track[flat] = True
    orphan = np.flatnonzero(referenced & ~in_track)
    if orphan.size:
        k = orphan[0]
        i = int(images.point2d_image[k])
        raise points2d_error(images, i, f"2D point {int(images.point2d_index[k])} refers to point "
                                         f"{images.point3d_ids[k]}, whose track does not hold it")
