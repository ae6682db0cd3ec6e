"""Bundle block adjustment of frame images: a FrameBlock turned into a problem of the core.

Observation groups (course chapter):

- ``image_points`` (P1): collinearity of every measured image point, sigma in px converted to mm;
- ``eo_observations`` (P2): GNSS/IMU observations of perspective centres and omega, phi, kappa
  (a 6 x 6 covariance block per image when GNSS positions are correlated: the position block
  given, the attitude block diagonal);
- ``control_points`` (P3): weighted observations of control point coordinates;
- ``interior_observations``: weighted observations of (f, x0, y0), the second algorithm of the
  ISPRS 1980 paper (camera parameters as observations);
- ``self_calibration_observations``: weighted observations of additional parameters.

Self-calibration: a camera with an additional-parameter set (``FrameCameraSpec.self_calibration``)
gets a block of the parameter set ``self_calibration`` (one block per camera, internal units of
:mod:`frame.self_calibration`, padded to the largest set of the block with fixed zeros), and the
image points are the residual kind ``frame_collinearity_ap``.  Free, weighted and fixed
parameters follow the block's sigma convention through the same priors as everything else.
Known corrections (earth curvature, refraction) are added to the measured coordinates once,
before the adjustment, for cameras that ask for them in a map-projection computation frame.

The two algorithms of that paper are configurations of this one model: (1) interior free,
control coordinates weighted, pass points unknown; (2) interior weighted (for example with the
posterior of run 1).  Check points are withheld: their image points act as tie points and their
adjusted coordinates are compared with the given ones afterwards.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .adjustment.covariance import cofactors
from .adjustment.manifolds import Euclidean, PositionRotation
from .adjustment.normal_equations import Linearization, NormalEquationStructure
from .adjustment.priors import POSE_PRIOR_DATA, euclidean_prior_kind, pose_prior_kind
from .adjustment.problem import ObservationGroup, ParameterSet, Problem, ResidualGroup
from .adjustment.reliability import observation_tests
from .adjustment.robust import RobustWeighting
from .adjustment.solver import SolverOptions, solve
from .adjustment.accuracy import difference_table
from .adjustment.statistics import AdjustmentStatistics, adjustment_statistics, redundancy_of, sigma0_of
from .adjustment.variance_components import estimate_variance_components
from .block import FrameBlock
from .bundle_residuals import COLLINEARITY_DATA, ap_data, frame_collinearity_ap_kind, frame_collinearity_kind
from .camera import FrameCamera
from .components import (DatumAnchors, IntersectionRays, ImageComponent, assemble, check_block_datum, positions_of,
                         prior_covariance, refuse_without_observations, sigma_parts)
from .errors import InputError, NotSolvableError
from .gnss_imu import BORESIGHT_SET, GNSS_IMU_DATA, LEVER_ARM_SET, STRIP_SET, gnss_imu_kind, perspective_centre_start
from .rotation import opk_from_rotation, rotation_from_rotvec
from .self_calibration.analysis import self_calibration_analysis
from .systematic_errors import earth_curvature_correction, refraction_correction

__all__ = ["BundleOptions", "FrameBundle", "FrameImages", "BundleResult", "build_bundle", "adjust_block", "check_datum",
           "data_snooping", "sigma_parts", "refuse_without_observations", "redundancy_of", "opk_covariance",
           "solve_and_snoop", "solve_components", "solve_block", "BlockSolution", "NEAR_FIXED_ANGLE_RAD"]

#: Sigma used where an attitude angle is fixed (0) but the other angles are not: a rotation
#: vector increment cannot hold a single Euler angle, so such an angle is a very tight observation.
NEAR_FIXED_ANGLE_RAD = 1e-9


@dataclass
class BundleOptions:
    """How to adjust a frame block.

    Attributes
    ----------
    solver : SolverOptions
    covariance : bool
        Posterior cofactors (sigmas of every parameter, redundancy numbers, w-tests,
        reliability) by selected inversion of the factor of the reduced normal equations, at any
        block size; False: sigma0 and the residuals only.
    snooping : bool
        Baarda data snooping on the image observations.
    snooping_critical : float
    snooping_max_removed : int
    variance_components : bool
        Estimate one variance factor per observation group (Foerstner's iteration,
        :mod:`frame.adjustment.variance_components`); needs the cofactors, computed for it.
    """

    solver: SolverOptions = field(default_factory=SolverOptions)
    covariance: bool = True
    snooping: bool = False
    snooping_critical: float = 3.29
    snooping_max_removed: int = 50
    variance_components: bool = False

    @classmethod
    def from_settings(cls, settings) -> "BundleOptions":
        """Options from the ``[adjustment]`` table of a project."""
        robust = RobustWeighting(kind=settings.robust, a=settings.robust_a, b=settings.robust_b, k=settings.huber_k)
        return cls(
            solver=SolverOptions(
                max_iterations=settings.max_iterations, robust=robust, function_tolerance=settings.tolerance
            ),
            snooping=settings.snooping,
            snooping_critical=settings.snooping_critical,
            snooping_max_removed=settings.snooping_max_removed,
            variance_components=settings.variance_components,
        )


@dataclass
class FrameBundle:
    """A problem built from a block, with the maps back to the block's ids."""

    block: FrameBlock
    problem: Problem
    camera_ids: list
    cameras: list
    point_ids: np.ndarray
    point_role: np.ndarray  # "control", "check" or "tie" for every point of the problem
    observation_image: np.ndarray  # image index of every kept image observation
    observation_point: np.ndarray
    kept_observations: np.ndarray  # indices into block.observations
    ignored_points: list
    control_index: np.ndarray  # point indices of control points (problem order)
    check_index: np.ndarray
    ap_models: list = field(default_factory=list)  # per camera: AdditionalParameterModel or None
    known_corrections: dict = field(default_factory=dict)  # per camera: names of applied corrections
    #: The components the problem was assembled from (:func:`frame.components.assemble`).
    assembly: object = None


