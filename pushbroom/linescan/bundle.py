"""Block adjustment of pushbroom strips, alone or with frame images, through the shared core.

A :class:`.block.LinescanBlock` becomes one :class:`frame.adjustment.problem.Problem`:

- the trajectory model's parameter sets and observation groups (:mod:`.polynomial`,
  :mod:`.gnss_imu`, :mod:`.orientation_fixes`);
- ``points``: every control, check and tie point, eliminated by the Schur complement;
- ``linescan_image_points``: the per-scan-line collinearity (:mod:`.residuals`; the calibrated
  interior orientation (f, x0, y0) of the sensor is data) of every measured
  point of a line image; y sigma = sigma_px * pixel_size, x sigma = sigma_px * |dx/drow|, the
  image motion of one row at the observation (the row error moves the time, and the time moves
  the point along x), taken at the adjusted point: the adjustment re-solves once when the
  motion at the adjusted points changes a sigma, so the result does not depend on the start;
- ``control_points``: weighted observations of control coordinates;
- with a sensor that has ``self_calibration`` (:mod:`.calibration`): the sets ``line_calibration``
  (6 internal parameters per CCD line of every sensor, ids ``sensor/line``) and
  ``sensor_calibration`` (the focal-length correction df per sensor), the residual kind
  ``linescan_collinearity_cal`` for the image points, and the weighted parameters as the groups
  ``line_calibration_observations`` and ``sensor_calibration_observations``; their analysis
  (t-values, correlations, recommendation) is :func:`frame.self_calibration.analysis.self_calibration_analysis`;
- with frame images (``block.frame``): ``eo`` (PositionRotation), ``interior``, ``image_points`` (the
  frame collinearity kind) and ``eo_observations`` exactly as :mod:`frame.bundle` builds them.

Solving, data snooping (:func:`frame.bundle.data_snooping`), robust reweighting, covariances and
reliability are those of the core.  The adjusted trajectory is reported at the input sample times
with posterior sigmas propagated from the parameter cofactors,
Sigma_EO(t) = sigma0^2 J(t) Q J(t)^T, J(t) = d(X_c, omega, phi, kappa)(t) / d(parameters) by
forward differences.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from frame.adjustment.accuracy import difference_table
from frame.adjustment.manifolds import Euclidean, PositionRotation
from frame.adjustment.priors import euclidean_prior_kind
from frame.adjustment.problem import ObservationGroup, ParameterSet, Problem, ResidualGroup
from frame.adjustment.statistics import AdjustmentStatistics
from frame.bundle import BundleOptions, FrameImages, opk_covariance, solve_block
from frame.components import (DatumAnchors, ImageComponent, IntersectionRays, assemble, check_block_datum,
                              positions_of, sigma_parts)
from frame.errors import InputError, NotSolvableError
from frame.rotation import opk_from_rotation
from frame.self_calibration.analysis import self_calibration_analysis

from .calibration import N_LINE, LineCalibration, LinescanCalibrationSet, file_factor, internal_factor
from .gnss_imu import GnssImuTrajectory
from .orientation_fixes import OrientationFixesTrajectory
from .polynomial import PolynomialTrajectory
from .residuals import (calibrated_point_data, linescan_calibrated_collinearity_kind, linescan_collinearity_kind,
                        point_data)
from .sensor import image_datation

__all__ = ["make_trajectory_model", "LinescanBundle", "LinescanResult", "build_linescan_bundle",
           "adjust_linescan_block"]

LINE_GROUP = "linescan_image_points"
FRAME_GROUP = "image_points"
LINE_SET = "line_calibration"
SENSOR_SET = "sensor_calibration"


def make_trajectory_model(settings, strips, sensor_ids):
    """The trajectory model of a ``[trajectory]`` table (:class:`.block.TrajectorySettings`)."""
    if settings.model == "polynomial":
        return PolynomialTrajectory(strips, sensor_ids, settings.degree)
    if settings.model == "gnss_imu":
        return GnssImuTrajectory(strips, sensor_ids, settings.position_degree, settings.attitude_degree,
                                 settings.boresight)
    if settings.model == "orientation_fixes":
        return OrientationFixesTrajectory(
            strips, sensor_ids, settings.fix_interval, settings.interpolation_degree, settings.boresight,
            settings.fix_position_sigma, settings.fix_attitude_sigma_rad, settings.smoothness_position_sigma,
            settings.smoothness_attitude_sigma_rad)
    raise InputError(f"trajectory model: expected 'polynomial', 'gnss_imu' or 'orientation_fixes', found {settings.model!r}")


@dataclass
class LinescanBundle:
    """The problem of a block and the maps back to the block's ids."""

    block: object
    problem: Problem
    model: object
    sensor_ids: list
    point_ids: np.ndarray
    point_role: np.ndarray
    line_obs: dict  # arrays of the kept line observations: image, strip, point, time, rate_mm_per_row, kept
    frame_obs: dict | None
    ignored_points: list
    #: (sensor id, line id) of every block of ``line_calibration`` (empty without self-calibration).
    line_keys: list = field(default_factory=list)
    #: The components the problem was assembled from (:func:`frame.components.assemble`).
    assembly: object = None

    @property
    def control_index(self):
        return np.flatnonzero(self.point_role == "control")

    @property
    def check_index(self):
        return np.flatnonzero(self.point_role == "check")


