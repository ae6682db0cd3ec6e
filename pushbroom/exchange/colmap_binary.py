"""COLMAP sparse models as binary files: ``cameras.bin``, ``images.bin``, ``points3D.bin`` (docs/exchange-formats.md).

Little-endian throughout.  Layouts (``u32``/``u64`` unsigned, ``i32`` signed, ``f64`` double):

- cameras.bin: ``u64`` count, then per camera ``u32`` CAMERA_ID, ``i32`` model id, ``u64`` WIDTH,
  ``u64`` HEIGHT, ``f64`` x the model's number of parameters;
- images.bin: ``u64`` count, then per image ``u32`` IMAGE_ID, ``f64`` QW QX QY QZ TX TY TZ,
  ``u32`` CAMERA_ID, NAME as bytes ended by a NUL, ``u64`` number of 2D points, then per 2D
  point ``f64`` X, ``f64`` Y, ``u64`` POINT3D_ID (2^64 - 1 for none);
- points3D.bin: ``u64`` count, then per point ``u64`` POINT3D_ID, ``f64`` X Y Z, ``u8`` R G B,
  ``f64`` ERROR, ``u64`` track length, then per element ``u32`` IMAGE_ID, ``u32`` POINT2D_IDX.

Records of points3D.bin have variable length (51 + 8 x track length bytes), so their start
offsets form a chain that only a scan can find: a small C kernel (built through
:func:`frame.native.load_kernel`) walks the chain, and everything else is read with numpy
gathers over all records at once.  Without a compiler the chain is walked in Python (the same
offsets, about 0.1 s per 100,000 points; one note on stderr per process).  images.bin is read
image by image (each image's 2D points with one structured read).  Truncated files, counts that
run past the end, trailing bytes and unknown model ids are refused with the file, the record and
its byte offset.
"""

from __future__ import annotations

import ctypes
import struct
import sys
from pathlib import Path

import numpy as np

from frame.errors import ProjectFormatError

from .colmap_model import (CAMERA_MODEL_IDS, CAMERA_MODELS, ColmapCameras, ColmapImages, ColmapModel, ColmapPoints,
                           RecordSource)

__all__ = ["read_binary_model", "binary_model_files", "BINARY_FILES", "point_record_offsets"]

BINARY_FILES = ("cameras.bin", "images.bin", "points3D.bin")
_INVALID_U64 = np.uint64(2 ** 64 - 1)
#: Fixed part of a points3D.bin record: id, xyz, rgb, error, track length.
_POINT_HEAD = 8 + 24 + 3 + 8 + 8
_POINT_HEAD_DTYPE = np.dtype([("id", "<u8"), ("xyz", "<f8", 3), ("rgb", "u1", 3), ("error", "<f8"), ("length", "<u8")])
_POINT2D_DTYPE = np.dtype([("xy", "<f8", 2), ("point3d_id", "<u8")])
_TRACK_DTYPE = np.dtype([("image_id", "<u4"), ("point2d_idx", "<u4")])

_OFFSETS_SOURCE = r"""
#include <stdint.h>
#include <string.h>

/* Start offsets of the n records of points3D.bin from byte `start`, and the end in offsets[n].
   Returns 0, or k + 1 when record k does not fit in the `size` bytes. */
int64_t point_record_offsets(const unsigned char *data, int64_t size, int64_t start, int64_t n, int64_t *offsets)
{
    int64_t o = start;
    for (int64_t i = 0; i < n; ++i) {
        uint64_t length;
        if (o > size - 51) return i + 1;
        memcpy(&length, data + o + 43, 8);
        if (length > (uint64_t)(size - o - 51) / 8) return i + 1;
        offsets[i] = o;
        o += 51 + 8 * (int64_t)length;
    }
    offsets[n] = o;
    return 0;
}
"""


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise ProjectFormatError("expected this file of a COLMAP binary model, found none", path=path) from None
    except IsADirectoryError:
        raise ProjectFormatError("expected a file, found a directory", path=path) from None


def _truncated(path: Path, what: str, offset: int, size: int) -> ProjectFormatError:
    return ProjectFormatError(f"expected {what} at byte {offset}, found the end of the file ({size} bytes): the file "
                              "is truncated or not a COLMAP binary file", path=path)


def _count(data: bytes, path: Path) -> int:
    if len(data) < 8:
        raise _truncated(path, "the record count (8 bytes)", 0, len(data))
    return struct.unpack_from("<Q", data, 0)[0]