class FrameImages(ImageComponent):
    """The frame images of a block as a component (:mod:`frame.components`).

    Parameter sets ``interior`` (f, x0, y0 per camera), ``eo`` (PositionRotation per image) and, with
    additional parameters, ``self_calibration``; groups ``image_points`` (P1), ``eo_observations``
    (P2), ``interior_observations`` and ``self_calibration_observations`` (module docstring).

    Parameters
    ----------
    block : FrameBlock
        Its cameras, images, observations, default image sigma and object space (the ground
        points give the ground height of the known corrections).
    """

    image_groups = ["image_points"]
    name = "frame"

    def __init__(self, block: FrameBlock):
        self.block = block
        self.camera_ids = list(block.cameras)
        self.cameras = [FrameCamera.from_spec(block.cameras[c]) for c in self.camera_ids]
        images = block.images
        self.image_camera = positions_of(self.camera_ids, images.camera_ids, "camera")
        self.obs_image_all = positions_of(images.ids, block.observations.image_ids, "image")
        gnss = getattr(block, "gnss_imu", None)
        #: the GNSS/IMU observations as recorded (frame.gnss_imu), or None: of the EO itself
        self.gnss = gnss if gnss is not None and gnss.in_use else None

    def observed_point_ids(self):
        return np.asarray(self.block.observations.point_ids, dtype=str)

    def add_parameter_sets(self, problem, keep):
        block, cameras, camera_ids = self.block, self.cameras, self.camera_ids
        obs, images = block.observations, block.images
        self.kept = kept = np.flatnonzero(keep)
        self.obs_image = obs_image = self.obs_image_all[kept]
        # Focal-plane observations (mm) and their sigmas.
        self.obs_camera = obs_camera = self.image_camera[obs_image]
        pixel_size = np.array([c.pixel_size_mm for c in cameras])[obs_camera]
        xy_mm = np.empty((len(kept), 2))
        for ci, camera in enumerate(cameras):  # loop over cameras (few), vectorised inside
            sel = obs_camera == ci
            xy_mm[sel] = camera.pixel_to_focal_plane(obs.col_row[kept][sel])
        sigma_px = np.where(np.isfinite(obs.sigma_px[kept]), obs.sigma_px[kept], block.default_image_sigma_px)
        self.sigma_mm = (sigma_px * pixel_size)[:, None] * np.ones((1, 2))

        # Additional parameters: which set each camera uses.
        self.ap_models = ap_models = [block.cameras[c].additional_parameter_model() for c in camera_ids]
        distinct = []
        for model in ap_models:
            if model is not None and all(model.key != m.key for m in distinct):
                distinct.append(model)
        self.distinct = distinct
        self.ap_size = ap_size = max([m.n_parameters for m in distinct], default=0)
        self.geometries = geometries = [block.cameras[c].focal_plane_geometry for c in camera_ids]
        self.ap_internal = np.zeros((len(cameras), max(ap_size, 1)))
        self.ap_free = np.zeros((len(cameras), max(ap_size, 1)), dtype=bool)
        self.ap_prior = np.full((len(cameras), max(ap_size, 1)), np.inf)
        for ci, (model, geometry) in enumerate(zip(ap_models, geometries)):
            if model is None:
                continue
            values, sigma = block.cameras[camera_ids[ci]].additional_parameters()
            factor = model.conventional_factor(geometry)
            n = model.n_parameters
            self.ap_internal[ci, :n] = values / factor
            free, prior = sigma_parts(sigma)
            self.ap_free[ci, :n] = free
            self.ap_prior[ci, :n] = prior / factor
        self.xy_mm, self.known = _known_corrections(block, camera_ids, cameras, obs_camera, obs_image, xy_mm)
        # The approximate points are intersected from coordinates corrected with the given values.
        self.xy_for_intersection = self.xy_mm.copy()
        for ci, (model, geometry) in enumerate(zip(ap_models, geometries)):
            sel = obs_camera == ci
            if model is not None and np.any(sel) and np.any(self.ap_internal[ci]):
                self.xy_for_intersection[sel] += model.correction(
                    self.xy_mm[sel], [cameras[ci].focal_length_mm, *cameras[ci].principal_point_mm],
                    self.ap_internal[ci, : model.n_parameters], geometry)

        # Interior orientation (f, x0, y0) per camera.
        interior_sigma = np.array([block.cameras[c].interior_sigma_mm for c in camera_ids], dtype=float).reshape(-1, 3)
        interior_free, self.interior_prior = sigma_parts(interior_sigma)
        self.interior = np.array([[c.focal_length_mm, *c.principal_point_mm] for c in cameras]).reshape(-1, 3)
        problem.add_parameter_set(ParameterSet("interior", Euclidean(3), self.interior, interior_free, ids=camera_ids))
        # Exterior orientation.
        position_free, position_prior = sigma_parts(images.position_sigma)
        attitude_sigma = np.asarray(images.opk_sigma_rad, dtype=float)
        attitude_fixed = np.all(attitude_sigma == 0, axis=1)
        attitude_prior = np.where(attitude_sigma > 0, attitude_sigma, np.inf)
        attitude_prior = np.where((attitude_sigma == 0) & ~attitude_fixed[:, None], NEAR_FIXED_ANGLE_RAD, attitude_prior)
        eo_free = np.hstack([position_free, np.repeat(~attitude_fixed[:, None], 3, axis=1)])
        self.eo_values = PositionRotation.from_opk(images.position, images.opk_rad)
        self.eo_prior = np.hstack([position_prior, attitude_prior])
        if self.gnss is not None:
            self._gnss_imu_sets(problem, images, position_free, attitude_fixed)
            eo_free = np.ones_like(eo_free)  # the observations are of the antenna and the IMU
        problem.add_parameter_set(ParameterSet("eo", PositionRotation(), self.eo_values, eo_free, ids=list(images.ids)))

    def _gnss_imu_sets(self, problem, images, position_free, attitude_fixed):
        """The lever arm and boresight of every camera and the GNSS shift and drift of every strip
        (:mod:`frame.gnss_imu`), and the approximate EO from the observations with their a priori values."""
        gnss = self.gnss
        if not (np.all(position_free) and not np.any(attitude_fixed)):
            raise InputError("images.csv: with [gnss_imu] (lever arm, boresight or strip corrections) the positions and "
                             "angles of images.csv are GNSS/IMU observations of the antenna and the IMU: give their "
                             "sigmas (or leave them empty), not 0 (a fixed exterior orientation)")
        centre, rotation = perspective_centre_start(gnss, images.position, images.opk_rad)
        self.eo_values = PositionRotation.from_opk(centre, np.stack(opk_from_rotation(rotation), axis=1))
        n_cameras = len(self.cameras)
        self.gnss_priors = []
        for name, values, sigma in ((LEVER_ARM_SET, gnss.lever_arm_m, gnss.lever_arm_sigma_m),
                                    (BORESIGHT_SET, gnss.boresight_rad, gnss.boresight_sigma_rad)):
            free, prior = sigma_parts(np.tile(sigma, (n_cameras, 1)))
            problem.add_parameter_set(ParameterSet(name, Euclidean(3), np.tile(values, (n_cameras, 1)), free,
                                                   ids=self.camera_ids))
            self.gnss_priors.append((name, np.tile(values, (n_cameras, 1)), prior, self.camera_ids))
        if gnss.strip_correction == "none":
            self.strip_ids = ["all"]
            self.image_strip = np.zeros(len(images), dtype=np.int64)
            self.image_dt = np.zeros(len(images))
        else:
            if images.strip_ids is None:
                raise InputError(f"images.csv: strip_correction = {gnss.strip_correction!r} needs the column 'strip' "
                                 "(the flight line of each image)")
            self.strip_ids, self.image_strip = np.unique(np.asarray(images.strip_ids, dtype=str), return_inverse=True)
            self.image_dt = np.zeros(len(images))
            if gnss.strip_correction == "shift_drift":
                if images.time_s is None or not np.all(np.isfinite(images.time_s)):
                    raise InputError("images.csv: strip_correction = 'shift_drift' needs the column 'time' (the exposure "
                                     "time of each image, s) in every row")
                t = np.asarray(images.time_s, dtype=float)
                mean = np.bincount(self.image_strip, weights=t) / np.bincount(self.image_strip)
                self.image_dt = t - mean[self.image_strip]
        free, prior = sigma_parts(np.tile(gnss.strip_sigma(), (len(self.strip_ids), 1)))
        problem.add_parameter_set(ParameterSet(STRIP_SET, Euclidean(6), np.zeros((len(self.strip_ids), 6)), free,
                                               ids=list(self.strip_ids)))
        self.gnss_priors.append((STRIP_SET, np.zeros((len(self.strip_ids), 6)), prior, list(self.strip_ids)))

    def intersection_rays(self):
        return IntersectionRays(
            self.xy_for_intersection, self.eo_values[:, 0:3], self.eo_values[:, 3:12].reshape(-1, 3, 3),
            np.array([c.focal_length_mm for c in self.cameras])[self.image_camera],
            np.array([c.principal_point_mm for c in self.cameras]).reshape(-1, 2)[self.image_camera],
            self.sigma_mm[:, 0], self.obs_image)

    def add_observations(self, problem, points, point_index):
        self.obs_point = point_index
        images = self.block.images
        # P1: image coordinates.
        if self.distinct:
            problem.add_parameter_set(ParameterSet("self_calibration", Euclidean(self.ap_size), self.ap_internal,
                                                   self.ap_free, ids=self.camera_ids))
            selector = np.zeros((len(self.cameras), len(self.distinct)))
            for ci, model in enumerate(self.ap_models):
                if model is not None:
                    selector[ci, [m.key for m in self.distinct].index(model.key)] = 1.0
            format_data = np.array([g.as_array() for g in self.geometries])
            kind = frame_collinearity_ap_kind(self.distinct, self.ap_size)
            sets = ["eo", "interior", "self_calibration", "points"]
            indices = [self.obs_image, self.obs_camera, self.obs_camera, point_index]
            data = ap_data(self.distinct).pack(len(point_index), xy=self.xy_mm, geometry=format_data[self.obs_camera],
                                               selector=selector[self.obs_camera])
        else:
            kind = frame_collinearity_kind()
            sets = ["eo", "interior", "points"]
            indices = [self.obs_image, self.obs_camera, point_index]
            data = COLLINEARITY_DATA.pack(len(point_index), xy=self.xy_mm)
        problem.add_residual_group(ResidualGroup(
            "image_points", kind, sets, indices, data, self.sigma_mm,
            labels={"point": points.ids[point_index], "image": np.asarray(images.ids, dtype=str)[self.obs_image]},
            robust=True, observation_groups=[
                ObservationGroup(f"image points, camera {c}", np.flatnonzero(self.obs_camera == ci))
                for ci, c in enumerate(self.camera_ids) if np.any(self.obs_camera == ci)]))
        # P2: GNSS/IMU exterior orientation observations.
        observed_eo = np.flatnonzero(np.any(np.isfinite(self.eo_prior), axis=1))
        if len(observed_eo):
            covariance = self.eo_covariance(observed_eo)
            position = np.asarray(images.position, dtype=float)[observed_eo]
            opk = np.asarray(images.opk_rad, dtype=float)[observed_eo]
            if self.gnss is None:
                kind, sets, indices = pose_prior_kind(), ["eo"], [observed_eo]
                data = POSE_PRIOR_DATA.pack(len(observed_eo), position=position, opk=opk)
            else:
                camera = self.image_camera[observed_eo]
                kind, sets = gnss_imu_kind(), ["eo", LEVER_ARM_SET, BORESIGHT_SET, STRIP_SET]
                indices = [observed_eo, camera, camera, self.image_strip[observed_eo]]
                data = GNSS_IMU_DATA.pack(len(observed_eo), position=position, opk=opk, dt=self.image_dt[observed_eo])
            problem.add_residual_group(ResidualGroup(
                "eo_observations", kind, sets, indices, data,
                self.eo_prior[observed_eo] if covariance is None else None, covariance=covariance,
                labels={"image": np.asarray(images.ids, dtype=str)[observed_eo]},
                observation_groups=[ObservationGroup("GNSS positions", components=(0, 1, 2)),
                                    ObservationGroup("IMU attitudes", components=(3, 4, 5))]))

    def eo_covariance(self, rows):
        """6 x 6 covariance blocks of the GNSS/IMU observations of images ``rows``, or None.

        The position block is the given 3 x 3 covariance of correlated GNSS positions
        (``ImageTable.position_covariance``, :func:`frame.components.prior_covariance`), the
        attitude block diagonal; None when no position is correlated (the sigmas say everything).
        """
        given = self.block.images.position_covariance
        position = prior_covariance(self.eo_prior[rows, :3], None if given is None else np.asarray(given)[rows],
                                    np.asarray(self.block.images.ids, dtype=str)[rows], "image")
        if position is None:
            return None
        covariance = np.zeros((len(rows), 6, 6))
        covariance[:, :3, :3] = position
        covariance[:, np.arange(3, 6), np.arange(3, 6)] = self.eo_prior[rows, 3:] ** 2
        return covariance

    def add_constraints(self, problem):
        camera_ids = self.camera_ids
        # Weighted lever arms, boresights and strip corrections as observations.
        for name, values, prior, ids in (self.gnss_priors if self.gnss is not None else []):
            rows = np.flatnonzero(np.any(np.isfinite(prior), axis=1))
            if len(rows):
                problem.add_residual_group(ResidualGroup(
                    f"{name}_observations", euclidean_prior_kind(values.shape[1]), [name], [rows], values[rows],
                    prior[rows], labels={"block": [ids[i] for i in rows]}))
        # Interior orientation as observations (second algorithm).
        observed_cameras = np.flatnonzero(np.any(np.isfinite(self.interior_prior), axis=1))
        if len(observed_cameras):
            problem.add_residual_group(ResidualGroup(
                "interior_observations", euclidean_prior_kind(3), ["interior"], [observed_cameras],
                self.interior[observed_cameras], self.interior_prior[observed_cameras],
                labels={"camera": [camera_ids[i] for i in observed_cameras]},
                observation_groups=[ObservationGroup("interior orientation observations")]))
        # Additional parameters as observations.
        observed_ap = (np.flatnonzero(np.any(np.isfinite(self.ap_prior), axis=1)) if self.distinct
                       else np.zeros(0, dtype=int))
        if len(observed_ap):
            problem.add_residual_group(ResidualGroup(
                "self_calibration_observations", euclidean_prior_kind(self.ap_size), ["self_calibration"],
                [observed_ap], self.ap_internal[observed_ap], self.ap_prior[observed_ap, :self.ap_size],
                labels={"camera": [camera_ids[i] for i in observed_ap]},
                observation_groups=[ObservationGroup("self-calibration observations")]))


    def results(self, problem, structure, q, sigma0, linearization, statistics=None):
        """With GNSS/IMU observations as recorded: the estimated lever arms and boresights (per camera)
        and strip shifts and drifts (per strip), with posterior sigmas (0 where fixed, nan without
        covariances; from the block's ``statistics``); None otherwise (the EO and interior results
        say everything)."""
        if self.gnss is None:
            return None
        out = {}
        for name in (LEVER_ARM_SET, BORESIGHT_SET, STRIP_SET):
            pset = problem.parameter_sets[name]
            sigma = np.full(pset.values.shape, np.nan)
            if q is not None and statistics is not None and statistics.cofactor_blocks is not None:
                sigma = statistics.sigmas(name)
            out[name] = {"ids": list(pset.ids), "values": pset.values.copy(), "sigma": np.where(pset.free, sigma, 0.0),
                         "free": pset.free.copy()}
        out["strip_correction"] = self.gnss.strip_correction
        return out

    def datum_anchors(self, problem):
        if self.gnss is not None and self.gnss.frees_strip_shifts:
            # every strip's GNSS positions move together by a free shift: they place no datum
            return DatumAnchors(np.zeros((0, 2)), np.zeros((0, 2)), 0, "images with GNSS positions")
        return DatumAnchors.of_set(problem, "eo", "eo_observations", "images with GNSS positions")

    def check_datum(self, problem, control, own, others):
        """The datum of frame images: 7 parameters of a similarity.

        Anchors are control points whose X and Y (planimetric anchors) or Z (height anchors) are
        observed or fixed, and perspective centres whose GNSS position is (of these images and of
        the block's other images).  The datum needs at least two planimetric anchors
        (translation, rotation about Z and scale) and three height anchors not on one line (Z
        translation and the two tilts).
        """
        every = [control, own] + list(others)
        plan = np.vstack([a.plan for a in every])
        height = np.vstack([a.height for a in every])
        problems = []
        if len(plan) < 2 or np.ptp(plan, axis=0).max() <= 0:
            problems.append(f"at least 2 distinct planimetric anchors (found {len(plan)})")
        spread = 0.0
        if len(height) >= 3:
            centred = height - height.mean(axis=0)
            singular = np.linalg.svd(centred, compute_uv=False)
            spread = singular[-1] / max(singular[0], 1e-300)
        if len(height) < 3 or spread < 1e-3:
            problems.append(f"at least 3 height anchors not on one line (found {len(height)})")
        if problems:
            extra = "".join(f", {len(a.plan)} {a.source} (X,Y), {len(a.height)} with Z" for a in others)
            raise NotSolvableError(
                "the datum of the block is not fixed: it needs "
                + " and ".join(problems)
                + f"; the block has {len(control.plan)} control points with observed X,Y, {len(control.height)} with "
                f"observed Z, and {len(own.plan)} images with GNSS positions (X,Y), {len(own.height)} with Z{extra}. "
                "Add control points (role = control with sigmas) or GNSS/IMU observations of the exterior orientation "
                "(sigma columns in images.csv)."
            )


