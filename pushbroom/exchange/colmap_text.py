"""COLMAP sparse models as text: ``cameras.txt``, ``images.txt``, ``points3D.txt`` (docs/exchange-formats.md).

Reading follows the format's own reader: lines whose first non-blank character is ``#`` and
blank lines are skipped, except the line after an image's header, which is that image's
POINTS2D list even when it is empty.  Fields are separated by blanks; an image NAME is one field
(a name with blanks cannot be written in this format, so the writer refuses it).  Numbers are
read in bulk: the numeric fields of points3D.txt with one numpy call over the whole file, each
image's POINTS2D list with one; only when a call fails is the file searched for the offending
line and field, to name them.  Writing uses the shortest text that reads back to the same double (at
most 17 significant digits), so that text models read back bit for bit.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from frame.errors import ProjectFormatError

from .colmap_model import CAMERA_MODEL_IDS, ColmapCameras, ColmapImages, ColmapModel, ColmapPoints, RecordSource
from .text_fields import integer, number, text_lines

__all__ = ["read_text_model", "text_model_files", "TEXT_FILES"]

TEXT_FILES = ("cameras.txt", "images.txt", "points3D.txt")
_PARAMETER_COUNTS = {name: count for name, count in CAMERA_MODEL_IDS.values()}
_UINT32_MAX = 2 ** 32 - 1
#: POINT3D_IDs are read through float64 in bulk: exact below 2^53.
_ID_LIMIT = 2 ** 53


def _lines(path: Path) -> list:
    return text_lines(path, "expected this file of a COLMAP text model, found none")


def _is_skipped(line: str) -> bool:
    stripped = line.strip()
    return not stripped or stripped.startswith("#")


def _data_lines(lines: list):
    """(1-based line numbers, lines) of the records: no comments, no blank lines."""
    numbers = [i + 1 for i, line in enumerate(lines) if not _is_skipped(line)]
    return np.array(numbers, dtype=np.int64), [lines[n - 1] for n in numbers]


def _bulk_numbers(text: str):
    """All blank-separated numbers of ``text`` as float64, or None when a field is not a number."""
    if not text.isascii():
        return None  # the slow path names the field (numbers are ASCII)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy < 2 warns (and stops) where numpy 2 raises
        try:
            return np.fromstring(text, sep=" ")
        except (ValueError, DeprecationWarning):
            return None


# --------------------------------------------------------------------------------------------- reading


def read_cameras_text(path: Path) -> ColmapCameras:
    """``cameras.txt``: ``CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]`` per line."""
    numbers, lines = _data_lines(_lines(path))
    ids, models, width, height, params = [], [], [], [], []
    for line_number, line in zip(numbers, lines):  # one line per camera: a handful
        fields = line.split()
        if len(fields) < 4:
            raise ProjectFormatError(f"expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[], found {len(fields)} fields",
                                     path=path, line=int(line_number))
        ids.append(integer(fields[0], path, line_number, "CAMERA_ID", 0, _UINT32_MAX))
        model = fields[1]
        if model not in _PARAMETER_COUNTS:
            raise ProjectFormatError(f"expected a camera model of the format ({', '.join(_PARAMETER_COUNTS)}), "
                                     f"found {model!r}", path=path, line=int(line_number), column="MODEL")
        models.append(model)
        width.append(integer(fields[2], path, line_number, "WIDTH", 1, 10 ** 6))
        height.append(integer(fields[3], path, line_number, "HEIGHT", 1, 10 ** 6))
        count = _PARAMETER_COUNTS[model]
        if len(fields) - 4 != count:
            raise ProjectFormatError(f"expected {count} PARAMS for the model {model}, found {len(fields) - 4}",
                                     path=path, line=int(line_number), column="PARAMS")
        params.append(np.array([number(t, path, line_number, "PARAMS") for t in fields[4:]]))
    return ColmapCameras(np.array(ids, dtype=np.int64), np.array(models, dtype=str), np.array(width, dtype=np.int64),
                         np.array(height, dtype=np.int64), params, RecordSource(path, lines=numbers))


_IMAGE_FIELDS = ("IMAGE_ID", "QW", "QX", "QY", "QZ", "TX", "TY", "TZ", "CAMERA_ID", "NAME")


def read_images_text(path: Path) -> ColmapImages:
    """``images.txt``: two lines per image, the header and its POINTS2D list (``X Y POINT3D_ID`` triples)."""
    lines = _lines(path)
    headers, point_lines = [], []
    k = 0
    while k < len(lines):
        if _is_skipped(lines[k]):
            k += 1
            continue
        headers.append(k)
        point_lines.append(k + 1)  # the next physical line, even blank; beyond the end: no points
        k += 2
    n = len(headers)
    ids = np.zeros(n, dtype=np.int64)
    pose = np.zeros((n, 7))
    camera_ids = np.zeros(n, dtype=np.int64)
    names = []
    counts = np.zeros(n, dtype=np.int64)
    xy_parts, id_parts = [], []
    for i, (h, p) in enumerate(zip(headers, point_lines)):  # per image; each POINTS2D list in one call
        line_number = h + 1
        fields = lines[h].split()
        if len(fields) != len(_IMAGE_FIELDS):
            extra = " (an image NAME cannot hold blanks)" if len(fields) > len(_IMAGE_FIELDS) else ""
            raise ProjectFormatError(f"expected the {len(_IMAGE_FIELDS)} fields {' '.join(_IMAGE_FIELDS)}, found "
                                     f"{len(fields)}{extra}", path=path, line=line_number)
        ids[i] = integer(fields[0], path, line_number, "IMAGE_ID", 0, _UINT32_MAX)
        pose[i] = [number(t, path, line_number, c) for t, c in zip(fields[1:8], _IMAGE_FIELDS[1:8])]
        camera_ids[i] = integer(fields[8], path, line_number, "CAMERA_ID", 0, _UINT32_MAX)
        names.append(fields[9])
        xy, point_ids = _points2d(lines[p] if p < len(lines) else "", path, p + 1)
        counts[i] = len(xy)
        xy_parts.append(xy)
        id_parts.append(point_ids)
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    xy = np.concatenate(xy_parts) if xy_parts else np.zeros((0, 2))
    point_ids = np.concatenate(id_parts) if id_parts else np.zeros(0, dtype=np.int64)
    return ColmapImages(ids, pose[:, :4], pose[:, 4:], camera_ids, np.array(names, dtype=str), start, xy, point_ids,
                        RecordSource(path, lines=np.array(headers, dtype=np.int64) + 1),
                        points2d_lines=np.array(point_lines, dtype=np.int64) + 1)


def _points2d(line: str, path: Path, line_number: int):
    """One POINTS2D list: (xy (m, 2), POINT3D_IDs (m,))."""
    fields = line.split()
    if len(fields) % 3:
        raise ProjectFormatError(f"expected the POINTS2D list as X Y POINT3D_ID triples, found {len(fields)} fields "
                                 "(not a multiple of 3)", path=path, line=line_number, column="POINTS2D")
    values = _bulk_numbers(line) if fields else np.zeros(0)
    if values is None or len(values) != len(fields) or not np.all(np.isfinite(values)):
        for k, token in enumerate(fields):
            column = ("X", "Y", "POINT3D_ID")[k % 3]
            if column == "POINT3D_ID":
                integer(token, path, line_number, column, -1, _ID_LIMIT - 1)
            else:
                number(token, path, line_number, column)
    triples = values.reshape(-1, 3)
    point_ids = triples[:, 2]
    bad = np.flatnonzero((point_ids != np.floor(point_ids)) | (point_ids < -1) | (point_ids >= _ID_LIMIT))
    if bad.size:
        raise ProjectFormatError(f"expected a POINT3D_ID (an integer, -1 for none), found {fields[3 * bad[0] + 2]!r} "
                                 f"(2D point {bad[0]})", path=path, line=line_number, column="POINTS2D")
    return triples[:, :2].copy(), point_ids.astype(np.int64)


def read_points_text(path: Path) -> ColmapPoints:
    """``points3D.txt``: ``POINT3D_ID X Y Z R G B ERROR TRACK[]`` per line, TRACK as ``IMAGE_ID POINT2D_IDX`` pairs.

    The fields of all lines are converted in one numpy call; each line's field count gives its
    track length.
    """
    numbers, lines = _data_lines(_lines(path))
    counts = np.fromiter(map(len, map(str.split, lines)), dtype=np.int64, count=len(lines))
    short = np.flatnonzero((counts < 8) | ((counts - 8) % 2 == 1))
    if short.size:
        k = short[0]
        raise ProjectFormatError(f"expected POINT3D_ID X Y Z R G B ERROR and IMAGE_ID POINT2D_IDX pairs, found "
                                 f"{counts[k]} fields", path=path, line=int(numbers[k]))
    values = _bulk_numbers("\n".join(lines)) if lines else np.zeros(0)
    if values is None or len(values) != counts.sum():
        _locate_bad_field(path, numbers, lines)
    start = (np.cumsum(counts) - counts).astype(np.int64)
    head = values[start[:, None] + np.arange(8)] if len(lines) else np.zeros((0, 8))
    _check_head(path, numbers, head)
    track_length = (counts - 8) // 2
    track_start = np.concatenate([[0], np.cumsum(track_length)]).astype(np.int64)
    element = np.arange(track_start[-1]) - np.repeat(track_start[:-1], track_length)
    position = np.repeat(start + 8, track_length) + 2 * element
    pairs = np.column_stack([values[position], values[position + 1]]) if len(position) else np.zeros((0, 2))
    bad = np.flatnonzero(np.any((pairs != np.floor(pairs)) | (pairs < 0) | (pairs > _UINT32_MAX), axis=1))
    if bad.size:
        line = int(numbers[np.repeat(np.arange(len(lines)), track_length)[bad[0]]])
        raise ProjectFormatError(f"expected TRACK pairs of integers IMAGE_ID POINT2D_IDX (0 .. {_UINT32_MAX}), found "
                                 f"{pairs[bad[0]][0]:.17g} {pairs[bad[0]][1]:.17g}", path=path, line=line, column="TRACK")
    return ColmapPoints(head[:, 0].astype(np.int64), head[:, 1:4].copy(), head[:, 4:7].astype(np.uint8),
                        head[:, 7].copy(), track_start, pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64),
                        RecordSource(path, lines=numbers))


_POINT_FIELDS = ("POINT3D_ID", "X", "Y", "Z", "R", "G", "B", "ERROR")


def _check_head(path: Path, numbers: np.ndarray, head: np.ndarray) -> None:
    """Finite values, integer ids in range, colours 0 .. 255."""
    checks = [
        (0, lambda v: (v == np.floor(v)) & (v >= 0) & (v < _ID_LIMIT), f"an integer POINT3D_ID in 0 .. 2^53 - 1"),
        *((c, np.isfinite, "a finite number") for c in (1, 2, 3, 7)),
        *((c, lambda v: (v == np.floor(v)) & (v >= 0) & (v <= 255), "an integer colour 0 .. 255") for c in (4, 5, 6)),
    ]
    for column, test, expected in checks:
        with np.errstate(invalid="ignore"):
            bad = np.flatnonzero(~test(head[:, column]))
        if bad.size:
            raise ProjectFormatError(f"expected {expected}, found {head[bad[0], column]:.17g}", path=path,
                                     line=int(numbers[bad[0]]), column=_POINT_FIELDS[column])


def _locate_bad_field(path: Path, numbers: np.ndarray, lines: list):
    """Raise for the first field of points3D.txt that is not a number (the slow path of a failed bulk read)."""
    for line_number, line in zip(numbers, lines):
        for k, token in enumerate(line.split()):
            column = _POINT_FIELDS[k] if k < 8 else "TRACK"
            number(token, path, int(line_number), column)
    raise ProjectFormatError("expected numbers, found text that could not be read as numbers", path=path)


def read_text_model(folder) -> ColmapModel:
    """The three text files of ``folder`` (not yet checked for consistency: :func:`.colmap_model.check_model`)."""
    folder = Path(folder)
    return ColmapModel(read_cameras_text(folder / TEXT_FILES[0]), read_images_text(folder / TEXT_FILES[1]),
                       read_points_text(folder / TEXT_FILES[2]), folder)


# --------------------------------------------------------------------------------------------- writing


def _g(values) -> list:
    """Numbers as the shortest text that reads back to the same double (at most 17 digits)."""
    return list(map(repr, np.asarray(values, dtype=float).ravel().tolist()))


def cameras_text(cameras: ColmapCameras) -> str:
    lines = ["# Camera list with one line of data per camera:", "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]",
             f"# Number of cameras: {len(cameras)}"]
    for i in range(len(cameras)):
        lines.append(" ".join([str(int(cameras.ids[i])), str(cameras.models[i]), str(int(cameras.width[i])),
                               str(int(cameras.height[i])), *_g(cameras.params[i])]))
    return "\n".join(lines) + "\n"


def images_text(images: ColmapImages) -> str:
    n = len(images)
    observations = len(images.xy)
    lines = ["# Image list with two lines of data per image:",
             "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME", "#   POINTS2D[] as (X, Y, POINT3D_ID)",
             f"# Number of images: {n}, mean observations per image: {observations / n if n else 0:.6f}"]
    x, y = _g(images.xy[:, 0]), _g(images.xy[:, 1])
    point_ids = list(map(str, images.point3d_ids.tolist()))
    triples = list(map(" ".join, zip(x, y, point_ids)))
    pose = _g(np.column_stack([images.quaternion_wxyz, images.translation]))
    for i in range(n):  # per image: its POINTS2D list joined in one call
        head = [str(int(images.ids[i])), *pose[7 * i:7 * i + 7], str(int(images.camera_ids[i])), str(images.names[i])]
        lines.append(" ".join(head))
        lines.append(" ".join(triples[images.points2d_start[i]:images.points2d_start[i + 1]]))
    return "\n".join(lines) + "\n"


def points_text(points: ColmapPoints) -> str:
    n = len(points)
    length = np.diff(points.track_start)
    lines = ["# 3D point list with one line of data per point:",
             "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)",
             f"# Number of points: {n}, mean track length: {length.mean() if n else 0:.6f}"]
    xyz = _g(points.xyz)
    heads = list(map(" ".join, zip(map(str, points.ids.tolist()), xyz[0::3], xyz[1::3], xyz[2::3],
                                   *(map(str, points.rgb[:, k].tolist()) for k in range(3)), _g(points.error))))
    pairs = list(map(" ".join, zip(map(str, points.track_image.tolist()), map(str, points.track_point2d.tolist()))))
    start = points.track_start.tolist()
    lines += [" ".join([heads[i], *pairs[start[i]:start[i + 1]]]) for i in range(n)]
    return "\n".join(lines) + "\n"


def text_model_files(model: ColmapModel) -> dict:
    """The three files as text, by name (for :func:`pushbroom.project.write_files_atomically`).

    Raises
    ------
    ProjectFormatError
        An image NAME that is empty or holds a blank (the format separates fields by blanks).
    """
    for i, name in enumerate(model.images.names):
        if not name or any(c.isspace() for c in str(name)):
            raise ProjectFormatError(f"expected an image name without blanks (a field of images.txt), found "
                                     f"{str(name)!r}; write the binary model instead", column="image")
    return {"cameras.txt": cameras_text(model.cameras), "images.txt": images_text(model.images),
            "points3D.txt": points_text(model.points)}
