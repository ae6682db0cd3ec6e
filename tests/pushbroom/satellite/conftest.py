"""A synthetic satellite line sensor: polar orbit over longitude 20 deg, body z to nadir."""

import pytest

from pushbroom.linesensor import EARTH, Corrections, DetectorArray, LineDatation, LineSensorModel, OrbitTrajectory
from pushbroom.simulate.orbit import OrbitSpec, orbit_tables

#: a polar orbit at 7000 km from the geocentre, tables every 0.1 s for 20 s, 10 deg latitude at t = 0
SPEC = OrbitSpec(altitude_m=7_000_000.0 - EARTH.ellipsoid.a_m, inclination_deg=90.0, node_longitude_deg=20.0,
                 latitude_argument_deg=10.0, duration_s=20.0, ephemeris_step_s=0.1, attitude_step_s=0.1)


def synthetic_tables():
    """(times, ECEF positions, ECEF velocities, world-from-body quaternions xyzw) of :data:`SPEC`."""
    t, pos, vel, t_att, q = orbit_tables(SPEC)
    return t, pos, vel, q


def synthetic_sensor(corrections=Corrections(aberration=True, light_time=True, refraction=True), **trajectory):
    """4000 x 3000 px, 10 um pitch at 1 m principal distance, 0.2 mm forward of the body's z axis."""
    t, pos, _, q = synthetic_tables()
    n_cols, n_rows = 4000, 3000
    pitch = 0.010
    detector = DetectorArray(n_cols, 0.2, (n_cols - 1) / 2 * pitch, pitch, 1000.0)
    orbit = OrbitTrajectory(t, pos, t, q, position_degree=7, attitude_degree=3, **trajectory)
    return LineSensorModel(LineDatation.constant_rate(-0.5, 1.0 / 3000.0, n_rows), detector, orbit, body=EARTH,
                           corrections=corrections)


@pytest.fixture
def sensor():
    return synthetic_sensor()