def build_bundle(block: FrameBlock, extra_components=()) -> FrameBundle:
    """Parameter sets and residual groups of a frame block (approximate values included).

    ``extra_components``: further image components of the block (satellite images beside the
    frame images, :mod:`pushbroom.satellite.adjustment`); a block of those alone has no frame images.
    """
    frame = FrameImages(block) if len(block.images) else None
    components = ([frame] if frame is not None else []) + list(extra_components)
    assembly = assemble(block.ground_points, components)
    points = assembly.points
    empty = np.zeros(0, dtype=np.int64)
    return FrameBundle(
        block=block,
        problem=assembly.problem,
        camera_ids=frame.camera_ids if frame else [],
        cameras=frame.cameras if frame else [],
        point_ids=points.ids,
        point_role=points.role,
        observation_image=frame.obs_image if frame else empty,
        observation_point=frame.obs_point if frame else empty,
        kept_observations=frame.kept if frame else empty,
        ignored_points=points.ignored,
        control_index=points.control_index,
        check_index=points.check_index,
        ap_models=frame.ap_models if frame else [],
        known_corrections=frame.known if frame else {},
        assembly=assembly,
    )


def _known_corrections(block, camera_ids, cameras, obs_camera, obs_image, xy_mm):
    """Measured coordinates plus the known corrections (earth curvature, refraction).

    Applied only when the block's computation frame is a map projection; H is the approximate
    perspective-centre height of the image, the ground height that of the block's ground points
    (their mean; 0 without any).  Returns (corrected xy, {camera: [names applied]}).
    """
    applied = {}
    if block.object_space not in ("cartesian", "map_projection"):
        raise InputError(
            f"FrameBlock.object_space: expected 'cartesian' or 'map_projection', found {block.object_space!r}")
    if block.object_space != "map_projection":
        return xy_mm, applied
    gp = block.ground_points
    ground = float(np.mean(gp.xyz[:, 2])) if len(gp) else 0.0
    out = xy_mm.copy()
    heights = np.asarray(block.images.position, dtype=float)[:, 2][obs_image]
    for ci, camera in enumerate(cameras):
        spec = block.cameras[camera_ids[ci]]
        sel = obs_camera == ci
        names = []
        if spec.earth_curvature:
            out[sel] += earth_curvature_correction(
                xy_mm[sel], camera.principal_point, camera.focal_length_mm, heights[sel] - ground)
            names.append("earth_curvature")
        if spec.refraction:
            out[sel] += refraction_correction(
                xy_mm[sel], camera.principal_point, camera.focal_length_mm, heights[sel], ground)
            names.append("refraction")
        if names:
            applied[camera_ids[ci]] = names
    return out, applied


