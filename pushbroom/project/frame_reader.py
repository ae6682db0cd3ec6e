"""The frame part of a project (docs/project-format.md): ``[[cameras]]``, ``images.csv`` and their image points.

A plugin of :func:`pushbroom.project.read_project`: :func:`read_frame_part` reads the cameras
and the images through the declarations of :mod:`.schema` (keys, types, ranges) and adds what
needs context: the ``free`` names and the tables of the camera's self-calibration set, a camera
id of ``images.csv`` that ``project.toml`` defines, an image point inside its image.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from frame.block import FrameCameraSpec, ImageObservationTable, ImageTable
from frame.self_calibration import DEGREE_SETS, MIN_DEGREE, model_for

from .correlations import covariance_of_rows
from .navigation import read_attitudes
from .parts import ImagePart
from .schema import (
    CAMERA,
    FRAME_FREE,
    GNSS_IMU,
    IMAGES,
    PROJECT,
    SELF_CALIBRATION_DEGREE_MAXIMUM,
    SELF_CALIBRATION_SIGMA,
    SELF_CALIBRATION_VALUE,
    SIGMA_MM,
    coordinate_cells,
)
from .validation import Array, Integer, KeyPath, Names, ParameterTable, describe

__all__ = ["FramePart", "read_frame_part", "read_cameras", "empty_frame_part", "PUSHBROOM_REFUSAL"]

PUSHBROOM_REFUSAL = (
    "a pushbroom project needs [[sensors]] (type = \"linescan\") in project.toml and strips.csv "
    "beside trajectory.csv; frame cameras are [[cameras]] with type = \"frame\""
)


@dataclass
class FramePart(ImagePart):
    """The frame cameras (id -> :class:`FrameCameraSpec`) and images of a project."""

    cameras: dict
    images: ImageTable
    lines: np.ndarray  # line of each image in images.csv
    file: str = IMAGES.file
    gnss_imu: object = None  # frame.gnss_imu.FrameGnssImu of [gnss_imu], or None

    def observations(self, points, rows: np.ndarray) -> ImageObservationTable:
        """The image points ``rows`` of ``points`` (all of frame images), checked inside their images."""
        camera_of_image = self.images.camera_ids[points.index_in(self.images.ids, rows)]
        size = np.zeros((len(rows), 2))
        for camera in self.cameras.values():
            size[camera_of_image == camera.id] = (camera.width, camera.height)
        points.check_inside(rows, size, lambda k: f"image {str(points.image_ids[rows[k]])!r} of camera "
                                                  f"{str(camera_of_image[k])!r}")
        return points.take(rows)


def read_frame_part(context) -> FramePart:
    """``[[cameras]]`` of ``project.toml`` and ``images.csv`` (a :class:`FramePart`)."""
    cameras = read_cameras(context.config, context.at)
    gnss = read_gnss_imu(context.config, context.at)
    images, lines = _read_images(context, cameras, gnss)
    return FramePart(cameras, images, lines, gnss_imu=gnss)


def read_cameras(config: dict, at: KeyPath) -> dict:
    """Every ``[[cameras]]`` table of ``project.toml``, by id (ids unique; at least one table)."""
    if "cameras" not in config:
        raise at.key("cameras").error(f"missing required key 'cameras': expected {PROJECT.key('cameras').spec.expected()}")
    result, first = {}, {}
    for index, table in enumerate(PROJECT.get(config, "cameras", at)):
        where = at.key("cameras").index(index)
        camera = _read_camera(table, where)
        if camera.id in result:
            raise where.key("id").error(f"expected each camera id once, found {camera.id!r} again "
                                        f"(first at cameras[{first[camera.id]}].id)")
        result[camera.id], first[camera.id] = camera, index
    return result


def _read_camera(table: dict, at: KeyPath) -> FrameCameraSpec:
    CAMERA.check(table, at)
    camera_id = CAMERA.get(table, "id", at)
    kind = CAMERA.get(table, "type", at)
    if kind != "frame":
        raise at.key("type").error(f'expected type = "frame", found {describe(kind)}: {PUSHBROOM_REFUSAL}')
    model, degree = _read_self_calibration(table, at)
    interior_sigma = _interior_sigma(table, at, model)
    ap_values, ap_sigma = _additional_parameters(table, at, model, interior_sigma)
    spec = FrameCameraSpec(
        id=camera_id,
        focal_length_mm=CAMERA.get(table, "focal_length", at),
        pixel_size_mm=CAMERA.get(table, "pixel_size", at),
        width=CAMERA.get(table, "width", at),
        height=CAMERA.get(table, "height", at),
        principal_point_mm=tuple(CAMERA.get(table, "principal_point", at)),
        self_calibration="none" if model is None else model.name,
        interior_sigma_mm=interior_sigma,
        self_calibration_degree=degree,
        self_calibration_values=ap_values,
        self_calibration_sigma=ap_sigma,
        earth_curvature=CAMERA.get(table, "earth_curvature", at),
        refraction=CAMERA.get(table, "refraction", at),
    )
    if model is not None:
        # A set may hold only for some values (radial_tangential inverts a polynomial over the format).
        reason = model.check_values(ap_values, spec.interior_mm, spec.focal_plane_geometry)
        if reason is not None:
            raise at.key("self_calibration_values").error(
                f"expected values of the set {json.dumps(model.name)} usable over the whole image, found {reason}")
    return spec


def _read_self_calibration(table: dict, at: KeyPath):
    """The camera's additional-parameter set and its degree (docs/self-calibration.md)."""
    name = CAMERA.get(table, "self_calibration", at)
    degree = None
    if "self_calibration_degree" in table:
        where = at.key("self_calibration_degree")
        if name not in DEGREE_SETS:
            raise where.error(
                f"expected no self_calibration_degree for self_calibration = {json.dumps(name)} (only "
                f"{' and '.join(json.dumps(n) for n in DEGREE_SETS)} have a degree), found "
                f"{describe(table['self_calibration_degree'])}")
        degree = Integer(MIN_DEGREE[name], SELF_CALIBRATION_DEGREE_MAXIMUM).read(table["self_calibration_degree"], where)
    model = model_for(name, degree)
    return model, (None if model is None else model.degree)


