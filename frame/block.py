"""In-memory description of a frame block: what a project folder says, validated, as arrays.

A block is pure data (no solving): cameras, images with approximate EO and optional GNSS/IMU
observations of it, ground points with their roles, and image observations.  The reader of the
project folder builds it; the bundle model turns it into a least-squares problem.

Sigma convention (docs/project-format.md), used by every ``*_sigma`` array here:
``nan`` leaves the value free (an approximation only), ``0`` fixes it, a positive number makes
it a weighted observation with that standard deviation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InputError

__all__ = [
    "FrameCameraSpec",
    "ImageTable",
    "GroundPointTable",
    "ImageObservationTable",
    "AdjustmentSettings",
    "FrameBlock",
]


@dataclass
class FrameCameraSpec:
    """Interior orientation of a frame camera as given in ``project.toml``.

    Focal-plane coordinates (mm, docs/project-format.md): x = (col - (width - 1)/2) * pixel_size,
    y = ((height - 1)/2 - row) * pixel_size; the principal point (x0, y0) is in that system.

    ``interior_sigma_mm`` holds the sigma convention for (focal_length, x0, y0): by default all
    three are fixed (0); names listed in ``free`` become free (nan) unless a positive sigma makes
    them weighted observations (the second algorithm of the ISPRS 1980 paper).

    ``self_calibration`` names an additional-parameter set (:mod:`frame.self_calibration`), of
    degree ``self_calibration_degree`` where the set has one; ``self_calibration_values`` and
    ``self_calibration_sigma`` (conventional units of the set, sigma convention of the module)
    hold its parameters.  ``earth_curvature`` and ``refraction`` ask for the known corrections
    of :mod:`frame.systematic_errors`; they are applied only when the block's computation frame
    is a map projection (``FrameBlock.object_space``).
    """

    id: str
    focal_length_mm: float
    pixel_size_mm: float
    width: int
    height: int
    principal_point_mm: tuple = (0.0, 0.0)
    self_calibration: str = "none"
    interior_sigma_mm: np.ndarray = field(default_factory=lambda: np.zeros(3))
    self_calibration_degree: int | None = None
    self_calibration_values: np.ndarray | None = None
    self_calibration_sigma: np.ndarray | None = None
    earth_curvature: bool = False
    refraction: bool = False

    @property
    def interior_mm(self) -> np.ndarray:
        """(focal_length, x0, y0) in mm."""
        return np.array([self.focal_length_mm, *self.principal_point_mm], dtype=float)

    def additional_parameter_model(self):
        """The self-calibration set of this camera (:func:`frame.self_calibration.model_for`), or None."""
        from .self_calibration import model_for

        return model_for(self.self_calibration, self.self_calibration_degree)

    @property
    def focal_plane_geometry(self):
        """:class:`frame.self_calibration.FocalPlaneGeometry` of the pixel array."""
        from .self_calibration import FocalPlaneGeometry

        return FocalPlaneGeometry.from_format(self.width, self.height, self.pixel_size_mm)

    def additional_parameters(self):
        """(values, sigmas) of the set's parameters in conventional units, shape (n,) each.

        Defaults: values 0, sigmas 0 (fixed: a set without free parameters applies the given
        values as a known calibration).  Sigma convention of the module.
        """
        model = self.additional_parameter_model()
        n = 0 if model is None else model.n_parameters
        values = np.zeros(n) if self.self_calibration_values is None else np.asarray(self.self_calibration_values, float)
        sigma = np.zeros(n) if self.self_calibration_sigma is None else np.asarray(self.self_calibration_sigma, float)
        if values.shape != (n,) or sigma.shape != (n,):
            raise InputError(
                f"camera {self.id!r}: self-calibration {self.self_calibration!r} has {n} parameters, found "
                f"{values.size} values and {sigma.size} sigmas"
            )
        return values, sigma


@dataclass
class ImageTable:
    """Frame images: ids, camera of each, approximate EO and the sigmas of its observations.

    Attributes
    ----------
    ids, camera_ids : ndarray of str, shape (n,)
    position : ndarray, shape (n, 3)
        Perspective centre X_c, Y_c, Z_c in metres.
    opk_rad : ndarray, shape (n, 3)
        omega, phi, kappa in radians.
    position_sigma : ndarray, shape (n, 3)
        Metres, sigma convention of the module.
    opk_sigma_rad : ndarray, shape (n, 3)
        Radians, sigma convention of the module.
    position_covariance : ndarray, shape (n, 3, 3), or None
        m^2: the full covariance of a GNSS position whose components are correlated (all nan
        for an image without one).  Only the weighted coordinates (sigma > 0) take part: their
        variances must be the squares of ``position_sigma``, and a coordinate that is free or
        fixed must not be correlated with another (0 or nan off the diagonal).
    strip_ids : ndarray of str, shape (n,), or None
        The flight line of each image, for per-strip GNSS corrections (:mod:`frame.gnss_imu`).
    time_s : ndarray, shape (n,), or None
        The exposure time of each image (s), for the strips' GNSS drift.
    """

    ids: np.ndarray
    camera_ids: np.ndarray
    position: np.ndarray
    opk_rad: np.ndarray
    position_sigma: np.ndarray
    opk_sigma_rad: np.ndarray
    position_covariance: np.ndarray | None = None
    strip_ids: np.ndarray | None = None
    time_s: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ids)


@dataclass
class GroundPointTable:
    """Ground points with given coordinates: ``role`` is ``"control"`` or ``"check"``.

    ``sigma`` (metres, shape (n, 3)) follows the sigma convention; for check points it is
    kept for the record but the coordinates are withheld from the adjustment.
    ``covariance`` (m^2, shape (n, 3, 3), optional) is the full covariance of control
    coordinates that are correlated (all nan for a point without one), under the rules of
    ``ImageTable.position_covariance``.
    """

    ids: np.ndarray
    xyz: np.ndarray
    sigma: np.ndarray
    role: np.ndarray
    covariance: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ids)

    def subset(self, rows) -> "GroundPointTable":
        """The points ``rows`` (indices or a mask), every field with them."""
        return GroundPointTable(ids=np.asarray(self.ids)[rows], xyz=np.asarray(self.xyz)[rows],
                                sigma=np.asarray(self.sigma)[rows], role=np.asarray(self.role)[rows],
                                covariance=None if self.covariance is None else np.asarray(self.covariance)[rows])


@dataclass
class ImageObservationTable:
    """Measured image coordinates: point id, image id, (col, row) in px and sigma in px."""

    point_ids: np.ndarray
    image_ids: np.ndarray
    col_row: np.ndarray
    sigma_px: np.ndarray

    def __len__(self) -> int:
        return len(self.point_ids)


@dataclass
class AdjustmentSettings:
    """The ``[adjustment]`` table of ``project.toml``.

    robust : {"none", "huber", "seed"}
        ``seed`` is the course chapter's weight function p = 1 / (1 + (a |v|)^b) with
        ``robust_a``, ``robust_b`` applied to standardised residuals; ``huber`` uses ``huber_k``.
    snooping : bool
        Baarda data snooping with critical value ``snooping_critical`` (3.29 by default).
    variance_components : bool
        Estimate one variance factor per observation group (image points per camera or sensor,
        GNSS positions, IMU attitudes, control points, each constraint group) by Foerstner's
        iteration (:mod:`frame.adjustment.variance_components`).
    """

    max_iterations: int = 50
    robust: str = "none"
    robust_a: float = 1.0 / 3.0
    robust_b: float = 4.0
    huber_k: float = 1.5
    snooping: bool = False
    snooping_critical: float = 3.29
    snooping_max_removed: int = 50
    tolerance: float = 1e-8
    variance_components: bool = False


@dataclass
class FrameBlock:
    """A validated frame block in one Cartesian computation frame (metres, Z up).

    ``computation_frame`` links that frame to the user's CRS when ``crs`` is not ``"local"``:
    any object with ``from_frame(xyz)`` (points back to the user's CRS) that the readers and
    writers of the project folder use; the adjustment itself never looks at it.

    ``satellite`` holds the satellite images of the block (a
    ``pushbroom.satellite.block.SatelliteImages``: sensors, images with their models, their
    image points), or None.  A block of satellite images only has no cameras, images or
    observations of its own; any other block needs at least one camera.
    """

    name: str
    crs: str
    cameras: dict
    images: ImageTable
    ground_points: GroundPointTable
    observations: ImageObservationTable
    settings: AdjustmentSettings = field(default_factory=AdjustmentSettings)
    default_image_sigma_px: float = 0.5
    computation_frame: object = None
    #: "cartesian" (crs = "local", or a CRS converted to a Cartesian frame) or "map_projection"
    #: (map-projection easting/northing with heights, computed as if Cartesian): only the latter
    #: gets the earth curvature and refraction corrections of the cameras that ask for them.
    object_space: str = "cartesian"
    # pushbroom.satellite.block.SatelliteImages (frame never imports pushbroom: a string annotation)
    satellite: SatelliteImages | None = None  # noqa: F821
    #: How the GNSS/IMU observations of images.csv were recorded (:class:`frame.gnss_imu.FrameGnssImu`:
    #: lever arm, strip shift and drift, boresight); None: of the perspective centre and the camera.
    gnss_imu: object = None

    def __post_init__(self):
        if not self.cameras and self.satellite is None:
            raise InputError(f"FrameBlock {self.name!r}: expected at least one camera, found none (a block without "
                             "frame cameras is accepted only with satellite images)")