def _check_end(path: Path, end: int, size: int) -> None:
    if end != size:
        raise ProjectFormatError(f"expected the file to end after its last record at byte {end}, found {size - end} "
                                 "more bytes", path=path)


# --------------------------------------------------------------------------------------------- reading


def read_cameras_binary(path: Path) -> ColmapCameras:
    data = _read_bytes(path)
    n = _count(data, path)
    o = 8
    ids, models, width, height, params, offsets = [], [], [], [], [], []
    for k in range(n):  # one record per camera: a handful
        if o + 24 > len(data):
            raise _truncated(path, f"camera record {k + 1} (24 bytes and its parameters)", o, len(data))
        camera_id, model_id, w, h = struct.unpack_from("<IiQQ", data, o)
        if model_id not in CAMERA_MODEL_IDS:
            raise ProjectFormatError(f"record {k + 1} at byte {o}: expected a camera model id 0 .. "
                                     f"{max(CAMERA_MODEL_IDS)}, found {model_id}", path=path, column="MODEL")
        name, count = CAMERA_MODEL_IDS[model_id]
        if o + 24 + 8 * count > len(data):
            raise _truncated(path, f"the {count} parameters of camera record {k + 1}", o + 24, len(data))
        values = np.frombuffer(data, "<f8", count, o + 24).astype(float)
        offsets.append(o)
        o += 24 + 8 * count
        ids.append(camera_id)
        models.append(name)
        width.append(w)
        height.append(h)
        params.append(values)
    _check_end(path, o, len(data))
    source = RecordSource(path, offsets=np.array(offsets, dtype=np.int64))
    cameras = ColmapCameras(np.array(ids, dtype=np.int64), np.array(models, dtype=str), np.array(width, dtype=np.int64),
                            np.array(height, dtype=np.int64), params, source)
    for k in range(len(cameras)):
        if not (1 <= cameras.width[k] <= 10 ** 6 and 1 <= cameras.height[k] <= 10 ** 6):
            raise source.error(f"expected WIDTH and HEIGHT in 1 .. 1000000, found {cameras.width[k]} x "
                               f"{cameras.height[k]}", k, "WIDTH")
        if not np.all(np.isfinite(cameras.params[k])):
            raise source.error(f"expected finite PARAMS, found {cameras.params[k].tolist()}", k, "PARAMS")
    return cameras


def read_images_binary(path: Path) -> ColmapImages:
    data = _read_bytes(path)
    n = _count(data, path)
    size = len(data)
    o = 8
    ids, pose, camera_ids, names, counts, offsets, parts = [], [], [], [], [], [], []
    for k in range(n):  # per image; its 2D points in one structured read
        if o + 64 > size:
            raise _truncated(path, f"image record {k + 1} (IMAGE_ID, pose, CAMERA_ID: 64 bytes)", o, size)
        image_id = struct.unpack_from("<I", data, o)[0]
        values = struct.unpack_from("<7d", data, o + 4)
        camera_id = struct.unpack_from("<I", data, o + 60)[0]
        end = data.find(b"\0", o + 64)
        if end < 0:
            raise _truncated(path, f"the NUL that ends the NAME of image record {k + 1}", o + 64, size)
        try:
            name = data[o + 64:end].decode("utf-8")
        except UnicodeDecodeError:
            raise ProjectFormatError(f"record {k + 1} at byte {o}: expected a UTF-8 NAME, found {data[o + 64:end]!r}",
                                     path=path, column="NAME") from None
        if end + 9 > size:
            raise _truncated(path, f"the 2D point count of image record {k + 1}", end + 1, size)
        m = struct.unpack_from("<Q", data, end + 1)[0]
        first = end + 9
        if m > (size - first) // _POINT2D_DTYPE.itemsize:
            raise _truncated(path, f"the {m} 2D points of image record {k + 1} ({24 * m} bytes)", first, size)
        parts.append(np.frombuffer(data, _POINT2D_DTYPE, m, first))
        offsets.append(o)
        ids.append(image_id)
        pose.append(values)
        camera_ids.append(camera_id)
        names.append(name)
        counts.append(m)
        o = first + 24 * m
    _check_end(path, o, size)
    points2d = np.concatenate(parts) if parts else np.zeros(0, _POINT2D_DTYPE)
    point3d_ids = points2d["point3d_id"]
    invalid = point3d_ids == _INVALID_U64
    pose = np.array(pose, dtype=float).reshape(-1, 7)
    source = RecordSource(path, offsets=np.array(offsets, dtype=np.int64))
    images = ColmapImages(np.array(ids, dtype=np.int64), pose[:, :4], pose[:, 4:], np.array(camera_ids, dtype=np.int64),
                          np.array(names, dtype=str), np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
                          points2d["xy"].astype(float), np.where(invalid, -1, point3d_ids.astype(np.int64)), source)
    _check_finite(source, pose, "pose (QW .. TZ)", np.arange(len(pose)))
    bad = np.flatnonzero(~np.all(np.isfinite(images.xy), axis=1))
    if bad.size:
        raise source.error(f"expected finite 2D point coordinates, found {images.xy[bad[0]].tolist()} (2D point "
                           f"{int(images.point2d_index[bad[0]])})", int(images.point2d_image[bad[0]]), "POINTS2D")
    return images


