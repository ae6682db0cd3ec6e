"""COLMAP model files: a text model written here from the format's description, the same model as binary
files packed here field by field with struct, both read back; the writers against these; refusals
naming the file, the line (or record) and the field; a 100,000-point binary model."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from frame.errors import ProjectFormatError
from pushbroom.exchange.colmap_binary import binary_model_files, read_binary_model
from pushbroom.exchange.colmap_model import (ColmapCameras, ColmapImages, ColmapModel, ColmapPoints, RecordSource,
                                             check_model)
from pushbroom.exchange.colmap_text import read_text_model, text_model_files

CAMERAS_TXT = """# Camera list with one line of data per camera:
#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]
3 SIMPLE_RADIAL 640 480 500.5 320.25 240.75 -0.0125
7 OPENCV 800 600 610.0 612.0 401.0 299.0 -0.05 0.01 0.001 -0.0005
"""
IMAGES_TXT = """# Image list with two lines of data per image:
#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME
#   POINTS2D[] as (X, Y, POINT3D_ID)
11 1 0 0 0 0.5 -0.25 4 3 left.jpg
100.5 200.25 5 300 400 -1 123.125 50.5 9

12 0.9238795325112867 0 0.3826834323650898 0 -1.5 0 4.5 7 right.jpg
110.5 210.75 5 410.25 300.5 9
"""
POINTS_TXT = """# 3D point list with one line of data per point:
#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)
5 0.125 -0.5 3.25 10 20 30 0.75 11 0 12 0
9 1.5 0.25 2.0 255 0 128 0.5 12 1 11 2
"""

# The same model, field by field.
CAMERAS = [(3, 2, 640, 480, [500.5, 320.25, 240.75, -0.0125]),
           (7, 4, 800, 600, [610.0, 612.0, 401.0, 299.0, -0.05, 0.01, 0.001, -0.0005])]
IMAGES = [(11, [1, 0, 0, 0], [0.5, -0.25, 4], 3, "left.jpg", [(100.5, 200.25, 5), (300, 400, -1), (123.125, 50.5, 9)]),
          (12, [0.9238795325112867, 0, 0.3826834323650898, 0], [-1.5, 0, 4.5], 7, "right.jpg",
           [(110.5, 210.75, 5), (410.25, 300.5, 9)])]
POINTS = [(5, [0.125, -0.5, 3.25], [10, 20, 30], 0.75, [(11, 0), (12, 0)]),
          (9, [1.5, 0.25, 2.0], [255, 0, 128], 0.5, [(12, 1), (11, 2)])]


def _pack_binary(folder):
    """cameras.bin, images.bin, points3D.bin packed with struct from the layout of the format (little endian)."""
    cameras = struct.pack("<Q", len(CAMERAS)) + b"".join(
        struct.pack("<IiQQ", i, m, w, h) + struct.pack(f"<{len(p)}d", *p) for i, m, w, h, p in CAMERAS)
    images = struct.pack("<Q", len(IMAGES))
    for i, q, t, c, name, pts in IMAGES:
        images += struct.pack("<I4d3dI", i, *q, *t, c) + name.encode() + b"\0" + struct.pack("<Q", len(pts))
        images += b"".join(struct.pack("<ddQ", x, y, pid if pid >= 0 else 2 ** 64 - 1) for x, y, pid in pts)
    points = struct.pack("<Q", len(POINTS))
    for i, xyz, rgb, error, track in POINTS:
        points += struct.pack("<Q3d3BdQ", i, *xyz, *rgb, error, len(track))
        points += b"".join(struct.pack("<II", a, b) for a, b in track)
    (folder / "cameras.bin").write_bytes(cameras)
    (folder / "images.bin").write_bytes(images)
    (folder / "points3D.bin").write_bytes(points)
    return cameras, images, points


@pytest.fixture
def text_folder(tmp_path):
    folder = tmp_path / "text"
    folder.mkdir()
    (folder / "cameras.txt").write_text(CAMERAS_TXT)
    (folder / "images.txt").write_text(IMAGES_TXT)
    (folder / "points3D.txt").write_text(POINTS_TXT)
    return folder


def _assert_model_is_the_listed_one(model: ColmapModel):
    c = model.cameras
    assert c.ids.tolist() == [3, 7] and c.models.tolist() == ["SIMPLE_RADIAL", "OPENCV"]
    assert c.width.tolist() == [640, 800] and c.height.tolist() == [480, 600]
    for got, (_, _, _, _, params) in zip(c.params, CAMERAS):
        assert got.tolist() == params
    im = model.images
    assert im.ids.tolist() == [11, 12] and im.names.tolist() == ["left.jpg", "right.jpg"]
    assert im.camera_ids.tolist() == [3, 7]
    np.testing.assert_array_equal(im.quaternion_wxyz, [q for _, q, *_ in IMAGES])
    np.testing.assert_array_equal(im.translation, [t for _, _, t, *_ in IMAGES])
    assert im.points2d_start.tolist() == [0, 3, 5]
    every = [p for *_, pts in IMAGES for p in pts]
    np.testing.assert_array_equal(im.xy, [(x, y) for x, y, _ in every])
    assert im.point3d_ids.tolist() == [pid for *_, pid in every]
    p = model.points
    assert p.ids.tolist() == [5, 9]
    np.testing.assert_array_equal(p.xyz, [xyz for _, xyz, *_ in POINTS])
    assert p.rgb.tolist() == [rgb for _, _, rgb, *_ in POINTS] and p.error.tolist() == [0.75, 0.5]
    assert p.track_start.tolist() == [0, 2, 4]
    assert p.track_image.tolist() == [11, 12, 12, 11] and p.track_point2d.tolist() == [0, 0, 1, 2]


def test_text_model_reads_as_listed(text_folder):
    model = read_text_model(text_folder)
    check_model(model)
    _assert_model_is_the_listed_one(model)
    # the image without a blank line before its header and the blank line after a POINTS2D list
    assert model.images.source.lines.tolist() == [4, 7] and model.images.points2d_lines.tolist() == [5, 8]


def test_binary_model_packed_by_hand_reads_as_listed(tmp_path):
    _pack_binary(tmp_path)
    model = read_binary_model(tmp_path)
    check_model(model)
    _assert_model_is_the_listed_one(model)


def test_binary_writer_writes_the_bytes_of_the_format(tmp_path, text_folder):
    packed = _pack_binary(tmp_path)
    files = binary_model_files(read_text_model(text_folder))
    assert (files["cameras.bin"], files["images.bin"], files["points3D.bin"]) == packed


def test_text_writer_reads_back_bit_for_bit(tmp_path, text_folder):
    model = read_text_model(text_folder)
    model.images.translation[0, 0] = 0.1 + 0.2  # 17 digits are needed for this one
    out = tmp_path / "written"
    out.mkdir()
    for name, text in text_model_files(model).items():
        (out / name).write_text(text)
    again = read_text_model(out)
    check_model(again)
    assert again.images.translation[0, 0] == 0.1 + 0.2
    np.testing.assert_array_equal(again.images.xy, model.images.xy)
    np.testing.assert_array_equal(again.points.xyz, model.points.xyz)


def _edit(folder, name, old, new):
    path = folder / name
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


@pytest.mark.parametrize("name,old,new,where", [
    ("cameras.txt", "7 OPENCV", "7 FULL_OPENCV", ("cameras.txt", "line 4", "FULL_OPENCV")),
    ("cameras.txt", "-0.0125\n", "\n", ("cameras.txt", "line 3", "PARAMS")),
    ("cameras.txt", "500.5", "5OO.5", ("cameras.txt", "line 3", "PARAMS")),
    ("images.txt", "123.125 50.5 9", "123.125 50.5", ("images.txt", "line 5", "POINTS2D")),
    ("images.txt", "410.25 300.5 9", "410.25 x 9", ("images.txt", "line 8", "Y")),
    ("images.txt", "4.5 7 right.jpg", "4.5 7 right image.jpg", ("images.txt", "line 7", "blanks")),
    ("images.txt", " 3 left.jpg", " 4 left.jpg", ("images.txt", "line 4", "CAMERA_ID")),
    ("images.txt", "right.jpg", "left.jpg", ("images.txt", "line 7", "NAME")),
    ("images.txt", "300 400 -1", "300 400 17", ("images.txt", "line 5", "POINTS2D")),
    ("points3D.txt", "10 20 30", "10 20 300", ("points3D.txt", "line 3", "B")),
    ("points3D.txt", "0.5 12 1 11 2", "0.5 12 1 11 1", ("points3D.txt", "line 4", "TRACK")),
    ("points3D.txt", "0.5 12 1 11 2", "0.5 12 1", ("images.txt", "line 5", "POINTS2D")),
    ("points3D.txt", "1.5 0.25 2.0", "1.5 nan 2.0", ("points3D.txt", "line 4", "Y")),
])
def test_text_refusals_name_file_line_and_field(text_folder, name, old, new, where):
    _edit(text_folder, name, old, new)
    with pytest.raises(ProjectFormatError) as error:
        check_model(read_text_model(text_folder))
    message = str(error.value)
    for part in where:
        assert part in message, message


@pytest.mark.parametrize("name,change,phrase", [
    ("points3D.bin", lambda b: b[:-3], "truncated"),
    ("points3D.bin", lambda b: b + b"\0", "more bytes"),
    ("images.bin", lambda b: b[:40], "truncated"),
    ("images.bin", lambda b: b.replace(b"left.jpg\0", b"left.jpg"), "images.bin"),
    ("cameras.bin", lambda b: b[:8] + struct.pack("<Ii", 3, 99) + b[16:], "camera model id"),
])
def test_binary_refusals_name_the_file(tmp_path, name, change, phrase):
    _pack_binary(tmp_path)
    path = tmp_path / name
    path.write_bytes(change(path.read_bytes()))
    with pytest.raises(ProjectFormatError) as error:
        check_model(read_binary_model(tmp_path))
    assert name in str(error.value) and phrase in str(error.value), str(error.value)


def _large_model(n_points=100_000, n_images=400, seed=0):
    """A consistent model: every point seen in 2 .. 8 images, each image's 2D points in point order."""
    rng = np.random.default_rng(seed)
    length = rng.integers(2, 9, n_points)
    track_start = np.concatenate([[0], np.cumsum(length)])
    owner = np.repeat(np.arange(n_points), length)
    # distinct images per point: first, first + step, ... modulo n_images
    first = rng.integers(0, n_images, n_points)
    step = rng.integers(1, n_images // 8, n_points)
    rank = np.arange(track_start[-1]) - np.repeat(track_start[:-1], length)
    image_index = (np.repeat(first, length) + rank * np.repeat(step, length)) % n_images
    order = np.lexsort((owner, image_index))
    counts = np.bincount(image_index, minlength=n_images)
    start = np.concatenate([[0], np.cumsum(counts)])
    element_of_obs = order  # observation j (grouped by image) is track element order[j]
    point2d_index = np.empty(track_start[-1], dtype=np.int64)
    point2d_index[element_of_obs] = np.arange(track_start[-1]) - np.repeat(start[:-1], counts)
    ids = np.arange(n_points, dtype=np.int64) * 3 + 1
    q = rng.normal(size=(n_images, 4))
    images = ColmapImages(np.arange(1, n_images + 1), q / np.linalg.norm(q, axis=1, keepdims=True),
                          rng.normal(size=(n_images, 3)), np.ones(n_images, dtype=np.int64),
                          np.array([f"img{k:04d}.jpg" for k in range(n_images)]), start,
                          rng.uniform(0, 1000, (track_start[-1], 2)), ids[owner[order]], RecordSource(None))
    points = ColmapPoints(ids, rng.normal(size=(n_points, 3)), rng.integers(0, 256, (n_points, 3)).astype(np.uint8),
                          rng.uniform(0, 2, n_points), track_start, image_index + 1, point2d_index, RecordSource(None))
    cameras = ColmapCameras(np.array([1]), np.array(["SIMPLE_PINHOLE"]), np.array([1000]), np.array([1000]),
                            [np.array([800.0, 500.0, 500.0])], RecordSource(None))
    return ColmapModel(cameras, images, points)


@pytest.mark.parametrize("compiled", [True, False])
def test_large_binary_model_reads_back(tmp_path, monkeypatch, compiled):
    """100,000 points (about 500,000 track elements): every field back, with the compiled record scan and without."""
    if not compiled:
        monkeypatch.setenv("PUSHBROOM_NO_CODEGEN", "1")
    model = _large_model()
    for name, data in binary_model_files(model).items():
        (tmp_path / name).write_bytes(data)
    back = read_binary_model(tmp_path)
    check_model(back)
    for field in ("ids", "xyz", "rgb", "error", "track_start", "track_image", "track_point2d"):
        np.testing.assert_array_equal(getattr(back.points, field), getattr(model.points, field), err_msg=field)
    for field in ("ids", "quaternion_wxyz", "translation", "camera_ids", "names", "points2d_start", "xy",
                  "point3d_ids"):
        np.testing.assert_array_equal(getattr(back.images, field), getattr(model.images, field), err_msg=field)
