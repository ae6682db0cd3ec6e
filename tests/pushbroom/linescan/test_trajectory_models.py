"""The numeric pose of each trajectory model (generated from its one symbolic definition) against
the formulas of docs/linescan.md written out here with numpy."""

from __future__ import annotations

import numpy as np
import pytest

from frame.adjustment.problem import Problem
from frame.rotation import rotation_matrix
from pushbroom.linescan.gnss_imu import GnssImuTrajectory
from pushbroom.linescan.orientation_fixes import OrientationFixesTrajectory
from pushbroom.linescan.polynomial import PolynomialTrajectory


@pytest.fixture(scope="module")
def strips(small_sim):
    return small_sim.block.strips, list(small_sim.block.sensors)


def _times(strip, n=50):
    return np.linspace(strip.times_s[0], strip.times_s[-1], n)


def _randomise(model, rng, scale):
    problem = Problem()
    model.add_to_problem(problem)
    for name, pset in problem.parameter_sets.items():
        pset.values[:] += rng.normal(0.0, scale[name], pset.values.shape)
    return problem


def test_gnss_imu_pose_is_the_corrected_samples(strips, rng):
    strips, sensors = strips
    model = GnssImuTrajectory(strips, sensors, position_degree=1, attitude_degree=1, boresight=True)
    problem = _randomise(model, rng, {"trajectory_correction": 1e-2, "boresight": 1e-3})
    c = problem.parameter_sets["trajectory_correction"].values[1]
    bore = problem.parameter_sets["boresight"].values[model.strip_sensor[1]]
    t = _times(strips[1])
    tau = strips[1].tau(t)
    x_gnss, m_imu = strips[1].samples.pose(t)
    position = x_gnss + c[0:3] + np.outer(tau, c[3:6])
    attitude = c[6:9] + np.outer(tau, c[9:12])
    rotation = rotation_matrix(*bore) @ m_imu @ rotation_matrix(attitude[:, 0], attitude[:, 1], attitude[:, 2])
    got_position, got_rotation = model.pose(1, t)
    np.testing.assert_allclose(got_position, position, atol=1e-9)
    np.testing.assert_allclose(got_rotation, rotation, atol=1e-14)
    # the caller's interpolated samples give the same pose
    again = model.pose(1, t, (x_gnss, m_imu))
    np.testing.assert_array_equal(again[0], got_position)


def test_orientation_fixes_pose_is_the_lagrange_interpolated_corrections(strips, rng):
    strips, sensors = strips
    degree = 3
    model = OrientationFixesTrajectory(strips, sensors, 0.5, degree, True, 0.1, 1e-3, 0.05, 1e-4)
    problem = _randomise(model, rng, {"trajectory_fixes": 1e-2, "boresight": 1e-3})
    fixes = problem.parameter_sets["trajectory_fixes"].values
    bore = problem.parameter_sets["boresight"].values[model.strip_sensor[0]]
    t = _times(strips[0])
    times = model.fix_times(0)
    own = fixes[model.fix_offset[0]:model.fix_offset[1]]
    expected = np.empty((len(t), 6))
    for i, ti in enumerate(t):  # the Lagrange polynomial through the degree + 1 fixes around t
        k = int(np.clip(np.floor((ti - times[0]) / 0.5), 0, len(times) - 2))
        start = int(np.clip(k - (degree - 1) // 2, 0, len(times) - degree - 1))
        window = np.arange(start, start + degree + 1)
        w = [np.prod([(ti - times[m]) / (times[j] - times[m]) for m in window if m != j]) for j in window]
        expected[i] = np.asarray(w) @ own[window]
    x_gnss, m_imu = strips[0].samples.pose(t)
    rotation = rotation_matrix(*bore) @ m_imu @ rotation_matrix(expected[:, 3], expected[:, 4], expected[:, 5])
    got_position, got_rotation = model.pose(0, t)
    np.testing.assert_allclose(got_position, x_gnss + expected[:, 0:3], atol=1e-9)
    np.testing.assert_allclose(got_rotation, rotation, atol=1e-13)


def test_polynomial_pose_is_the_polynomials_of_the_elements(strips, rng):
    strips, sensors = strips
    model = PolynomialTrajectory(strips, sensors, degree=2)
    problem = _randomise(model, rng, {"trajectory_polynomial": 1e-3})
    c = problem.parameter_sets["trajectory_polynomial"].values[0].reshape(6, 3)
    t = _times(strips[0])
    elements = (strips[0].tau(t)[:, None] ** np.arange(3)) @ c.T  # sum_k c_k tau^k of each element
    got_position, got_rotation = model.pose(0, t)
    np.testing.assert_allclose(got_position, elements[:, 0:3], atol=1e-9)
    np.testing.assert_allclose(got_rotation, rotation_matrix(elements[:, 3], elements[:, 4], elements[:, 5]), atol=1e-14)
