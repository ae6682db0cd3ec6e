"""A simulated satellite line scanner: circular orbit over a rotating Earth, yaw-steered attitude.

The orbit is circular at radius r in an inclined plane (inclination ``inclination_deg``,
argument of latitude u(t) = u0 + n t, n = sqrt(GM / r^3)), seen from the rotating Earth
(ECEF: longitude of the node lon0 - omega_E t); the body axes point z to the geocentre, x along
the velocity (yaw steering) and y = z x x, rolled by ``roll_deg`` about x and pitched by
``pitch_deg`` about y.  The camera is a straight detector array (:class:`pushbroom.linesensor.DetectorArray`)
across track, looking along +z.  Ephemeris and attitude are tabulated on their own grids
(``ephemeris_step_s``, ``attitude_step_s``) as a vendor product would give them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from ..linesensor.body import EARTH
from ..linesensor.corrections import Corrections
from ..linesensor.datation import LineDatation
from ..linesensor.lines_of_sight import DetectorArray
from ..linesensor.model import LineSensorModel
from ..linesensor.trajectories import OrbitTrajectory

__all__ = ["OrbitSpec", "orbit_tables", "simulated_satellite", "aimed_at"]

GM_EARTH_M3_S2 = 3.986004418e14


@dataclass(frozen=True)
class OrbitSpec:
    """A simulated satellite image (module docstring); lengths in m, angles in degrees, times in s."""

    altitude_m: float = 630_000.0
    inclination_deg: float = 97.8
    node_longitude_deg: float = 20.0
    latitude_argument_deg: float = 40.0
    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    n_cols: int = 6000
    n_rows: int = 8000
    pitch_mm: float = 0.008
    principal_distance_mm: float = 6300.0
    line_period_s: float = 1.0 / 6700.0
    duration_s: float = 20.0
    ephemeris_step_s: float = 0.5
    attitude_step_s: float = 0.05


def _states(spec: OrbitSpec, t):
    radius = EARTH.ellipsoid.a_m + spec.altitude_m
    n = np.sqrt(GM_EARTH_M3_S2 / radius ** 3)
    u = np.radians(spec.latitude_argument_deg) + n * t
    i = np.radians(spec.inclination_deg)
    node = np.radians(spec.node_longitude_deg) - EARTH.rotation_rate_rad_s * t
    # inertial position in the orbit frame, then the node's rotation about z (the Earth's turn included)
    x_orbit, y_orbit = np.cos(u), np.sin(u)
    pos = radius * np.column_stack([np.cos(node) * x_orbit - np.sin(node) * np.cos(i) * y_orbit,
                                    np.sin(node) * x_orbit + np.cos(node) * np.cos(i) * y_orbit,
                                    np.sin(i) * y_orbit])
    dx, dy = -np.sin(u) * n, np.cos(u) * n
    dnode = -EARTH.rotation_rate_rad_s
    vel = radius * np.column_stack([
        np.cos(node) * dx - np.sin(node) * np.cos(i) * dy - dnode * (np.sin(node) * x_orbit + np.cos(node) * np.cos(i) * y_orbit),
        np.sin(node) * dx + np.cos(node) * np.cos(i) * dy + dnode * (np.cos(node) * x_orbit - np.sin(node) * np.cos(i) * y_orbit),
        np.sin(i) * dy])
    return pos, vel


def orbit_tables(spec: OrbitSpec = OrbitSpec()):
    """(ephemeris times, positions, velocities, attitude times, world_from_body quaternions xyzw)."""
    half = spec.duration_s / 2
    t_eph = np.arange(-half, half + spec.ephemeris_step_s / 2, spec.ephemeris_step_s)
    t_att = np.arange(-half, half + spec.attitude_step_s / 2, spec.attitude_step_s)
    pos, vel = _states(spec, t_eph)
    pos_a, vel_a = _states(spec, t_att)
    z = -pos_a / np.linalg.norm(pos_a, axis=1, keepdims=True)
    x = vel_a - np.sum(vel_a * z, axis=1, keepdims=True) * z
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    world_from_body = np.stack([x, np.cross(z, x), z], axis=2)
    tilt = Rotation.from_euler("xy", [spec.roll_deg, spec.pitch_deg], degrees=True).as_matrix()
    q = Rotation.from_matrix(world_from_body @ tilt).as_quat()
    return t_eph, pos, vel, t_att, q


def simulated_satellite(spec: OrbitSpec = OrbitSpec(), corrections: Corrections = Corrections(aberration=True,
                        light_time=True, refraction=True)) -> LineSensorModel:
    """The line-sensor model of the simulated image, rows centred on t = 0."""
    t_eph, pos, _, t_att, q = orbit_tables(spec)
    trajectory = OrbitTrajectory(t_eph, pos, t_att, q, position_degree=7, attitude_degree=3)
    detector = DetectorArray(spec.n_cols, 0.0, (spec.n_cols - 1) / 2 * spec.pitch_mm, spec.pitch_mm,
                             spec.principal_distance_mm)
    datation = LineDatation.constant_rate(-(spec.n_rows - 1) / 2 * spec.line_period_s, spec.line_period_s, spec.n_rows)
    return LineSensorModel(datation, detector, trajectory, body=EARTH, corrections=corrections)


def aimed_at(spec: OrbitSpec, lon_deg: float, lat_deg: float, iterations: int = 6) -> OrbitSpec:
    """``spec`` with the orbit moved (argument of latitude and node longitude) so that the image
    centre (middle column and row) sees the ground point (lon, lat) on the ellipsoid.

    Newton iterations on the two orbit angles with a numerical Jacobian; the views of one target
    from several pitch or roll angles make a simulated stereo block.
    """
    from ..geodesy.crs import geodetic_from_ecef

    def centre(s):
        model = simulated_satellite(s, Corrections())
        xyz = model.localize([0.5 * (s.n_cols - 1)], [0.5 * (s.n_rows - 1)], 0.0).xyz
        lon, lat, _ = geodetic_from_ecef(xyz[0], EARTH.ellipsoid)
        return np.array([float(lon), float(lat)])

    target = np.array([lon_deg, lat_deg], dtype=float)
    x = np.array([spec.node_longitude_deg, spec.latitude_argument_deg], dtype=float)
    for _ in range(iterations):
        here = replace(spec, node_longitude_deg=x[0], latitude_argument_deg=x[1])
        f = centre(here)
        if np.max(np.abs(f - target)) < 1e-10:
            break
        jac = np.column_stack([(centre(replace(here, node_longitude_deg=x[0] + 1e-3)) - f) / 1e-3,
                               (centre(replace(here, latitude_argument_deg=x[1] + 1e-3)) - f) / 1e-3])
        x = x - np.linalg.solve(jac, f - target)
    return replace(spec, node_longitude_deg=float(x[0]), latitude_argument_deg=float(x[1]))