def check_datum(bundle) -> None:
    """Refuse a block whose observations cannot fix its datum (:func:`frame.components.check_block_datum`)."""
    check_block_datum(bundle.assembly)


@dataclass
class BundleResult:
    """Everything an adjustment produced, in the block's ids and units."""

    bundle: FrameBundle
    summary: object
    converged: bool
    iterations: int
    seconds: float
    sigma0: float
    redundancy: int
    eo_position: np.ndarray
    eo_opk_rad: np.ndarray
    eo_sigma: np.ndarray  # (n, 6): m, m, m, rad, rad, rad (nan without covariance)
    interior: np.ndarray
    interior_sigma: np.ndarray
    points_xyz: np.ndarray
    points_sigma: np.ndarray
    residuals_px: np.ndarray  # (n_kept, 2) v_col, v_row = adjusted - measured
    observation_active: np.ndarray
    w: np.ndarray | None
    redundancy_numbers: np.ndarray | None
    blunders: list
    control: dict | None
    check: dict | None
    image_residuals: dict
    robust_weights: np.ndarray | None
    snooping: bool = False
    #: Per camera with an additional-parameter set: the analysis of
    #: :func:`frame.self_calibration.analysis.self_calibration_analysis` (values, sigmas, t).
    self_calibration: list = field(default_factory=list)
    #: Points data snooping took out (dicts ``point``, ``reason``); their rows of ``points_xyz``
    #: and ``points_sigma`` are nan.
    dropped_points: list = field(default_factory=list)
    #: Results of the block's other image components by name (``"satellite"``:
    #: :class:`pushbroom.satellite.adjustment.SatelliteResult`).
    components: dict = field(default_factory=dict)
    #: The core's statistics of the adjustment (:class:`frame.adjustment.statistics.AdjustmentStatistics`):
    #: sigma0, observation groups and their variance components, per observation r, w, MDB and
    #: its effects, the cofactor blocks of every parameter set.
    statistics: AdjustmentStatistics = None