def _line_observations(block):
    images = block.images
    obs = block.observations
    obs_image = positions_of(images.ids, obs.image_ids, "image observation of a pushbroom image")
    image_strip = positions_of([s.id for s in block.strips], images.strip_ids, "strip of a pushbroom image")
    xy = np.empty((len(obs), 2))
    t = np.empty(len(obs))
    pixel = np.empty(len(obs))
    line_period = np.empty(len(obs))
    for k in np.unique(obs_image):  # loop over images (few), vectorised inside
        sel = obs_image == k
        sensor = block.sensors[str(images.sensor_ids[k])]
        line = str(images.line_ids[k])
        xy[sel] = sensor.focal_plane(line, obs.col_row[sel, 0])
        datation = image_datation(sensor, images.timing(k))
        t[sel] = datation.time(obs.col_row[sel, 1])
        pixel[sel] = sensor.pixel_size_mm
        line_period[sel] = datation.period(obs.col_row[sel, 1])
    sigma_px = np.where(np.isfinite(obs.sigma_px), obs.sigma_px, block.default_image_sigma_px)
    return obs_image, image_strip[obs_image], xy, t, pixel, line_period, sigma_px


def _model_poses(model, strip_index, t):
    position = np.empty((len(t), 3))
    rotation = np.empty((len(t), 3, 3))
    for s in np.unique(strip_index):
        sel = strip_index == s
        position[sel], rotation[sel] = model.pose(int(s), t[sel])
    return position, rotation


def image_motion_rate(model, strip_index, time_s, half_period_s, focal_mm, xyz) -> np.ndarray:
    """Along-track image motion per row (mm) at line observations: x(t + T/2) - x(t - T/2).

    x = -f U / W with (U, V, W) = M(t) (X - X_c(t)) from the trajectory model's poses; the row
    sigma of an observation times |rate| is its along-track sigma in the focal plane.
    """
    rate = np.zeros(len(time_s))
    for sign in (1.0, -1.0):
        p_s, r_s = _model_poses(model, strip_index, time_s + sign * half_period_s)
        uvw = np.einsum("nij,nj->ni", r_s, xyz - p_s)
        rate += sign * (-focal_mm * uvw[:, 0] / uvw[:, 2])
    return rate


#: Relative change of an along-track sigma that makes the adjustment re-solve with the new weights.
WEIGHT_UPDATE_TOLERANCE = 1e-6