def _check_finite(source: RecordSource, values: np.ndarray, what: str, record: np.ndarray) -> None:
    bad = np.flatnonzero(~np.all(np.isfinite(values.reshape(len(values), -1)), axis=1))
    if bad.size:
        raise source.error(f"expected finite numbers in {what}, found {values[bad[0]].tolist()}", int(record[bad[0]]))


def point_record_offsets(data: bytes, n: int, path: Path) -> np.ndarray:
    """Start offsets of the ``n`` records of points3D.bin (after the count), and the end, shape (n + 1,)."""
    from frame.native import I64, PTR, failure, load_kernel, report_fallback

    offsets = np.empty(n + 1, dtype=np.int64)
    kernel = load_kernel(_OFFSETS_SOURCE, "colmap_point_offsets", "point_record_offsets", [PTR, I64, I64, I64, PTR],
                         ctypes.c_int64) if sys.byteorder == "little" else None
    if kernel is not None:
        buffer = np.frombuffer(data, np.uint8)  # no copy: the kernel only reads
        status = kernel(buffer.ctypes.data, len(data), 8, n, offsets.ctypes.data)
        if status:
            raise _truncated(path, f"point record {status} (51 bytes and its track)", _last_fitting(data, offsets, status),
                             len(data))
        return offsets
    if sys.byteorder == "little" and failure("colmap_point_offsets"):
        report_fallback(failure("colmap_point_offsets"))
    o, size = 8, len(data)
    for i in range(n):  # without compiled code: the same chain, walked here
        if o > size - _POINT_HEAD:
            raise _truncated(path, f"point record {i + 1} (51 bytes and its track)", o, size)
        length = struct.unpack_from("<Q", data, o + 43)[0]
        if length > (size - o - _POINT_HEAD) // 8:
            raise _truncated(path, f"the track of point record {i + 1} ({length} elements)", o + _POINT_HEAD, size)
        offsets[i] = o
        o += _POINT_HEAD + 8 * length
    offsets[n] = o
    return offsets


def _last_fitting(data, offsets, status) -> int:
    """Byte offset of the record the kernel could not fit (``status`` = its index + 1)."""
    k = status - 1
    if k == 0:
        return 8
    previous = int(offsets[k - 1])
    length = struct.unpack_from("<Q", data, previous + 43)[0]
    return previous + _POINT_HEAD + 8 * length