def opk_covariance(rotations: np.ndarray, tangent_cov: np.ndarray) -> np.ndarray:
    """Propagate the rotation-vector covariance (n, 3, 3) to omega, phi, kappa.

    J = d opk(exp([d]x) M) / d d at d = 0, by central differences (step 1e-7 rad), all images
    at once; cov_opk = J cov_d J^T.
    """
    h = 1e-7
    n = len(rotations)
    jac = np.empty((n, 3, 3))
    for k in range(3):
        step = np.zeros((n, 3))
        step[:, k] = h
        plus = np.stack(opk_from_rotation(rotation_from_rotvec(step) @ rotations), axis=1)
        minus = np.stack(opk_from_rotation(rotation_from_rotvec(-step) @ rotations), axis=1)
        diff = np.arctan2(np.sin(plus - minus), np.cos(plus - minus))
        jac[:, :, k] = diff / (2 * h)
    return jac @ tangent_cov @ jac.transpose(0, 2, 1)


def undetermined_points(problem: Problem, image_groups: list, candidates) -> np.ndarray:
    """Those of ``candidates`` (point indices) that fewer than two active rays and no full control determine.

    Rays are the active observations of the image-observation groups ``image_groups`` that read
    the point; a point is fully controlled when each of its X, Y and Z is fixed or observed by an
    active row of a group that reads the points alone (the control coordinates).  This is the
    rule by which :func:`frame.components.assemble` ignores points of the input.
    """
    candidates = np.unique(np.asarray(candidates, dtype=np.int64))
    points = problem.parameter_sets["points"]
    rays = np.zeros(len(points), dtype=np.int64)
    for g in image_groups:
        group = problem.residual_groups[g]
        index = group.indices[group.parameter_sets.index("points")]
        rays += np.bincount(index[group.active], minlength=len(points))
    known = ~points.free
    for group in problem.residual_groups:
        if group.parameter_sets == ["points"]:
            rows = np.flatnonzero(group.active)
            np.logical_or.at(known, group.indices[0][rows], np.isfinite(group.sigma[rows]))
    controlled = np.all(known, axis=1)
    return candidates[(rays[candidates] < 2) & ~controlled[candidates]]


