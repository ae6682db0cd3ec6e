"""Attitude conversions between the user's map, the computation frame and navigation angles.

All attitudes are the course chapter's object-to-image matrices M = M_kappa M_phi M_omega
(:func:`frame.rotation.rotation_matrix`): x_image = lambda M (X - X_c).  Converting an attitude
from one object frame to another is a change of basis of the object vectors,

    M_frame = M_map . map_from_frame,

where ``map_from_frame`` is the rotation taking computation-frame vectors into the map's local
axes (grid east, grid north, local vertical) at the camera.  It is built rigorously from the two
local frames expressed in ECEF (:meth:`ComputationFrame.map_axes_ecef`), so it holds the meridian
convergence (grid north versus true north) and the tilt of the local vertical at the camera
against the vertical at the block centre, and nothing is approximated by a small-angle formula.
"""

from __future__ import annotations

import numpy as np

from frame.errors import InputError
from frame.rotation import opk_from_rotation, rotation_matrix

from .crs import ComputationFrame, as_triples, enu_from_ecef_rotation, geodetic_from_ecef

__all__ = [
    "map_from_frame_rotation",
    "enu_opk_from_map_opk",
    "map_opk_from_enu_opk",
    "opk_from_navigation",
    "map_opk_from_navigation",
    "map_from_local_enu_rotation",
    "CAMERA_AXES_IN_BODY_ALONG_TRACK",
]

#: Camera axes of an ideally mounted nadir camera in the navigation body frame (x forward,
#: y right, z down): image x along the flight direction, image y to the left, image z up
#: (the camera looks down its -z axis).  Columns are the camera axes in body coordinates.
CAMERA_AXES_IN_BODY_ALONG_TRACK = np.diag([1.0, -1.0, -1.0])

#: ENU from NED: swap north and east, flip down.
_ENU_FROM_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def map_from_frame_rotation(frame: ComputationFrame, camera_crs):
    """Rotation (n, 3, 3) from computation-frame vectors to the map's local axes at each camera.

    map_from_frame = A . frame_from_ecef^T, with A (rows: grid east, grid north, up in ECEF)
    from :meth:`ComputationFrame.map_axes_ecef` at the camera positions ``camera_crs`` (n, 3).
    """
    if frame.kind == "local":
        n = np.asarray(camera_crs, dtype=float).reshape(-1, 3).shape[0]
        return np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    a = frame.map_axes_ecef(camera_crs)
    return a @ frame.frame_from_ecef.T


def enu_opk_from_map_opk(frame: ComputationFrame, camera_crs, opk_map_rad):
    """omega, phi, kappa (n, 3) in the computation frame from omega, phi, kappa in the map.

    M_frame = M_map . map_from_frame (see the module docstring).

    Parameters
    ----------
    frame : ComputationFrame
        The computation frame (ENU at the block centre, or ECEF).
    camera_crs : array_like, shape (n, 3)
        Camera positions in the user's CRS (where the map's local axes are taken).
    opk_map_rad : array_like, shape (n, 3)
        Attitude relative to the map's axes (grid east, grid north, local up), radians.
    """
    opk = as_triples(opk_map_rad, "opk_map_rad")
    m_map = rotation_matrix(opk[:, 0], opk[:, 1], opk[:, 2])
    m_frame = m_map @ map_from_frame_rotation(frame, camera_crs)
    return np.stack(opk_from_rotation(m_frame), axis=-1)


def map_opk_from_enu_opk(frame: ComputationFrame, camera_crs, opk_frame_rad):
    """Inverse of :func:`enu_opk_from_map_opk`: M_map = M_frame . map_from_frame^T."""
    opk = as_triples(opk_frame_rad, "opk_frame_rad")
    m_frame = rotation_matrix(opk[:, 0], opk[:, 1], opk[:, 2])
    m_map = m_frame @ np.swapaxes(map_from_frame_rotation(frame, camera_crs), -1, -2)
    return np.stack(opk_from_rotation(m_map), axis=-1)


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1),
                     np.stack([z, s, c], -1)], -2)


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1),
                     np.stack([-s, z, c], -1)], -2)


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1),
                     np.stack([z, z, o], -1)], -2)


