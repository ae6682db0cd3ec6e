"""Line timing, focal plane and the interpolation of GNSS/IMU samples."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import lagrange
from scipy.spatial.transform import Rotation, Slerp

from frame.rotation import rotation_matrix
from pushbroom.linescan import CcdLine, LineSensor, SampledTrajectory, ads_sensor
from pushbroom.linesensor.interpolation import lagrange_window


def test_ads_sensor_geometry():
    sensor = ads_sensor()
    assert sensor.detectors == 12000 and sensor.line_period_s == 0.00125
    angles = {k: np.degrees(np.arctan(v.x_mm / sensor.focal_length_mm)) for k, v in sensor.lines.items()}
    assert angles == pytest.approx({"F27": 27.0, "N02": 2.0, "B14": -14.0})
    assert sensor.gsd_m(2000.0) == pytest.approx(0.208)


def test_row_time_and_detector_position():
    from pushbroom.linescan.sensor import image_datation

    sensor = LineSensor("s", 62.5, 0.0065, 5, 0.002, [CcdLine("a", 10.0, 0.1)])
    datation = image_datation(sensor, 100.0)
    assert datation.time(3) == pytest.approx(100.006)
    assert datation.row(100.006) == pytest.approx(3.0)
    np.testing.assert_allclose(sensor.col_to_y_mm("a", [0, 2, 4]), [-0.013 + 0.1, 0.1, 0.013 + 0.1])
    np.testing.assert_allclose(sensor.y_mm_to_col("a", sensor.col_to_y_mm("a", [0.3, 4.2])), [0.3, 4.2])
    np.testing.assert_allclose(sensor.focal_plane("a", [1.0]), [[10.0, -0.0065 + 0.1]])


@pytest.mark.parametrize("kwargs, match", [
    (dict(focal_length_mm=-1.0), "focal_length_mm"),
    (dict(detectors=0), "detectors"),
    (dict(line_period_s=float("nan")), "line_period_s"),
    (dict(lines=[]), "CCD line"),
])
def test_bad_sensors_are_refused(kwargs, match):
    spec = dict(id="s", focal_length_mm=62.5, pixel_size_mm=0.0065, detectors=10, line_period_s=0.001,
                lines=[CcdLine("a", 0.0)])
    spec.update(kwargs)
    with pytest.raises(ValueError, match=match):
        LineSensor(**spec)


def test_lagrange_weights_reproduce_scipy_lagrange(rng):
    times = np.sort(rng.uniform(0, 10, 12))
    values = rng.normal(size=12)
    t = rng.uniform(times[2], times[-3], 20)
    start, weights = lagrange_window(times, t, 3)
    for k in range(len(t)):
        window = slice(start[k], start[k] + 4)
        assert times[start[k] + 1] <= t[k] <= times[start[k] + 2] or start[k] in (0, len(times) - 4)
        poly = lagrange(times[window] - t[k], values[window])
        assert weights[k] @ values[window] == pytest.approx(poly(0.0), abs=1e-9)


def test_positions_of_a_cubic_motion_are_interpolated_exactly():
    times = 345600.0 + np.arange(0, 2.0, 0.005)
    def motion(t):
        u = t - 345600.0
        return np.column_stack([166.0 * u, 2.0 * u**2 - 0.3 * u**3, 2000.0 + 0.5 * u**3])
    traj = SampledTrajectory(times, motion(times), np.tile(np.eye(3), (len(times), 1, 1)))
    t = 345600.0 + np.linspace(0.001, 1.99, 77)
    np.testing.assert_allclose(traj.pose(t)[0], motion(t), atol=1e-7)


def test_attitude_across_kappa_180_matches_slerp_and_the_truth():
    """Kappa crossing +-180 deg (a strip flown towards -X): no wrap-around artefact."""
    times = np.arange(0.0, 1.0, 0.005)
    def opk(t):
        return np.column_stack([0.01 * np.sin(3 * t), 0.008 * np.cos(2 * t), np.pi - 0.02 + 0.04 * t])
    angles = opk(times)
    m = rotation_matrix(angles[:, 0], angles[:, 1], angles[:, 2])
    traj = SampledTrajectory(times, np.zeros((len(times), 3)), m)
    t = np.linspace(0.01, 0.98, 101)
    _, interpolated = traj.pose(t)
    truth = opk(t)
    m_true = rotation_matrix(truth[:, 0], truth[:, 1], truth[:, 2])
    angle_error = Rotation.from_matrix(interpolated @ np.swapaxes(m_true, 1, 2)).magnitude()
    assert angle_error.max() < 1e-10
    slerp = Slerp(times, Rotation.from_matrix(m))(t).as_matrix()
    assert Rotation.from_matrix(interpolated @ np.swapaxes(slerp, 1, 2)).magnitude().max() < 1e-6  # slerp is only linear


@pytest.mark.parametrize("degree", [1, 2, 3, 5])
def test_compiled_interpolation_matches_the_numpy_form(rng, degree):
    """Irregular sample times, rotations through kappa 180, times outside the samples and at the samples, nan."""
    from pushbroom.linescan.interpolation_kernel import interpolate_pose

    n = 300
    times = 4e5 + np.cumsum(rng.uniform(0.004, 0.006, n))
    opk = np.column_stack([rng.normal(0, 0.01, n), rng.normal(0, 0.01, n), np.linspace(2.0, 4.0, n)])
    traj = SampledTrajectory.from_opk(times, rng.normal(0, 1, (n, 3)) + 0.8 * np.arange(n)[:, None], opk, degree)
    t = np.concatenate([rng.uniform(times[0] - 0.05, times[-1] + 0.05, 5000), times, [np.nan]])
    if interpolate_pose(traj.times_s, traj.positions_m, traj._relative_rotvec, traj.rotations,
                        traj._inverse_denominators, degree, t[:1]) is None:
        pytest.skip("no C compiler (or PUSHBROOM_NO_CODEGEN set): only the numpy interpolation exists")
    position, rotation = traj.pose(t)
    position_np, rotation_np = traj.pose(t, compiled=False)
    np.testing.assert_allclose(position[:-1], position_np[:-1], rtol=1e-15, atol=1e-12)
    np.testing.assert_allclose(rotation[:-1], rotation_np[:-1], rtol=0, atol=1e-15)
    assert np.isnan(position[-1]).all() and np.isnan(rotation[-1]).all()
    assert np.isnan(position_np[-1]).all()
    # Strided (non-contiguous) input arrays and times: the same numbers.
    wide = np.zeros((n, 6))
    wide[:, ::2] = traj.positions_m
    strided = SampledTrajectory(traj.times_s, wide[:, ::2], traj.rotations, degree)
    np.testing.assert_array_equal(strided.pose(t[::2])[0], position[::2])
    np.testing.assert_array_equal(strided.pose(t[::2])[1], rotation[::2])


def test_samples_must_increase():
    with pytest.raises(ValueError, match="increase strictly"):
        SampledTrajectory([0.0, 1.0, 1.0, 2.0, 3.0], np.zeros((5, 3)), np.tile(np.eye(3), (5, 1, 1)))
    with pytest.raises(ValueError, match="at least 4 samples"):
        SampledTrajectory([0.0, 1.0], np.zeros((2, 3)), np.tile(np.eye(3), (2, 1, 1)))


def test_line_time_table_and_its_inverse():
    from pushbroom.linescan import LineTimeTable
    from pushbroom.linescan.sensor import image_datation, row_to_time

    table = LineTimeTable([0, 100, 300], [10.0, 10.1, 10.4])
    sensor = ads_sensor()
    np.testing.assert_allclose(row_to_time(sensor, table, [0, 50, 200, 400, -10]), [10.0, 10.05, 10.25, 10.55, 9.99])
    np.testing.assert_allclose(table.row(table.time([3.3, 123.4, 350.0])), [3.3, 123.4, 350.0])
    np.testing.assert_allclose(table.period([50.0, 200.0]), [0.001, 0.0015])
    assert row_to_time(sensor, 5.0, 8) == pytest.approx(5.0 + 8 * 0.00125)
    assert image_datation(sensor, table, rows=250).time_span == pytest.approx((10.0 - 0.0005, 10.1 + 149.5 * 0.0015))
    with pytest.raises(ValueError, match="increase strictly"):
        LineTimeTable([0, 0, 1], [1.0, 2.0, 3.0])