def drop_points(problem: Problem, points) -> None:
    """Take ``points`` (indices) out of the adjustment: every observation that reads them is switched
    off and their coordinates are held (no longer unknowns).  The normal-equation structure must
    be built anew afterwards (it copies the free masks)."""
    points = np.asarray(points, dtype=np.int64)
    for group in problem.residual_groups:
        if "points" in group.parameter_sets:
            group.active[np.isin(group.indices[group.parameter_sets.index("points")], points)] = False
    problem.parameter_sets["points"].free[points] = False


def data_snooping(problem: Problem, structure: NormalEquationStructure, summary, options: BundleOptions,
                  group_indices: list):
    """Baarda data snooping over the image-observation groups ``group_indices`` of a solved problem.

    Repeatedly: cofactors at the solution, redundancy numbers and w = v / (sigma sqrt(r)) of every
    active observation of those groups; the one with the largest |w| above
    ``options.snooping_critical`` is switched off (``group.active``) and the problem re-solved,
    at most ``options.snooping_max_removed`` times.  Groups must carry ``labels`` with ``point``
    and ``image``.  A point left with fewer than two rays and without full control
    (:func:`undetermined_points`) is dropped (:func:`drop_points`) instead of making the block
    singular: the adjustment goes on without it, and it is returned with the reason.

    Returns
    -------
    (structure, summary, blunders, dropped)
        The structure of the normal equations (built anew when points were dropped), the last
        solver summary, the removed observations as dicts ``point, image, w``, and the dropped
        points as dicts ``index`` (in the points set), ``point``, ``reason``.
    """
    quiet = SolverOptions(**{**options.solver.__dict__, "check_rank": False})
    blunders, dropped = [], []
    while len(blunders) < options.snooping_max_removed:
        lin = Linearization(structure, summary.weights)
        q = cofactors(structure, lin, options.solver.linear_solver)
        worst_value, worst = 0.0, None
        for g in group_indices:
            group = problem.residual_groups[g]
            w = observation_tests(structure, lin, q, g, effects=False).w
            magnitude = np.where(group.active, np.nanmax(np.abs(np.nan_to_num(w, nan=0.0)), axis=1), 0.0)
            if len(magnitude) and magnitude.max() > worst_value:
                worst_value, worst = float(magnitude.max()), (g, int(np.argmax(magnitude)))
        if worst is None or worst_value <= options.snooping_critical:
            break
        group = problem.residual_groups[worst[0]]
        group.active[worst[1]] = False
        blunder = {"point": str(group.labels["point"][worst[1]]), "image": str(group.labels["image"][worst[1]]),
                   "w": worst_value}
        blunders.append(blunder)
        point = group.indices[group.parameter_sets.index("points")][worst[1]]
        lost = undetermined_points(problem, group_indices, [point])
        if len(lost):
            drop_points(problem, lost)
            structure = NormalEquationStructure(problem)
            dropped += [{"index": int(i), "point": blunder["point"],
                         "reason": f"data snooping removed its observation in image {blunder['image']} "
                                   f"(w = {worst_value:.2f}): fewer than two rays and no control coordinates "
                                   "for X, Y and Z were left"} for i in lost]
        summary = solve(problem, quiet, structure)
    return structure, summary, blunders, dropped


def solve_and_snoop(problem: Problem, options: BundleOptions, image_groups: list):
    """Solve a block's problem, run data snooping over ``image_groups`` if asked, and get sigma0.

    The redundancy is checked first (a negative one is refused), then the problem is solved by
    Levenberg-Marquardt over its reduced normal equations; with ``options.snooping`` the worst
    w-test observation is removed and the block re-solved until none exceeds the critical value
    (points that lose their last rays are dropped, :func:`data_snooping`).

    Returns
    -------
    (structure, summary, blunders, redundancy, linearization, sigma0, dropped)
        sigma0 = sqrt(v^T P v / r), with the final robust weights if any; nan when r = 0.
        ``dropped``: the points data snooping took out, as :func:`data_snooping` returns them.
    """
    redundancy = redundancy_of(problem)
    if redundancy < 0:
        raise NotSolvableError(f"too few observations: the redundancy would be {redundancy}")
    structure = NormalEquationStructure(problem)
    summary = solve(problem, options.solver, structure)
    blunders, dropped = [], []
    if options.snooping:
        structure, summary, blunders, dropped = data_snooping(problem, structure, summary, options, image_groups)
        redundancy = redundancy_of(problem)
    lin = Linearization(structure, summary.weights)
    return structure, summary, blunders, redundancy, lin, sigma0_of(2.0 * lin.cost(), redundancy), dropped


def solve_components(problem: Problem, options: BundleOptions, image_groups: list, components: list):
    """:func:`solve_and_snoop`, then once more where a component's data changed at the solution.

    Some data are evaluated at approximate values (the along-track sigmas of line images, the
    refraction displacements of satellite images): each component re-evaluates them at the
    adjusted values (:meth:`frame.components.ImageComponent.refresh`), and where any changed the
    block is solved again from there, so that the result does not depend on the start.  The
    returned summary covers both solutions; blunders and dropped points are those of both.
    """
    structure, summary, blunders, redundancy, lin, sigma0, dropped = solve_and_snoop(problem, options, image_groups)
    changed = [c.refresh(problem) for c in components]  # every component refreshes, not only the first
    if not any(changed):
        return structure, summary, blunders, redundancy, lin, sigma0, dropped
    first = summary
    structure, summary, more, redundancy, lin, sigma0, more_dropped = solve_and_snoop(problem, options, image_groups)
    return structure, merged_summary(first, summary), blunders + more, redundancy, lin, sigma0, dropped + more_dropped