def _gather(buffer: np.ndarray, offsets: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """The records of ``dtype`` that start at ``offsets`` of the byte array ``buffer``."""
    rows = buffer[offsets[:, None] + np.arange(dtype.itemsize)]
    return rows.view(dtype).reshape(len(offsets))


def read_points_binary(path: Path) -> ColmapPoints:
    data = _read_bytes(path)
    n = _count(data, path)
    if n > (len(data) - 8) // _POINT_HEAD:
        raise _truncated(path, f"{n} point records of at least {_POINT_HEAD} bytes", 8, len(data))
    offsets = point_record_offsets(data, n, path)
    _check_end(path, int(offsets[n]), len(data))
    buffer = np.frombuffer(data, np.uint8)
    head = _gather(buffer, offsets[:n], _POINT_HEAD_DTYPE)
    length = head["length"].astype(np.int64)
    track_start = np.concatenate([[0], np.cumsum(length)]).astype(np.int64)
    element = np.arange(track_start[-1]) - np.repeat(track_start[:-1], length)
    element_offset = np.repeat(offsets[:n] + _POINT_HEAD, length) + 8 * element
    track = _gather(buffer, element_offset, _TRACK_DTYPE)
    source = RecordSource(path, offsets=offsets[:n])
    _check_finite(source, np.column_stack([head["xyz"], head["error"]]) if n else np.zeros((0, 4)), "X, Y, Z, ERROR",
                  np.arange(n))
    ids = head["id"]
    if np.any(ids >= np.uint64(2 ** 63)):
        k = int(np.argmax(ids >= np.uint64(2 ** 63)))
        raise source.error(f"expected a POINT3D_ID below 2^63, found {ids[k]}", k, "POINT3D_ID")
    return ColmapPoints(ids.astype(np.int64), head["xyz"].astype(float), head["rgb"].copy(), head["error"].astype(float),
                        track_start, track["image_id"].astype(np.int64), track["point2d_idx"].astype(np.int64), source)


def read_binary_model(folder) -> ColmapModel:
    """The three binary files of ``folder`` (consistency: :func:`.colmap_model.check_model`)."""
    folder = Path(folder)
    return ColmapModel(read_cameras_binary(folder / BINARY_FILES[0]), read_images_binary(folder / BINARY_FILES[1]),
                       read_points_binary(folder / BINARY_FILES[2]), folder)


# --------------------------------------------------------------------------------------------- writing


def cameras_bytes(cameras: ColmapCameras) -> bytes:
    out = [struct.pack("<Q", len(cameras))]
    for k in range(len(cameras)):
        model_id = CAMERA_MODELS[str(cameras.models[k])][0]
        out.append(struct.pack("<IiQQ", int(cameras.ids[k]), model_id, int(cameras.width[k]), int(cameras.height[k])))
        out.append(np.asarray(cameras.params[k], dtype="<f8").tobytes())
    return b"".join(out)


def images_bytes(images: ColmapImages) -> bytes:
    points2d = np.zeros(len(images.xy), _POINT2D_DTYPE)
    points2d["xy"] = images.xy
    points2d["point3d_id"] = np.where(images.point3d_ids < 0, _INVALID_U64, images.point3d_ids.astype(np.uint64))
    out = [struct.pack("<Q", len(images))]
    for i in range(len(images)):  # per image: its 2D points in one block
        name = str(images.names[i]).encode("utf-8")
        if b"\0" in name:
            raise ProjectFormatError(f"expected an image name without NUL characters, found {images.names[i]!r}",
                                     column="image")
        out.append(struct.pack("<I7dI", int(images.ids[i]), *images.quaternion_wxyz[i], *images.translation[i],
                               int(images.camera_ids[i])))
        a, b = images.points2d_start[i], images.points2d_start[i + 1]
        out.append(name + b"\0" + struct.pack("<Q", int(b - a)) + points2d[a:b].tobytes())
    return b"".join(out)


def points_bytes(points: ColmapPoints) -> bytes:
    """points3D.bin assembled with two scatters (heads and track elements) into one byte array."""
    n = len(points)
    length = np.diff(points.track_start)
    record = _POINT_HEAD + 8 * length
    offsets = 8 + np.concatenate([[0], np.cumsum(record)[:-1]]).astype(np.int64) if n else np.zeros(0, np.int64)
    total = 8 + int(record.sum())
    out = np.zeros(total, np.uint8)
    out[:8] = np.frombuffer(struct.pack("<Q", n), np.uint8)
    head = np.zeros(n, _POINT_HEAD_DTYPE)
    head["id"], head["xyz"], head["rgb"], head["error"], head["length"] = (points.ids, points.xyz, points.rgb,
                                                                           points.error, length)
    out[offsets[:, None] + np.arange(_POINT_HEAD)] = head.view(np.uint8).reshape(n, _POINT_HEAD)
    element = np.arange(points.track_start[-1]) - np.repeat(points.track_start[:-1], length)
    element_offset = np.repeat(offsets + _POINT_HEAD, length) + 8 * element
    track = np.zeros(len(element), _TRACK_DTYPE)
    track["image_id"], track["point2d_idx"] = points.track_image, points.track_point2d
    out[element_offset[:, None] + np.arange(8)] = track.view(np.uint8).reshape(len(element), 8)
    return out.tobytes()


def binary_model_files(model: ColmapModel) -> dict:
    """The three files as bytes, by name (for :func:`pushbroom.project.write_files_atomically`)."""
    return {"cameras.bin": cameras_bytes(model.cameras), "images.bin": images_bytes(model.images),
            "points3D.bin": points_bytes(model.points)}
