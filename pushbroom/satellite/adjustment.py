"""Satellite and RPC images of a block as a component of the shared adjustment (:mod:`frame.components`).

A block's satellite images (``satellite_images.csv``, docs/project-format.md "Satellite and RPC
blocks") enter the block's one least-squares problem beside its frame images and pushbroom
strips; their ground points are the block's points, in its east-north-up computation frame.

Per image, by the type of its sensor:

- ``rpc``: the image's RPC00B with an image-space correction (a0, a1, a2, b0, b1, b2) px
  (:mod:`pushbroom.rpc.correction`; ``shift``, ``shift_drift`` or ``affine`` frees 2, 4 or 6 of
  them), parameter set ``rpc_corrections``, observations ``rpc_image_points`` (kind
  :func:`pushbroom.rpc.residuals.rpc_frame_point_kind`);
- ``satellite``: the rigorous line-sensor model of its metadata with orbit corrections
  (:class:`pushbroom.linesensor.OrbitCorrections`; ``attitude`` frees the 3 bias angles,
  ``attitude_rate`` also their rates, ``attitude_position`` also the position offset), parameter
  set ``satellite_corrections``, observations ``satellite_image_points`` (kind
  :func:`.residuals.satellite_image_point_kind`).

Both observation groups are image observations of the block: data snooping, robust weights,
w-tests and redundancy numbers run over them as over frame and line images; their residuals are
in pixels (v = predicted - measured).  Approximate points come from the rays of the uncorrected
models (an RPC's ray is the line between its ground points at two heights).

The refined models are exported as RPC00B (``models/IMAGE.rpb``): the corrected RPC
(:func:`pushbroom.rpc.correction.corrected_rpc`, exact where the algebra allows, else fitted), or
an RPC fitted to the corrected rigorous model over the block's heights
(:func:`pushbroom.rpc.fit.fit_rpc_to_sensor`); the fit error goes with it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from frame.adjustment.codegen import BatchFunction
from frame.adjustment.manifolds import Euclidean
from frame.adjustment.problem import ConstantSet, ObservationGroup, ParameterSet, ResidualGroup
from frame.components import ImageComponent, positions_of, rays_as_focal_planes
from frame.errors import InputError, NotSolvableError

from ..geodesy.crs import ecef_from_geodetic, geodetic_from_ecef
from ..linesensor.model import LineSensorModel
from ..linesensor.status import OK, STATUS_NAMES
from ..linesensor.trajectories import OrbitCorrections, OrbitTrajectory, velocity_of
from ..rpc.correction import corrected_rpc, correction_mask
from ..rpc.model import RPC
from ..rpc.residuals import COMPUTATION_FRAME_ROW, RPC_POINT_DATA, rpc_frame_point_kind, rpc_model_rows
from .residuals import (N_ORBIT_CORRECTIONS, SATELLITE_IMAGE_ROW, SATELLITE_POINT_DATA, detector_coordinates_sx,
                        satellite_fields, satellite_image_point_kind)

__all__ = ["satellite_components", "ORBIT_CORRECTIONS", "RPC_GROUP", "SATELLITE_GROUP", "RPC_SET", "SATELLITE_SET", "SatelliteImagesComponent",
           "SatelliteImageResult", "SatelliteResult"]

#: Free orbit corrections of each ``correction`` of a ``satellite`` sensor, as indices into the nine values.
ORBIT_CORRECTIONS = {"attitude": tuple(range(3)), "attitude_rate": tuple(range(6)),
                     "attitude_position": tuple(range(9))}
RPC_GROUP, SATELLITE_GROUP = "rpc_image_points", "satellite_image_points"
RPC_SET, SATELLITE_SET = "rpc_corrections", "satellite_corrections"
#: Constant sets of the observations: the RPCs (one row per RPC image), the rigorous images (one row
#: per satellite image) and the block's computation frame (one row).
RPC_MODELS, SATELLITE_IMAGES, COMPUTATION_FRAME = "rpc_models", "satellite_images", "computation_frame"
RPC_CORRECTION_NAMES = ("a0", "a1", "a2", "b0", "b1", "b2")

#: Change of a refraction displacement (m) or a row scale (relative) at the adjusted points that
#: makes the adjustment solve again with the re-evaluated data.
REFRESH_SHIFT_M = 1e-4
REFRESH_SCALE = 1e-6
#: Least margin (m) below and above the block's heights of an RPC fitted to a refined rigorous model.
RPC_HEIGHT_MARGIN_M = 100.0
#: Distance (m) above the upper of an RPC's two localised heights at which its rays start.
RPC_RAY_ORIGIN_M = 100_000.0


@dataclass
class _Image:
    """One satellite image as the component uses it."""

    id: str
    sensor_id: str
    kind: str            # "rpc" or "satellite"
    correction: str
    model: object        # RPC, or LineSensorModel
    node: int = -1       # row in the component's parameter set of its kind


def _rigorous_model(metadata, spec, image_id) -> LineSensorModel:
    """The line-sensor model of a satellite image's metadata with the sensor's corrections switched."""
    model = metadata if isinstance(metadata, LineSensorModel) else metadata.sensor()
    flags = {k: getattr(spec, k) for k in ("aberration", "light_time", "refraction") if getattr(spec, k, None) is not None}
    if flags:
        model = model.with_corrections(**flags)
    if not isinstance(model.trajectory, OrbitTrajectory):
        raise InputError(f"satellite image {image_id!r}: expected an orbit (ephemeris and attitude) in its metadata, "
                         f"found a trajectory of type {type(model.trajectory).__name__}")
    return model


def satellite_components(block) -> list:
    """The satellite component of a block with satellite images (``block.satellite``), else none."""
    satellite = getattr(block, "satellite", None)
    if satellite is None:
        return []
    return [SatelliteImagesComponent(satellite, block.computation_frame, block.default_image_sigma_px)]


class SatelliteImagesComponent(ImageComponent):
    """The satellite images of a block (module docstring).

    Parameters
    ----------
    satellite : pushbroom.satellite.block.SatelliteImages
        Sensors (``type``, ``correction`` and for ``satellite`` the correction switches), images
        with their loaded models, and their image points.
    computation_frame : pushbroom.geodesy.ComputationFrame
        The block's frame (``enu`` or ``ecef``): the ground points' coordinates.
    default_sigma_px : float
        Sigma of image points without their own.
    """

    observations_file = "image_points.csv"
    name = "satellite"

    def __init__(self, satellite, computation_frame, default_sigma_px: float):
        if computation_frame is None or computation_frame.kind not in ("enu", "ecef"):
            kind = None if computation_frame is None else computation_frame.kind
            raise InputError(f"satellite images: expected a block whose points are on the Earth (an east-north-up or "
                             f"ECEF computation frame of a real crs), found computation frame {kind!r}")
        self.frame = computation_frame
        #: fit options of RPC00B exports that are not exact (:func:`pushbroom.rpc.correction.corrected_rpc`)
        self.rpc_export_options = {}
        #: False: the corrections only, no RPC00B export of the refined RPC images (its rpc is None;
        #: for repeated refinements that need the correction alone, e.g. leave-one-out)
        self.export_rpcs = True
        self.rotation = np.asarray(computation_frame.frame_from_ecef, dtype=float)  # R_fe
        self.origin = np.asarray(computation_frame.origin_ecef_m, dtype=float)      # o
        self.images = []
        counts = {"rpc": 0, "satellite": 0}
        table = satellite.images
        for k in range(len(table)):  # one per image: few
            image_id, sensor_id = str(table.ids[k]), str(table.sensor_ids[k])
            spec = satellite.sensors[sensor_id]
            if spec.type == "rpc":
                correction_mask(spec.correction)
                if not isinstance(table.models[k], RPC):
                    raise InputError(f"satellite image {image_id!r}: an rpc sensor needs an RPC model, found "
                                     f"{type(table.models[k]).__name__}")
                model = table.models[k]
            elif spec.type == "satellite":
                if spec.correction not in ORBIT_CORRECTIONS:
                    raise InputError(f"sensor {sensor_id!r}: correction: expected one of {sorted(ORBIT_CORRECTIONS)}, "
                                     f"found {spec.correction!r}")
                model = _rigorous_model(table.models[k], spec, image_id)
                self._check_body(model, image_id)
            else:
                raise InputError(f"sensor {sensor_id!r}: type: expected 'rpc' or 'satellite', found {spec.type!r}")
            self.images.append(_Image(image_id, sensor_id, spec.type, spec.correction, model, counts[spec.type]))
            counts[spec.type] += 1
        obs = satellite.observations
        self.observations = obs
        ids = np.array([im.id for im in self.images], dtype=str)
        self.obs_image_all = positions_of(ids, obs.image_ids, "satellite image")
        self.col_row_all = np.asarray(obs.col_row, dtype=float)
        sigma = np.asarray(obs.sigma_px, dtype=float)
        self.sigma_px_all = np.where(np.isfinite(sigma), sigma, float(default_sigma_px))
        self.rigorous_image_all = np.array([im.kind == "satellite" for im in self.images], dtype=bool)[self.obs_image_all]
        self.image_groups = [name for name, present in ((RPC_GROUP, counts["rpc"]), (SATELLITE_GROUP, counts["satellite"]))
                             if present]
        self.counts = counts

    def _check_body(self, model, image_id):
        if not model.body.is_earth:
            raise InputError(f"satellite image {image_id!r}: its model images {model.body.name!r}; the satellite images "
                             "of a block are images of the Earth (their ground points are in the project's crs)")
        body = model.body.ellipsoid
        ours = getattr(self.frame, "ellipsoid", None)
        if body is None or ours is None or abs(body.a_m - ours.a_m) > 1.0 or abs(body.b_m - ours.b_m) > 1.0:
            raise InputError(f"satellite image {image_id!r}: its model images {model.body.name!r} (a = "
                             f"{getattr(body, 'a_m', None)} m), but the block's crs is on an ellipsoid with a = "
                             f"{getattr(ours, 'a_m', None)} m")

    # -- frames -----------------------------------------------------------------------------
    def ecef_of(self, xyz_frame):
        """Body-fixed (ECEF) coordinates of computation-frame points (n, 3): X = R_fe^T p + o."""
        return np.asarray(xyz_frame, float) @ self.rotation + self.origin

    def frame_of(self, xyz_ecef):
        """Computation-frame coordinates of ECEF points (n, 3): p = R_fe (X - o)."""
        return (np.asarray(xyz_ecef, float) - self.origin) @ self.rotation.T

    # -- the component hooks ----------------------------------------------------------------
    def observed_point_ids(self):
        return np.asarray(self.observations.point_ids, dtype=str)

    def add_parameter_sets(self, problem, keep):
        self.kept = np.flatnonzero(keep)
        for kind, set_name, width, free_of in (
                ("rpc", RPC_SET, 6, lambda im: correction_mask(im.correction)),
                ("satellite", SATELLITE_SET, N_ORBIT_CORRECTIONS, lambda im: np.isin(
                    np.arange(N_ORBIT_CORRECTIONS), ORBIT_CORRECTIONS[im.correction]))):
            images = [im for im in self.images if im.kind == kind]
            if images:
                free = np.array([free_of(im) for im in images], dtype=bool)
                problem.add_parameter_set(ParameterSet(set_name, Euclidean(width), np.zeros((len(images), width)), free,
                                                       ids=[im.id for im in images]))

    def intersection_rays(self):
        kept = self.kept
        origin = np.empty((len(kept), 3))
        direction = np.empty((len(kept), 3))
        sigma = np.empty(len(kept))
        image_k = self.obs_image_all[kept]
        for k in np.unique(image_k):  # loop over images (few), vectorised inside
            sel = np.flatnonzero(image_k == k)
            col, row = self.col_row_all[kept[sel]].T
            origin[sel], direction[sel], angle = self._rays(self.images[k], col, row, self.observations.point_ids[kept[sel]])
            sigma[sel] = self.sigma_px_all[kept[sel]] * angle
        return rays_as_focal_planes(self.frame_of(origin), direction @ self.rotation.T, sigma)

    def _rays(self, image, col, row, point_ids):
        """ECEF origins and unit directions of the pixels' rays and the angle of a pixel (rad)."""
        if image.kind == "satellite":
            model = image.model
            origin, direction, status = model.line_of_sight_world(col, row)
            bad = np.flatnonzero(status != OK)
            if len(bad):
                i = bad[0]
                raise NotSolvableError(f"satellite image {image.id!r}: the image point of {str(point_ids[i])!r} at "
                                       f"({col[i]:g}, {row[i]:g}) has no ray ({STATUS_NAMES[int(status[i])]})")
            step = np.stack([model.line_of_sight.directions(col + 0.5), model.line_of_sight.directions(col - 0.5)])
            step /= np.linalg.norm(step, axis=2, keepdims=True)
            return origin, direction, np.linalg.norm(step[0] - step[1], axis=1)
        rpc = image.model
        h = rpc.height_off + np.array([0.5, -0.5]) * abs(rpc.height_scale)
        # A pixel the RPC cannot localise (a fitted RPC with a pole nearby) has no ray: nan, and the
        # intersection leaves it out (its point then needs other rays, or control coordinates).
        ends = []
        for height in h:
            lon, lat, ok = rpc.localize(col, row, np.full(col.shape, height))
            ends.append(np.where(ok[:, None], ecef_from_geodetic(lon, lat, np.full(col.shape, height)), np.nan))
        lon, lat, ok = rpc.localize(col + 1.0, row, np.full(col.shape, h[1]))
        ground_step = np.where(ok, np.linalg.norm(ecef_from_geodetic(lon, lat, np.full(col.shape, h[1])) - ends[1], axis=1),
                               np.nan)
        length = np.linalg.norm(ends[1] - ends[0], axis=1)
        direction = (ends[1] - ends[0]) / length[:, None]
        # The ray's origin far above the model's heights, so that every point of the block lies in
        # front of it (the intersection refuses points behind a ray's origin).
        origin = ends[0] - RPC_RAY_ORIGIN_M * direction
        distance = RPC_RAY_ORIGIN_M + length
        pixel_angle = ground_step / distance
        pixel_angle = np.where(np.isfinite(pixel_angle), pixel_angle, np.nanmedian(pixel_angle) if ok.any() else 1e-6)
        return origin, direction, pixel_angle

    def add_observations(self, problem, points, point_index):
        kept = self.kept
        self.point_index = np.asarray(point_index, dtype=np.int64)
        xyz = problem.parameter_sets["points"].values[self.point_index]
        rigorous = self.rigorous_image_all[kept]
        image_k = self.obs_image_all[kept]
        labels = {"point": points.ids[self.point_index], "image": np.array([im.id for im in self.images])[image_k]}
        self.rows = {}
        for name, select in ((RPC_GROUP, ~rigorous), (SATELLITE_GROUP, rigorous)):
            rows = np.flatnonzero(select)
            if not len(rows):
                continue
            self.rows[name] = rows
            nodes = np.array([im.node for im in self.images], dtype=np.int64)[image_k[rows]]
            constants = {}
            if name == RPC_GROUP:
                kind, set_name = rpc_frame_point_kind(), RPC_SET
                data = RPC_POINT_DATA.pack(len(rows), observed=self.col_row_all[kept[rows]])
                constants = self._rpc_constants(problem, nodes)
            else:
                kind, set_name = satellite_image_point_kind(), SATELLITE_SET
                constants = self._satellite_constants(problem, nodes)
                data = self._satellite_data(rows, xyz[rows], np.zeros((len(rows), N_ORBIT_CORRECTIONS)))
            sigma = np.repeat(self.sigma_px_all[kept[rows]][:, None], 2, axis=1)
            sensors = np.array([im.sensor_id for im in self.images], dtype=str)[image_k[rows]]
            what = "RPC image points" if name == RPC_GROUP else "satellite image points"
            problem.add_residual_group(ResidualGroup(
                name, kind, [set_name, "points"], [nodes, self.point_index[rows]], data, sigma,
                labels={k: v[rows] for k, v in labels.items()}, robust=True, **constants,
                observation_groups=[ObservationGroup(f"{what}, sensor {sensor}", np.flatnonzero(sensors == sensor))
                                    for sensor in np.unique(sensors)]))

    def check_datum(self, problem, control, own, others):
        """Satellite images need control points when nothing else places the block.

        Their orbits give the block its scale and orientation, but the corrections of every
        image and a common shift of the ground are one defect: without GNSS positions of other
        images, at least one control point with X and Y and one with Z.  Weaker geometries (one
        control point for the attitude of a single image) are left to the rank check of the
        normal equations.
        """
        if others or (len(control.plan) >= 1 and len(control.height) >= 1):
            return
        raise NotSolvableError(
            f"the datum of the block is not fixed: satellite images need at least one control point with X and Y "
            f"and one with Z (role = control with sigmas in ground_points.csv); found {len(control.plan)} with X and "
            f"Y, {len(control.height)} with Z")

    # -- data of the observations ---------------------------------------------------------------
    def _frame_constant(self, problem) -> str:
        """The block's computation frame as a constant set of ``problem`` (added once)."""
        if COMPUTATION_FRAME not in problem.constant_sets:
            problem.add_constant_set(ConstantSet(COMPUTATION_FRAME, COMPUTATION_FRAME_ROW.pack(
                1, frame_from_ecef=self.rotation.ravel(), frame_origin=self.origin)))
        return COMPUTATION_FRAME

    def _rpc_constants(self, problem, nodes):
        """The RPC images' models (one row per image, by node) and the computation frame as constant
        sets of ``problem``; the constant inputs of the RPC group for observations of ``nodes``."""
        rpc_images = sorted((im for im in self.images if im.kind == "rpc"), key=lambda im: im.node)
        problem.add_constant_set(ConstantSet(RPC_MODELS, rpc_model_rows([im.model for im in rpc_images]),
                                             ids=[im.id for im in rpc_images]))
        return {"constant_sets": [RPC_MODELS, self._frame_constant(problem)],
                "constant_indices": [nodes, np.zeros(len(nodes), dtype=np.int64)]}

    def _satellite_constants(self, problem, nodes):
        """The rigorous images' rows (:data:`.residuals.SATELLITE_IMAGE_ROW`, by node) and the computation
        frame as constant sets; the constant inputs of the satellite group for observations of ``nodes``."""
        images = sorted((im for im in self.images if im.kind == "satellite"), key=lambda im: im.node)
        problem.add_constant_set(ConstantSet(SATELLITE_IMAGES, np.vstack([self._image_row(im.model) for im in images]),
                                             ids=[im.id for im in images]))
        return {"constant_sets": [SATELLITE_IMAGES, self._frame_constant(problem)],
                "constant_indices": [nodes, np.zeros(len(nodes), dtype=np.int64)]}

    @staticmethod
    def _image_row(model) -> np.ndarray:
        """One rigorous image's constant row: detector basis, mounting, the body's spin, correction switches."""
        return SATELLITE_IMAGE_ROW.pack(1, detector_basis=model.detector_table.basis.ravel(),
                                        body_from_camera=model.trajectory.body_from_camera.ravel(),
                                        omega=model.body.angular_velocity,
                                        aberration=float(model.corrections.aberration),
                                        light_time=float(model.corrections.light_time))

    def _satellite_data(self, rows, xyz_frame, corrections):
        """Data rows (:data:`.residuals.SATELLITE_POINT_DATA`) of rigorous observations ``rows``.

        The refraction displacement and the row scale are evaluated at the points ``xyz_frame``
        seen through the orbit ``corrections`` (n, 9) of their images.
        """
        obs = self.kept[rows]
        image_k = self.obs_image_all[obs]
        n = len(rows)
        fields = {name: np.zeros((n, where.stop - where.start)) for name, where in SATELLITE_POINT_DATA.slices.items()}
        image_rows = np.empty((n, SATELLITE_IMAGE_ROW.size))
        ground = self.ecef_of(xyz_frame)
        for k in np.unique(image_k):  # loop over images (few), vectorised inside
            sel = np.flatnonzero(image_k == k)
            model = self.images[k].model
            col, row = self.col_row_all[obs[sel]].T
            for name, value in self._pixel_fields(model, col, row).items():
                fields[name][sel] = value.reshape(len(sel), -1)
            image_rows[sel] = self._image_row(model)
            fields["refraction_shift"][sel] = self._refraction_shift(model, ground[sel], fields["centre"][sel]
                                                                     + corrections[sel, 6:9])
        data = SATELLITE_POINT_DATA.pack(n, **fields)
        data[:, SATELLITE_POINT_DATA.slices["scale"].start + 1] = self._row_scale(obs, data, image_rows, xyz_frame,
                                                                                  corrections)
        return data

    def _pixel_fields(self, model, col, row):
        """What the measured pixels fix: the line of sight's (a, b) and da/dcol, and the pose at t(row)."""
        trajectory = model.trajectory
        t = model.datation.time(row)
        basis = model.detector_table.basis
        world_from_body = trajectory.world_from_body(t)
        centre = trajectory.ephemeris_position(t) + np.einsum("nij,j->ni", world_from_body,
                                                              trajectory.perspective_centre_body_m)

        def ab(c):
            p = model.line_of_sight.directions(c) @ basis.T
            return p[:, :2] / p[:, 2:3]

        n = len(col)
        return {
            "observed_ab": ab(col),
            "scale": np.column_stack([ab(col + 0.5)[:, 0] - ab(col - 0.5)[:, 0], np.ones(n)]),
            "world_from_body": world_from_body,
            "centre": centre,
            "dt": (t - trajectory.corrections.reference_time_s)[:, None],
            "velocity": velocity_of(trajectory, t),
        }

    @staticmethod
    def _refraction_shift(model, ground, centre):
        if not model.corrections.refraction:
            return np.zeros_like(ground)
        return model.with_corrections(light_time=False).ground_shift(ground, centre)

    def _row_scale(self, obs, data, image_rows, xyz_frame, corrections):
        """-db/drow: how far a point's image moves across the detector (b) in one row, per observation.

        b at t +- T/2 (T the line period at the row) by the kind's own formula with the pose of those times.
        """
        image_k = self.obs_image_all[obs]
        b = []
        for sign in (0.5, -0.5):
            shifted = data.copy()
            for k in np.unique(image_k):
                sel = np.flatnonzero(image_k == k)
                model = self.images[k].model
                row = self.col_row_all[obs[sel], 1]
                t = model.datation.time(row) + sign * model.datation.period(row)
                pose = self._pixel_fields(model, self.col_row_all[obs[sel], 0], model.datation.row(t))
                for name in ("world_from_body", "centre", "dt", "velocity"):
                    shifted[sel, SATELLITE_POINT_DATA.slices[name]] = pose[name].reshape(len(sel), -1)
            frame_row = COMPUTATION_FRAME_ROW.pack(1, frame_from_ecef=self.rotation.ravel(), frame_origin=self.origin)
            b.append(_detector_coordinates().broadcast(corrections, xyz_frame, shifted, image_rows, frame_row)[1][:, 0, 0])
        return -(b[0] - b[1])

    def refresh(self, problem) -> bool:
        """Re-evaluate the refraction displacements and row scales at the adjusted points and corrections.

        Returns True when a value changed by more than :data:`REFRESH_SHIFT_M` (displacements) or
        :data:`REFRESH_SCALE` (relative, scales): the block is then solved again.
        """
        rows = self.rows.get(SATELLITE_GROUP)
        if rows is None:
            return False
        group = problem.group(SATELLITE_GROUP)
        xyz = problem.parameter_sets["points"].values[self.point_index[rows]]
        corrections = problem.parameter_sets[SATELLITE_SET].values[group.indices[0]]
        new = self._satellite_data(rows, xyz, corrections)
        shift = SATELLITE_POINT_DATA.slices["refraction_shift"]
        scale = SATELLITE_POINT_DATA.slices["scale"]
        changed = (np.max(np.abs(new[:, shift] - group.data[:, shift]), initial=0.0) > REFRESH_SHIFT_M
                   or np.max(np.abs(new[:, scale] / group.data[:, scale] - 1.0), initial=0.0) > REFRESH_SCALE)
        if changed:
            group.data[:] = new
        return bool(changed)

    # -- results ----------------------------------------------------------------------------------
    def results(self, problem, structure, q, sigma0: float, linearization, statistics=None) -> "SatelliteResult":
        """Corrections with posterior sigmas, residuals, w-tests, refined models and their RPC00B.

        ``q``: the cofactors (None without covariances: sigmas and w-tests are then nan/None);
        ``statistics``: the block's (:class:`frame.adjustment.statistics.AdjustmentStatistics`),
        whose tests and cofactor blocks these are.  RPCs fitted to refined rigorous models cover
        the ellipsoidal heights of the block's adjusted points, widened by 10 % of their range
        and at least 100 m each side (:func:`pushbroom.rpc.fit.height_range`).
        """
        from ..rpc.fit import height_range

        if q is not None and statistics is None:
            raise InputError("satellite results: the cofactors come with the block's statistics (statistics=)")
        heights_m = height_range(self.geodetic_heights(problem.parameter_sets["points"].values),
                                 minimum_margin_m=RPC_HEIGHT_MARGIN_M)
        names = [g.name for g in problem.residual_groups]
        n = len(self.kept)
        residuals = np.full((n, 2), np.nan)
        active = np.zeros(n, dtype=bool)
        w = np.full((n, 2), np.nan) if q is not None else None
        redundancy = np.full((n, 2), np.nan) if q is not None else None
        for name, rows in self.rows.items():
            index = names.index(name)
            group = problem.residual_groups[index]
            residuals[rows] = linearization.raw_residuals[index]
            active[rows] = group.active
            if q is not None:
                tests = statistics.tests[name]
                redundancy[rows] = tests.redundancy
                w[rows] = tests.w
        images = [self._image_result(im, problem, statistics if q is not None else None, heights_m)
                  for im in self.images]
        image_ids = np.array([im.id for im in self.images], dtype=str)[self.obs_image_all[self.kept]]
        return SatelliteResult(images, residuals, active, w, redundancy,
                               np.asarray(self.observations.point_ids, dtype=str)[self.kept], image_ids, self.kept)

    def _image_result(self, image, problem, statistics, heights_m):
        set_name = RPC_SET if image.kind == "rpc" else SATELLITE_SET
        pset = problem.parameter_sets[set_name]
        values = pset.values[image.node].copy()
        sigma = np.full(values.shape, np.nan)
        if statistics is not None:
            sigma = statistics.sigmas(set_name)[image.node]
        sigma = np.where(pset.free[image.node], sigma, 0.0)
        if image.kind == "rpc":
            refined, fit_error = (corrected_rpc(image.model, values, **self.rpc_export_options) if self.export_rpcs
                                  else (None, float("nan")))
            return SatelliteImageResult(image.id, image.sensor_id, image.kind, image.correction, RPC_CORRECTION_NAMES,
                                        values, sigma, pset.free[image.node].copy(), refined, refined, fit_error)
        from ..georef.adapters import SatelliteSensor
        from ..rpc.fit import fit_rpc_to_sensor

        trajectory = image.model.trajectory
        corrections = trajectory.corrections.with_vector(values)
        refined = image.model.with_trajectory(trajectory.with_corrections(corrections))
        rpc, report = fit_rpc_to_sensor(SatelliteSensor(refined), heights_m)
        return SatelliteImageResult(image.id, image.sensor_id, image.kind, image.correction, OrbitCorrections.NAMES,
                                    values, sigma, pset.free[image.node].copy(), refined, rpc, report.max_error_px,
                                    fit_report=report)

    def geodetic_heights(self, xyz_frame):
        """Ellipsoidal heights (m) of computation-frame points."""
        return geodetic_from_ecef(self.ecef_of(xyz_frame))[2]


