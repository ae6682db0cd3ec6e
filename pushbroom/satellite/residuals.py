"""The observation equation of an image point of a rigorous satellite model (CasADi residual kind).

Unknowns: the image's orbit corrections q (:class:`pushbroom.linesensor.OrbitCorrections`,
nine values: attitude bias b, attitude rate r, position offset dC) and the ground point p in the
block's computation frame (east-north-up at the block centre, :class:`pushbroom.geodesy.ComputationFrame`).

The row of an observation fixes its time t; what the trajectory gives at t is data: the nominal
perspective centre C0 (ephemeris plus the body-frame offset), the attitude R_wb(t), the mounting
R_bc, the body-fixed velocity v.  With X = R_fe^T p + o the point in the body-fixed frame:

    C     = C0 + dC
    R_v   = exp([b + r (t - t_ref)]x)                                (about the body axes)
    X'    = X - lt (omega x X) |X - C| / c - s                        (the straight ray's point)
    u     = (X' - C) / |X' - C| + ab (v + omega x C) / c              (aberration)
    w     = E R_bc^T R_v^T R_wb^T u                                   (detector basis E)
    a, b  = w1 / w3, w2 / w3

lt and ab switch light time and aberration (0 or 1) and, with E, R_bc and omega, are constant
rows of the image (:data:`SATELLITE_IMAGE_ROW`), R_fe and o the block's row; s is the refraction displacement of the
point (:func:`pushbroom.linesensor.corrections.refraction_displacement_m`, data evaluated at the
current point: it changes by millimetres per metre of height, :meth:`SatelliteImages.refresh`
re-evaluates it after a solution).  These are the formulas of the line-sensor model's ground to
image (:mod:`pushbroom.linesensor.ground_to_image`), so a solution of the adjustment projects with
``LineSensorModel.project`` onto the measured pixels.

The residual compares (a, b) with the normalised coordinates (a_obs, b_obs) of the measured
pixel's line of sight and scales them to pixels:

    v_col = (a - a_obs) / (da/dcol),      v_row = (b - b_obs) / (-db/drow)

da/dcol is the detector's angular pitch at the measured column, db/drow the motion of the
point's image across the detector per row (both data); to first order v_col and v_row are the
predicted minus the measured column and row, so the sigmas are the image sigmas in pixels.
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca

from frame.adjustment.data_layout import DataLayout
from frame.adjustment.manifolds import Euclidean
from frame.adjustment.problem import ResidualKind, residual_kind
from frame.rotation import rotation_from_elements_sx, rotation_from_rotvec_sx

from ..linesensor.corrections import SPEED_OF_LIGHT_M_S, apparent_from_true_sx
from ..rpc.residuals import COMPUTATION_FRAME_ROW

__all__ = ["SATELLITE_POINT_DATA", "SATELLITE_IMAGE_ROW", "N_ORBIT_CORRECTIONS", "satellite_fields",
           "satellite_image_point_kind", "detector_coordinates_sx"]

N_ORBIT_CORRECTIONS = 9

#: Data of one observation of :func:`satellite_image_point_kind` (rotations row-major).
SATELLITE_POINT_DATA = DataLayout([
    ("observed_ab", 2),          # normalised detector coordinates of the measured pixel's line of sight
    ("scale", 2),                # da/dcol (per px) and -db/drow (per row)
    ("world_from_body", 9),      # R_wb(t)
    ("centre", 3),               # C0(t), body-fixed, m
    ("dt", 1),                   # t - t_ref, s
    ("velocity", 3),             # v(t), body-fixed, m/s
    ("refraction_shift", 3),     # s, body-fixed, m
])

#: What an observation reads of its image, one constant row per rigorous image.
SATELLITE_IMAGE_ROW = DataLayout([
    ("detector_basis", 9),       # E: rows are the detector axes in the camera frame
    ("body_from_camera", 9),     # R_bc
    ("omega", 3),                # the body's spin, rad/s
    ("aberration", 1),           # 1 with velocity aberration, 0 without
    ("light_time", 1),           # 1 with light time, 0 without
])


def satellite_fields(data, image_row, frame_row) -> SimpleNamespace:
    """The fields of an observation's data, its image's row and the block's computation-frame row."""
    return SimpleNamespace(**vars(SATELLITE_POINT_DATA.fields(data)), **vars(SATELLITE_IMAGE_ROW.fields(image_row)),
                           **vars(COMPUTATION_FRAME_ROW.fields(frame_row)))


def detector_coordinates_sx(corrections, point_frame, f):
    """(a, b) of a ground point (module docstring) as SX; ``f`` the fields of :func:`satellite_fields`."""
    x = ca.mtimes(rotation_from_elements_sx(f.frame_from_ecef).T, point_frame) + f.frame_origin
    centre = f.centre + corrections[6:9]
    correction = rotation_from_rotvec_sx(corrections[0:3] + corrections[3:6] * f.dt)
    omega = f.omega
    tau = ca.norm_2(x - centre) / SPEED_OF_LIGHT_M_S
    straight = x - f.light_time * ca.cross(omega, x) * tau - f.refraction_shift
    true = (straight - centre) / ca.norm_2(straight - centre)
    inertial_velocity = f.aberration * (f.velocity + ca.cross(omega, centre))
    seen = apparent_from_true_sx(true, inertial_velocity)
    world_from_camera = ca.mtimes(ca.mtimes(rotation_from_elements_sx(f.world_from_body), correction),
                                  rotation_from_elements_sx(f.body_from_camera))
    camera_from_world = world_from_camera.T
    w = ca.mtimes(rotation_from_elements_sx(f.detector_basis), ca.mtimes(camera_from_world, seen))
    return w[0] / w[2], w[1] / w[2]


def satellite_image_point_kind() -> ResidualKind:
    """Kind ``satellite_image_point``: inputs (orbit corrections 9, point 3), data :data:`SATELLITE_POINT_DATA`,
    constant rows :data:`SATELLITE_IMAGE_ROW` (of the image) and
    :data:`pushbroom.rpc.residuals.COMPUTATION_FRAME_ROW` (of the block)."""

    def residual(blocks, data, constants):
        f = satellite_fields(data, constants[0], constants[1])
        a, b = detector_coordinates_sx(blocks[0], blocks[1], f)
        return ca.vertcat((a - f.observed_ab[0]) / f.scale[0], (b - f.observed_ab[1]) / f.scale[1])

    return residual_kind(("satellite_image_point", "image_row"), lambda: ResidualKind(
        "satellite_image_point", [Euclidean(N_ORBIT_CORRECTIONS), Euclidean(3)], SATELLITE_POINT_DATA.size, residual,
        constants=[SATELLITE_IMAGE_ROW.size, COMPUTATION_FRAME_ROW.size]))