class LineImages(ImageComponent):
    """The line images of a pushbroom block as a component (:mod:`frame.components`).

    The trajectory model's parameter sets and groups (:meth:`add_to_problem` of the model), the
    calibration sets of sensors with ``self_calibration`` and the group ``linescan_image_points``
    (module docstring).
    """

    image_groups = [LINE_GROUP]
    name = "lines"

    def __init__(self, block):
        self.block = block
        self.sensor_ids = list(block.sensors)
        self.sensors = [block.sensors[s] for s in self.sensor_ids]
        sensor_of = {s: i for i, s in enumerate(self.sensor_ids)}
        self.model = make_trajectory_model(block.trajectory, block.strips, self.sensor_ids)
        (self.obs_image_all, self.obs_strip_all, self.xy_all, self.t_all, self.pixel_all, self.period_all,
         self.sigma_px_all) = _line_observations(block)
        self.obs_sensor_all = np.array([sensor_of[str(s)] for s in block.images.sensor_ids],
                                       dtype=np.int64)[self.obs_image_all]
        self.line_keys = []

    def observed_point_ids(self):
        return np.asarray(self.block.observations.point_ids, dtype=str)

    def add_parameter_sets(self, problem, keep):
        self.model.add_to_problem(problem)
        self.kept = kept = np.flatnonzero(keep)
        self.strip_k, self.t_k = self.obs_strip_all[kept], self.t_all[kept]
        # Initial poses of the line observations from the model's starting values.
        self.position, self.rotation = _model_poses(self.model, self.strip_k, self.t_k)
        sensor_k = self.obs_sensor_all[kept]
        self.focal = np.array([s.focal_length_mm for s in self.sensors])[sensor_k]
        self.principal = np.array([s.principal_point_mm for s in self.sensors])[sensor_k]
        self.sigma_y = self.sigma_px_all[kept] * self.pixel_all[kept]

    def intersection_rays(self):
        return IntersectionRays(self.xy_all[self.kept], self.position, self.rotation, self.focal, self.principal,
                                self.sigma_y)

    def add_observations(self, problem, points, point_index):
        block, sensors, model, kept = self.block, self.sensors, self.model, self.kept
        obs_image = self.obs_image_all[kept]
        sensor_k = self.obs_sensor_all[kept]
        sigma_px = self.sigma_px_all[kept]
        half_period = 0.5 * self.period_all[kept]
        xyz = problem.parameter_sets["points"].values[point_index]
        rate = image_motion_rate(model, self.strip_k, self.t_k, half_period, self.focal, xyz)
        sigma_x = sigma_px * np.abs(rate)
        manifolds, set_names, indices, pose_data = model.image_inputs(self.strip_k, self.t_k)
        interior_k = np.array([s.interior() for s in sensors])[sensor_k]
        if any(s.self_calibration for s in sensors):
            self.line_keys, obs_line = _add_calibration_sets(problem, block, self.sensor_ids)
            obs_line = obs_line[obs_image]
            line_of = [block.sensors[sid].lines[lid] for sid, lid in self.line_keys]
            x_line = np.array([line.x_mm for line in line_of])[obs_line]
            y_offset = np.array([line.y_offset_mm for line in line_of])[obs_line]
            half = np.array([s.half_length_mm for s in sensors])[sensor_k]
            eta = np.empty(len(kept))
            for k in np.unique(sensor_k):
                sel = sensor_k == k
                eta[sel] = sensors[k].detector_mm(block.observations.col_row[kept[sel], 0])
            kind = linescan_calibrated_collinearity_kind(model, manifolds)
            sets = [*set_names, LINE_SET, SENSOR_SET, "points"]
            indices = [*indices, obs_line, sensor_k, point_index]
            data = calibrated_point_data(model).pack(len(kept), pose=pose_data, interior=interior_k, x_line=x_line,
                                                     y_offset=y_offset, eta=eta, half=half)
        else:
            kind = linescan_collinearity_kind(model, manifolds)
            sets = [*set_names, "points"]
            indices = [*indices, point_index]
            data = point_data(model).pack(len(kept), pose=pose_data, interior=interior_k, observed=self.xy_all[kept])
        problem.add_residual_group(ResidualGroup(
            LINE_GROUP, kind, sets, indices, data, np.stack([sigma_x, self.sigma_y], axis=1),
            labels={"point": points.ids[point_index], "image": np.asarray(block.images.ids, dtype=str)[obs_image]},
            robust=True, observation_groups=[
                ObservationGroup(f"line image points, sensor {sid}", np.flatnonzero(sensor_k == k))
                for k, sid in enumerate(self.sensor_ids) if np.any(sensor_k == k)]))
        self.line_obs = {"image": obs_image, "strip": self.strip_k, "point": point_index, "time": self.t_k,
                         "rate_mm_per_row": rate, "pixel": self.pixel_all[kept], "kept": kept, "sigma_px": sigma_px,
                         "half_period": half_period, "focal": self.focal, "sigma_x": sigma_x}


    def refresh(self, problem):
        """The along-track sigmas again, with the image motion at the adjusted points (module docstring).

        They were converted to mm with the motion at the approximate points; where that changes
        a sigma by more than :data:`WEIGHT_UPDATE_TOLERANCE` (relative) the sigmas are rescaled by
        the change and True returned, so the block is solved again.  Rescaled, not replaced: a
        variance factor that variance component estimation applied stays.
        """
        obs = self.line_obs
        group = problem.group(LINE_GROUP)
        rate = image_motion_rate(self.model, obs["strip"], obs["time"], obs["half_period"], obs["focal"],
                                 problem.parameter_sets["points"].values[obs["point"]])
        sigma_x = obs["sigma_px"] * np.abs(rate)
        change = sigma_x / obs["sigma_x"]
        if np.max(np.abs(change - 1.0), initial=0.0) <= WEIGHT_UPDATE_TOLERANCE:
            return False
        group.sigma[:, 0] *= change
        obs["sigma_x"] = sigma_x
        obs["rate_mm_per_row"] = rate
        return True


    def frees_positions(self, problem) -> bool:
        """True when the trajectory model estimates a position correction per strip, so that the
        GNSS positions no longer anchor the block: ``gnss_imu`` with ``position_degree >= 0``,
        ``polynomial`` without weighted samples (orientation fixes are weighted: they anchor)."""
        model = self.model
        return (isinstance(model, GnssImuTrajectory) and model.position_degree >= 0) or (
            isinstance(model, PolynomialTrajectory) and not any(g.name == "trajectory_samples"
                                                                for g in problem.residual_groups))

    def datum_anchors(self, problem):
        if self.frees_positions(problem):
            return None
        positions = np.vstack([s.positions_m for s in self.block.strips])
        return DatumAnchors(positions[:, :2], positions[:, :2], len(positions), "GNSS trajectory samples")

    def check_datum(self, problem, control, own, others):
        """Strips whose model frees the GNSS positions need 3 control points with X, Y and Z,
        unless other images of the block (GNSS positions of frame images) anchor it: a defect the
        first, undamped iteration would find too, but not this clearly."""
        if own is not None or others or control.full >= 3:
            return
        raise NotSolvableError(
            f"the datum of the block is not fixed: the trajectory model {self.model.key[0]!r} estimates a position "
            f"correction per strip, so at least 3 control points with X, Y and Z are needed (found {control.full}); "
            "add control points or set position_degree = -1 in [trajectory] (direct georeferencing)")


