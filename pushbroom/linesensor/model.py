"""The line-sensor model: one line-scanner image, aerial or satellite, and its two verbs.

An image is four pieces and the body it looks at:

- line datation (:class:`.datation.LineDatation`): row -> time;
- line of sight (:mod:`.lines_of_sight`): detector column -> direction in the camera frame;
- trajectory (:mod:`.trajectories`): time -> perspective centre and camera_from_world;
- corrections (:class:`.corrections.Corrections`): aberration, light time, refraction;
- body (:class:`.body.Body`): the world frame's ellipsoid and spin (a local frame for aerial
  blocks).

``project`` (ground to image) is :mod:`.ground_to_image`'s search on certified tables of the
pose and of the detector; ``localize`` (image to ground) casts the exact ray of a pixel,

    origin C(t(row)),  direction = true(camera_from_world(t)^T d(col) / |d(col)|)

(``true`` removes the aberration), and meets a surface (:mod:`.surfaces`) with it, then moves
the straight ray's point by light time and refraction.  Both return a status per point in the
vocabulary of :mod:`.status`; an ``ok`` is verified, never a guess.
"""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

import numpy as np

from frame.errors import InputError

from .body import LOCAL, Body
from .corrections import SPEED_OF_LIGHT_M_S, Corrections, refraction_displacement_m, true_from_apparent, zenith_and_toward
from .datation import LineDatation
from .ground_to_image import PointCorrections, search
from .status import OK, OUTSIDE_DETECTOR, OUTSIDE_TIME
from .surfaces import EllipsoidHeight, Plane
from .tables import DetectorTable, PoseTable
from .trajectories import velocity_of

__all__ = ["LineSensorModel", "ProjectionResult", "LocalizationResult"]


class ProjectionResult(NamedTuple):
    """col, row (n,) px, time_s (n,) (nan where status != ok), status (n,) int8, residual_px (n,)."""

    col: np.ndarray
    row: np.ndarray
    time_s: np.ndarray
    status: np.ndarray
    residual_px: np.ndarray

    @property
    def ok(self):
        return self.status == OK


class LocalizationResult(NamedTuple):
    """xyz (n, 3) world frame (nan where status != ok) and status (n,) int8."""

    xyz: np.ndarray
    status: np.ndarray

    @property
    def ok(self):
        return self.status == OK


