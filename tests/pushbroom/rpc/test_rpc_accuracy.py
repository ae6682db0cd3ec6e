"""ERR_BIAS and ERR_RAND of a refined RPC (pushbroom/rpc/accuracy.py) against their definitions."""

import numpy as np
import pytest
from pyproj import Geod

from helpers.synthetic_rpc import plane_rpc
from pushbroom.rpc.accuracy import bias_error_px, ground_sample_distance_m, random_error_px
from pushbroom.rpc.correction import apply_correction


def test_bias_error_is_the_rms_over_the_image_of_the_corrections_error():
    """s_bias^2 = mean over the image of the variance of a0 + a1 c + a2 r (and of b), per axis:
    drawn here as corrections with those sigmas, evaluated by the observation equation at uniform pixels."""
    rpc = plane_rpc(width=1000, height=1000)
    sigma = np.array([0.3, 0.8, 0.5, 0.2, 0.1, 0.9])
    rng = np.random.default_rng(5)
    lon = rng.uniform(9.99, 10.01, 4000)
    lat = rng.uniform(44.99, 45.01, 4000)
    col0, row0 = rpc.project(lon, lat, 100.0)
    errors = []
    for correction in rng.normal(0.0, sigma, (400, 6)):
        col, row = apply_correction(rpc, correction, lon, lat, 100.0)
        errors.append(np.stack([col - col0, row - row0], 1))
    per_axis = np.sqrt(np.mean(np.square(errors)))  # over draws, points and both axes
    assert bias_error_px(sigma) == pytest.approx(per_axis, rel=0.03)


def test_random_error_divides_by_the_redundancy():
    v = np.array([[0.3, -0.1], [-0.2, 0.2], [0.1, 0.3]])
    assert random_error_px(v, 4) == pytest.approx(np.sqrt(np.sum(v**2) / 4))
    assert np.isnan(random_error_px(v, 0))


def test_ground_sample_distance_of_a_sheared_model_against_geodesics():
    """col = 500 + 500 L + 100 P, row = 500 - 300 P: G = J^-1 from pyproj's geodesic lengths of a degree."""
    samp_num = np.zeros(20)
    samp_num[1], samp_num[2] = 1.0, 0.2
    line_num = np.zeros(20)
    line_num[2] = -0.6
    rpc = plane_rpc(samp_num=samp_num, line_num=line_num)
    geod = Geod(ellps="WGS84")
    step = 1e-6
    east = geod.inv(10.0, 45.0, 10.0 + step, 45.0)[2] / step  # m per degree at the centre
    north = geod.inv(10.0, 45.0, 10.0, 45.0 + step)[2] / step
    jacobian = np.array([[500.0 / 0.01 / east, 100.0 / 0.01 / north], [0.0, -300.0 / 0.01 / north]])  # px per m
    g = np.linalg.inv(jacobian)
    assert ground_sample_distance_m(rpc) == pytest.approx(np.sqrt(np.sum(g**2) / 2), rel=1e-4)
