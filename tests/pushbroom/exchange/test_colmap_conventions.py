"""Each COLMAP convention against a hand computation: a point projected by COLMAP's formulas, written
out here (x_cam = R X + t, u = x/z, the model's distortion, pixel = f u_d + c with the top-left
corner at 0), is where the project's collinearity with the mapped camera puts it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from frame.camera import FrameCamera
from frame.collinearity import project_to_focal_plane
from frame.errors import InputError, ProjectFormatError
from frame.rotation import rotation_matrix
from helpers.colmap_projection import colmap_pixel
from pushbroom.exchange.colmap_model import ColmapCameras, ColmapImages, ColmapModel, ColmapPoints, RecordSource
from pushbroom.exchange.colmap_project import (ColmapReading, block_from_model, colmap_camera, colmap_pose_from_world,
                                               model_from_block, world_from_colmap_pose)

WIDTH, HEIGHT = 1200, 900
MODELS = {
    "SIMPLE_PINHOLE": [1000.0, 610.5, 440.25],
    "PINHOLE": [1004.0, 996.0, 590.0, 455.5],
    "SIMPLE_RADIAL": [1000.0, 605.0, 449.0, -0.08],
    "RADIAL": [1000.0, 601.0, 451.0, -0.09, 0.03],
    "OPENCV": [1003.0, 998.0, 598.0, 452.0, -0.1, 0.02, 8e-4, -6e-4],
}


def _one_image_model(model, params, quaternion, t, xy, point_ids):
    n = len(xy)
    cameras = ColmapCameras(np.array([4]), np.array([model]), np.array([WIDTH]), np.array([HEIGHT]),
                            [np.array(params)], RecordSource(None))
    images = ColmapImages(np.array([2]), np.array([quaternion]), np.array([t]), np.array([4]), np.array(["a.jpg"]),
                          np.array([0, n]), xy, np.asarray(point_ids), RecordSource(None))
    points = ColmapPoints(np.asarray(point_ids), np.zeros((n, 3)), np.zeros((n, 3), np.uint8), np.zeros(n),
                          np.arange(n + 1), np.full(n, 2), np.arange(n), RecordSource(None))
    return ColmapModel(cameras, images, points)


@pytest.mark.parametrize("model", list(MODELS))
def test_colmap_projection_is_the_project_collinearity(model):
    rng = np.random.default_rng(11)
    quaternion = Rotation.from_euler("xyz", [170.0, 8.0, 33.0], degrees=True).as_quat(scalar_first=True)
    t = np.array([3.0, -2.0, 50.0])
    r = Rotation.from_quat(quaternion, scalar_first=True).as_matrix()
    centre = -r.T @ t
    # points in front of the camera, spread over the image (rays through pixels, at 40 .. 60 m)
    ray = np.column_stack([rng.uniform(-0.5, 0.5, 60), rng.uniform(-0.4, 0.4, 60), np.ones(60)])
    xyz = centre + (ray * rng.uniform(40, 60, (60, 1))) @ r  # camera ray r^T d in the world
    pixel, depth = colmap_pixel(model, MODELS[model], quaternion, t, xyz)
    assert np.all(depth > 0) and np.all((pixel > 0) & (pixel < [WIDTH, HEIGHT]))
    block = block_from_model(_one_image_model(model, MODELS[model], quaternion, t, pixel, np.arange(1, 61)),
                             ColmapReading(pixel_size_mm=0.0043))
    spec = block.cameras["4"]
    assert spec.self_calibration == ("none" if model == "SIMPLE_PINHOLE" else "radial_tangential")
    camera = FrameCamera.from_spec(spec)
    measured = camera.pixel_to_focal_plane(block.observations.col_row)  # (col, row) = (X - 0.5, Y - 0.5)
    correction = np.zeros_like(measured)
    ap = spec.additional_parameter_model()
    if ap is not None:
        correction = ap.correction(measured, spec.interior_mm, spec.self_calibration_values, spec.focal_plane_geometry)
    m = rotation_matrix(*block.images.opk_rad[0])
    projected = project_to_focal_plane(xyz, block.images.position[0], m, spec.focal_length_mm,
                                       spec.principal_point_mm, correction)
    assert np.all(projected.in_front)
    np.testing.assert_allclose(projected.xy_mm / spec.pixel_size_mm, measured / spec.pixel_size_mm, rtol=0, atol=1e-8)
    np.testing.assert_allclose(block.images.position[0], centre, rtol=0, atol=1e-12)


def test_pose_formulas_against_a_hand_example():
    """A camera 10 m above the origin looking straight down (COLMAP: +z towards the ground, y down the image
    = -Y of the world): the project's omega = phi = kappa = 0 nadir image, X_c = (0, 0, 10)."""
    r = np.diag([1.0, -1.0, -1.0])  # world to camera: x = X, y = -Y, z = -Z (looking down)
    quaternion = np.array([0.0, 1.0, 0.0, 0.0])  # 180 degrees about x
    np.testing.assert_allclose(Rotation.from_quat(quaternion, scalar_first=True).as_matrix(), r, atol=1e-15)
    t = -r @ np.array([0.0, 0.0, 10.0])
    centre, m = world_from_colmap_pose(quaternion[None], t[None])
    np.testing.assert_allclose(centre[0], [0.0, 0.0, 10.0], atol=1e-15)
    np.testing.assert_allclose(m[0], np.eye(3), atol=1e-15)  # M = F R = I: the nadir image of the chapter
    q, t_back = colmap_pose_from_world(centre, m)
    np.testing.assert_allclose(np.abs(q[0]), [0.0, 1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(t_back[0], t, atol=1e-15)


def test_poses_round_trip_against_scipy():
    rng = np.random.default_rng(5)
    rotations = Rotation.random(200, random_state=6)
    quaternion = rotations.as_quat(scalar_first=True)
    t = rng.normal(scale=100, size=(200, 3))
    centre, m = world_from_colmap_pose(quaternion, t)
    np.testing.assert_allclose(m, np.diag([1.0, -1.0, -1.0]) @ rotations.as_matrix(), atol=1e-15)
    np.testing.assert_allclose(centre, -np.einsum("nji,nj->ni", rotations.as_matrix(), t), atol=1e-12)
    q, t_back = colmap_pose_from_world(centre, m)
    same = np.where(np.sum(q * quaternion, axis=1, keepdims=True) < 0, -q, q)  # q and -q: one rotation
    np.testing.assert_allclose(same, quaternion, atol=1e-15)
    np.testing.assert_allclose(t_back, t, atol=1e-12)
    assert np.all(q[:, 0] >= 0)


@pytest.mark.parametrize("model", list(MODELS))
def test_camera_maps_back_to_the_smallest_exact_model(model):
    """COLMAP camera -> frame camera -> COLMAP camera gives the same projection (parameters to rounding)."""
    params = MODELS[model]
    block = block_from_model(_one_image_model(model, params, [1, 0, 0, 0], [0, 0, 5], np.array([[600.0, 450.0]]),
                                              [1]), ColmapReading(pixel_size_mm=0.0043))
    name, back = colmap_camera(block.cameras["4"], "here")
    assert name == model
    np.testing.assert_allclose(back, params, rtol=1e-14, atol=1e-15)


def test_refusals_name_the_line_and_the_model(tmp_path):
    from pushbroom.exchange.colmap_text import read_text_model

    (tmp_path / "cameras.txt").write_text("1 FULL_OPENCV 100 100 " + " ".join(["50"] * 4 + ["0"] * 8) + "\n"
                                          "2 OPENCV 100 100 30 30 50 50 -0.9 0 0 0\n")
    (tmp_path / "images.txt").write_text("1 1 0 0 0 0 0 1 1 a.jpg\n\n2 1 0 0 0 0 0 1 2 b.jpg\n\n")
    (tmp_path / "points3D.txt").write_text("")
    model = read_text_model(tmp_path)
    with pytest.raises(ProjectFormatError) as error:
        block_from_model(model)
    assert "cameras.txt, line 1, column 'MODEL'" in str(error.value) and "FULL_OPENCV" in str(error.value)
    (tmp_path / "cameras.txt").write_text("2 OPENCV 100 100 30 30 50 50 -0.9 0 0 0\n")
    (tmp_path / "images.txt").write_text("2 1 0 0 0 0 0 1 2 b.jpg\n\n")
    with pytest.raises(ProjectFormatError) as error:
        block_from_model(read_text_model(tmp_path))
    assert "cameras.txt, line 1, column 'PARAMS'" in str(error.value) and "OPENCV" in str(error.value)


def test_a_set_that_corrects_the_measured_point_is_not_written():
    from frame.block import FrameCameraSpec

    spec = FrameCameraSpec("c", 50.0, 0.005, 1000, 800, self_calibration="brown",
                           self_calibration_values=np.array([1e-5, 0, 0, 0, 0]), self_calibration_sigma=np.zeros(5))
    with pytest.raises(InputError) as error:
        colmap_camera(spec, "project.toml, camera 'c' (cameras[0])")
    assert "cameras[0]" in str(error.value) and "brown" in str(error.value)
    spec.self_calibration_values = np.zeros(5)
    assert colmap_camera(spec, "here")[0] == "SIMPLE_PINHOLE"


def test_pixel_origin_and_principal_point():
    """cx = W/2 + x0/p, cy = H/2 - y0/p; COLMAP (X, Y) = (col + 0.5, row + 0.5)."""
    from frame.block import FrameCameraSpec

    spec = FrameCameraSpec("c", 4.3, 0.0043, 1200, 900, principal_point_mm=(0.0215, -0.043))
    name, params = colmap_camera(spec, "here")
    assert name == "SIMPLE_PINHOLE"
    np.testing.assert_allclose(params, [1000.0, 605.0, 460.0], rtol=1e-14)
    # the principal point itself: focal plane (x0, y0) is pixel (col, row) with col + 0.5 = cx, row + 0.5 = cy
    col, row = FrameCamera.from_spec(spec).focal_plane_to_pixel(spec.principal_point_mm)
    np.testing.assert_allclose([col + 0.5, row + 0.5], params[1:], rtol=1e-14)


def test_model_from_block_numbers_points_and_keeps_observation_order():
    from frame.block import FrameBlock, FrameCameraSpec, GroundPointTable, ImageObservationTable, ImageTable

    spec = FrameCameraSpec("c", 4.3, 0.0043, 1200, 900)
    images = ImageTable(np.array(["i1", "i2"]), np.array(["c", "c"]), np.array([[0, 0, 10], [1, 0, 10.0]]),
                        np.zeros((2, 3)), np.full((2, 3), np.nan), np.full((2, 3), np.nan))
    obs = ImageObservationTable(np.array(["p", "q", "p", "r"]), np.array(["i2", "i1", "i1", "i2"]),
                                np.array([[1.0, 2], [3, 4], [5, 6], [7, 8]]), np.full(4, 0.5))
    empty = GroundPointTable(np.zeros(0, str), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, str))
    block = FrameBlock("b", "local", {"c": spec}, images, empty, obs)
    model, ids = model_from_block(block, np.array(["p", "q"]), np.array([[0, 0, 0], [1, 1, 1.0]]))
    assert model.images.names.tolist() == ["i1", "i2"]
    np.testing.assert_array_equal(model.images.xy, [[3.5, 4.5], [5.5, 6.5], [1.5, 2.5], [7.5, 8.5]])
    assert model.images.point3d_ids.tolist() == [2, 1, 1, -1]  # "r" has no 3D point
    assert model.points.ids.tolist() == [1, 2] and model.points.track_start.tolist() == [0, 2, 3]
    assert model.points.track_image.tolist() == [1, 2, 1] and model.points.track_point2d.tolist() == [1, 0, 0]
    assert "point,1,p,i1,5.0,6.0" in ids.splitlines()