_DETECTOR_FUNCTION = []


def _detector_coordinates() -> BatchFunction:
    """(a, b) of :func:`.residuals.detector_coordinates_sx` in bulk: inputs corrections (n, 9), points (n, 3),
    data (n, ...), image rows (n, ...) and the frame row."""
    if not _DETECTOR_FUNCTION:
        q = ca.SX.sym("q", N_ORBIT_CORRECTIONS)
        p = ca.SX.sym("p", 3)
        d = ca.SX.sym("d", SATELLITE_POINT_DATA.size)
        image = ca.SX.sym("image", SATELLITE_IMAGE_ROW.size)
        frame = ca.SX.sym("frame", COMPUTATION_FRAME_ROW.size)
        a, b = detector_coordinates_sx(q, p, satellite_fields(d, image, frame))
        _DETECTOR_FUNCTION.append(BatchFunction(ca.Function("satellite_detector_coordinates", [q, p, d, image, frame],
                                                            [a, b])))
    return _DETECTOR_FUNCTION[0]


@dataclass
class SatelliteImageResult:
    """One satellite image after the adjustment.

    ``values``/``sigma``/``free``: the correction (``names``; px for RPC images; rad, rad/s and m
    for orbit corrections), its posterior sigmas (0 where not estimated); ``refined`` the refined
    model (an RPC, or a LineSensorModel with the orbit corrections), ``rpc`` its RPC00B export and
    ``rpc_error_px`` the export's maximum error (0 when exact).
    """

    id: str
    sensor_id: str
    kind: str
    correction: str
    names: tuple
    values: np.ndarray
    sigma: np.ndarray
    free: np.ndarray
    refined: object
    rpc: RPC
    rpc_error_px: float
    fit_report: object = None


@dataclass
class SatelliteResult:
    """The satellite part of an adjustment: per image results and per kept observation residuals (px)."""

    images: list
    residuals_px: np.ndarray
    active: np.ndarray
    w: np.ndarray | None
    redundancy_numbers: np.ndarray | None
    point_ids: np.ndarray
    image_ids: np.ndarray
    observation_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