def merged_summary(first, then):
    """One summary of two successive solutions: iterations, costs and seconds of both, the end of ``then``."""
    return replace(
        then, iterations=first.iterations + then.iterations, initial_cost=first.initial_cost,
        cost_history=list(first.cost_history) + list(then.cost_history),
        seconds={k: first.seconds.get(k, 0.0) + v for k, v in then.seconds.items()})


@dataclass
class BlockSolution:
    """A solved block: what :func:`solve_block` found, for the models to turn into their results.

    ``q`` the cofactors (None without covariances), ``statistics`` the core's
    :class:`~frame.adjustment.statistics.AdjustmentStatistics`, ``blunders`` and ``dropped`` as
    :func:`data_snooping` returns them.
    """

    structure: NormalEquationStructure
    summary: object
    blunders: list
    lin: Linearization
    q: object
    statistics: AdjustmentStatistics
    dropped: list

    @property
    def redundancy(self) -> int:
        return self.statistics.redundancy

    @property
    def sigma0(self) -> float:
        return self.statistics.sigma0

    @property
    def covariance_sigma0(self) -> float:
        """The sigma0 the cofactors are scaled by (a posteriori; the a priori 1 when r = 0)."""
        return float(np.sqrt(self.statistics.covariance_scale))


def solve_block(problem: Problem, options: BundleOptions, image_groups: list, components: list,
                covariance: bool | None = None) -> BlockSolution:
    """Solve a block (:func:`solve_components`), then its cofactors and statistics, with variance components if asked.

    ``covariance`` overrides ``options.covariance``.  With ``options.variance_components`` the
    variances of every observation group are estimated (Foerstner's iteration, each step a
    solution with :func:`solve_components` at the new weights); the returned solution is the
    last one, whose statistics carry the estimate.
    """
    want = options.covariance if covariance is None else covariance
    state = {}

    def adjust(first: bool):
        if first and state:  # the solution already made
            return problem, state["stats"], state["solved"]
        solved = solve_components(problem, options, image_groups, components)
        if state:  # a further solution at new weights: the summary and the removals of all of them
            before = state["solved"]
            solved = (solved[0], merged_summary(before[1], solved[1]), before[2] + solved[2], *solved[3:6],
                      before[6] + solved[6])
        structure, summary, _, _, lin, _, _ = solved
        q = cofactors(structure, lin, options.solver.linear_solver) if (want or options.variance_components) else None
        stats = adjustment_statistics(structure, lin, q, weights=summary.weights)
        state.update(solved=solved, q=q, stats=stats)
        return problem, stats, solved

    _, stats, solved = adjust(False)
    if options.variance_components:
        _, stats, solved = estimate_variance_components(adjust)
    structure, summary, blunders, _, lin, _, dropped = solved
    q = state["q"] if want else None
    if not want:
        stats.tests = stats.cofactor_blocks = None
    return BlockSolution(structure, summary, blunders, lin, q, stats, dropped)


def adjust_block(block: FrameBlock, options: BundleOptions | None = None, bundle: FrameBundle | None = None) -> BundleResult:
    """Adjust a frame block: build, check the datum, solve, snoop, and compute the statistics.

    A block with satellite images (``block.satellite``) is built with their component
    (``build_bundle(block, [SatelliteImagesComponent(...)])``, which
    :func:`pushbroom.block_adjustment.adjust_project_block` does) and passed as ``bundle``.

    Raises
    ------
    NotSolvableError
        Datum defect, points that cannot be determined, singular normal equations.
    """
    options = options or BundleOptions.from_settings(block.settings)
    started = time.perf_counter()
    if bundle is None:
        if getattr(block, "satellite", None) is not None:
            raise InputError("adjust_block: this block has satellite images; build its bundle with their component "
                             "(pushbroom.block_adjustment.adjust_project_block does) and pass it as bundle")
        bundle = build_bundle(block)
    problem = bundle.problem
    components = bundle.assembly.components
    has_frame = "eo" in problem.parameter_sets
    check_block_datum(bundle.assembly)
    image_groups = bundle.assembly.image_group_indices()
    solution = solve_block(problem, options, image_groups, components)
    structure, summary, blunders, lin, q, stats = (solution.structure, solution.summary, solution.blunders,
                                                   solution.lin, solution.q, solution.statistics)
    sigma0, redundancy, dropped, s0 = solution.sigma0, solution.redundancy, solution.dropped, solution.covariance_sigma0

    pts = problem.parameter_sets["points"]
    points_sigma = stats.sigmas("points") if q is not None else np.full((len(pts), 3), np.nan)
    # Zero sigmas of fixed coordinates are exact; dropped points are not determined at all.
    points_sigma = np.where(pts.free, points_sigma, 0.0)
    points_xyz = pts.values.copy()
    lost = np.array([d["index"] for d in dropped], dtype=np.int64)
    points_sigma[lost] = np.nan
    points_xyz[lost] = np.nan

    frame = _frame_results(bundle, stats, lin) if has_frame else _no_frame_results()
    extra = {c.name: c.results(problem, structure, q, sigma0, lin, stats) for c in components}
    extra = {name: value for name, value in extra.items() if value is not None}
    every_residual = ([frame["residuals_px"][frame["active"]]] if has_frame else []) + [
        r.residuals_px[r.active] for r in extra.values() if hasattr(r, "residuals_px")]
    v = np.vstack(every_residual) if every_residual else np.zeros((0, 2))
    image_residuals = {"rmse_px": float(np.sqrt(np.mean(v**2))) if len(v) else 0.0,
                       "max_px": float(np.max(np.abs(v))) if len(v) else 0.0}
    gp = block.ground_points
    gp_index = {str(p): k for k, p in enumerate(gp.ids)}

    def table(indices):
        indices = np.setdiff1d(indices, lost)
        if len(indices) == 0:
            return None
        reference = gp.xyz[[gp_index[str(p)] for p in bundle.point_ids[indices]]]
        out = difference_table(pts.values[indices], reference)
        return {"rmse": out["rmse"], "max_abs": out["max_abs"]}

    self_calibration = _analyse_self_calibration(bundle, structure, q, s0, redundancy) if has_frame else []
    return BundleResult(
        bundle=bundle,
        summary=summary,
        converged=summary.converged,
        iterations=summary.iterations,
        seconds=time.perf_counter() - started,
        sigma0=sigma0,
        redundancy=int(redundancy),
        eo_position=frame["position"],
        eo_opk_rad=frame["opk"],
        eo_sigma=frame["eo_sigma"],
        interior=frame["interior"],
        interior_sigma=frame["interior_sigma"],
        points_xyz=points_xyz,
        points_sigma=points_sigma,
        residuals_px=frame["residuals_px"],
        observation_active=frame["active"],
        w=frame["w"],
        redundancy_numbers=frame["r"],
        blunders=blunders,
        control=table(bundle.control_index),
        check=table(bundle.check_index),
        image_residuals=image_residuals,
        robust_weights=frame["weights"](summary),
        snooping=options.snooping,
        self_calibration=self_calibration,
        dropped_points=[{"point": d["point"], "reason": d["reason"]} for d in dropped],
        components=extra,
        statistics=stats,
    )