def build_linescan_bundle(block, extra_components=()) -> LinescanBundle:
    """Parameter sets and residual groups of a pushbroom (and frame) block, with starting values.

    ``extra_components``: further image components (satellite images, :mod:`pushbroom.satellite.adjustment`).
    """
    lines = LineImages(block)
    frame = FrameImages(block.frame) if block.frame is not None and len(block.frame.images) else None
    components = [lines] + ([frame] if frame is not None else []) + list(extra_components)
    assembly = assemble(block.ground_points, components, failure_note="the GNSS/IMU trajectory")
    frame_obs = None
    if frame is not None:
        pixel = np.array([c.pixel_size_mm for c in frame.cameras])[frame.obs_camera]
        frame_obs = {"image": frame.obs_image, "camera": frame.obs_camera, "point": frame.obs_point, "xy": frame.xy_mm,
                     "kept": frame.kept, "sigma_mm": frame.sigma_mm, "pixel": pixel, "camera_ids": frame.camera_ids,
                     "cameras": frame.cameras, "eo_prior": frame.eo_prior}
    points = assembly.points
    return LinescanBundle(block, assembly.problem, lines.model, lines.sensor_ids, points.ids, points.role, lines.line_obs,
                          frame_obs, points.ignored, lines.line_keys, assembly=assembly)


def _add_calibration_sets(problem, block, sensor_ids):
    """The sets ``line_calibration`` and ``sensor_calibration`` and their weighted observations.

    Values and sigmas come from the sensors (:class:`.sensor.CcdLine` ``calibration`` and
    ``calibration_sigma``, :class:`.sensor.LineSensor` ``focal_length_sigma_mm``); sensors without
    ``self_calibration`` keep everything fixed at the given values.  Returns the (sensor, line)
    keys of the line blocks and, per line image of the block, the index of its line block.
    """
    keys, values, sigma = [], [], []
    for sid in sensor_ids:
        sensor = block.sensors[sid]
        factor = internal_factor(sensor.half_length_mm)
        for lid, line in sensor.lines.items():
            keys.append((sid, lid))
            values.append(line.calibration.as_array() * factor)
            given = np.asarray(line.calibration_sigma, dtype=float) if sensor.self_calibration else np.zeros(N_LINE)
            sigma.append(given * factor)
    values, sigma = np.array(values), np.array(sigma)
    free, prior = sigma_parts(sigma)
    ids = [f"{sid}/{lid}" for sid, lid in keys]
    problem.add_parameter_set(ParameterSet(LINE_SET, Euclidean(N_LINE), values, free, ids=ids))
    f_sigma = np.array([[block.sensors[sid].focal_length_sigma_mm if block.sensors[sid].self_calibration else 0.0]
                        for sid in sensor_ids])
    f_free, f_prior = sigma_parts(f_sigma)
    problem.add_parameter_set(ParameterSet(SENSOR_SET, Euclidean(1), np.zeros((len(sensor_ids), 1)), f_free,
                                           ids=list(sensor_ids)))
    for name, set_name, dim, v, p, labels in (("line_calibration_observations", LINE_SET, N_LINE, values, prior, ids),
                                              ("sensor_calibration_observations", SENSOR_SET, 1,
                                               np.zeros((len(sensor_ids), 1)), f_prior, list(sensor_ids))):
        rows = np.flatnonzero(np.any(np.isfinite(p), axis=1))
        if len(rows):
            problem.add_residual_group(ResidualGroup(name, euclidean_prior_kind(dim), [set_name], [rows], v[rows],
                                                     p[rows], labels={"block": [labels[i] for i in rows]}))
    key_index = {k: i for i, k in enumerate(keys)}
    image_line = np.array([key_index[(str(s), str(l))] for s, l in zip(block.images.sensor_ids, block.images.line_ids)],
                          dtype=np.int64)
    return keys, image_line


