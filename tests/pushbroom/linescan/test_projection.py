"""project (ground to image) and localize (image + height to ground) of a line image of a strip."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from pushbroom.linescan import LineTimeTable, ads_sensor, line_image_model
from pushbroom.linescan.bundle import build_linescan_bundle
from pushbroom.linesensor import BEHIND, MISSED, NOT_CONVERGED, OK, OUTSIDE_DETECTOR, OUTSIDE_TIME
from pushbroom.linesensor.ground_to_image import compiled_available


@pytest.fixture(scope="module")
def strip(small_sim):
    """Sensor, the true trajectory of strip 1 (towards +X) and one of strip 2 (towards -X, kappa 180)."""
    return ads_sensor(), small_sim.true_trajectories, small_sim.block.strips


def _ground(rng, n, z=300.0):
    return np.column_stack([rng.uniform(0, 600, n), rng.uniform(-900, 900, n), rng.uniform(z - 30, z + 30, n)])


@pytest.mark.parametrize("strip_index", [0, 1])
@pytest.mark.parametrize("line_id", ["F27", "N02", "B14"])
def test_project_then_localize_round_trip(strip, rng, strip_index, line_id):
    sensor, truths, strips = strip
    trajectory = truths[strip_index]
    time0 = strips[strip_index].images[f"S{strip_index + 1}_{line_id}"][1]
    image = line_image_model(sensor, line_id, time0, trajectory)
    xyz = _ground(rng, 500) + np.array([0.0, 1000.0 * strip_index, 0.0])
    res = image.project(xyz)
    assert np.mean(res.ok) > 0.5
    ok = res.ok
    back = image.localize(res.col[ok], res.row[ok], xyz[ok, 2])
    assert np.all(back.ok)
    np.testing.assert_allclose(back.xyz, xyz[ok], atol=1e-6)  # 1 um on the ground
    again = image.project(back.xyz)
    assert np.all(again.ok)
    assert np.max(np.abs(again.col - res.col[ok])) < 1e-6
    assert np.max(np.abs(again.row - res.row[ok])) < 1e-6


def test_localize_then_project_round_trip_in_pixels(strip, rng):
    sensor, truths, strips = strip
    image = line_image_model(sensor, "N02", strips[0].images["S1_N02"][1], truths[0])
    col = rng.uniform(0, sensor.detectors - 1, 300)
    row = rng.uniform(0, 10000, 300)
    ground = image.localize(col, row, rng.uniform(250, 350, 300))
    assert np.all(ground.ok)
    res = image.project(ground.xyz)
    assert np.all(res.ok)
    assert np.max(np.abs(res.col - col)) < 1e-6 and np.max(np.abs(res.row - row)) < 1e-6
    assert np.max(res.residual_px) < 1e-4  # the verified bound


def test_project_agrees_with_an_independent_root_finder(strip, rng):
    """scipy's brentq on x(t) - x_line over the strip's span, point by point."""
    sensor, truths, strips = strip
    trajectory = truths[1]
    time0 = strips[1].images["S2_F27"][1]
    xyz = _ground(rng, 8) + np.array([0.0, 1000.0, 0.0])
    res = line_image_model(sensor, "F27", time0, trajectory).project(xyz)
    line = sensor.line("F27")
    assert res.ok.sum() >= 4
    for k in np.flatnonzero(res.ok):
        def g(t):
            position, rotation = trajectory.pose(np.array([t]))
            uvw = rotation[0] @ (xyz[k] - position[0])
            return -sensor.focal_length_mm * uvw[0] / uvw[2] - line.x_mm
        t = brentq(g, *trajectory.time_span, xtol=1e-12)
        position, rotation = trajectory.pose(np.array([t]))
        uvw = rotation[0] @ (xyz[k] - position[0])
        col = sensor.y_mm_to_col("F27", -sensor.focal_length_mm * uvw[1] / uvw[2])
        assert abs(res.time_s[k] - t) < 1e-8
        assert abs(res.col[k] - col) < 1e-6
        assert abs(res.row[k] - (t - time0) / sensor.line_period_s) < 1e-5


def test_points_off_the_strip_or_behind_the_sensor_get_their_status(strip):
    sensor, truths, strips = strip
    trajectory = truths[0]
    time0 = strips[0].images["S1_N02"][1]
    image = line_image_model(sensor, "N02", time0, trajectory, rows=20000)
    xyz = np.array([
        [300.0, 0.0, 300.0],      # inside
        [300.0, 5000.0, 300.0],   # far across track: off the detectors
        [50000.0, 0.0, 300.0],    # far ahead along track: no time in the span
        [300.0, 0.0, 5000.0],     # above the aircraft: behind the sensor
        [np.nan, 0.0, 300.0],     # not a point
    ])
    res = image.project(xyz)
    assert res.status.tolist() == [OK, OUTSIDE_DETECTOR, OUTSIDE_TIME, BEHIND, OUTSIDE_TIME]
    assert np.isnan(res.col[1:]).all() and np.isnan(res.row[1:]).all()
    assert np.isfinite(res.col[0])
    # rows: a point imaged after the last row is outside the image's time span.
    short = line_image_model(sensor, "N02", time0, trajectory, rows=10).project(xyz[:1])
    assert short.status[0] == OUTSIDE_TIME
    # localize: a plane above the sensor, a row outside the trajectory's time span, columns and
    # rows off the image, and a ray parallel to the plane cannot be localised.
    loc = image.localize([6000.0, 6000.0, -5000.0, 1e9, 6000.0, 6000.0], [100.0, 1e7, 100.0, 100.0, -10.0, 25000.0],
                         [5000.0, 300.0, 300.0, 300.0, 300.0, 300.0])
    assert loc.status.tolist() == [BEHIND, OUTSIDE_TIME, OUTSIDE_DETECTOR, OUTSIDE_DETECTOR, OUTSIDE_TIME, OUTSIDE_TIME]
    assert np.isnan(loc.xyz).all()


def test_a_ray_parallel_to_the_plane_misses_it():
    from pushbroom.linesensor import Plane

    xyz, status = Plane(0.0).intersect(np.array([[0.0, 0.0, 100.0]]), np.array([[1.0, 0.0, 0.0]]))
    assert status.tolist() == [MISSED] and np.isnan(xyz).all()


def test_the_first_and_last_trajectory_samples_are_inside(strip):
    """A point seen exactly at the first (or last) sample time is projected, not refused."""
    sensor, truths, strips = strip
    trajectory = truths[0]
    image = line_image_model(sensor, "N02", strips[0].images["S1_N02"][1], trajectory)
    lo, hi = trajectory.time_span
    rows = image.datation.row(np.array([lo, hi]))
    ground = image.localize([6000.0, 6000.0], rows, [300.0, 300.0])
    assert np.all(ground.ok)
    res = image.project(ground.xyz)
    assert np.all(res.ok)
    np.testing.assert_allclose(res.row, rows, atol=1e-6)


def test_project_with_an_adjusted_model_trajectory(small_sim):
    """model.trajectory(s) is usable by project: at the starting values it is the GNSS/IMU samples."""
    bundle = build_linescan_bundle(small_sim.block)
    sensor = small_sim.block.sensors["ads"]
    xyz = np.array([[300.0, 0.0, 300.0]])
    time0 = small_sim.block.strips[0].images["S1_B14"][1]
    via_model = line_image_model(sensor, "B14", time0, bundle.model.trajectory(0)).project(xyz)
    via_samples = line_image_model(sensor, "B14", time0, small_sim.block.strips[0].samples).project(xyz)
    assert via_model.status[0] == OK
    assert abs(via_model.col[0] - via_samples.col[0]) < 1e-9 and abs(via_model.row[0] - via_samples.row[0]) < 1e-9


def test_project_refuses_a_wrong_shape(strip):
    sensor, truths, strips = strip
    with pytest.raises(ValueError, match="shape"):
        line_image_model(sensor, "N02", 0.0, truths[0]).project(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="no CCD line"):
        line_image_model(sensor, "X99", 0.0, truths[0])


def test_a_scalar_point_gives_scalars(strip):
    sensor, truths, strips = strip
    image = line_image_model(sensor, "N02", strips[0].images["S1_N02"][1], truths[0])
    res = image.project(np.array([300.0, 0.0, 300.0]))
    assert np.ndim(res.col) == 0 and res.status == OK


def test_project_and_localize_with_a_line_time_table(strip, rng):
    """Rows recorded with a varying line period: a table of row times in place of time0."""
    sensor, truths, strips = strip
    time0 = strips[0].images["S1_N02"][1]
    rows_tab = np.arange(0, 14001, 1000)
    periods = 0.00125 * (1 + 0.05 * np.sin(rows_tab[:-1] / 3000.0))
    times = time0 + np.concatenate([[0.0], np.cumsum(np.diff(rows_tab) * periods)])
    table = LineTimeTable(rows_tab, times)
    image = line_image_model(sensor, "N02", table, truths[0])
    xyz = _ground(rng, 300)
    res = image.project(xyz)
    ok = res.ok
    assert ok.mean() > 0.5
    np.testing.assert_allclose(table.time(res.row[ok]), res.time_s[ok], atol=1e-9)
    back = image.localize(res.col[ok], res.row[ok], xyz[ok, 2])
    np.testing.assert_allclose(back.xyz, xyz[ok], atol=1e-6)


@pytest.mark.parametrize("compiled", [False, True])
def test_points_that_do_not_converge_are_reported(strip, rng, compiled):
    """With one iteration allowed the search cannot finish: not_converged, nan coordinates, no exception."""
    if compiled and not compiled_available():
        pytest.skip("no C compiler (or PUSHBROOM_NO_CODEGEN set): only the numpy search exists")
    sensor, truths, strips = strip
    image = line_image_model(sensor, "N02", strips[0].images["S1_N02"][1], truths[0])
    res = image.project(_ground(rng, 50), max_iterations=1, compiled=compiled)
    assert np.all(res.status == NOT_CONVERGED)
    assert np.isnan(res.col).all() and np.isnan(res.row).all()


def test_round_trip_on_noisy_gnss_imu_samples(small_sim, rng):
    """The measured 200 Hz samples (attitude noise) make a wiggly trajectory: still exact."""
    bundle = build_linescan_bundle(small_sim.block)
    sensor = small_sim.block.sensors["ads"]
    for strip_index, line_id in ((0, "F27"), (1, "B14")):
        time0 = small_sim.block.strips[strip_index].images[f"S{strip_index + 1}_{line_id}"][1]
        image = line_image_model(sensor, line_id, time0, bundle.model.trajectory(strip_index))
        col = rng.uniform(0, sensor.detectors - 1, 400)
        row = rng.uniform(0, 10000, 400)
        ground = image.localize(col, row, rng.uniform(250, 350, 400))
        res = image.project(ground.xyz[ground.ok])
        assert np.all(res.ok)
        assert np.max(np.abs(res.col - col[ground.ok])) < 1e-6
        assert np.max(np.abs(res.row - row[ground.ok])) < 1e-6


@pytest.mark.parametrize("calibrated", [False, True])
def test_compiled_and_numpy_searches_agree(small_sim, rng, calibrated):
    """The C pass and the numpy form of the search: the same statuses and numbers to 1e-9 px."""
    from pushbroom.linescan.calibration import LineCalibration

    if not compiled_available():
        pytest.skip("no C compiler (or PUSHBROOM_NO_CODEGEN set): only the numpy search exists")
    bundle = build_linescan_bundle(small_sim.block)
    sensor = small_sim.block.sensors["ads"]
    if calibrated:
        sensor = sensor.with_calibration(62.52, {line: LineCalibration(0.002, -0.001, 30e-6, np.radians(0.01),
                                                                       0.004, -0.002) for line in sensor.lines})
    image = line_image_model(sensor, "F27", small_sim.block.strips[0].images["S1_F27"][1], bundle.model.trajectory(0))
    # Inside, far across track, far ahead (no root) and above the aircraft (behind).
    xyz = np.vstack([_ground(rng, 2000), [[300.0, 5000.0, 300.0], [50000.0, 0.0, 300.0], [300.0, 0.0, 5000.0]]])
    fast = image.project(xyz, compiled=True)
    slow = image.project(xyz, compiled=False)
    np.testing.assert_array_equal(fast.status, slow.status)
    for name in ("col", "row"):
        np.testing.assert_allclose(getattr(fast, name), getattr(slow, name), atol=1e-9, rtol=0, err_msg=name)
    assert 0.5 < np.mean(fast.ok) < 1.0
