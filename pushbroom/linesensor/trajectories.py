"""Trajectory providers: the camera's position and attitude at any time of an image.

A trajectory is anything with

``pose(t) -> (position_m (n, 3), camera_from_world (n, 3, 3))``
    the perspective centre in the world frame (a local Cartesian frame, or the body-fixed
    frame of a planet: ECEF for the Earth) and the rotation taking world vectors into the camera
    frame (for aerial sensors the chapter's M of omega, phi, kappa);
``time_span -> (t_first_s, t_last_s)``
    where the pose is defined;

and optionally ``breakpoints``, the times where the pose is smooth only piecewise (the sample
times of a piecewise interpolation), which :class:`.tables.PoseTable` makes nodes.  The
GNSS/IMU samples of aerial strips (:class:`pushbroom.linescan.SampledTrajectory`) and the
strip views of the adjustment's trajectory models are such providers; :class:`OrbitTrajectory`
here is the satellite one: an ephemeris and an attitude table, each on its own time grid.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from frame.errors import InputError
from frame.rotation import rotation_from_quaternion, rotation_from_rotvec

from .interpolation import ENDS, align_quaternion_signs, interpolate_quaternions, lagrange_interpolate

__all__ = ["OrbitCorrections", "OrbitTrajectory", "velocity_of"]


def _times(name, times):
    t = np.asarray(times, dtype=float).ravel()
    if t.size < 2 or not np.all(np.isfinite(t)):
        raise InputError(f"OrbitTrajectory: {name} must hold at least 2 finite times, found {t.size}")
    if np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise InputError(f"OrbitTrajectory: {name} must increase strictly; sample {i + 1} ({t[i + 1]!r}) does "
                         f"not follow sample {i} ({t[i]!r})")
    return t


@dataclass(frozen=True)
class OrbitCorrections:
    """Adjustable corrections of a satellite's orientation.

    The body attitude becomes R_wb(t) R_v(b + r (t - t_ref)), R_v the rotation of the rotation
    vector (about the body axes) b + r (t - t_ref); the perspective centre moves by ``position_offset_m``
    (world frame).

    Attributes
    ----------
    attitude_bias_rad, attitude_rate_rad_s, position_offset_m : ndarray (3,)
    reference_time_s : float
        Time of zero drift (the image's middle row by default).
    """

    attitude_bias_rad: np.ndarray = field(default_factory=lambda: np.zeros(3))
    attitude_rate_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    position_offset_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    reference_time_s: float = 0.0

    #: names of the nine values, in the order of :meth:`as_vector`
    NAMES = ("attitude_bias_x", "attitude_bias_y", "attitude_bias_z",
             "attitude_rate_x", "attitude_rate_y", "attitude_rate_z",
             "position_offset_x", "position_offset_y", "position_offset_z")

    def as_vector(self) -> np.ndarray:
        """The nine values (rad, rad/s, m) in the order of :attr:`NAMES`."""
        return np.concatenate([np.asarray(self.attitude_bias_rad, float), np.asarray(self.attitude_rate_rad_s, float),
                               np.asarray(self.position_offset_m, float)])

    def with_vector(self, values) -> "OrbitCorrections":
        v = np.asarray(values, dtype=float)
        if v.shape != (9,) or not np.all(np.isfinite(v)):
            raise InputError(f"OrbitCorrections: expected 9 finite values {self.NAMES}, found {values!r}")
        return replace(self, attitude_bias_rad=v[0:3], attitude_rate_rad_s=v[3:6], position_offset_m=v[6:9])

    @property
    def is_zero(self) -> bool:
        return not np.any(self.as_vector())


class OrbitTrajectory:
    """Camera pose from an ephemeris and an attitude table (each on its own time grid).

        C(t) = S(t) + R_wb(t) c_body + dC,
        camera_from_world(t) = (R_wb(t) R_v(b + r (t - t_ref)) R_bc)^T

    S(t): the ephemeris positions interpolated by Lagrange polynomials of ``position_degree``;
    R_wb(t): the world-from-body rotation of the attitude quaternions (scalar last, sign-aligned,
    Lagrange of ``attitude_degree`` component-wise, normalised); R_bc the camera-to-body mounting;
    c_body the perspective centre's offset from the ephemeris point in the body frame; b, r, dC the
    corrections (:class:`OrbitCorrections`).  ``ends`` is the window policy of
    :func:`.interpolation.lagrange_window` at the ends of the tables.

    Parameters
    ----------
    ephemeris_times_s, positions_m : (n,), (n, 3)
    attitude_times_s, world_from_body_xyzw : (m,), (m, 4)
    body_from_camera : (3, 3), optional
    perspective_centre_body_m : (3,), optional
    position_degree, attitude_degree : int
    ends : {"shift", "shrink"}
    corrections : OrbitCorrections, optional
    """

    def __init__(self, ephemeris_times_s, positions_m, attitude_times_s, world_from_body_xyzw, *,
                 body_from_camera=None, perspective_centre_body_m=None, position_degree: int = 7,
                 attitude_degree: int = 3, ends: str = "shift", corrections: OrbitCorrections | None = None):
        self.ephemeris_times_s = _times("ephemeris_times_s", ephemeris_times_s)
        self.positions_m = np.asarray(positions_m, dtype=float).reshape(-1, 3)
        self.attitude_times_s = _times("attitude_times_s", attitude_times_s)
        q = np.asarray(world_from_body_xyzw, dtype=float).reshape(-1, 4)
        if len(self.positions_m) != len(self.ephemeris_times_s) or not np.all(np.isfinite(self.positions_m)):
            raise InputError(f"OrbitTrajectory: expected {len(self.ephemeris_times_s)} finite positions, found "
                             f"{len(self.positions_m)}")
        if len(q) != len(self.attitude_times_s) or not np.all(np.isfinite(q)):
            raise InputError(f"OrbitTrajectory: expected {len(self.attitude_times_s)} finite quaternions, found "
                             f"{len(q)}")
        norms = np.linalg.norm(q, axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-3):
            i = int(np.argmax(np.abs(norms - 1.0)))
            raise InputError(f"OrbitTrajectory: expected unit quaternions, found norm {norms[i]:.6f} at sample {i}")
        self.world_from_body_xyzw = align_quaternion_signs(q / norms[:, None])
        for name, degree, count in (("position_degree", position_degree, len(self.ephemeris_times_s)),
                                    ("attitude_degree", attitude_degree, len(self.attitude_times_s))):
            if isinstance(degree, bool) or int(degree) != degree or not 1 <= degree <= count - 1:
                raise InputError(f"OrbitTrajectory: {name} must be an integer from 1 to {count - 1} (the samples "
                                 f"less one), found {degree!r}")
        if ends not in ENDS:
            raise InputError(f"OrbitTrajectory: ends must be one of {ENDS}, found {ends!r}")
        self.position_degree, self.attitude_degree, self.ends = int(position_degree), int(attitude_degree), ends
        self.body_from_camera = np.eye(3) if body_from_camera is None else np.asarray(body_from_camera, float)
        self.perspective_centre_body_m = (np.zeros(3) if perspective_centre_body_m is None
                                          else np.asarray(perspective_centre_body_m, float).reshape(3))
        if self.body_from_camera.shape != (3, 3) or not np.allclose(
                self.body_from_camera @ self.body_from_camera.T, np.eye(3), atol=1e-9):
            raise InputError(f"OrbitTrajectory: body_from_camera must be a rotation matrix, found "
                             f"{self.body_from_camera!r}")
        lo = max(self.ephemeris_times_s[0], self.attitude_times_s[0])
        hi = min(self.ephemeris_times_s[-1], self.attitude_times_s[-1])
        if not lo < hi:
            raise InputError(f"OrbitTrajectory: the ephemeris ({self.ephemeris_times_s[0]}..{self.ephemeris_times_s[-1]}"
                             f" s) and the attitude ({self.attitude_times_s[0]}..{self.attitude_times_s[-1]} s) do not "
                             "overlap in time")
        self.time_span = (float(lo), float(hi))
        self.corrections = corrections if corrections is not None else OrbitCorrections(
            reference_time_s=0.5 * (lo + hi))

    def with_corrections(self, corrections: OrbitCorrections) -> "OrbitTrajectory":
        """A copy with other corrections (the tables are shared)."""
        other = object.__new__(OrbitTrajectory)
        other.__dict__.update(self.__dict__)
        other.corrections = corrections
        return other

    @property
    def breakpoints(self) -> np.ndarray:
        """Sample times of both tables inside the time span (the piecewise interpolation's joints)."""
        times = np.union1d(self.ephemeris_times_s, self.attitude_times_s)
        lo, hi = self.time_span
        return times[(times > lo) & (times < hi)]

    def ephemeris_position(self, t):
        """S(t): the interpolated ephemeris (n, 3), without offsets or corrections."""
        return lagrange_interpolate(self.ephemeris_times_s, self.positions_m, t, self.position_degree, self.ends)

    def world_from_body(self, t):
        """R_wb(t) (n, 3, 3) of the interpolated attitude, without corrections."""
        q = interpolate_quaternions(self.attitude_times_s, self.world_from_body_xyzw, t, self.attitude_degree,
                                    self.ends)
        return rotation_from_quaternion(q)

    def pose(self, t):
        """Perspective centres (n, 3) and camera_from_world rotations (n, 3, 3) at times t (n,)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        world_from_body = self.world_from_body(t)
        c = self.corrections
        if not c.is_zero:
            rotvec = c.attitude_bias_rad[None, :] + c.attitude_rate_rad_s[None, :] * (t - c.reference_time_s)[:, None]
            world_from_body_corrected = world_from_body @ rotation_from_rotvec(rotvec)
        else:
            world_from_body_corrected = world_from_body
        centre = (self.ephemeris_position(t) + np.einsum("nij,j->ni", world_from_body, self.perspective_centre_body_m)
                  + np.asarray(c.position_offset_m, float)[None, :])
        camera_from_world = np.swapaxes(world_from_body_corrected @ self.body_from_camera, -1, -2)
        return centre, camera_from_world


def velocity_of(trajectory, t, step_s: float | None = None):
    """World-frame velocity (n, 3) m/s of a trajectory's perspective centre: central differences.

    v(t) = (C(t + h) - C(t - h)) / (2 h), h = 1e-3 s by default (the trajectory's own derivative;
    consistent with the positions the models use).  Times within h of the span's ends use a
    one-sided difference inside the span.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    h = 1e-3 if step_s is None else float(step_s)
    lo, hi = trajectory.time_span
    h = min(h, 0.25 * (hi - lo))
    a = np.clip(t - h, lo, hi - 2 * h)
    b = a + 2 * h
    pa, _ = trajectory.pose(a)
    pb, _ = trajectory.pose(b)
    return (pb - pa) / (2 * h)
