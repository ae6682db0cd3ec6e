"""The line-sensor model of a satellite on a synthetic orbit: inverse pairs, corrections, statuses."""

import numpy as np
import pytest

from pushbroom.geodesy.crs import ecef_from_geodetic, geodetic_from_ecef
from pushbroom.linesensor import (BEHIND, EARTH, MISSED, NOT_CONVERGED, OK, OUTSIDE_DETECTOR, OUTSIDE_TIME,
                                  Corrections, OrbitCorrections, velocity_of)
from pushbroom.linesensor.corrections import SPEED_OF_LIGHT_M_S, apparent_from_true, true_from_apparent

from .conftest import synthetic_sensor


def _pixels(sensor, n=7):
    col, row = np.meshgrid(np.linspace(0, sensor.n_cols - 1, n), np.linspace(0, sensor.n_rows - 1, n))
    return col.ravel(), row.ravel()


@pytest.mark.parametrize("aberration, light_time, refraction", [(False, False, False), (True, False, False),
                                                                (False, True, False), (False, False, True),
                                                                (True, True, True)])
@pytest.mark.parametrize("compiled", [False, None])
def test_project_inverts_localize(aberration, light_time, refraction, compiled):
    s = synthetic_sensor(Corrections(aberration, light_time, refraction))
    col, row = _pixels(s)
    h = np.linspace(-100, 3000, col.size)
    ground = s.localize(col, row, h)
    assert np.all(ground.status == OK)
    _, _, h_back = geodetic_from_ecef(ground.xyz)
    np.testing.assert_allclose(h_back, h, atol=1e-6)
    res = s.project(ground.xyz, compiled=compiled)
    assert np.all(res.status == OK)
    np.testing.assert_allclose(res.col, col, atol=1e-6)
    np.testing.assert_allclose(res.row, row, atol=1e-6)
    assert np.all(res.residual_px < s.tolerance_px)


def test_nadir_pixel_is_below_the_satellite():
    """Look vector (0.2 mm, 0, PD) at the middle column: 0.2 mrad off nadir along track."""
    s = synthetic_sensor(Corrections())
    row = 1500.0
    ground = s.localize([(s.n_cols - 1) / 2], [row], [0.0])
    centre, _ = s.trajectory.pose(s.datation.time([row]))
    direction = (ground.xyz[0] - centre[0]) / np.linalg.norm(ground.xyz[0] - centre[0])
    nadir = -centre[0] / np.linalg.norm(centre[0])
    assert np.degrees(np.arccos(direction @ nadir)) == pytest.approx(np.degrees(np.arctan(0.2 / 1000.0)),
                                                                    abs=2e-3)  # geocentric vs geodetic nadir