def _parameter_table(table: dict, key: str, at: KeyPath, model, *, sigma: bool) -> dict:
    """``[cameras.self_calibration_values]`` or ``_sigma``: the set's parameter = number."""
    where = at.key(key)
    value = CAMERA.get(table, key, at)
    if not isinstance(value, dict):
        raise where.error(f"expected a table [{where.path}] of parameter = number, found {describe(value)}")
    if value and model is None:
        raise where.error(f"expected no [{where.path}] without a self-calibration set (self_calibration = \"none\"), "
                          "found one")
    if model is None:
        return {}
    return ParameterTable(model.parameter_names, SELF_CALIBRATION_SIGMA if sigma else SELF_CALIBRATION_VALUE,
                          f"parameter {{name}} of the set {json.dumps(model.name)}").read(value, where)


def _additional_parameters(table: dict, at: KeyPath, model, interior: np.ndarray):
    """Values (default 0) and sigmas of the set's parameters, conventional units.

    Sigma: 0 (fixed) by default, nan (free) for names in ``free`` (``"self_calibration"`` frees
    them all), and a ``[cameras.self_calibration_sigma]`` entry overrides both (> 0 weighted).
    """
    values_given = _parameter_table(table, "self_calibration_values", at, model, sigma=False)
    sigma_given = _parameter_table(table, "self_calibration_sigma", at, model, sigma=True)
    if model is None:
        return None, None
    names = model.parameter_names
    values = np.array([values_given.get(n, 0.0) for n in names])
    sigma = np.zeros(len(names))
    free = CAMERA.get(table, "free", at)
    for i, n in enumerate(names):
        if n in free or "self_calibration" in free:
            sigma[i] = np.nan
        if n in sigma_given:
            sigma[i] = sigma_given[n]
    if model.name == "gruen":
        for ap_index, int_index, label in ((0, 1, "principal_point"), (1, 2, "principal_point"), (2, 0, "focal_length")):
            if sigma[ap_index] != 0 and interior[int_index] != 0:
                raise at.key("free").error(
                    f"expected only one of {names[ap_index]!r} (gruen set) and {label!r} to be estimated: "
                    f"they are the same correction of the interior orientation, and estimating both makes the "
                    f"normal equations singular; found both free or weighted")
    return values, sigma


def _interior_sigma(table: dict, at: KeyPath, model=None) -> np.ndarray:
    """Sigmas of (focal_length, x0, y0) in mm: 0 (fixed) by default, nan if in ``free``,
    and a given ``focal_length_sigma`` / ``principal_point_sigma`` overrides both."""
    sigma = np.zeros(3)
    choices = FRAME_FREE if model is None else FRAME_FREE + ("self_calibration",) + model.parameter_names
    hint = "" if model is not None else " (additional parameters need a set: self_calibration = \"brown\", ...)"
    for name in Names(choices).read(CAMERA.get(table, "free", at), at.key("free"), hint):
        if name in FRAME_FREE:
            sigma[[0] if name == "focal_length" else [1, 2]] = np.nan
    if "focal_length_sigma" in table:
        sigma[0] = CAMERA.get(table, "focal_length_sigma", at)
    if "principal_point_sigma" in table:
        where, value = at.key("principal_point_sigma"), table["principal_point_sigma"]
        if isinstance(value, list):
            sigma[1:] = Array(SIGMA_MM, 2).read(value, where)
        else:
            sigma[1:] = SIGMA_MM.read(value, where)
    return sigma


