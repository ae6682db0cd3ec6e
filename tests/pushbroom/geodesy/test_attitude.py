"""Attitude conversions: map-projection opk, ENU opk, navigation angles."""

import numpy as np
import pyproj
import pytest
from scipy.spatial.transform import Rotation

from frame.errors import InputError
from frame.rotation import rotation_matrix
from pushbroom.geodesy.attitude import (
    map_opk_from_enu_opk,
    enu_opk_from_map_opk,
    opk_from_navigation,
)
from pushbroom.geodesy.crs import ComputationFrame, geodetic_from_ecef

CENTRE_LONLAT = (10.3, 46.2)   # 1.3 degrees east of the UTM 32 central meridian


@pytest.fixture(scope="module")
def frame():
    return ComputationFrame.enu_at("EPSG:32632", *CENTRE_LONLAT, 400.0)


def _to_utm(lon, lat):
    return pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True).transform(lon, lat)


def test_camera_at_the_centre_differs_by_the_meridian_convergence(frame):
    """Grid-aligned camera at the frame origin: kappa_ENU - kappa_map = +-convergence (pyproj)."""
    e, n = _to_utm(*CENTRE_LONLAT)
    camera = np.array([[e, n, 400.0]])
    opk_enu = enu_opk_from_map_opk(frame, camera, [0.0, 0.0, 0.0])[0]
    factors = pyproj.Proj("EPSG:32632").get_factors(*CENTRE_LONLAT)
    assert abs(opk_enu[0]) < 1e-9 and abs(opk_enu[1]) < 1e-9
    # 1e-6 deg = 17 nrad: PROJ computes its factors by numerical differentiation too.
    assert abs(np.degrees(opk_enu[2])) == pytest.approx(abs(factors.meridian_convergence), abs=1e-6)


def test_vertical_tilt_of_a_distant_camera(frame):
    """The camera's z axis (third row of M) is the local vertical at the camera, in ENU."""
    e0, n0 = _to_utm(*CENTRE_LONLAT)
    camera = np.array([[e0 + 15_000.0, n0 - 8_000.0, 2500.0]])
    m_enu = rotation_matrix(*enu_opk_from_map_opk(frame, camera, [0.0, 0.0, 0.0])[0])
    above = camera + np.array([[0.0, 0.0, 1.0]])
    up_enu = frame.to_frame(above) - frame.to_frame(camera)       # 1 m up the local vertical
    np.testing.assert_allclose(m_enu[2], up_enu[0] / np.linalg.norm(up_enu), atol=1e-9)
    # ~17 km from the centre: the vertical is tilted by ~17 km / R = 2.7 mrad.
    assert np.degrees(np.arccos(m_enu[2, 2])) == pytest.approx(np.degrees(17_000 / 6.37e6), rel=0.02)


def test_map_and_enu_opk_round_trip(frame):
    e0, n0 = _to_utm(*CENTRE_LONLAT)
    rng = np.random.default_rng(4)
    cameras = np.column_stack([e0 + rng.uniform(-20e3, 20e3, 30), n0 + rng.uniform(-20e3, 20e3, 30),
                               rng.uniform(500, 4000, 30)])
    opk = np.column_stack([rng.uniform(-0.2, 0.2, 30), rng.uniform(-0.2, 0.2, 30),
                           rng.uniform(-3, 3, 30)])
    back = map_opk_from_enu_opk(frame, cameras, enu_opk_from_map_opk(frame, cameras, opk))
    np.testing.assert_allclose(rotation_matrix(*back.T), rotation_matrix(*opk.T), atol=1e-12)


def test_navigation_angles_match_scipy_euler():
    rng = np.random.default_rng(5)
    roll, pitch, heading = rng.uniform(-0.1, 0.1, 20), rng.uniform(-0.1, 0.1, 20), rng.uniform(-3, 3, 20)
    bore = np.array([0.002, -0.001, 0.003])
    opk = opk_from_navigation(roll, pitch, heading, boresight_rad=bore)
    ned_from_body = Rotation.from_euler("ZYX", np.column_stack([heading, pitch, roll])).as_matrix()
    body_from_mount = Rotation.from_euler("XYZ", bore).as_matrix()
    enu_from_ned = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1.0]])
    enu_from_camera = enu_from_ned @ ned_from_body @ body_from_mount @ np.diag([1.0, -1, -1])
    np.testing.assert_allclose(rotation_matrix(*opk.T), np.swapaxes(enu_from_camera, 1, 2), atol=1e-12)


def test_level_flight_to_the_east_is_the_identity_attitude():
    opk = opk_from_navigation(0.0, 0.0, np.pi / 2)
    np.testing.assert_allclose(rotation_matrix(*opk.T)[0], np.eye(3), atol=1e-12)


def test_navigation_in_a_tilted_frame(frame):
    """At a distant camera the level attitude points the camera z along the local vertical."""
    e0, n0 = _to_utm(*CENTRE_LONLAT)
    camera = np.array([[e0 - 12_000.0, n0 + 9_000.0, 1800.0]])
    opk = opk_from_navigation(0.0, 0.0, 0.3, frame=frame, camera_crs=camera)
    m = rotation_matrix(*opk.T)[0]
    lon, lat, _ = geodetic_from_ecef(frame.ecef_from_crs(camera)[0])
    up_ecef = np.array([np.cos(np.radians(lat)) * np.cos(np.radians(lon)),
                        np.cos(np.radians(lat)) * np.sin(np.radians(lon)), np.sin(np.radians(lat))])
    np.testing.assert_allclose(m[2], frame.frame_from_ecef @ up_ecef, atol=1e-12)
    with pytest.raises(InputError, match="camera_crs"):
        opk_from_navigation(0.0, 0.0, 0.3, frame=frame)
    with pytest.raises(InputError, match="boresight_rad"):
        opk_from_navigation(0.0, 0.0, 0.3, boresight_rad=[0.0, 1.0])