def test_aberration_is_the_inertial_velocity_over_c():
    """Aberration tilts the true ray by |V_perp| / c, V = v + omega x C the inertial velocity."""
    col, row = np.array([2000.0]), np.array([1500.0])
    plain = synthetic_sensor(Corrections()).localize(col, row, 0.0).xyz
    aberrated = synthetic_sensor(Corrections(aberration=True)).localize(col, row, 0.0).xyz
    s = synthetic_sensor(Corrections())
    t = s.datation.time(row)
    centre, _ = s.trajectory.pose(t)
    velocity = velocity_of(s.trajectory, t) + np.cross(EARTH.angular_velocity, centre)
    slant = np.linalg.norm(plain[0] - centre[0])
    ray = (plain[0] - centre[0]) / slant
    v_perp = velocity[0] - (velocity[0] @ ray) * ray
    # The ground point moves against the velocity (the apparent ray leans forward).
    np.testing.assert_allclose(aberrated[0] - plain[0], -slant * v_perp / SPEED_OF_LIGHT_M_S, rtol=0.01, atol=0.005)
    u = np.random.default_rng(0).normal(size=(20, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.full((20, 3), [7000.0, -2000.0, 500.0])
    np.testing.assert_allclose(true_from_apparent(apparent_from_true(u, v), v), u, atol=1e-15)


def test_light_time_moves_the_point_by_the_earths_turn_during_the_flight_of_light():
    """The point seen left the ground tau = range / c earlier: it is found omega x X tau further on."""
    col, row = np.array([300.0]), np.array([200.0])
    plain = synthetic_sensor(Corrections()).localize(col, row, 0.0).xyz[0]
    delayed = synthetic_sensor(Corrections(light_time=True)).localize(col, row, 0.0).xyz[0]
    s = synthetic_sensor(Corrections())
    centre, _ = s.trajectory.pose(s.datation.time(row))
    tau = np.linalg.norm(plain - centre[0]) / SPEED_OF_LIGHT_M_S
    np.testing.assert_allclose(delayed - plain, np.cross(EARTH.angular_velocity, plain) * tau, atol=1e-6)
    assert 0.5 < np.linalg.norm(delayed - plain) < 1.5  # ~1 m at 40 deg latitude from 700 km


def test_orbit_corrections_move_the_ground():
    bias = np.array([2e-6, -1e-6, 0.0])
    sensor = synthetic_sensor(Corrections())
    biased = sensor.with_trajectory(sensor.trajectory.with_corrections(
        OrbitCorrections(attitude_bias_rad=bias, reference_time_s=0.0)))
    col, row = np.array([2000.0]), np.array([1500.0])
    a = sensor.localize(col, row, 0.0).xyz
    b = biased.localize(col, row, 0.0).xyz
    altitude = np.linalg.norm(sensor.trajectory.pose(sensor.datation.time(row))[0]) - 6.378e6
    # A rotation of 2.2 microradian about body axes moves the nadir ground by ~altitude * angle.
    assert np.linalg.norm(b - a) == pytest.approx(altitude * np.linalg.norm(bias), rel=0.05)
    shifted = sensor.with_trajectory(sensor.trajectory.with_corrections(
        OrbitCorrections(position_offset_m=np.array([3.0, -2.0, 1.0]))))
    c = shifted.localize(col, row, 0.0).xyz
    assert np.linalg.norm(c[0] - a[0]) == pytest.approx(np.sqrt(14.0), rel=0.3)


def test_every_failure_gets_its_status_and_no_number():
    """Behind, off the detector, outside the time span, missed, not converged: never a wrong ok."""
    s = synthetic_sensor()
    centre, _ = s.trajectory.pose(s.datation.time([1500.0]))
    inside = s.localize([2000.0], [1500.0], [100.0]).xyz[0]
    lon, lat, _ = geodetic_from_ecef(inside[None, :])
    points = np.vstack([
        inside,
        2 * centre[0] - inside,                                     # behind the satellite
        s.localize([2000.0], [1500.0], [100.0]).xyz[0] + 20000.0 * np.cross(centre[0], [0, 0, 1]) / np.linalg.norm(
            np.cross(centre[0], [0, 0, 1])),                         # 20 km across track: off the detector
        ecef_from_geodetic(lon[0] + 54.0, lat[0], 100.0),            # 54 degrees away: never seen
        [np.nan, 0.0, 0.0],
    ])
    res = s.project(points)
    assert res.status.tolist() == [OK, BEHIND, OUTSIDE_DETECTOR, OUTSIDE_TIME, OUTSIDE_TIME]
    assert np.isnan(res.col[1:]).all() and np.isnan(res.row[1:]).all()
    # localize: off the detector, outside the rows, a ray above the horizon (a 75 deg roll)
    loc = s.localize([-30.5, 4000.0, 100.0, 100.0], [100.0, 100.0, -1.0, 3000.0], 0.0)
    assert loc.status.tolist() == [OUTSIDE_DETECTOR, OUTSIDE_DETECTOR, OUTSIDE_TIME, OUTSIDE_TIME]
    rolled = s.with_trajectory(s.trajectory.with_corrections(OrbitCorrections(attitude_bias_rad=np.array([1.3, 0.0, 0.0]))))
    missed = rolled.localize([100.0, 2000.0], [10.0, 20.0], [0.0, 0.0])
    assert missed.status.tolist() == [MISSED, MISSED] and np.isnan(missed.xyz).all()
    # a ray that points away from the Earth meets it only behind the sensor
    away = s.with_trajectory(s.trajectory.with_corrections(OrbitCorrections(attitude_bias_rad=np.array([np.pi, 0.0, 0.0]))))
    assert away.localize([2000.0], [10.0], [0.0]).status.tolist() == [BEHIND]
    # a search allowed one step does not converge
    assert s.project(inside[None, :], max_iterations=1).status.tolist() == [NOT_CONVERGED]


@pytest.mark.parametrize("compiled", [False, None])
def test_extrapolated_projections_are_verified_and_flagged(compiled):
    """With extrapolate=True, points off the image keep their verified coordinates and their status."""
    s = synthetic_sensor()
    col = np.array([-200.0, 4300.0, 2000.0, 2000.0, 2000.0])
    row = np.array([1500.0, 1500.0, -300.0, 3400.0, 1500.0])
    t = s.datation.time(row)
    centre, camera_from_world = s.trajectory.pose(t)
    d = s.line_of_sight.directions(col)
    ray = np.einsum("nji,nj->ni", camera_from_world, d / np.linalg.norm(d, axis=1, keepdims=True))
    plain = synthetic_sensor(Corrections())
    # the straight rays to the ground at 500 m (no corrections: the extension is the plain geometry)
    from pushbroom.linesensor import EllipsoidHeight

    xyz, status = EllipsoidHeight(EARTH.ellipsoid, 500.0).intersect(centre, ray)
    assert np.all(status == OK)
    res = plain.project(xyz, compiled=compiled, extrapolate=True)
    assert res.status.tolist() == [OUTSIDE_DETECTOR, OUTSIDE_DETECTOR, OUTSIDE_TIME, OUTSIDE_TIME, OK]
    np.testing.assert_allclose(res.col, col, atol=1e-5)
    np.testing.assert_allclose(res.row, row, atol=1e-5)
    hidden = plain.project(xyz, compiled=compiled)
    assert np.isnan(hidden.col[:4]).all() and np.isfinite(hidden.col[4])
