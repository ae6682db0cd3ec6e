"""Synthetic aerial frame block: a project folder of docs/project-format.md with its truth beside it.

The block is a classical photo flight over gently undulating terrain:

* **Flight plan.** ``strips`` parallel strips along the object X axis, flown back and forth
  (strip 0 towards +X, strip 1 towards -X, ...), spaced in +Y.  Within a strip the base is
  ``B = (1 - forward_overlap) * L_along`` and the strips are ``A = (1 - side_overlap) * L_across``
  apart, where ``L_along = width * pixel_size * H / f`` and ``L_across = height * pixel_size * H / f``
  are the ground footprints at the flying height ``H`` above the mean terrain.
* **Image axes.** The image x axis (columns, ``width``) points along the flight direction, the
  image y axis (rows upwards, ``height``) across track to the left; the image is longer across
  track (``height > width`` by default, as for the DMC).  With M = M_kappa M_phi M_omega this
  means kappa = 0 when flying towards +X and kappa = 180 deg towards -X (plus a small crab angle).
* **True EO.** Planned positions plus ``position_jitter_m`` (normal, every axis), omega and phi
  uniform in ``+-tilt_deg``, kappa = heading + uniform ``+-kappa_jitter_deg``.
* **Terrain.** ``Z = terrain_base_m + terrain_amplitude_m * sum_i w_i sin(k_i . (X, Y) + p_i)``
  with three plane waves of wavelengths ``terrain_wavelengths_m``, weights 0.5, 0.3, 0.2 (so
  ``|Z - terrain_base_m| <= terrain_amplitude_m``), random directions and phases.
* **Tie points.** A jittered square grid over the block whose spacing gives ``points_per_image``
  grid points per image footprint; each point is measured in every image where its true
  projection lies inside the image with ``margin_px`` to spare; points seen in fewer than two
  images are dropped.  Occlusion is not modelled (the terrain is gentle).
* **Control and check points.** Full-control XYZ points on the block corners, the middle of the
  first and last strips and inside; check points stratified-randomly over the block.  Both are
  measured like tie points.  The coordinates written to ``ground_points.csv`` are the truth plus
  normal noise of ``ground_sigma_xy_m`` / ``ground_sigma_z_m`` (also for the check points, so a
  check-point RMSE contains the same ground noise as a real survey would), and those sigmas are
  written in the sigma columns.
* **Image observations.** The true projection (collinearity of the course chapter, below) plus
  normal noise ``sigma_px`` in col and row, plus ``blunders`` gross errors of ``blunder_px`` in a
  random direction on tie-point observations (at most one per point, only points with >= 3 rays).
* **Distortion (optional).** ``distortion`` names an additional-parameter set of
  :mod:`frame.self_calibration` and ``distortion_values`` its conventional parameter values; the
  true image positions are then the measured x with x + dx(x) = x_ideal (the chapter's sign), so
  adjusting with the same set recovers the values (written to ``truth/distortion.json``).
* **EO observations.** With ``gnss_imu=True`` the written EO is the truth plus normal noise of
  ``gnss_sigma_m`` and ``imu_sigma_deg`` and those sigmas are written in the sigma columns
  (weighted observations).  With ``gnss_imu=False`` the written EO is the truth perturbed by
  ``approx_position_error_m`` and ``approx_attitude_error_deg`` (normal) with EMPTY sigma cells:
  free unknowns, approximations only.

Projection (course chapter, docs/project-format.md), camera looking down its -z axis (W < 0 in front)::

    (U, V, W) = M (X - X_c)
    x = x0 - f U / W,            y = y0 - f V / W            (mm)
    col = x / pixel_size + (width - 1) / 2
    row = (height - 1) / 2 - y / pixel_size                   (px, (0, 0) = centre of top-left pixel)

It is written here from :func:`frame.rotation.rotation_matrix` only, so that the simulator is an
independent check of the library's own collinearity.

Scale: tie-point candidates come from each image's frustum box on the grid (no search over all
points), projected in chunks of at most 250,000 (point, image) pairs; memory grows only with the
observations kept.  ``FrameBlockSpec(strips=20, images_per_strip=100, points_per_image=500,
side_overlap=0.5)`` gives 2,000 images, ~212,000 points and ~1,000,000 observations in ~1 s
(~2 s with writing, ~45 MB of files).

Randomness: one :class:`numpy.random.SeedSequence` of ``seed`` is spawned into independent
streams for terrain, EO, points, noise and blunders, so the block is deterministic given the
seed, and e.g. changing ``blunders`` does not change the noise of the other observations.

Files written (``out_dir``): ``project.toml``, ``images.csv``, ``image_points.csv``,
``ground_points.csv`` (docs/project-format.md), and ``truth/images.csv`` (true EO, degrees),
``truth/points.csv`` (``point,x,y,z,role`` for every point, role tie/control/check),
``truth/blunders.csv`` (``point,image,d_col,d_row``), ``truth/spec.json`` (the spec and the
derived figures: GSD, base, strip spacing, achieved overlaps, counts, terrain parameters).

Written precision: metres ``%.6f`` (1 um), degrees ``%.8f`` (2e-10 rad, 0.2 um at 1 km), pixels
``%.3f`` (rounding error 0.0003 px rms): all far below the noise.  The arrays in the returned
:class:`SimulatedBlock` that describe written values hold exactly the written (rounded) numbers.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from frame.errors import InputError, NotSolvableError
from frame.rotation import opk_from_rotation, rotation_matrix
from frame.self_calibration import FocalPlaneGeometry, model_for

from ..project.toml_file import toml_text

__all__ = [
    "FrameBlockSpec",
    "SimulatedBlock",
    "simulate_frame_block",
    "write_demo_block",
    "demo_spec",
]

_METRE = "%.6f"
_DEGREE = "%.8f"
_TRUE_DEGREE = "%.10f"
_PIXEL = "%.3f"

# candidate (point, image) pairs projected at once; bounds the temporaries to ~ 50 MB
_CHUNK_PAIRS = 250_000


@dataclass
class FrameBlockSpec:
    """Everything that defines a synthetic frame block (defaults: a 4 x 10 DMC block at GSD 10 cm).

    Flight plan
    -----------
    strips : int, default 4
        Number of parallel strips along X, flown alternately towards +X and -X.
    images_per_strip : int, default 10
    forward_overlap : float, default 0.6
        Planned overlap of consecutive images of a strip (fraction of the along-track footprint).
    side_overlap : float, default 0.3
        Planned overlap of neighbouring strips (fraction of the across-track footprint).
    flying_height_m : float, default 1000.0
        Above the mean terrain height ``terrain_base_m``: Z_c = terrain_base_m + flying_height_m.
    origin_xy_m : tuple, default (1000.0, 1000.0)
        Planned (X, Y) of the first image centre of strip 0 (the block's lower-left image centre).
    position_jitter_m : float, default 3.0
        Standard deviation of the true perspective centres about the plan (each axis).
    tilt_deg : float, default 1.0
        True omega and phi are uniform in [-tilt_deg, tilt_deg].
    kappa_jitter_deg : float, default 1.0
        True kappa = heading (0 or 180 deg) + uniform in [-kappa_jitter_deg, kappa_jitter_deg].

    Camera (defaults: Z/I DMC, 12 um pixels, 7680 px along track x 13824 px across track)
    ------
    camera_id : str, default "dmc"
    focal_length_mm : float, default 120.0
    pixel_size_mm : float, default 0.012
    width : int, default 7680
        Columns = image x axis = along track.
    height : int, default 13824
        Rows = image y axis = across track.
    principal_point_mm : tuple, default (0.0, 0.0)

    Terrain
    -------
    terrain_base_m : float, default 100.0
        Mean terrain height.
    terrain_amplitude_m : float, default 30.0
        Terrain heights stay within terrain_base_m +- terrain_amplitude_m.
    terrain_wavelengths_m : tuple, default (2000.0, 1300.0, 900.0)
        Wavelengths of the three plane waves (weights 0.5, 0.3, 0.2).

    Points
    ------
    points_per_image : float, default 100
        Tie-point grid density: grid points per image footprint (about the number of tie points
        each image sees).  With 60 % / 30 % overlap a tie point is seen in ~3.6 images, so the
        block has ~0.28 * points_per_image tie points per image.
    tie_jitter : float, default 0.8
        Jitter of the tie points within their grid cell, as a fraction of the grid spacing (<= 1).
    control_points : int, default 8
        Full-control XYZ points: 4 block corners, middle of the first and last strips, then
        inside, then edge middles, then stratified random.
    check_points : int, default 20
        Stratified random over the block.
    ground_sigma_xy_m, ground_sigma_z_m : float, default 0.02, 0.03
        Noise added to the written control and check coordinates, and their sigma columns.

    Observations
    ------------
    sigma_px : float, default 0.5
        Image noise (col and row), written as ``[defaults] image_sigma``.
    margin_px : float, default 10.0
        A point is measured only where its true projection is at least this far inside the image.
    blunders : int, default 0
        Number of tie-point observations corrupted by ``blunder_px``.
    blunder_px : float, default 20.0
        Length of each blunder (random direction).
    gnss_imu : bool, default True
        True: GNSS/IMU observations of the EO with sigmas; False: approximate EO, empty sigmas.
    gnss_sigma_m : float, default 0.05
    imu_sigma_deg : float, default 0.005
    approx_position_error_m : float, default 2.0
        Only with gnss_imu=False: standard deviation of the approximate positions.
    approx_attitude_error_deg : float, default 0.2
        Only with gnss_imu=False: standard deviation of the approximate angles.

    GNSS/IMU as recorded (:mod:`frame.gnss_imu`; all off by default)
    ------------------------------------------------------------------
    lever_arm_m : tuple, default (0, 0, 0)
        True GNSS antenna offset in the camera's image system; images.csv then holds the antenna.
    imu_boresight_deg : tuple, default (0, 0, 0)
        True boresight b (M = dM(b) M_imu); images.csv then holds the IMU's attitude.
    gnss_strip_shift_m, gnss_strip_drift_m_s : float, default 0
        Standard deviations of each strip's true GNSS shift (m) and drift (m/s).
    speed_m_s : float, default 70
        Ground speed: the exposure times of images.csv's ``time`` column.
    gnss_imu_free : tuple, default ()
        Of "lever_arm", "boresight": written as free in ``[gnss_imu]`` (a priori zero) instead of
        known at their true values.
    strip_correction : str, default "none"
        ``[gnss_imu] strip_correction`` written ("shift", "shift_drift").

    Project file
    ------------
    name : str or None, default None
        ``project.toml`` name; None makes one from the spec.
    max_iterations : int, default 50
    robust : str, default "none"
    snooping : bool, default False
    seed : int, default 1
    """

    strips: int = 4
    images_per_strip: int = 10
    forward_overlap: float = 0.6
    side_overlap: float = 0.3
    flying_height_m: float = 1000.0
    origin_xy_m: tuple = (1000.0, 1000.0)
    position_jitter_m: float = 3.0
    tilt_deg: float = 1.0
    kappa_jitter_deg: float = 1.0

    camera_id: str = "dmc"
    focal_length_mm: float = 120.0
    pixel_size_mm: float = 0.012
    width: int = 7680
    height: int = 13824
    principal_point_mm: tuple = (0.0, 0.0)
    distortion: str = "none"
    distortion_degree: int | None = None
    distortion_values: dict = field(default_factory=dict)

    terrain_base_m: float = 100.0
    terrain_amplitude_m: float = 30.0
    terrain_wavelengths_m: tuple = (2000.0, 1300.0, 900.0)

    points_per_image: float = 100
    tie_jitter: float = 0.8
    control_points: int = 8
    check_points: int = 20
    ground_sigma_xy_m: float = 0.02
    ground_sigma_z_m: float = 0.03

    sigma_px: float = 0.5
    margin_px: float = 10.0
    blunders: int = 0
    blunder_px: float = 20.0
    gnss_imu: bool = True
    gnss_sigma_m: float = 0.05
    imu_sigma_deg: float = 0.005
    approx_position_error_m: float = 2.0
    approx_attitude_error_deg: float = 0.2
    lever_arm_m: tuple = (0.0, 0.0, 0.0)
    imu_boresight_deg: tuple = (0.0, 0.0, 0.0)
    gnss_strip_shift_m: float = 0.0
    gnss_strip_drift_m_s: float = 0.0
    speed_m_s: float = 70.0
    gnss_imu_free: tuple = ()
    strip_correction: str = "none"

    name: str | None = None
    max_iterations: int = 50
    robust: str = "none"
    snooping: bool = False
    seed: int = 1

    @property
    def gnss_imu_recorded(self) -> bool:
        """True when images.csv holds the antenna and the IMU (lever arm, boresight, strip errors)."""
        return bool(np.any(self.lever_arm_m) or np.any(self.imu_boresight_deg) or self.gnss_strip_shift_m
                    or self.gnss_strip_drift_m_s or self.gnss_imu_free or self.strip_correction != "none")

    # -- derived plan figures -------------------------------------------------------------
    @property
    def gsd_m(self) -> float:
        """Ground sample distance at the mean terrain: pixel_size * H / f."""
        return self.pixel_size_mm * self.flying_height_m / self.focal_length_mm

    @property
    def footprint_along_m(self) -> float:
        """Along-track footprint (image x, width) at the mean terrain."""
        return self.width * self.gsd_m

    @property
    def footprint_across_m(self) -> float:
        """Across-track footprint (image y, height) at the mean terrain."""
        return self.height * self.gsd_m

    @property
    def base_m(self) -> float:
        """Planned base between consecutive images of a strip."""
        return (1.0 - self.forward_overlap) * self.footprint_along_m

    @property
    def strip_spacing_m(self) -> float:
        """Planned distance between neighbouring strips."""
        return (1.0 - self.side_overlap) * self.footprint_across_m

    def validate(self) -> None:
        """Raise :class:`frame.errors.InputError` naming the first invalid field."""

        def bad(name, expected):
            raise InputError(f"FrameBlockSpec.{name}: expected {expected}, found {getattr(self, name)!r}")

        for name in ("strips", "images_per_strip", "width", "height", "max_iterations"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                bad(name, "an integer >= 1")
        for name in ("control_points", "check_points", "blunders", "seed"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 0:
                bad(name, "an integer >= 0")
        if self.strips * self.images_per_strip < 2:
            bad("images_per_strip", "at least 2 images in the block (strips * images_per_strip >= 2)")
        for name in ("forward_overlap", "side_overlap"):
            if not 0.0 <= getattr(self, name) < 1.0:
                bad(name, "a fraction in [0, 1)")
        for name in ("flying_height_m", "focal_length_mm", "pixel_size_mm", "points_per_image", "sigma_px"):
            if not getattr(self, name) > 0.0:
                bad(name, "a positive number")
        for name in (
            "position_jitter_m", "tilt_deg", "kappa_jitter_deg", "terrain_amplitude_m", "margin_px",
            "blunder_px", "ground_sigma_xy_m", "ground_sigma_z_m", "gnss_sigma_m", "imu_sigma_deg",
            "approx_position_error_m", "approx_attitude_error_deg",
        ):
            if not getattr(self, name) >= 0.0:
                bad(name, "a number >= 0")
        if self.tilt_deg > 20.0:
            bad("tilt_deg", "a near-nadir tilt of at most 20 deg")
        for name in ("lever_arm_m", "imu_boresight_deg"):
            if len(getattr(self, name)) != 3:
                bad(name, "three numbers")
        for name in ("gnss_strip_shift_m", "gnss_strip_drift_m_s"):
            if not getattr(self, name) >= 0.0:
                bad(name, "a number >= 0")
        if not self.speed_m_s > 0.0:
            bad("speed_m_s", "a positive number")
        if self.strip_correction not in ("none", "shift", "shift_drift"):
            bad("strip_correction", "'none', 'shift' or 'shift_drift'")
        if any(n not in ("lever_arm", "boresight") for n in self.gnss_imu_free):
            bad("gnss_imu_free", "names of 'lever_arm', 'boresight'")
        if self.gnss_imu_recorded and not self.gnss_imu:
            bad("gnss_imu", "True with GNSS/IMU as recorded (lever arm, boresight, strip errors)")
        if not 0.0 <= self.tie_jitter <= 1.0:
            bad("tie_jitter", "a fraction in [0, 1]")
        if self.terrain_amplitude_m >= self.flying_height_m:
            bad("terrain_amplitude_m", f"less than flying_height_m = {self.flying_height_m}")
        if len(self.origin_xy_m) != 2:
            bad("origin_xy_m", "two numbers (X, Y)")
        if len(self.principal_point_mm) != 2:
            bad("principal_point_mm", "two numbers (x0, y0)")
        if len(self.terrain_wavelengths_m) != 3 or not all(w > 0 for w in self.terrain_wavelengths_m):
            bad("terrain_wavelengths_m", "three positive wavelengths")
        if self.distortion != "none" or self.distortion_values:
            try:
                model = model_for(self.distortion, self.distortion_degree)
            except InputError as exc:
                raise InputError(f"FrameBlockSpec.distortion: {exc}") from None
            names = () if model is None else model.parameter_names
            unknown = [k for k in self.distortion_values if k not in names]
            if unknown:
                bad("distortion_values", f"parameter names of the set {self.distortion!r} ({', '.join(names)})")
        if self.robust not in ("none", "huber", "seed"):
            bad("robust", '"none", "huber" or "seed"')
        if 2 * self.margin_px >= min(self.width, self.height):
            bad("margin_px", "less than half the image size")


@dataclass
class SimulatedBlock:
    """What :func:`simulate_frame_block` wrote, with the truth, as arrays.

    Indices: ``obs_point`` indexes the point arrays (order: control, check, tie), ``obs_image``
    the image arrays (order: strip by strip, in flight order).  Angles in radians.

    Attributes
    ----------
    spec : FrameBlockSpec
    out_dir : pathlib.Path
    image_ids : ndarray of str, shape (n_images,)
    image_strip : ndarray of int, shape (n_images,)
    position_true : ndarray, shape (n_images, 3)
        True perspective centres, metres.
    opk_true_rad : ndarray, shape (n_images, 3)
    position_written, opk_written_rad : ndarray, shape (n_images, 3)
        EO as written to ``images.csv`` (GNSS/IMU observations or approximations).
    position_sigma_m, opk_sigma_rad : ndarray, shape (n_images, 3)
        Sigmas as written; nan where the cell is empty (free).
    point_ids : ndarray of str, shape (n_points,)
    point_role : ndarray of str, shape (n_points,)
        "control", "check" or "tie".
    point_xyz_true : ndarray, shape (n_points, 3)
    point_xyz_written : ndarray, shape (n_points, 3)
        Coordinates written to ``ground_points.csv``; nan for tie points.
    obs_point, obs_image : ndarray of int, shape (n_obs,)
    col_row_true : ndarray, shape (n_obs, 2)
        Noise-free projections of the true points with the true EO, px.
    col_row : ndarray, shape (n_obs, 2)
        Written observations (noise and blunders, rounded as written), px.
    blunder_obs : ndarray of int, shape (n_blunders,)
        Indices into the observations of the corrupted ones.
    blunder_px : ndarray, shape (n_blunders, 2)
        (d_col, d_row) added on top of the noise.
    terrain : dict
        ``base``, ``amplitude``, ``weights``, ``wavenumbers`` (3, 2) rad/m, ``phases``.
    stats : dict
        Derived figures as written to ``truth/spec.json``.
    """

    spec: FrameBlockSpec
    out_dir: Path
    image_ids: np.ndarray
    image_strip: np.ndarray
    position_true: np.ndarray
    opk_true_rad: np.ndarray
    position_written: np.ndarray
    opk_written_rad: np.ndarray
    position_sigma_m: np.ndarray
    opk_sigma_rad: np.ndarray
    point_ids: np.ndarray
    point_role: np.ndarray
    point_xyz_true: np.ndarray
    point_xyz_written: np.ndarray
    obs_point: np.ndarray
    obs_image: np.ndarray
    col_row_true: np.ndarray
    col_row: np.ndarray
    blunder_obs: np.ndarray
    blunder_px: np.ndarray
    terrain: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    #: exposure time of every image (s)
    time_s: np.ndarray | None = None
    #: with GNSS/IMU as recorded: the true lever arm, boresight and strip shifts and drifts
    gnss_truth: dict | None = None

    @property
    def n_images(self) -> int:
        return len(self.image_ids)

    @property
    def n_points(self) -> int:
        return len(self.point_ids)

    @property
    def n_observations(self) -> int:
        return len(self.obs_point)

    @property
    def rotation_true(self) -> np.ndarray:
        """True object-to-image matrices M, shape (n_images, 3, 3)."""
        return rotation_matrix(*self.opk_true_rad.T)

    def terrain_height(self, x, y):
        """Terrain height Z(X, Y) in metres (array_like in, ndarray out)."""
        return _terrain_height(self.terrain, np.asarray(x, float), np.asarray(y, float))


# ---------------------------------------------------------------------------------------
# geometry
# ---------------------------------------------------------------------------------------


def _terrain_height(terrain, x, y):
    k = np.asarray(terrain["wavenumbers"], float)
    z = np.full(np.broadcast(x, y).shape, float(terrain["base"]))
    for w, (kx, ky), p in zip(terrain["weights"], k, terrain["phases"]):
        z = z + terrain["amplitude"] * w * np.sin(kx * x + ky * y + p)
    return z


def _project_pairs(xyz, centre, m, cam):
    """Collinearity for paired rows: xyz (n, 3), centre (n, 3), m (n, 3, 3) or (n, 9).

    Returns col, row (px) and W (negative in front of the camera).
    """
    m = m.reshape(-1, 9)
    dx = xyz[:, 0] - centre[:, 0]
    dy = xyz[:, 1] - centre[:, 1]
    dz = xyz[:, 2] - centre[:, 2]
    u = m[:, 0] * dx + m[:, 1] * dy + m[:, 2] * dz
    v = m[:, 3] * dx + m[:, 4] * dy + m[:, 5] * dz
    w = m[:, 6] * dx + m[:, 7] * dy + m[:, 8] * dz
    f, x0, y0, pix, width, height = cam
    with np.errstate(divide="ignore", invalid="ignore"):
        x_mm = x0 - f * u / w
        y_mm = y0 - f * v / w
    col = x_mm / pix + (width - 1) / 2.0
    row = (height - 1) / 2.0 - y_mm / pix
    return col, row, w


def _inside(col, row, w, cam, margin):
    width, height = cam[4], cam[5]
    return (
        (w < 0.0)
        & (col >= margin)
        & (col <= width - 1 - margin)
        & (row >= margin)
        & (row <= height - 1 - margin)
    )


def _pixel_rays(m, cam, col, row):
    """Object-space ray directions M^T (x - x0, y - y0, -f) of pixels; m (n,3,3) -> (n, k, 3)."""
    f, x0, y0, pix, width, height = cam
    x = (np.asarray(col, float) - (width - 1) / 2.0) * pix
    y = ((height - 1) / 2.0 - np.asarray(row, float)) * pix
    d_img = np.stack([x - x0, y - y0, np.full_like(x, -f)], -1)  # (k, 3)
    return np.einsum("nji,kj->nki", m, d_img)


def _rays_to_plane(centre, rays, z):
    """Intersect rays (n, k, 3) from centres (n, 3) with the plane Z = z; (n, k, 3)."""
    dz = rays[..., 2]
    if np.any(dz >= 0.0):
        raise InputError("FrameBlockSpec: an image corner ray does not reach the ground (tilt too large)")
    t = (z - centre[:, None, 2]) / dz
    return centre[:, None, :] + t[..., None] * rays


def _footprint_bbox(centre, m, cam, zmin, zmax):
    """Ground bounding boxes (n, 4) = xmin, xmax, ymin, ymax of the image frusta between zmin and zmax.

    The frustum truncated by two planes is the convex hull of its 8 corner-ray intersections,
    so this box contains every ground point with zmin <= Z <= zmax that projects into the image.
    """
    width, height = cam[4], cam[5]
    cc = np.array([-0.5, width - 0.5, width - 0.5, -0.5])
    rr = np.array([-0.5, -0.5, height - 0.5, height - 0.5])
    rays = _pixel_rays(m, cam, cc, rr)
    g = np.concatenate([_rays_to_plane(centre, rays, zmin), _rays_to_plane(centre, rays, zmax)], 1)
    return np.stack([g[..., 0].min(1), g[..., 0].max(1), g[..., 1].min(1), g[..., 1].max(1)], 1)


def _achieved_overlaps(spec, centre, m, cam, strip, bbox):
    """Mean forward and side overlap on the mean terrain plane, from sampled footprints.

    Forward: the fraction of an image's footprint (25 x 25 sampled pixels taken to the plane
    Z = terrain_base_m) that the next image of the strip sees, over all consecutive pairs.
    Side: the fraction of an image's footprint that any image of the next strip sees, over up to
    8 images per strip away from the strip ends.
    """
    width, height = cam[4], cam[5]
    k = 25
    cc, rr = np.meshgrid((np.arange(k) + 0.5) / k * width - 0.5, (np.arange(k) + 0.5) / k * height - 0.5)
    cc, rr = cc.ravel(), rr.ravel()
    m9 = m.reshape(-1, 9)
    forward, side = [], []
    for s in range(spec.strips):
        idx = np.flatnonzero(strip == s)
        if len(idx) >= 2:
            a, b = idx[:-1], idx[1:]
            g = _rays_to_plane(centre[a], _pixel_rays(m[a], cam, cc, rr), spec.terrain_base_m).reshape(-1, 3)
            bb = np.repeat(b, k * k)
            col, row, w = _project_pairs(g, centre[bb], m9[bb], cam)
            forward.append(_inside(col, row, w, cam, 0.0).reshape(len(a), -1).mean(1))
        if s + 1 < spec.strips:
            nxt = np.flatnonzero(strip == s + 1)
            inner = idx[1:-1] if len(idx) > 2 else idx
            inner = inner[np.unique(np.linspace(0, len(inner) - 1, min(8, len(inner))).round().astype(int))]
            g = _rays_to_plane(centre[inner], _pixel_rays(m[inner], cam, cc, rr), spec.terrain_base_m)
            for a, ga in zip(inner, g):
                near = nxt[
                    (bbox[nxt, 0] <= bbox[a, 1]) & (bbox[nxt, 1] >= bbox[a, 0])
                    & (bbox[nxt, 2] <= bbox[a, 3]) & (bbox[nxt, 3] >= bbox[a, 2])
                ]
                seen = np.zeros(len(ga), bool)
                for jj in near:
                    col, row, w = _project_pairs(ga, np.broadcast_to(centre[jj], ga.shape), np.broadcast_to(m9[jj], (len(ga), 9)), cam)
                    seen |= _inside(col, row, w, cam, 0.0)
                side.append([seen.mean()])
    fwd = float(np.concatenate(forward).mean()) if forward else float("nan")
    sde = float(np.concatenate(side).mean()) if side else float("nan")
    return fwd, sde


# ---------------------------------------------------------------------------------------
# simulation
# ---------------------------------------------------------------------------------------


def _ids(prefix, n, width=None):
    width = max(width or 0, len(str(max(n, 1))))
    return np.array([f"{prefix}{i + 1:0{width}d}" for i in range(n)], dtype=object)


def _stratified(rng, n, x0, x1, y0, y1):
    """n points stratified-randomly over a rectangle: one per cell of a ~square grid."""
    if n == 0:
        return np.zeros((0, 2))
    lx, ly = max(x1 - x0, 1e-9), max(y1 - y0, 1e-9)
    nx = max(1, int(round(math.sqrt(n * lx / ly))))
    ny = max(1, int(math.ceil(n / nx)))
    while nx * ny < n:
        nx += 1
    cells = rng.permutation(nx * ny)[:n]
    cx, cy = cells % nx, cells // nx
    u = rng.uniform(size=(n, 2))
    return np.stack([x0 + (cx + u[:, 0]) / nx * lx, y0 + (cy + u[:, 1]) / ny * ly], 1)


def _control_layout(rng, n, x0, x1, y0, y1):
    """Corners, middle of first/last strip, inside (1/3, 2/3 along the centre line), edge middles,
    centre, then stratified random; each jittered by up to 3 % of the extent, reflected inside."""
    xm, ym = (x0 + x1) / 2, (y0 + y1) / 2
    fixed = [
        (x0, y0), (x1, y0), (x1, y1), (x0, y1),
        (xm, y0), (xm, y1),
        (x0 + (x1 - x0) / 3, ym), (x0 + 2 * (x1 - x0) / 3, ym),
        (x0, ym), (x1, ym), (xm, ym),
    ]
    pts = np.array(fixed[:n], float).reshape(-1, 2)
    if n > len(fixed):
        pts = np.concatenate([pts, _stratified(rng, n - len(fixed), x0, x1, y0, y1)])
    jit = rng.uniform(-0.03, 0.03, size=pts.shape) * [x1 - x0, y1 - y0]
    pts = pts + jit
    for axis, (lo, hi) in enumerate(((x0, x1), (y0, y1))):  # reflect at the rectangle's edges
        v = pts[:, axis]
        v = np.where(v < lo, 2 * lo - v, v)
        pts[:, axis] = np.clip(np.where(v > hi, 2 * hi - v, v), lo, hi)
    return pts


def _project_all_images(xyz, centre, m9, cam, margin):
    """Brute force for a few points: every (point, image) pair; returns point idx, image idx, col, row."""
    npt, nim = len(xyz), len(centre)
    if npt == 0:
        e = np.zeros(0, np.int64)
        return e, e, np.zeros(0), np.zeros(0)
    pi = np.repeat(np.arange(npt), nim)
    ii = np.tile(np.arange(nim), npt)
    col, row, w = _project_pairs(xyz[pi], centre[ii], m9[ii], cam)
    ok = _inside(col, row, w, cam, margin)
    return pi[ok], ii[ok], col[ok], row[ok]


def _tie_observations(grid, centre, m9, bbox, cam, margin):
    """Project the tie-point grid into every image whose frustum box contains it, chunked.

    grid: dict with x0, y0, s, nx, ny, xyz (ny*nx, 3).  Returns flat grid idx, image idx, col, row.
    """
    s, nx, ny = grid["s"], grid["nx"], grid["ny"]
    ix0 = np.clip(np.floor((bbox[:, 0] - grid["x0"]) / s), 0, nx - 1).astype(np.int64)
    ix1 = np.clip(np.floor((bbox[:, 1] - grid["x0"]) / s), 0, nx - 1).astype(np.int64)
    iy0 = np.clip(np.floor((bbox[:, 2] - grid["y0"]) / s), 0, ny - 1).astype(np.int64)
    iy1 = np.clip(np.floor((bbox[:, 3] - grid["y0"]) / s), 0, ny - 1).astype(np.int64)
    cx = ix1 - ix0 + 1
    cnt = cx * (iy1 - iy0 + 1)
    xyz = grid["xyz"]
    out_p, out_i, out_c, out_r = [], [], [], []
    start = 0
    nim = len(centre)
    cum = np.cumsum(cnt)
    while start < nim:
        # images [start, stop) with at most _CHUNK_PAIRS candidate pairs (at least one image)
        base = cum[start - 1] if start else 0
        stop = int(np.searchsorted(cum, base + _CHUNK_PAIRS, side="right"))
        stop = min(max(stop, start + 1), nim)
        imgs = np.arange(start, stop)
        c = cnt[imgs]
        img = np.repeat(imgs, c)
        offs = np.repeat(np.cumsum(c) - c, c)
        local = np.arange(len(img)) - offs
        gx = ix0[img] + local % cx[img]
        gy = iy0[img] + local // cx[img]
        gidx = gy * nx + gx
        col, row, w = _project_pairs(xyz[gidx], centre[img], m9[img], cam)
        ok = _inside(col, row, w, cam, margin)
        out_p.append(gidx[ok])
        out_i.append(img[ok])
        out_c.append(col[ok])
        out_r.append(row[ok])
        start = stop
    return (np.concatenate(out_p), np.concatenate(out_i), np.concatenate(out_c), np.concatenate(out_r))


def simulate_frame_block(spec: FrameBlockSpec | None = None, out_dir=None) -> SimulatedBlock:
    """Simulate an aerial frame block and write it as a project folder (docs/project-format.md) with its truth.

    Parameters
    ----------
    spec : FrameBlockSpec, optional
        The block; default ``FrameBlockSpec()`` (4 strips x 10 DMC images, GSD 10 cm).
    out_dir : path-like or None
        Project folder to write (created; existing files replaced).  ``None`` only simulates.

    Returns
    -------
    SimulatedBlock
        The written values and the truth as arrays.

    Notes
    -----
    Projection (course chapter): (U, V, W) = M (X - X_c), x = x0 - f U/W, y = y0 - f V/W,
    col = x/pixel + (width-1)/2, row = (height-1)/2 - y/pixel.  See the module docstring for the
    flight plan, the terrain, the point layout and the noise model.
    """
    spec = FrameBlockSpec() if spec is None else spec
    spec.validate()
    ss = np.random.SeedSequence(spec.seed)
    rng_terrain, rng_eo, rng_tie, rng_gcp, rng_img_noise, rng_gnd_noise, rng_eo_noise, rng_blunder = (
        np.random.default_rng(c) for c in ss.spawn(8)
    )

    cam = (
        float(spec.focal_length_mm), float(spec.principal_point_mm[0]), float(spec.principal_point_mm[1]),
        float(spec.pixel_size_mm), int(spec.width), int(spec.height),
    )
    H = float(spec.flying_height_m)
    z_c = spec.terrain_base_m + H

    # terrain -----------------------------------------------------------------------------
    theta = rng_terrain.uniform(0.0, 2 * np.pi, 3)
    k = 2 * np.pi / np.asarray(spec.terrain_wavelengths_m, float)
    terrain = {
        "base": float(spec.terrain_base_m),
        "amplitude": float(spec.terrain_amplitude_m),
        "weights": [0.5, 0.3, 0.2],
        "wavenumbers": np.stack([k * np.cos(theta), k * np.sin(theta)], 1).tolist(),
        "phases": rng_terrain.uniform(0.0, 2 * np.pi, 3).tolist(),
    }
    zmin = spec.terrain_base_m - spec.terrain_amplitude_m
    zmax = spec.terrain_base_m + spec.terrain_amplitude_m

    # flight plan and true EO -------------------------------------------------------------
    ns, npi = spec.strips, spec.images_per_strip
    strip = np.repeat(np.arange(ns), npi)
    j = np.tile(np.arange(npi), ns)
    forward = strip % 2 == 0
    along = np.where(forward, j, npi - 1 - j)
    plan = np.stack(
        [spec.origin_xy_m[0] + along * spec.base_m, spec.origin_xy_m[1] + strip * spec.strip_spacing_m, np.full(len(j), z_c)], 1
    )
    n_img = len(plan)
    position_true = plan + rng_eo.normal(0.0, spec.position_jitter_m, (n_img, 3))
    tilt = np.deg2rad(spec.tilt_deg)
    heading = np.where(forward, 0.0, np.pi)
    kappa = heading + rng_eo.uniform(-1, 1, n_img) * np.deg2rad(spec.kappa_jitter_deg)
    kappa = np.angle(np.exp(1j * kappa))  # wrap to (-pi, pi]
    opk_true = np.stack([rng_eo.uniform(-tilt, tilt, n_img), rng_eo.uniform(-tilt, tilt, n_img), kappa], 1)
    m_true = rotation_matrix(*opk_true.T)
    m9 = m_true.reshape(-1, 9)
    width_img = max(2, len(str(npi)))
    image_ids = np.array(
        [f"s{s + 1:0{max(2, len(str(ns)))}d}_{jj + 1:0{width_img}d}" for s, jj in zip(strip, j)], dtype=object
    )

    bbox = _footprint_bbox(position_true, m_true, cam, zmin, zmax)

    # tie-point grid ------------------------------------------------------------------------
    footprint_area = spec.footprint_along_m * spec.footprint_across_m
    s = math.sqrt(footprint_area / spec.points_per_image)
    gx0, gx1 = bbox[:, 0].min(), bbox[:, 1].max()
    gy0, gy1 = bbox[:, 2].min(), bbox[:, 3].max()
    nx = max(1, int(math.ceil((gx1 - gx0) / s)))
    ny = max(1, int(math.ceil((gy1 - gy0) / s)))
    jit = (rng_tie.uniform(-0.5, 0.5, (ny * nx, 2)) * spec.tie_jitter).clip(-0.4999999, 0.4999999)
    flat = np.arange(ny * nx)
    tx = gx0 + (flat % nx + 0.5 + jit[:, 0]) * s
    ty = gy0 + (flat // nx + 0.5 + jit[:, 1]) * s
    grid_xyz = np.stack([tx, ty, _terrain_height(terrain, tx, ty)], 1)
    grid = {"x0": gx0, "y0": gy0, "s": s, "nx": nx, "ny": ny, "xyz": grid_xyz}
    del jit, tx, ty, flat

    t_p, t_i, t_c, t_r = _tie_observations(grid, position_true, m9, bbox, cam, spec.margin_px)
    n_rays = np.bincount(t_p, minlength=ny * nx)
    keep_grid = np.flatnonzero(n_rays >= 2)
    new_index = np.full(ny * nx, -1, np.int64)
    new_index[keep_grid] = np.arange(len(keep_grid))
    sel = new_index[t_p] >= 0
    t_p, t_i, t_c, t_r = new_index[t_p[sel]], t_i[sel], t_c[sel], t_r[sel]
    tie_xyz = grid_xyz[keep_grid]
    del grid, grid_xyz, n_rays, new_index, sel

    # control and check points ----------------------------------------------------------------
    ax0, ax1 = plan[:, 0].min(), plan[:, 0].max()
    ay0, ay1 = plan[:, 1].min(), plan[:, 1].max()
    if ax1 - ax0 < 1e-6:
        ax0, ax1 = ax0 - 0.2 * spec.footprint_along_m, ax1 + 0.2 * spec.footprint_along_m
    if ay1 - ay0 < 1e-6:
        ay0, ay1 = ay0 - 0.3 * spec.footprint_across_m, ay1 + 0.3 * spec.footprint_across_m
    gcp_xy = np.concatenate(
        [
            _control_layout(rng_gcp, spec.control_points, ax0, ax1, ay0, ay1),
            _stratified(rng_gcp, spec.check_points, ax0, ax1, ay0, ay1),
        ]
    )
    n_gcp = len(gcp_xy)
    for _ in range(50):  # replace the few points seen in fewer than two images
        gcp_xyz = np.stack([gcp_xy[:, 0], gcp_xy[:, 1], _terrain_height(terrain, gcp_xy[:, 0], gcp_xy[:, 1])], 1)
        g_p, g_i, g_c, g_r = _project_all_images(gcp_xyz, position_true, m9, cam, spec.margin_px)
        few = np.flatnonzero(np.bincount(g_p, minlength=n_gcp) < 2)
        if len(few) == 0:
            break
        gcp_xy[few] = np.stack([rng_gcp.uniform(ax0, ax1, len(few)), rng_gcp.uniform(ay0, ay1, len(few))], 1)
    else:
        raise NotSolvableError(
            "simulate_frame_block: could not place the control and check points where at least two "
            "images see them; increase forward_overlap or images_per_strip"
        )

    # all points: control, check, tie ----------------------------------------------------------
    n_tie = len(tie_xyz)
    point_xyz_true = np.concatenate([gcp_xyz, tie_xyz])
    point_role = np.array(["control"] * spec.control_points + ["check"] * spec.check_points + ["tie"] * n_tie, dtype=object)
    point_ids = np.concatenate(
        [_ids("c", spec.control_points, 2), _ids("k", spec.check_points, 2), _ids("t", n_tie, 5)]
    )
    obs_point = np.concatenate([g_p, t_p + n_gcp])
    obs_image = np.concatenate([g_i, t_i])
    order = np.lexsort((obs_point, obs_image))
    obs_point, obs_image = obs_point[order], obs_image[order]
    col_row_true = np.stack([np.concatenate([g_c, t_c])[order], np.concatenate([g_r, t_r])[order]], 1)
    del t_p, t_i, t_c, t_r, order
    col_row_true = _apply_distortion(spec, col_row_true)

    # noise --------------------------------------------------------------------------------
    n_obs = len(obs_point)
    col_row = col_row_true + rng_img_noise.normal(0.0, spec.sigma_px, (n_obs, 2))

    # blunders: tie observations of points with >= 3 rays, one per point, staying inside the image
    n_b = spec.blunders
    blunder_obs = np.zeros(0, np.int64)
    blunder_px = np.zeros((0, 2))
    if n_b:
        rays = np.bincount(obs_point, minlength=len(point_ids))
        angle = rng_blunder.uniform(0.0, 2 * np.pi, n_obs)
        d = spec.blunder_px * np.stack([np.cos(angle), np.sin(angle)], 1)
        moved = col_row + d
        ok = (
            (point_role[obs_point] == "tie")
            & (rays[obs_point] >= 3)
            & (moved[:, 0] >= spec.margin_px) & (moved[:, 0] <= spec.width - 1 - spec.margin_px)
            & (moved[:, 1] >= spec.margin_px) & (moved[:, 1] <= spec.height - 1 - spec.margin_px)
        )
        cand = rng_blunder.permutation(np.flatnonzero(ok))
        _, first = np.unique(obs_point[cand], return_index=True)
        cand = cand[np.sort(first)]
        if len(cand) < n_b:
            raise InputError(
                f"FrameBlockSpec.blunders: expected at most {len(cand)} for this block "
                f"(one per tie point with >= 3 rays), found {n_b}"
            )
        blunder_obs = np.sort(cand[:n_b])
        blunder_px = d[blunder_obs]
        col_row[blunder_obs] += blunder_px
    col_row = np.round(col_row, 3)
    blunder_px = np.round(blunder_px, 3)

    # ground point observations
    point_xyz_written = np.full_like(point_xyz_true, np.nan)
    gnd_sigma = np.array([spec.ground_sigma_xy_m, spec.ground_sigma_xy_m, spec.ground_sigma_z_m])
    point_xyz_written[:n_gcp] = np.round(gcp_xyz + rng_gnd_noise.normal(0.0, 1.0, (n_gcp, 3)) * gnd_sigma, 6)

    # EO observations or approximations
    if spec.gnss_imu:
        pos_err, att_err = spec.gnss_sigma_m, np.deg2rad(spec.imu_sigma_deg)
        position_sigma = np.full((n_img, 3), float(spec.gnss_sigma_m))
        opk_sigma = np.full((n_img, 3), np.deg2rad(spec.imu_sigma_deg))
    else:
        pos_err, att_err = spec.approx_position_error_m, np.deg2rad(spec.approx_attitude_error_deg)
        position_sigma = np.full((n_img, 3), np.nan)
        opk_sigma = np.full((n_img, 3), np.nan)
    # exposure times: strips flown one after the other, a minute's turn between them
    strip_duration = (npi - 1) * spec.base_m / spec.speed_m_s + 60.0
    time_s = np.round(strip * strip_duration + j * spec.base_m / spec.speed_m_s, 6)  # j: the flight order
    observed_position, observed_opk = position_true, opk_true
    gnss_truth = None
    if spec.gnss_imu_recorded:
        rng_gnss = np.random.default_rng(ss.spawn(1)[0])
        shifts = rng_gnss.normal(0.0, spec.gnss_strip_shift_m, (ns, 3)) if spec.gnss_strip_shift_m else np.zeros((ns, 3))
        drifts = (rng_gnss.normal(0.0, spec.gnss_strip_drift_m_s, (ns, 3)) if spec.gnss_strip_drift_m_s
                  else np.zeros((ns, 3)))
        mean_time = np.bincount(strip, weights=time_s) / np.bincount(strip)
        boresight = rotation_matrix(*np.deg2rad(spec.imu_boresight_deg))
        observed_position = (position_true + np.einsum("nji,j->ni", m_true, np.asarray(spec.lever_arm_m, float))
                             + shifts[strip] + drifts[strip] * (time_s - mean_time[strip])[:, None])
        observed_opk = np.stack(opk_from_rotation(np.swapaxes(boresight, -1, -2) @ m_true), axis=1)
        gnss_truth = {"lever_arm_m": list(map(float, spec.lever_arm_m)),
                      "boresight_deg": list(map(float, spec.imu_boresight_deg)),
                      "strips": [f"s{k + 1:0{max(2, len(str(ns)))}d}" for k in range(ns)],
                      "strip_shift_m": shifts.tolist(), "strip_drift_m_s": drifts.tolist()}
    position_written = np.round(observed_position + rng_eo_noise.normal(0.0, pos_err, (n_img, 3)), 6)
    opk_written_deg = np.rad2deg(observed_opk + rng_eo_noise.normal(0.0, att_err, (n_img, 3)))
    opk_written_deg[:, 2] = (opk_written_deg[:, 2] + 180.0) % 360.0 - 180.0
    opk_written_deg = np.round(opk_written_deg, 8)
    opk_written = np.deg2rad(opk_written_deg)

    # statistics ------------------------------------------------------------------------------
    fwd, side = _achieved_overlaps(spec, position_true, m_true, cam, strip, bbox)
    rays_per_point = np.bincount(obs_point, minlength=len(point_ids))
    obs_per_image = np.bincount(obs_image, minlength=n_img)
    stats = {
        "gsd_m": spec.gsd_m,
        "footprint_along_m": spec.footprint_along_m,
        "footprint_across_m": spec.footprint_across_m,
        "base_m": spec.base_m,
        "strip_spacing_m": spec.strip_spacing_m,
        "base_to_height": spec.base_m / H,
        "flying_height_above_mean_terrain_m": H,
        "perspective_centre_z_m": z_c,
        "achieved_forward_overlap": fwd,
        "achieved_side_overlap": side,
        "tie_grid_spacing_m": s,
        "images": int(n_img),
        "points": int(len(point_ids)),
        "tie_points": int(n_tie),
        "control_points": int(spec.control_points),
        "check_points": int(spec.check_points),
        "image_observations": int(n_obs),
        "mean_rays_per_tie_point": float(rays_per_point[n_gcp:].mean()) if n_tie else 0.0,
        "mean_observations_per_image": float(obs_per_image.mean()),
        "min_observations_per_image": int(obs_per_image.min()),
        "blunders": int(len(blunder_obs)),
    }

    block = SimulatedBlock(
        spec=spec,
        out_dir=None if out_dir is None else Path(out_dir),
        image_ids=image_ids,
        image_strip=strip,
        position_true=position_true,
        opk_true_rad=opk_true,
        position_written=position_written,
        opk_written_rad=opk_written,
        position_sigma_m=position_sigma,
        opk_sigma_rad=opk_sigma,
        point_ids=point_ids,
        point_role=point_role,
        point_xyz_true=point_xyz_true,
        point_xyz_written=point_xyz_written,
        obs_point=obs_point,
        obs_image=obs_image,
        col_row_true=col_row_true,
        col_row=col_row,
        blunder_obs=blunder_obs,
        blunder_px=blunder_px,
        terrain=terrain,
        stats=stats,
        time_s=time_s,
        gnss_truth=gnss_truth,
    )
    if out_dir is not None:
        _write(block, opk_written_deg)
    return block


# ---------------------------------------------------------------------------------------
# writers
# ---------------------------------------------------------------------------------------


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8", newline="\n")
    tmp.replace(path)


def _fmt_sigma(x):
    return "" if not np.isfinite(x) else repr(float(x))


def distortion_truth(spec: FrameBlockSpec):
    """(model, conventional values, internal values) of the simulated distortion, or None."""
    model = model_for(spec.distortion, spec.distortion_degree)
    if model is None:
        return None
    geometry = FocalPlaneGeometry.from_format(spec.width, spec.height, spec.pixel_size_mm)
    values = np.array([float(spec.distortion_values.get(name, 0.0)) for name in model.parameter_names])
    return model, values, model.to_internal(values, geometry)


def _apply_distortion(spec: FrameBlockSpec, col_row: np.ndarray) -> np.ndarray:
    """Distorted image positions: the measured x with x + dx(x) = x_ideal (the chapter's sign).

    The distortion is the additional-parameter set ``spec.distortion`` with the conventional
    values ``spec.distortion_values`` (others 0), so adjusting with the same set recovers them.
    """
    truth = distortion_truth(spec)
    if truth is None:
        return col_row
    model, _, internal = truth
    geometry = FocalPlaneGeometry.from_format(spec.width, spec.height, spec.pixel_size_mm)
    cx, cy = (spec.width - 1) / 2.0, (spec.height - 1) / 2.0
    xy = np.stack([(col_row[:, 0] - cx) * spec.pixel_size_mm, (cy - col_row[:, 1]) * spec.pixel_size_mm], 1)
    interior = [spec.focal_length_mm, *spec.principal_point_mm]
    distorted = model.distort(xy, interior, internal, geometry)
    out = np.stack([distorted[:, 0] / spec.pixel_size_mm + cx, cy - distorted[:, 1] / spec.pixel_size_mm], 1)
    outside = (out < -0.5) | (out > np.array([spec.width, spec.height]) - 0.5)
    if np.any(outside):
        raise InputError(
            f"FrameBlockSpec.distortion_values: the distortion moves {int(outside.any(axis=1).sum())} image points off "
            f"the image; increase margin_px (now {spec.margin_px}) or reduce the distortion"
        )
    return out


def _write(block: SimulatedBlock, opk_written_deg) -> None:
    spec = block.spec
    out = block.out_dir
    truth = out / "truth"
    truth.mkdir(parents=True, exist_ok=True)

    name = spec.name or (
        f"Synthetic frame block {spec.strips} x {spec.images_per_strip} "
        f"({'GNSS/IMU' if spec.gnss_imu else 'approximate EO'}, seed {spec.seed})"
    )
    document = {
        "format": 1, "name": name, "crs": "local",
        "defaults": {"image_sigma": float(spec.sigma_px)},
        "adjustment": {"max_iterations": int(spec.max_iterations), "robust": spec.robust, "snooping": bool(spec.snooping)},
        "cameras": [{"id": spec.camera_id, "type": "frame", "focal_length": float(spec.focal_length_mm),
                     "pixel_size": float(spec.pixel_size_mm), "width": int(spec.width), "height": int(spec.height),
                     "principal_point": [float(v) for v in spec.principal_point_mm], "self_calibration": "none",
                     "free": []}],
    }
    if spec.gnss_imu_recorded:
        free = [n for n in ("lever_arm", "boresight") if n in spec.gnss_imu_free]
        document["gnss_imu"] = {
            "lever_arm": [0.0] * 3 if "lever_arm" in free else [float(v) for v in spec.lever_arm_m],
            "boresight": [0.0] * 3 if "boresight" in free else [float(v) for v in spec.imu_boresight_deg],
            "free": free, "strip_correction": spec.strip_correction}
        _write_text(truth / "gnss_imu.json", json.dumps(block.gnss_truth, indent=2) + "\n")
    _write_text(out / "project.toml", toml_text(
        document, "Synthetic aerial frame block written by pushbroom.simulate.frame_block; truth in truth/"))
    truth_ap = distortion_truth(spec)
    if truth_ap is not None:
        model, values, _ = truth_ap
        record = {"set": model.name, "degree": model.degree, "camera": spec.camera_id,
                  "values": {n: float(v) for n, v in zip(model.parameter_names, values)},
                  "units": dict(zip(model.parameter_names, model.parameter_units))}
        _write_text(truth / "distortion.json", json.dumps(record, indent=2) + "\n")

    cam = spec.camera_id
    ids = block.image_ids.tolist()

    # images.csv
    pos = block.position_written
    sig_p, sig_a = block.position_sigma_m, np.rad2deg(block.opk_sigma_rad)
    row_fmt = f"%s,%s,{_METRE},{_METRE},{_METRE},{_DEGREE},{_DEGREE},{_DEGREE},%s,%s,%s,%s,%s,%s"
    header = "image,camera,x,y,z,omega,phi,kappa,sigma_x,sigma_y,sigma_z,sigma_omega,sigma_phi,sigma_kappa"
    recorded = spec.gnss_imu_recorded
    strip_names = block.gnss_truth["strips"] if recorded else None
    lines = [header + (",strip,time" if recorded else "") + "\n"]
    for i in range(block.n_images):
        lines.append(
            row_fmt % (ids[i], cam, *pos[i], *opk_written_deg[i], *(_fmt_sigma(v) for v in sig_p[i]), *(_fmt_sigma(v) for v in sig_a[i]))
            + (f",{strip_names[block.image_strip[i]]},{float(block.time_s[i])!r}" if recorded else "") + "\n"
        )
    _write_text(out / "images.csv", "".join(lines))

    # image_points.csv, formatted in chunks to bound memory
    path = out / "image_points.csv"
    tmp = path.with_name(path.name + ".tmp")
    fmt = f"%s,%s,{_PIXEL},{_PIXEL}\n"
    with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("point,image,col,row\n")
        for a in range(0, block.n_observations, 200_000):
            sl = slice(a, a + 200_000)
            pid = block.point_ids[block.obs_point[sl]].tolist()
            iid = block.image_ids[block.obs_image[sl]].tolist()
            cr = block.col_row[sl]
            fh.write("".join(map(fmt.__mod__, zip(pid, iid, cr[:, 0].tolist(), cr[:, 1].tolist()))))
    tmp.replace(path)

    # ground_points.csv
    gcp = np.flatnonzero(block.point_role != "tie")
    sx, sz = repr(float(spec.ground_sigma_xy_m)), repr(float(spec.ground_sigma_z_m))
    fmt = f"%s,{_METRE},{_METRE},{_METRE},%s,%s,%s,%s\n"
    lines = ["point,x,y,z,sigma_x,sigma_y,sigma_z,role\n"]
    for p in gcp:
        lines.append(fmt % (block.point_ids[p], *block.point_xyz_written[p], sx, sx, sz, block.point_role[p]))
    _write_text(out / "ground_points.csv", "".join(lines))

    # truth/images.csv
    opk_true_deg = np.rad2deg(block.opk_true_rad)
    fmt = f"%s,%s,{_METRE},{_METRE},{_METRE},{_TRUE_DEGREE},{_TRUE_DEGREE},{_TRUE_DEGREE}\n"
    lines = ["image,camera,x,y,z,omega,phi,kappa\n"]
    for i in range(block.n_images):
        lines.append(fmt % (ids[i], cam, *block.position_true[i], *opk_true_deg[i]))
    _write_text(truth / "images.csv", "".join(lines))

    # truth/points.csv
    fmt = f"%s,{_METRE},{_METRE},{_METRE},%s\n"
    xyz = block.point_xyz_true
    body = "".join(
        map(fmt.__mod__, zip(block.point_ids.tolist(), xyz[:, 0].tolist(), xyz[:, 1].tolist(), xyz[:, 2].tolist(), block.point_role.tolist()))
    )
    _write_text(truth / "points.csv", "point,x,y,z,role\n" + body)

    # truth/blunders.csv
    fmt = f"%s,%s,{_PIXEL},{_PIXEL}\n"
    lines = ["point,image,d_col,d_row\n"]
    for o, d in zip(block.blunder_obs, block.blunder_px):
        lines.append(fmt % (block.point_ids[block.obs_point[o]], block.image_ids[block.obs_image[o]], *d))
    _write_text(truth / "blunders.csv", "".join(lines))

    # truth/spec.json
    doc = {
        "description": (
            "Synthetic aerial frame block (pushbroom.simulate.frame_block). The project files hold "
            "noisy observations; truth/ holds the true EO (images.csv, degrees), the true points "
            "(points.csv), the blunders added to image_points.csv (blunders.csv, px, on top of the "
            "noise) and this spec. Control and check coordinates in ground_points.csv are truth + "
            "noise of the given sigmas."
        ),
        # the distortion and GNSS/IMU fields only when used, so blocks without them keep their earlier spec.json
        "spec": {f.name: getattr(spec, f.name) for f in fields(spec)
                 if (spec.distortion != "none" or not f.name.startswith("distortion"))
                 and (spec.gnss_imu_recorded or f.name not in _GNSS_IMU_FIELDS)},
        "derived": block.stats,
        "terrain": {
            "formula": "Z = base + amplitude * sum_i weights[i] * sin(wavenumbers[i] . (X, Y) + phases[i])",
            **block.terrain,
        },
    }
    _write_text(truth / "spec.json", json.dumps(doc, indent=2, default=_json_default) + "\n")


#: The fields of :class:`FrameBlockSpec` for GNSS/IMU observations as recorded.
_GNSS_IMU_FIELDS = ("lever_arm_m", "imu_boresight_deg", "gnss_strip_shift_m", "gnss_strip_drift_m_s", "speed_m_s",
                    "gnss_imu_free", "strip_correction")


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


# ---------------------------------------------------------------------------------------
# demo
# ---------------------------------------------------------------------------------------

def demo_spec() -> FrameBlockSpec:
    """Spec of the bundled demo block ``pushbroom/data/demo_frame`` (a new instance each call)."""
    return FrameBlockSpec(
        strips=3,
        images_per_strip=6,
        points_per_image=60,
        control_points=6,
        check_points=10,
        gnss_imu=True,
        name="Demo frame block: 3 strips x 6 DMC images, GSD 10 cm, GNSS/IMU, 6 control, 10 check",
        seed=2024,
    )


def write_demo_block(out_dir) -> SimulatedBlock:
    """Write the small bundled demo block (3 strips x 6 images, ~60 points per image, 6 control,
    10 check points, GNSS/IMU EO observations) into ``out_dir``; deterministic.

    The committed copy in ``pushbroom/data/demo_frame`` is exactly ``write_demo_block(that_dir)``.
    """
    return simulate_frame_block(demo_spec(), out_dir)