def _frame_results(bundle: FrameBundle, stats: AdjustmentStatistics, lin) -> dict:
    """EO, interior orientation with sigmas and the image-point residuals (px), w and r of the frame images."""
    problem = bundle.problem
    group_index = [g.name for g in problem.residual_groups].index("image_points")
    image_group = problem.residual_groups[group_index]
    eo = problem.parameter_sets["eo"]
    interior = problem.parameter_sets["interior"]
    position, opk = PositionRotation.to_opk(eo.values)
    eo_sigma = np.full((len(eo), 6), np.nan)
    interior_sigma = np.full((len(interior), 3), np.nan)
    w = r = None
    if stats.cofactor_blocks is not None:
        tangent = stats.covariance("eo")
        eo_sigma[:, 0:3] = np.sqrt(np.maximum(np.einsum("nii->ni", tangent[:, 0:3, 0:3]), 0.0))
        opk_cov = opk_covariance(eo.values[:, 3:12].reshape(-1, 3, 3), tangent[:, 3:6, 3:6])
        eo_sigma[:, 3:6] = np.sqrt(np.maximum(np.einsum("nii->ni", opk_cov), 0.0))
        interior_sigma = stats.sigmas("interior")
        tests = stats.tests["image_points"]
        r, w = tests.redundancy, tests.w
    # Residuals in pixels: v = adjusted - measured; col follows x, row runs against y.
    raw_mm = lin.raw_residuals[group_index]
    pixel = np.array([c.pixel_size_mm for c in bundle.cameras])[image_group.indices[1]]

    def weights(summary):
        return summary.weights[group_index] if summary.weights is not None else None

    return {"position": position, "opk": opk, "eo_sigma": np.where(eo.free, eo_sigma, 0.0),
            "interior": interior.values.copy(), "interior_sigma": np.where(interior.free, interior_sigma, 0.0),
            "residuals_px": np.stack([raw_mm[:, 0] / pixel, -raw_mm[:, 1] / pixel], axis=1),
            "active": image_group.active.copy(), "w": w, "r": r, "weights": weights}


def _no_frame_results() -> dict:
    """The frame fields of a block without frame images: empty."""
    return {"position": np.zeros((0, 3)), "opk": np.zeros((0, 3)), "eo_sigma": np.zeros((0, 6)),
            "interior": np.zeros((0, 3)), "interior_sigma": np.zeros((0, 3)), "residuals_px": np.zeros((0, 2)),
            "active": np.zeros(0, dtype=bool), "w": None, "r": None, "weights": lambda summary: None}


_EO_LABELS = ("X_c", "Y_c", "Z_c", "rot_x", "rot_y", "rot_z")
_INTERIOR_LABELS = ("focal_length", "x0", "y0")


def _analyse_self_calibration(bundle: FrameBundle, structure, q, s0: float, redundancy: int) -> list:
    """Values, sigmas, t-values and flagged correlations of every camera's additional parameters.

    ``s0``: the sigma0 of the covariances (:attr:`BlockSolution.covariance_sigma0`).
    """
    problem = bundle.problem
    if "self_calibration" not in problem.parameter_sets:
        return []
    ap = problem.parameter_sets["self_calibration"]
    try:
        weighted_group = problem.group("self_calibration_observations")
    except KeyError:
        weighted_group = None
    out = []
    image_camera = np.array([bundle.camera_ids.index(c) for c in bundle.block.images.camera_ids])
    for ci, model in enumerate(bundle.ap_models):
        if model is None:
            continue
        n = model.n_parameters
        spec = bundle.block.cameras[bundle.camera_ids[ci]]
        factor = model.conventional_factor(spec.focal_plane_geometry)
        weighted = np.zeros(n, dtype=bool)
        if weighted_group is not None:
            rows = np.flatnonzero(weighted_group.indices[0] == ci)
            if len(rows):
                weighted = np.isfinite(weighted_group.sigma[rows[0], :n])
        status = ["fixed" if not ap.free[ci, i] else "weighted" if weighted[i] else "free" for i in range(n)]
        cov = None
        others = []
        if q is not None:
            rows_ap = structure.node_offsets(structure.set_index["self_calibration"], np.array([ci]))[0] + np.arange(n)
            cov = s0**2 * q.reduced_submatrix(rows_ap)
            images = np.flatnonzero(image_camera == ci)
            eo_rows = (structure.node_offsets(structure.set_index["eo"], images)[:, None] + np.arange(6)).ravel()
            eo_labels = [f"{bundle.block.images.ids[i]}.{lab}" for i in images for lab in _EO_LABELS]
            int_rows = structure.node_offsets(structure.set_index["interior"], np.array([ci]))[0] + np.arange(3)
            for labels, rows in ((eo_labels, eo_rows), (list(_INTERIOR_LABELS), int_rows)):
                others.append((labels, s0**2 * q.reduced_submatrix(rows_ap, rows),
                               s0**2 * q.reduced_entries(rows, rows)))
        out.append(self_calibration_analysis(
            bundle.camera_ids[ci], model, factor, ap.values[ci], status, cov, others, redundancy))
    return out