def check_calibration_datum(bundle: LinescanBundle) -> None:
    """Refuse the exact defect: a free focal length with dx and scale free (unweighted) on every line.

    Scaling the focal plane by (f + df) / f is the same as moving every line by dx = x_line df / f
    and scaling it by s = df / f, so df cannot be told apart from them.
    """
    problem = bundle.problem
    if LINE_SET not in problem.parameter_sets:
        return
    block, keys = bundle.block, bundle.line_keys
    line_free = problem.parameter_sets[LINE_SET].free
    line_weighted = np.zeros(line_free.shape, bool)
    if "line_calibration_observations" in [g.name for g in problem.residual_groups]:
        group = problem.group("line_calibration_observations")
        line_weighted[group.indices[0]] = np.isfinite(group.sigma)
    for si, sid in enumerate(bundle.sensor_ids):
        sigma = block.sensors[sid].focal_length_sigma_mm
        if not (block.sensors[sid].self_calibration and np.isnan(sigma)):
            continue
        rows = [i for i, (s, _) in enumerate(keys) if s == sid]
        if all(line_free[i, 0] and line_free[i, 2] and not line_weighted[i, 0] and not line_weighted[i, 2] for i in rows):
            raise NotSolvableError(
                f"sensor {sid!r}: the focal length and the dx and scale of every CCD line are all free; a change of "
                "the focal length is exactly a change of those (dx = x_line df / f, scale = df / f), so the normal "
                "equations are singular: fix or weight dx and scale of at least one line (e.g. the nadir line), "
                "or the focal length")


@dataclass
class LinescanResult:
    """Everything an adjustment of a pushbroom block produced, in the block's ids and units."""

    bundle: LinescanBundle
    summary: object
    converged: bool
    iterations: int
    seconds: float
    sigma0: float
    redundancy: int
    points_xyz: np.ndarray
    points_sigma: np.ndarray
    residuals_px: np.ndarray  # line observations (n, 2): v_col, v_row
    frame_residuals_px: np.ndarray | None
    observation_active: np.ndarray
    w: np.ndarray | None
    redundancy_numbers: np.ndarray | None
    blunders: list
    control: dict | None
    check: dict | None
    image_residuals: dict
    trajectories: list  # per strip: dict times, position, opk_rad, sigma (n, 6)
    boresight_rad: np.ndarray | None
    boresight_sigma_rad: np.ndarray | None
    eo_position: np.ndarray | None = None
    eo_opk_rad: np.ndarray | None = None
    eo_sigma: np.ndarray | None = None
    interior: np.ndarray | None = None
    interior_sigma: np.ndarray | None = None
    snooping: bool = False
    robust_weights: np.ndarray | None = None
    #: Per (sensor id, line id): (adjusted LineCalibration, posterior sigmas (6,) SI-like, 0 where fixed).
    line_calibration: dict = field(default_factory=dict)
    #: Per sensor id: (adjusted focal length mm, posterior sigma mm, 0 where fixed).
    focal_length: dict = field(default_factory=dict)
    #: Per sensor with self-calibration: :func:`frame.self_calibration.analysis.self_calibration_analysis`.
    self_calibration: list = field(default_factory=list)
    #: Points data snooping took out (dicts ``point``, ``reason``); nan in ``points_xyz``, ``points_sigma``.
    dropped_points: list = field(default_factory=list)
    #: Results of the block's other image components by name (``"satellite"``:
    #: :class:`pushbroom.satellite.adjustment.SatelliteResult`).
    components: dict = field(default_factory=dict)
    #: The core's statistics (:class:`frame.adjustment.statistics.AdjustmentStatistics`).
    statistics: AdjustmentStatistics = None

    def calibrated_sensors(self) -> dict:
        """{sensor id: LineSensor} with the adjusted focal length and line calibrations (for project/localize)."""
        out = {}
        for sid, sensor in self.bundle.block.sensors.items():
            if sid not in self.focal_length:
                out[sid] = sensor
                continue
            lines = {lid: cal for (s, lid), (cal, _) in self.line_calibration.items() if s == sid}
            out[sid] = sensor.with_calibration(self.focal_length[sid][0], lines)
        return out