def opk_from_navigation(roll_rad, pitch_rad, heading_rad, *, frame: ComputationFrame | None = None,
                        camera_crs=None, boresight_rad=(0.0, 0.0, 0.0),
                        camera_axes_in_body=CAMERA_AXES_IN_BODY_ALONG_TRACK):
    """omega, phi, kappa in the computation frame from navigation roll, pitch and heading.

    Navigation angles (aerospace convention) rotate the body frame (x forward, y right,
    z down) into the local north-east-down frame at the antenna/IMU:

        ned_from_body = R_z(heading) . R_y(pitch) . R_x(roll)

    (heading from true north, clockwise seen from above).  The camera follows through the
    boresight misalignment (small rotations about the body x, y, z axes,
    ``body_from_mount = R_x(bx) R_y(by) R_z(bz)``) and the nominal mounting
    ``camera_axes_in_body`` (columns: camera axes in body coordinates):

        frame_from_camera = frame_from_ecef . enu_at_camera^T . enu_from_ned . ned_from_body
                            . body_from_mount . camera_axes_in_body

    and M = frame_from_camera^T, returned as omega, phi, kappa.  For ``frame=None`` (or a
    ``local`` frame) the computation frame is taken as the local ENU at every camera.

    Parameters
    ----------
    roll_rad, pitch_rad, heading_rad : array_like, shape (n,)
    frame : ComputationFrame, optional
    camera_crs : array_like, shape (n, 3), optional
        Camera positions in the user's CRS; required with a geodetic ``frame`` (the local
        ENU at each camera is tilted against the frame's axes).
    boresight_rad : array_like, shape (3,)
    camera_axes_in_body : array_like, shape (3, 3)

    Returns
    -------
    ndarray, shape (n, 3): omega, phi, kappa in radians.
    """
    enu_from_camera = _enu_from_camera(roll_rad, pitch_rad, heading_rad, boresight_rad, camera_axes_in_body)
    if frame is None or frame.kind == "local":
        frame_from_camera = enu_from_camera
    else:
        if camera_crs is None:
            raise InputError("camera_crs: required with a geodetic computation frame")
        ecef = frame.ecef_from_crs(camera_crs)
        lon, lat, _ = geodetic_from_ecef(ecef, frame.ellipsoid)
        enu_at_camera = enu_from_ecef_rotation(lon, lat)
        frame_from_camera = (frame.frame_from_ecef @ np.swapaxes(enu_at_camera, -1, -2)
                             @ enu_from_camera)
    m = np.swapaxes(frame_from_camera, -1, -2)
    return np.stack(opk_from_rotation(m), axis=-1)


def _enu_from_camera(roll_rad, pitch_rad, heading_rad, boresight_rad, camera_axes_in_body):
    """enu_from_ned . ned_from_body . body_from_mount . camera_axes_in_body, shape (n, 3, 3)."""
    roll, pitch, heading = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, dtype=float))
                                                 for a in (roll_rad, pitch_rad, heading_rad)))
    bore = np.asarray(boresight_rad, dtype=float)
    if bore.shape != (3,):
        raise InputError(f"boresight_rad: expected 3 angles, found shape {bore.shape}")
    axes = np.asarray(camera_axes_in_body, dtype=float)
    if axes.shape != (3, 3) or not np.allclose(axes @ axes.T, np.eye(3), atol=1e-9) \
            or np.linalg.det(axes) < 0:
        raise InputError("camera_axes_in_body: expected a 3x3 proper rotation matrix, found "
                         f"{axes.tolist()}")
    ned_from_body = _rot_z(heading) @ _rot_y(pitch) @ _rot_x(roll)
    body_from_mount = _rot_x(bore[0]) @ _rot_y(bore[1]) @ _rot_z(bore[2])
    return _ENU_FROM_NED @ ned_from_body @ body_from_mount @ axes


def map_from_local_enu_rotation(crs, camera_crs):
    """Rotation (n, 3, 3) from the local east-north-up frame at each camera to the map's axes there.

    map_from_enu = A . R_enu^T with A the map's axes (grid east, grid north, local up) in ECEF
    (:meth:`ComputationFrame.map_axes_ecef`) and R_enu the ENU axes at the camera in ECEF.  For a
    projected CRS this is the rotation about the vertical by the meridian convergence; for a
    geographic CRS the identity; for a geocentric CRS (the "map" axes are the ECEF axes) R_enu^T.
    ``crs=None`` (``"local"``): the identity, the local axes are taken as east, north and up.
    """
    c = np.asarray(camera_crs, dtype=float).reshape(-1, 3)
    if crs is None:
        return np.broadcast_to(np.eye(3), (c.shape[0], 3, 3)).copy()
    probe = ComputationFrame.ecef(crs)
    a = probe.map_axes_ecef(c)
    lon, lat, _ = geodetic_from_ecef(probe.ecef_from_crs(c), probe.ellipsoid)
    return a @ np.swapaxes(enu_from_ecef_rotation(lon, lat), -1, -2)


def map_opk_from_navigation(roll_rad, pitch_rad, heading_rad, *, map_from_enu,
                            boresight_rad=(0.0, 0.0, 0.0),
                            camera_axes_in_body=CAMERA_AXES_IN_BODY_ALONG_TRACK):
    """omega, phi, kappa relative to the map's axes at each camera, from navigation angles.

    map_from_camera = map_from_enu . enu_from_ned . ned_from_body . body_from_mount
    . camera_axes_in_body, M_map = map_from_camera^T (conventions of :func:`opk_from_navigation`;
    heading from true north).  These are the attitudes a project file gives in ``images.csv`` and
    ``trajectory.csv`` (relative to grid east, grid north and the local vertical); the reader
    converts them into the computation frame like any other map attitude.

    Parameters
    ----------
    roll_rad, pitch_rad, heading_rad : array_like, shape (n,)
    map_from_enu : ndarray, shape (n, 3, 3)
        From :func:`map_from_local_enu_rotation` at the camera positions.
    boresight_rad : array_like, shape (3,)
    camera_axes_in_body : array_like, shape (3, 3)

    Returns
    -------
    ndarray, shape (n, 3): omega, phi, kappa in radians.
    """
    enu_from_camera = _enu_from_camera(roll_rad, pitch_rad, heading_rad, boresight_rad, camera_axes_in_body)
    m = np.swapaxes(np.asarray(map_from_enu, dtype=float) @ enu_from_camera, -1, -2)
    return np.stack(opk_from_rotation(m), axis=-1)