def _read_images(context, cameras: dict, gnss):
    """images.csv (an ImageTable, and the line of each image); attitudes as omega,phi,kappa or
    roll,pitch,heading (:mod:`.navigation`)."""
    table = IMAGES.read(context.folder)
    angle_names = IMAGES.alternative(table)[:3]
    ids = IMAGES.values(table, "image")
    table.check_unique("image", what="image id")
    camera_ids = IMAGES.values(table, "camera")
    unknown = np.flatnonzero(~np.isin(camera_ids, list(cameras)))
    if unknown.size:
        row = unknown[0]
        raise table.error(f"expected a camera id of project.toml ({', '.join(map(repr, cameras))}), "
                          f"found {str(camera_ids[row])!r}", row, "camera")
    cells = coordinate_cells(context.parsed_crs)
    position = np.column_stack([IMAGES.values(table, c, cell) for c, cell in zip("xyz", cells)]).reshape(-1, 3)
    sigma = np.column_stack([IMAGES.values(table, f"sigma_{c}") for c in "xyz"]).reshape(-1, 3)
    opk, opk_sigma = read_attitudes(table, IMAGES, angle_names, crs=context.crs, positions=position, ids=ids,
                                    mounting=context.mounting, folder=context.folder)
    strip_ids = IMAGES.values(table, "strip") if table.has("strip") else None
    time_s = IMAGES.values(table, "time") if table.has("time") else None
    images = ImageTable(ids=ids, camera_ids=camera_ids, position=position, opk_rad=opk, position_sigma=sigma,
                        opk_sigma_rad=opk_sigma, position_covariance=covariance_of_rows(table, IMAGES, sigma),
                        strip_ids=strip_ids, time_s=time_s)
    if gnss is not None and gnss.strip_correction != "none":
        if strip_ids is None:
            raise table.error(f"expected the column 'strip' (the flight line of each image) for strip_correction = "
                              f"{gnss.strip_correction!r} of [gnss_imu], found none")
        if gnss.strip_correction == "shift_drift":
            missing = np.flatnonzero(~np.isfinite(time_s)) if time_s is not None else np.array([0])
            if missing.size:
                raise table.error("expected the exposure time of every image for strip_correction = 'shift_drift' of "
                                  "[gnss_imu]", int(missing[0]) if time_s is not None else None, "time")
    return images, table.line_numbers


def read_gnss_imu(config: dict, at: KeyPath):
    """``[gnss_imu]``: a :class:`frame.gnss_imu.FrameGnssImu` in radians, or None when the table is absent.

    Sigma convention of the file: 0 fixed (the default), > 0 weighted; a name in ``free`` frees
    the lever arm or the boresight; an absent strip sigma leaves the strips' corrections free.
    """
    from frame.gnss_imu import FrameGnssImu

    if "gnss_imu" not in config:
        return None
    where = at.key("gnss_imu")
    values = GNSS_IMU.read(config["gnss_imu"], where)
    free = set(values["free"])
    lever_sigma = np.full(3, np.nan) if "lever_arm" in free else np.asarray(values["lever_arm_sigma"], float)
    bore_sigma = np.full(3, np.nan) if "boresight" in free else np.radians(values["boresight_sigma"])

    def sigma(key):
        return float(values[key]) if values[key] is not None else float("nan")

    return where.checked(lambda: FrameGnssImu(
        lever_arm_m=values["lever_arm"], lever_arm_sigma_m=lever_sigma, boresight_rad=np.radians(values["boresight"]),
        boresight_sigma_rad=bore_sigma, strip_correction=values["strip_correction"],
        strip_shift_sigma_m=sigma("strip_shift_sigma"), strip_drift_sigma_m_s=sigma("strip_drift_sigma")))


def empty_frame_part() -> FramePart:
    """No frame cameras or images (a project of satellite images only)."""
    empty = np.zeros(0, dtype=str)
    return FramePart({}, ImageTable(empty, empty, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
                                    np.zeros((0, 3))), np.zeros(0, dtype=np.int64))