def _pose_elements(model, s, t, base=None):
    position, rotation = model.pose(s, t, base)
    return np.hstack([position, np.stack(opk_from_rotation(rotation), axis=1)])


def _trajectory_sigma(model, structure, q, s, t, s0):
    """Posterior sigmas (n, 6) of X_c, omega, phi, kappa at times t of strip s.

    Sigma(t) = s0^2 J(t) Q J(t)^T with Q the cofactors of the strip's parameters (selected
    inversion: the coefficients one observation connects are on the factor's pattern) and J(t)
    by forward differences (step 1e-7 in m or rad; the pose is smooth in its parameters, so the
    relative error of J is about 1e-7), with the interpolated samples computed once.
    """
    problem = structure.problem
    columns, derivatives = [], []
    h = 1e-7
    base = model.base(s, t)
    reference = _pose_elements(model, s, t, base)
    for name, nodes in model.strip_parameters(s):
        pset = problem.parameter_sets[name]
        s_index = structure.set_index[name]
        for node in nodes:
            for k in range(pset.tangent_dim):
                if not pset.free[node, k]:
                    continue
                saved = pset.values[node, k]
                pset.values[node, k] = saved + h
                d = _pose_elements(model, s, t, base) - reference
                pset.values[node, k] = saved
                d[:, 3:6] = np.arctan2(np.sin(d[:, 3:6]), np.cos(d[:, 3:6]))
                derivatives.append(d / h)
                columns.append(int(structure.node_offsets(s_index, np.array([node]))[0]) + k)
    if not columns:
        return np.zeros((len(t), 6))
    jac = np.stack(derivatives, axis=2)  # (n, 6, k)
    cofactor = q.reduced_submatrix(columns)
    variance = np.sum((jac @ cofactor) * jac, axis=2)  # diag(J Q J^T) per time
    return s0 * np.sqrt(np.maximum(variance, 0.0))


