"""A CSM line-scan ISD (JSON) of a simulated satellite image, for project folders with rigorous models.

:func:`write_csm_isd` writes the image of :func:`.orbit.simulated_satellite` in the keys that
:func:`pushbroom.satellite.read_csm_isd` reads (docs/satellite.md):

- ``line_scan_rate`` one segment [0.5, t(row 0) - T/2, T], times relative to
  ``center_ephemeris_time``;
- the straight detector array as a focal plane: detector sample s = col + 0.5 at focal-plane
  y = y0 - col p, x = x0 (``focal2pixel_lines`` [0, 1/p, 0], ``focal2pixel_samples`` [0, 0, -1/p],
  ``detector_center`` (0, y0 / p + 0.5)), ``focal_length`` the principal distance;
- ``instrument_position`` the ephemeris (m), ``instrument_pointing`` the camera_from_world
  quaternions [w, x, y, z] at the attitude times, ``body_rotation`` the identity (the positions
  are given in the body-fixed frame already), ``radii`` WGS 84 in metres, ``naif_keywords.BODY_CODE``
  399 (the Earth).

Read back, the model is the simulated one to the reader's resampling (cubic Hermite with the
ephemeris velocities, spherical interpolation of the pointing): a few millimetres and a few
nanoradians.  An ISD carries no physical corrections: simulate with ``Corrections()``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from frame.errors import InputError

from ..linesensor.lines_of_sight import DetectorArray
from ..linesensor.trajectories import OrbitTrajectory

__all__ = ["csm_isd_of", "write_csm_isd"]

#: An epoch of the ephemeris-time scale (s) for the simulated images' times.
CENTER_EPHEMERIS_TIME_S = 4.0e8


def csm_isd_of(model, n_velocity_step_s: float = 1e-3) -> dict:
    """The ISD (a JSON-ready dict) of a simulated satellite line-sensor model (module docstring)."""
    detector, trajectory = model.line_of_sight, model.trajectory
    if not isinstance(detector, DetectorArray) or not isinstance(trajectory, OrbitTrajectory):
        raise InputError("csm_isd_of: expected a model of pushbroom.simulate.orbit.simulated_satellite (a DetectorArray "
                         f"on an OrbitTrajectory), found {type(detector).__name__} on {type(trajectory).__name__}")
    if detector.rotation_rad != 0.0 or detector.distortion.degree >= 0:
        raise InputError("csm_isd_of: only a straight array without rotation or distortion is written")
    if model.corrections.any:
        raise InputError("csm_isd_of: an ISD carries no physical corrections; simulate with Corrections()")
    pitch = detector.pitch_mm
    x0, y0 = (float(v) for v in detector.origin_mm)
    period = float(model.datation.periods_s[0])
    t0 = float(model.datation.time(np.array([0.0]))[0])
    t_eph = trajectory.ephemeris_times_s
    t_att = trajectory.attitude_times_s
    positions = trajectory.ephemeris_position(t_eph)
    velocities = (trajectory.ephemeris_position(t_eph + n_velocity_step_s)
                  - trajectory.ephemeris_position(t_eph - n_velocity_step_s)) / (2 * n_velocity_step_s)
    world_from_camera = trajectory.world_from_body(t_att) @ trajectory.body_from_camera
    q = Rotation.from_matrix(np.swapaxes(world_from_camera, -1, -2)).as_quat()  # camera_from_world, x y z w
    return {
        "name_model": "USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL",
        "name_platform": "simulated",
        "name_sensor": "simulated line scanner",
        "image_lines": int(model.n_rows),
        "image_samples": int(model.n_cols),
        "center_ephemeris_time": CENTER_EPHEMERIS_TIME_S,
        "line_scan_rate": [[0.5, t0 - 0.5 * period, period]],
        "focal_length_model": {"focal_length": detector.principal_distance_mm},
        "focal2pixel_lines": [0.0, 1.0 / pitch, 0.0],
        "focal2pixel_samples": [0.0, 0.0, -1.0 / pitch],
        "detector_center": {"line": -x0 / pitch, "sample": y0 / pitch + 0.5},
        "starting_detector_line": 0.0,
        "starting_detector_sample": 0.0,
        "detector_sample_summing": 1.0,
        "radii": {"semimajor": model.body.ellipsoid.a_m, "semiminor": model.body.ellipsoid.b_m, "unit": "m"},
        "naif_keywords": {"BODY_CODE": 399},
        "instrument_position": {"ephemeris_times": (CENTER_EPHEMERIS_TIME_S + t_eph).tolist(),
                                "positions": positions.tolist(), "velocities": velocities.tolist(), "unit": "m"},
        "instrument_pointing": {"ephemeris_times": (CENTER_EPHEMERIS_TIME_S + t_att).tolist(),
                                "quaternions": np.column_stack([q[:, 3], q[:, :3]]).tolist()},
        "body_rotation": {"ephemeris_times": [CENTER_EPHEMERIS_TIME_S + t_att[0], CENTER_EPHEMERIS_TIME_S + t_att[-1]],
                          "quaternions": [[1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]},
    }


def write_csm_isd(model, path) -> Path:
    """Write :func:`csm_isd_of` ``model`` to ``path`` (JSON)."""
    path = Path(path)
    path.write_text(json.dumps(csm_isd_of(model), indent=1) + "\n", encoding="utf-8")
    return path
