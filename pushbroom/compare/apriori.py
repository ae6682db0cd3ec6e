"""The a priori rigorous model of every image, and an RPC fitted to it (the ``rpc`` model of compare).

The a priori model is the sensor model with the navigation data as given, before any
adjustment:

- a line image of a pushbroom project: its CCD line of the strip's sensor, flown along the
  strip's GNSS/IMU samples (:class:`pushbroom.linescan.SampledTrajectory`, Lagrange
  interpolation), no boresight, no trajectory correction;
- a frame image: the camera's (f, x0, y0) and the image's position and omega, phi, kappa of
  ``images.csv`` (collinearity; images without a complete a priori EO have no a priori model).

For every image an RPC00B is fitted terrain-independently (:func:`pushbroom.rpc.fit.fit_rpc_to_sensor`)
over the image: a grid of its pixels localized on height layers from the lowest to the highest
ellipsoidal height of the block's points, extended by the heights' margin, in the longitude and
latitude of :class:`.geodetic.GeodeticMapping`.
The fit report (max and RMS error in pixels on the independent denser grid) says how well a
cubic rational function follows the sensor: for a satellite strip to far below a pixel, for an
airborne line image not at all, as the aircraft's attitude changes within the strip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.camera import FrameCamera
from frame.collinearity import image_ray, project_to_focal_plane
from frame.errors import NotSolvableError
from frame.rotation import rotation_matrix

from ..linescan.image_model import line_image_model
from ..linescan.sensor import image_datation
from ..rpc.fit import fit_rpc_to_sensor

__all__ = ["AprioriImage", "apriori_images", "fit_image_rpc", "ImageRpc"]


@dataclass
class AprioriImage:
    """One image's a priori model in block coordinates (m) and pixels.

    ``project(xyz (n, 3)) -> (n, 2)`` col, row (NaN where not imaged);
    ``localize(col (n,), row (n,), z (n,)) -> xyz (n, 3)`` (NaN where the ray misses);
    ``size`` = (columns, rows) of the image.
    """

    image_id: str
    project: object
    localize: object
    size: tuple


def _line_image(block, k):
    images = block.images
    sensor = block.sensors[str(images.sensor_ids[k])]
    line = str(images.line_ids[k])
    timing = images.timing(k)
    strip = next(s for s in block.strips if s.id == str(images.strip_ids[k]))
    trajectory = strip.samples
    rows = int(images.rows[k])
    datation = image_datation(sensor, timing)
    if rows <= 0:  # unknown: the rows the trajectory covers
        rows = int(np.floor(float(datation.row(trajectory.time_span[1])))) + 1
    first = max(0.0, float(np.ceil(datation.row(trajectory.time_span[0]))))
    model = line_image_model(sensor, line, timing, trajectory, rows)

    def project(xyz):
        res = model.project(np.asarray(xyz, dtype=float).reshape(-1, 3))
        return np.stack([res.col, res.row], axis=1)

    def localize(col, row, z):
        return model.localize(col, row, z).xyz

    return AprioriImage(str(images.ids[k]), project, localize, (sensor.detectors, rows, first))


def _frame_image(block, k):
    images = block.images
    camera = FrameCamera.from_spec(block.cameras[str(images.camera_ids[k])])
    position = np.asarray(images.position[k], dtype=float)
    opk = np.asarray(images.opk_rad[k], dtype=float)
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(opk))):
        return None
    rotation = rotation_matrix(*opk)
    f = camera.focal_length_mm
    pp = camera.principal_point_mm

    def project(xyz):
        xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
        fp = project_to_focal_plane(xyz, position, rotation, f, pp)
        col_row = camera.focal_plane_to_pixel(fp.xy_mm)
        col_row[~fp.in_front] = np.nan
        outside = np.any((col_row < -0.5) | (col_row > np.array([camera.width, camera.height]) - 0.5), axis=1)
        col_row[outside] = np.nan
        return col_row

    def localize(col, row, z):
        d = image_ray(camera.pixel_to_focal_plane(np.stack([col, row], axis=1)), rotation, f, pp)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (np.asarray(z, dtype=float) - position[2]) / d[:, 2]
        xyz = position + s[:, None] * d
        xyz[~(s > 0)] = np.nan
        return xyz

    return AprioriImage(str(images.ids[k]), project, localize, (camera.width, camera.height, 0.0))


def apriori_images(block) -> list:
    """The a priori model of every image of ``block`` (None for frame images without an a priori EO)."""
    if hasattr(block, "strips"):
        return [_line_image(block, k) for k in range(len(block.images))]
    return [_frame_image(block, k) for k in range(len(block.images))]


@dataclass
class ImageRpc:
    """An RPC fitted to one image's a priori model, with its fit report (None and a reason on failure).

    ``unusable``: the fit succeeded but its report is worse than the comparison's threshold
    (:meth:`judged`): ``rpc`` is None, ``report`` kept, ``reason`` says why.
    """

    rpc: object
    report: object
    reason: str = ""
    unusable: bool = False

    def judged(self, max_error_px: float) -> "ImageRpc":
        """This fit, or an unusable one when its check grid's maximum error exceeds ``max_error_px``."""
        if self.rpc is None or self.report is None or self.report.max_error_px <= max_error_px:
            return self
        return ImageRpc(None, self.report, f"RPC unusable: its fit to the a priori model errs by more than "
                                           f"{max_error_px:g} px (--rpc-max-fit-error-px)", unusable=True)


class _AprioriSensor:
    """An a priori model through the sensor interface (block coordinates, planes Z = z), for
    :class:`pushbroom.georef.adapters.GeodeticSensor`."""

    def __init__(self, image: AprioriImage):
        self.image = image
        self.width, self.height = int(image.size[0]), int(image.size[1])

    def project(self, x, y, z):
        col_row = self.image.project(np.column_stack([x, y, z]))
        return col_row[:, 0], col_row[:, 1], np.all(np.isfinite(col_row), axis=1)

    def localize(self, col, row, z):
        xyz = self.image.localize(col, row, z)
        return xyz[:, 0], xyz[:, 1], np.all(np.isfinite(xyz), axis=1)


def fit_image_rpc(image: AprioriImage, mapping, heights, **fit_options) -> ImageRpc:
    """Fit an RPC00B to the image's a priori model over the image (see the module docstring).

    The fit is :func:`pushbroom.rpc.fit.fit_rpc_to_sensor` of the image seen in geodetic
    coordinates (:class:`pushbroom.georef.adapters.GeodeticSensor`), its grid's rows from the
    first one the trajectory covers.

    Parameters
    ----------
    image : AprioriImage or None
    mapping : GeodeticMapping
        Block coordinates <-> lon, lat, h.
    heights : (float, float)
        Lowest and highest ellipsoidal height (m) the RPC must cover (:func:`pushbroom.rpc.fit.height_range` of the
        points' heights through ``mapping``).
    **fit_options
        Passed to :func:`pushbroom.rpc.fit.fit_rpc_to_sensor` (grid, check_grid, regularisation).
    """
    from ..georef.adapters.geodetic import GeodeticSensor

    if image is None:
        return ImageRpc(None, None, "no a priori exterior orientation (position and angles) in images.csv")
    try:
        rpc, report = fit_rpc_to_sensor(GeodeticSensor(_AprioriSensor(image), mapping), heights,
                                        first_row=image.size[2], **fit_options)
    except NotSolvableError as exc:
        return ImageRpc(None, None, str(exc))
    return ImageRpc(rpc, report)