def adjust_linescan_block(block, options: BundleOptions | None = None, bundle: LinescanBundle | None = None,
                          covariance: bool | None = None) -> LinescanResult:
    """Adjust a pushbroom block (strips, optionally with frame images).

    Raises
    ------
    NotSolvableError
        Datum defect, points that cannot be determined, singular normal equations.
    """
    options = options or BundleOptions.from_settings(block.settings)
    started = time.perf_counter()
    if bundle is None:
        from ..satellite.adjustment import satellite_components

        bundle = build_linescan_bundle(block, satellite_components(block))
    check_block_datum(bundle.assembly)
    check_calibration_datum(bundle)
    problem = bundle.problem
    model = bundle.model
    names = [g.name for g in problem.residual_groups]
    line_index = names.index(LINE_GROUP)
    frame_index = names.index(FRAME_GROUP) if FRAME_GROUP in names else None
    image_groups = bundle.assembly.image_group_indices()
    want = covariance if covariance is not None else options.covariance
    solution = solve_block(problem, options, image_groups, bundle.assembly.components, covariance=want)
    structure, summary, blunders, lin, q, stats = (solution.structure, solution.summary, solution.blunders,
                                                   solution.lin, solution.q, solution.statistics)
    sigma0, redundancy, dropped, s0 = solution.sigma0, solution.redundancy, solution.dropped, solution.covariance_sigma0
    line_group = problem.residual_groups[line_index]
    pts = problem.parameter_sets["points"]
    points_sigma = np.full((len(pts), 3), np.nan)
    w = r = None
    if q is not None:
        points_sigma = stats.sigmas("points")
        tests = stats.tests[LINE_GROUP]
        r, w = tests.redundancy, tests.w
    points_sigma = np.where(pts.free, points_sigma, 0.0)
    points_xyz = pts.values.copy()
    lost = np.array([d["index"] for d in dropped], dtype=np.int64)
    points_sigma[lost] = np.nan  # dropped by data snooping: not determined at all
    points_xyz[lost] = np.nan

    # Residuals in pixels: v_col from y; v_row = -v_x / (dx/drow).
    raw = lin.raw_residuals[line_index]
    obs = bundle.line_obs
    residuals_px = np.stack([raw[:, 1] / obs["pixel"], -raw[:, 0] / obs["rate_mm_per_row"]], axis=1)
    active = line_group.active.copy()
    frame_px = None
    all_v = [residuals_px[active]]
    if frame_index is not None:
        fr = lin.raw_residuals[frame_index]
        frame_px = np.stack([fr[:, 0] / bundle.frame_obs["pixel"], -fr[:, 1] / bundle.frame_obs["pixel"]], axis=1)
        all_v.append(frame_px[problem.residual_groups[frame_index].active])
    extra = {c.name: c.results(problem, structure, q, sigma0, lin, stats) for c in bundle.assembly.components}
    extra = {name: value for name, value in extra.items() if value is not None}
    all_v += [r.residuals_px[r.active] for r in extra.values() if hasattr(r, "residuals_px")]
    v = np.vstack(all_v)
    image_residuals = {"rmse_px": float(np.sqrt(np.mean(v**2))) if len(v) else 0.0,
                       "max_px": float(np.max(np.abs(v))) if len(v) else 0.0}

    # Adjusted trajectories at the input sample times.
    trajectories = []
    for s, strip in enumerate(block.strips):
        elements = _pose_elements(model, s, strip.times_s)
        sigma = (_trajectory_sigma(model, structure, q, s, strip.times_s, s0) if q is not None
                 else np.full((len(strip.times_s), 6), np.nan))
        trajectories.append({"strip": strip.id, "times": strip.times_s, "position": elements[:, 0:3],
                             "opk_rad": elements[:, 3:6], "sigma": sigma})
    boresight = boresight_sigma = None
    if "boresight" in problem.parameter_sets:
        bs = problem.parameter_sets["boresight"]
        boresight = bs.values.copy()
        boresight_sigma = np.zeros_like(boresight)
        if q is not None:
            boresight_sigma = stats.sigmas("boresight")
        boresight_sigma = np.where(bs.free, boresight_sigma, 0.0)

    line_calibration, focal_length, analysis = _calibration_results(bundle, structure, q, s0, int(redundancy))
    gp = block.ground_points
    gp_index = {str(p): k for k, p in enumerate(gp.ids)}

    def table(indices):
        indices = np.setdiff1d(indices, lost)
        if len(indices) == 0:
            return None
        reference = gp.xyz[[gp_index[str(p)] for p in bundle.point_ids[indices]]]
        out = difference_table(pts.values[indices], reference)
        return {"rmse": out["rmse"], "max_abs": out["max_abs"]}

    result = LinescanResult(
        bundle=bundle, summary=summary, converged=summary.converged, iterations=summary.iterations,
        seconds=time.perf_counter() - started, sigma0=sigma0, redundancy=int(redundancy),
        points_xyz=points_xyz, points_sigma=points_sigma, residuals_px=residuals_px,
        frame_residuals_px=frame_px, observation_active=active, w=w, redundancy_numbers=r, blunders=blunders,
        control=table(bundle.control_index), check=table(bundle.check_index), image_residuals=image_residuals,
        trajectories=trajectories, boresight_rad=boresight, boresight_sigma_rad=boresight_sigma,
        snooping=options.snooping,
        robust_weights=summary.weights[line_index] if summary.weights is not None else None,
        line_calibration=line_calibration, focal_length=focal_length, self_calibration=analysis,
        dropped_points=[{"point": d["point"], "reason": d["reason"]} for d in dropped], components=extra,
        statistics=stats)
    if frame_index is not None:
        eo = problem.parameter_sets["eo"]
        result.eo_position, result.eo_opk_rad = PositionRotation.to_opk(eo.values)
        result.eo_sigma = np.full((len(eo), 6), np.nan)
        interior = problem.parameter_sets["interior"]
        result.interior = interior.values.copy()
        result.interior_sigma = np.full((len(interior), 3), np.nan)
        if q is not None:
            tangent = stats.covariance("eo")
            result.eo_sigma[:, 0:3] = np.sqrt(np.maximum(np.einsum("nii->ni", tangent[:, 0:3, 0:3]), 0.0))
            cov = opk_covariance(eo.values[:, 3:12].reshape(-1, 3, 3), tangent[:, 3:6, 3:6])
            result.eo_sigma[:, 3:6] = np.sqrt(np.maximum(np.einsum("nii->ni", cov), 0.0))
            result.interior_sigma = stats.sigmas("interior")
        result.eo_sigma = np.where(eo.free, result.eo_sigma, 0.0)
        result.interior_sigma = np.where(interior.free, result.interior_sigma, 0.0)
    return result


_BORESIGHT_LABELS = ("boresight_omega", "boresight_phi", "boresight_kappa")