class LineSensorModel:
    """One line-scanner image (module docstring).

    Parameters
    ----------
    datation : LineDatation
        Row -> time; its ``n_rows`` is the image height (None where unknown).
    line_of_sight : LineOfSight
        Its ``n_cols`` is the image width.
    trajectory : object
        ``pose(t)`` and ``time_span`` (:mod:`.trajectories`).
    body : Body
        :data:`.body.LOCAL` (default) for a local Cartesian frame, :data:`.body.EARTH`, or any body.
    corrections : Corrections
    tolerance_px : float
        The verification bound of ``project``: a point is ``ok`` when it lies on its pixel's ray
        within this many pixels (search residual plus the tables' certified deviation).
    """

    def __init__(self, datation: LineDatation, line_of_sight, trajectory, *, body: Body = LOCAL,
                 corrections: Corrections = Corrections(), tolerance_px: float = 1e-4):
        if not isinstance(datation, LineDatation):
            raise InputError(f"LineSensorModel: datation must be a LineDatation, found {type(datation).__name__}")
        if not (hasattr(line_of_sight, "directions") and hasattr(line_of_sight, "n_cols")):
            raise InputError(f"LineSensorModel: line_of_sight must have n_cols and directions(col), found "
                             f"{type(line_of_sight).__name__}")
        if not (hasattr(trajectory, "pose") and hasattr(trajectory, "time_span")):
            raise InputError(f"LineSensorModel: trajectory must have pose(t) and time_span, found "
                             f"{type(trajectory).__name__}")
        if corrections.refraction and (body.ellipsoid is None or not body.is_earth):
            raise InputError("LineSensorModel: atmospheric refraction is modelled for the Earth only; this sensor "
                             f"looks at {body.name!r}")
        if not (np.isfinite(tolerance_px) and tolerance_px > 0):
            raise InputError(f"LineSensorModel: tolerance_px must be a positive number, found {tolerance_px!r}")
        self.datation = datation
        self.line_of_sight = line_of_sight
        self.trajectory = trajectory
        self.body = body
        self.corrections = corrections
        self.tolerance_px = float(tolerance_px)
        lo, hi = (float(v) for v in trajectory.time_span)
        # Rows at the very ends of the tables must not fall outside by the rounding of the times
        # written in the files (a time of 999.2 s is not a binary number): the span is widened by
        # a millionth of a line period, or a few units in the last place of the times.
        self.span_tolerance_s = max(1e-6 * float(np.min(datation.periods_s)),
                                    64 * np.finfo(float).eps * max(abs(lo), abs(hi), 1.0))
        lo, hi = lo - self.span_tolerance_s, hi + self.span_tolerance_s
        self.trajectory_span = (lo, hi)
        image = datation.time_span
        if image is not None:
            lo, hi = max(lo, image[0]), min(hi, image[1])
        if not lo < hi:
            raise InputError(f"LineSensorModel: the image's rows ({image[0]:.6f} .. {image[1]:.6f} s) lie outside the "
                             f"trajectory's time span {trajectory.time_span}")
        #: the times of the image's rows within the trajectory: where ``project`` looks
        self.search_span = (lo, hi)
        self._pose_table = None
        self._detector_table = None

    def __getstate__(self):
        # the tables are rebuilt where the model is unpickled (a Dask worker): they are large
        state = dict(self.__dict__)
        state["_pose_table"] = state["_detector_table"] = None
        return state

    # -- size and copies ------------------------------------------------------------------
    @property
    def n_rows(self):
        return self.datation.n_rows

    @property
    def n_cols(self) -> int:
        return int(self.line_of_sight.n_cols)

    def with_trajectory(self, trajectory) -> "LineSensorModel":
        """The same image with another trajectory (e.g. with adjusted corrections); the detector table is kept."""
        other = LineSensorModel(self.datation, self.line_of_sight, trajectory, body=self.body,
                                corrections=self.corrections, tolerance_px=self.tolerance_px)
        other._detector_table = self._detector_table
        return other

    def with_corrections(self, **flags) -> "LineSensorModel":
        """A copy with some corrections switched, e.g. ``with_corrections(aberration=False)``."""
        other = LineSensorModel(self.datation, self.line_of_sight, self.trajectory, body=self.body,
                                corrections=replace(self.corrections, **flags), tolerance_px=self.tolerance_px)
        other._detector_table, other._pose_table = self._detector_table, self._pose_table
        return other

    # -- tables -----------------------------------------------------------------------------
    @property
    def detector_table(self) -> DetectorTable:
        if self._detector_table is None:
            self._detector_table = DetectorTable(self.line_of_sight)
        return self._detector_table

    @property
    def pose_table(self) -> PoseTable:
        """The certified pose table over the trajectory's span (rotation target 1e-7 of a pixel)."""
        if self._pose_table is None:
            pixel = float(np.min(self.detector_table.pixel_size))
            period = float(np.min(self.datation.periods_s))
            self._pose_table = PoseTable(self.trajectory, *self.trajectory_span, max_step_s=max(64 * period, 1e-3),
                                         rotation_tolerance_rad=1e-7 * pixel)
        return self._pose_table

    # -- rays -------------------------------------------------------------------------------
    def _pixel_status(self, col, row):
        status = np.zeros(col.shape, dtype=np.int8)
        t = self.datation.time(row)
        lo, hi = self.trajectory_span
        outside_time = ~((t >= lo) & (t <= hi))
        span = self.datation.row_span
        if span is not None:
            outside_time |= ~((row >= span[0]) & (row <= span[1]))
        status[~((col >= -0.5) & (col <= self.n_cols - 0.5))] = OUTSIDE_DETECTOR
        status[outside_time] = OUTSIDE_TIME
        return t, status

    def line_of_sight_world(self, col, row):
        """Perspective centres (n, 3), true unit ray directions (n, 3) and a status per pixel.

        Pixels outside the image (rows or trajectory span, columns) get their status and nan rays.
        """
        col, row = np.broadcast_arrays(np.atleast_1d(np.asarray(col, float)), np.atleast_1d(np.asarray(row, float)))
        col, row = col.ravel(), row.ravel()
        t, status = self._pixel_status(col, row)
        good = status == OK
        origin = np.full((len(col), 3), np.nan)
        direction = np.full((len(col), 3), np.nan)
        if np.any(good):
            centre, camera_from_world = self.trajectory.pose(t[good])
            d = self.line_of_sight.directions(col[good])
            d = d / np.linalg.norm(d, axis=1, keepdims=True)
            u = np.einsum("nji,nj->ni", camera_from_world, d)
            if self.corrections.aberration:
                velocity = velocity_of(self.trajectory, t[good]) + np.cross(self.body.angular_velocity, centre)
                u = true_from_apparent(u, velocity)
            origin[good], direction[good] = centre, u / np.linalg.norm(u, axis=1, keepdims=True)
        return origin, direction, status

    def ground_shift(self, ground, centre):
        """Displacement (n, 3) from the straight ray's point to the point seen: light time and refraction.

        ``ground`` (n, 3) the points, ``centre`` (n, 3) the perspective centres they are seen from;
        zero without those corrections.
        """
        shift = np.zeros_like(ground)
        if self.corrections.light_time:
            tau = np.linalg.norm(ground - centre, axis=1) / SPEED_OF_LIGHT_M_S
            shift += np.cross(self.body.angular_velocity, ground) * tau[:, None]
        if self.corrections.refraction:
            z, toward, h = zenith_and_toward(ground, centre, self.body.ellipsoid)
            shift += refraction_displacement_m(z, h)[:, None] * toward
        return shift

    def localize(self, col, row, surface) -> LocalizationResult:
        """Ground points (n, 3) of pixels on a surface, and a status per pixel.

        Parameters
        ----------
        col, row : array_like (n,)
        surface : Plane, EllipsoidHeight, DemSurface, or a number / array of heights (m): a
            :class:`.surfaces.Plane` Z = h in a local frame, a height above the body's ellipsoid
            otherwise.
        """
        origin, direction, status = self.line_of_sight_world(col, row)
        if not hasattr(surface, "intersect"):
            heights = np.asarray(surface, dtype=float)
            if heights.ndim:
                heights = np.broadcast_to(heights.ravel() if heights.size == len(status) else heights, status.shape)
            surface = Plane(heights) if self.body.ellipsoid is None else EllipsoidHeight(self.body.ellipsoid, heights)
        xyz = np.full(origin.shape, np.nan)
        good = np.flatnonzero(status == OK)
        if len(good):
            surface = surface.take(good)
            hit, hit_status = surface.intersect(origin[good], direction[good])
            if self.corrections.light_time or self.corrections.refraction:
                if hasattr(surface, "dem"):
                    # terrain: re-intersect with the ray moved by the shift at the last hit
                    for _ in range(3):
                        ok = hit_status == OK
                        moved = np.where(ok[:, None], self.ground_shift(np.where(ok[:, None], hit, origin[good]), origin[good]), 0.0)
                        hit, hit_status = surface.intersect(origin[good] + moved, direction[good])
                else:
                    # the shift is horizontal and varies by millimetres per metre: a fixed point
                    straight = hit
                    for _ in range(3):
                        hit = straight + self.ground_shift(hit, origin[good])
            status[good] = hit_status
            xyz[good[hit_status == OK]] = hit[hit_status == OK]
        return LocalizationResult(xyz, status)

    # -- project ----------------------------------------------------------------------------
    def _point_corrections(self) -> PointCorrections:
        # refraction's per-point terms are computed by the search (the compiled one point by point)
        return PointCorrections(None, None, self.corrections.light_time, self.corrections.aberration,
                                self.body.angular_velocity,
                                self.body.ellipsoid if self.corrections.refraction else None)

    def project(self, xyz, compiled: bool | None = None, max_iterations: int = 60,
                extrapolate: bool = False) -> ProjectionResult:
        """Image coordinates of world points (n, 3) (or one point (3,)) and a status per point.

        ``compiled``: None uses the compiled search when available, True requires it, False the
        numpy form (:func:`.ground_to_image.search`); ``max_iterations`` bounds the search's
        iterations (its start, then Newton steps).
        ``extrapolate``: search the trajectory's whole time span and keep the (verified)
        coordinates of points imaged off the image, beyond its rows or its detector, with their
        status ``outside_time`` / ``outside_detector`` (an RPC fitted to the model needs them);
        otherwise only ``ok`` points have numbers.
        """
        xyz = np.asarray(xyz, dtype=float)
        scalar = xyz.ndim == 1
        xyz = np.ascontiguousarray(np.atleast_2d(xyz))
        if xyz.shape[-1] != 3 or xyz.ndim != 2:
            raise InputError(f"project: points must have shape (n, 3), found {xyz.shape}")
        n = len(xyz)
        finite = np.all(np.isfinite(xyz), axis=1)
        col = np.full(n, np.nan)
        row = np.full(n, np.nan)
        time_s = np.full(n, np.nan)
        residual = np.full(n, np.nan)
        status = np.full(n, OUTSIDE_TIME, dtype=np.int8)
        idx = np.flatnonzero(finite)
        if len(idx):
            points = xyz[idx]
            period = float(np.min(self.datation.periods_s))
            span = self.trajectory_span if extrapolate else self.search_span
            scale = max(abs(span[0]), abs(span[1]), 1.0)
            # a Newton step of 1e-7 rows leaves an error far below it (the next step would be ~1e-12)
            tolerance_t = max(1e-7 * period, 8 * np.finfo(float).eps * scale)
            found = search(self.pose_table, self.detector_table, points, self._point_corrections(), span,
                           self.n_cols, tolerance_t, self.tolerance_px, max_iterations, compiled=compiled)
            status[idx], time_s[idx], col[idx], residual[idx] = found.status, found.time_s, found.col, found.residual_px
            verified = np.isfinite(time_s)
            row[verified] = self.datation.row(time_s[verified])
            rows = self.datation.row_span
            if rows is not None:
                beyond = verified & ~((row >= rows[0]) & (row <= rows[1]))
                status[beyond] = OUTSIDE_TIME
            if not extrapolate:
                hide = status != OK
                col[hide], row[hide], time_s[hide], residual[hide] = np.nan, np.nan, np.nan, np.nan
        if scalar:
            return ProjectionResult(col[0], row[0], time_s[0], status[0], residual[0])
        return ProjectionResult(col, row, time_s, status, residual)