def _calibration_results(bundle: LinescanBundle, structure, q, s0: float, redundancy: int):
    """Adjusted line calibrations and focal lengths with sigmas, and the analysis of every sensor
    with self-calibration (estimates, sigmas, t-values; correlations |r| > 0.9 between its
    parameters and with its boresight and the trajectory corrections of its strips)."""
    problem = bundle.problem
    if LINE_SET not in problem.parameter_sets:
        return {}, {}, []
    block = bundle.block
    lines = problem.parameter_sets[LINE_SET]
    focal = problem.parameter_sets[SENSOR_SET]

    def rows_of(name, nodes, dim):
        if name not in structure.set_index:
            return None
        return (structure.node_offsets(structure.set_index[name], np.asarray(nodes))[:, None] + np.arange(dim)).ravel()

    variance = None if q is None else s0**2 * q.reduced_diagonal()
    line_calibration, focal_length, analysis = {}, {}, []
    weighted_lines = np.zeros(lines.values.shape, bool)
    weighted_focal = np.zeros(focal.values.shape, bool)
    for group_name, target in (("line_calibration_observations", weighted_lines),
                               ("sensor_calibration_observations", weighted_focal)):
        try:
            group = problem.group(group_name)
        except KeyError:
            continue
        target[group.indices[0]] = np.isfinite(group.sigma)
    for si, sid in enumerate(bundle.sensor_ids):
        sensor = block.sensors[sid]
        factor = internal_factor(sensor.half_length_mm)
        nodes = [i for i, (s, _) in enumerate(bundle.line_keys) if s == sid]
        line_rows = rows_of(LINE_SET, nodes, N_LINE)
        focal_rows = rows_of(SENSOR_SET, [si], 1)
        sigma_lines = np.zeros((len(nodes), N_LINE))
        sigma_focal = 0.0
        if variance is not None:
            if line_rows is not None:
                sigma_lines = np.sqrt(np.maximum(variance[line_rows], 0.0)).reshape(-1, N_LINE)
            if focal_rows is not None:
                sigma_focal = float(np.sqrt(max(variance[focal_rows][0], 0.0)))
        sigma_lines = np.where(lines.free[nodes], sigma_lines, 0.0)
        sigma_focal = sigma_focal if focal.free[si, 0] else 0.0
        if q is None:  # no covariances: sigmas unknown where estimated, 0 where fixed
            sigma_lines = np.where(lines.free[nodes], np.nan, 0.0)
            sigma_focal = np.nan if focal.free[si, 0] else 0.0
        for k, node in enumerate(nodes):
            line_calibration[bundle.line_keys[node]] = (LineCalibration.from_array(lines.values[node] / factor),
                                                        sigma_lines[k] / factor)
        focal_length[sid] = (sensor.focal_length_mm + float(focal.values[si, 0]), sigma_focal)
        if not sensor.self_calibration:
            continue
        line_ids = [bundle.line_keys[n][1] for n in nodes]
        set_model = LinescanCalibrationSet(line_ids)
        values = np.concatenate([lines.values[nodes].ravel(), focal.values[si]])
        free = np.concatenate([lines.free[nodes].ravel(), focal.free[si]])
        weighted = np.concatenate([weighted_lines[nodes].ravel(), weighted_focal[si]])
        status = ["fixed" if not f else "weighted" if w else "free" for f, w in zip(free, weighted)]
        to_file = np.concatenate([np.tile(file_factor(sensor.half_length_mm), len(nodes)), [1.0]])
        cov = None
        others = []
        if q is not None:
            own = np.concatenate([line_rows if line_rows is not None else np.full(len(nodes) * N_LINE, -1),
                                  focal_rows if focal_rows is not None else [-1]])
            valid = own >= 0
            cov = np.zeros((len(own), len(own)))
            cov[np.ix_(valid, valid)] = s0**2 * q.reduced_submatrix(own[valid])
            other_labels, other_rows = [], []
            bore = rows_of("boresight", [si], 3)
            if bore is not None:
                other_labels += [f"{sid}.{lab}" for lab in _BORESIGHT_LABELS]
                other_rows.append(bore)
            for s_index, strip in enumerate(block.strips):
                if strip.sensor != sid:
                    continue
                for set_name, strip_nodes in bundle.model.strip_parameters(s_index):
                    if set_name == "boresight":
                        continue
                    dim = problem.parameter_sets[set_name].tangent_dim
                    rows = rows_of(set_name, strip_nodes, dim)
                    if rows is None:
                        continue
                    other_labels += [f"{strip.id}.{set_name}[{n}].{k}" for n in strip_nodes for k in range(dim)]
                    other_rows.append(rows)
            if other_rows:
                rows = np.concatenate(other_rows)
                cross = np.zeros((len(own), len(rows)))
                cross[valid] = s0**2 * q.reduced_submatrix(own[valid], rows)
                others.append((other_labels, cross, variance[rows]))
        entry = self_calibration_analysis(sid, set_model, to_file, values, status, cov, others, redundancy)
        analysis.append({"sensor": sid, **entry})
    return line_calibration, focal_length, analysis
