"""Write a frame block as a project folder (docs/project-format.md): the inverse of :mod:`.frame_reader`.

:func:`frame_project_files` returns ``project.toml``, ``images.csv``, ``image_points.csv`` and
``ground_points.csv`` as text, by name, for :func:`.atomic.write_files_atomically`; the
converters of :mod:`pushbroom.exchange` use it to write what they read.  Numbers are written with
the shortest text that reads back to the same double (Python's ``repr``), so a block written and
read again is the same block bit for bit; ids that hold a comma or a double quote, or start with
``#``, are quoted as the CSV rules of the format allow.  Free, weighted and fixed values follow the
sigma convention both ways: a free interior or additional parameter is named in ``free``, a
weighted one gets its sigma key, a fixed one is the default.  Not written (the converters never
build them): ``[gnss_imu]`` and ``[navigation]``; a block with ``[gnss_imu]`` is refused rather
than written without it.  Correlated coordinates are written as their ``corr_*`` columns.
"""

from __future__ import annotations

import numpy as np

from frame.block import AdjustmentSettings
from frame.errors import InputError

from .toml_file import toml_text

__all__ = ["frame_project_files", "frame_project_toml", "images_csv", "image_points_csv", "ground_points_csv", "csv_field",
           "number_cells"]


def csv_field(text: str) -> str:
    """``text`` as one CSV field: quoted (with doubled quotes) when it holds a comma or a quote or
    starts with ``#`` (which would make the line a comment); a line break is refused."""
    text = str(text)
    if "\n" in text or "\r" in text:
        raise InputError(f"expected an id without line breaks (one CSV record per line), found {text!r}")
    if "," in text or '"' in text or text.lstrip().startswith("#"):
        return '"' + text.replace('"', '""') + '"'
    return text


def number_cells(values) -> list:
    """Numbers as the shortest text that reads back exactly; ``nan`` (free, or no value) as an empty cell."""
    out = list(map(repr, np.asarray(values, dtype=float).tolist()))
    for k in np.flatnonzero(~np.isfinite(np.asarray(values, dtype=float))):
        out[k] = ""
    return out


def _csv(header: list, columns: list) -> str:
    """One header line and a row per element of the columns (lists of cell texts of equal length)."""
    body = "\n".join(map(",".join, zip(*columns))) if columns and len(columns[0]) else ""
    return ",".join(header) + "\n" + (body + "\n" if body else "")


def _ids(values) -> list:
    return [csv_field(v) for v in np.asarray(values, dtype=str).tolist()]


def _camera_table(spec, index: int) -> dict:
    """One ``[[cameras]]`` table of a :class:`frame.block.FrameCameraSpec`."""
    where = f"camera {spec.id!r}"
    table = {"id": spec.id, "type": "frame", "focal_length": float(spec.focal_length_mm),
             "pixel_size": float(spec.pixel_size_mm), "width": int(spec.width), "height": int(spec.height),
             "principal_point": [float(v) for v in spec.principal_point_mm],
             "self_calibration": spec.self_calibration}
    free = []
    sf, sx0, sy0 = (float(v) for v in spec.interior_sigma_mm)
    if np.isnan(sf):
        free.append("focal_length")
    elif sf > 0:
        table["focal_length_sigma"] = sf
    if np.isnan(sx0) and np.isnan(sy0):
        free.append("principal_point")
    elif np.isnan(sx0) or np.isnan(sy0):
        raise InputError(f"{where}: x0 and y0 of the principal point are either both free or neither in "
                         f"project.toml, found sigmas {sx0!r}, {sy0!r}")
    elif sx0 > 0 or sy0 > 0:
        table["principal_point_sigma"] = [sx0, sy0]
    model = spec.additional_parameter_model()
    if model is not None:
        if spec.self_calibration_degree is not None:
            table["self_calibration_degree"] = int(spec.self_calibration_degree)
        values, sigma = spec.additional_parameters()
        given = {n: float(v) for n, v in zip(model.parameter_names, values) if v != 0}
        if given:
            table["self_calibration_values"] = given
        free += [n for n, s in zip(model.parameter_names, sigma) if np.isnan(s)]
        weighted = {n: float(s) for n, s in zip(model.parameter_names, sigma) if s > 0}
        if weighted:
            table["self_calibration_sigma"] = weighted
    table["free"] = free
    if spec.earth_curvature:
        table["earth_curvature"] = True
    if spec.refraction:
        table["refraction"] = True
    return table


def frame_project_toml(block, comment: str = "") -> str:
    """``project.toml`` of a frame block: name, crs, ``[defaults]``, ``[adjustment]``, ``[[cameras]]``."""
    s = block.settings or AdjustmentSettings()
    document = {
        "format": 1, "name": block.name, "crs": block.crs,
        "defaults": {"image_sigma": float(block.default_image_sigma_px)},
        "adjustment": {"max_iterations": int(s.max_iterations), "robust": s.robust, "robust_a": float(s.robust_a),
                       "robust_b": float(s.robust_b), "huber_k": float(s.huber_k), "snooping": bool(s.snooping),
                       "snooping_critical": float(s.snooping_critical),
                       "snooping_max_removed": int(s.snooping_max_removed), "tolerance": float(s.tolerance)},
        "cameras": [_camera_table(spec, k) for k, spec in enumerate(block.cameras.values())],
    }
    return toml_text(document, comment or "Frame block (docs/project-format.md version 1)")


def _correlation_cells(covariance, sigma) -> tuple:
    """(header, columns) of corr_xy, corr_xz, corr_yz from covariances (n, 3, 3) (nan rows: none), or ((), [])."""
    from .correlations import CORRELATION_COLUMNS

    if covariance is None:
        return [], []
    covariance, sigma = np.asarray(covariance, dtype=float), np.asarray(sigma, dtype=float)
    header, columns = [], []
    for name, a, b in CORRELATION_COLUMNS:
        with np.errstate(invalid="ignore", divide="ignore"):
            rho = covariance[:, a, b] / (sigma[:, a] * sigma[:, b])
        header.append(name)
        columns.append(number_cells(np.where(np.isfinite(rho), rho, np.nan)))
    return header, columns


def images_csv(images) -> str:
    """``images.csv`` of an :class:`frame.block.ImageTable` (angles in degrees); the sigma columns only
    when some value has a sigma."""
    deg = np.degrees
    columns = [_ids(images.ids), _ids(images.camera_ids),
               *(number_cells(images.position[:, k]) for k in range(3)),
               *(number_cells(deg(images.opk_rad[:, k])) for k in range(3))]
    header = ["image", "camera", "x", "y", "z", "omega", "phi", "kappa"]
    sigma = np.column_stack([images.position_sigma, deg(images.opk_sigma_rad)]) if len(images) else np.zeros((0, 6))
    if np.any(np.isfinite(sigma)):
        header += ["sigma_x", "sigma_y", "sigma_z", "sigma_omega", "sigma_phi", "sigma_kappa"]
        columns += [number_cells(sigma[:, k]) for k in range(6)]
    corr_header, corr_columns = _correlation_cells(getattr(images, "position_covariance", None),
                                                   images.position_sigma)
    header += corr_header
    columns += corr_columns
    if getattr(images, "strip_ids", None) is not None:
        header.append("strip")
        columns.append(_ids(images.strip_ids))
    if getattr(images, "time_s", None) is not None:
        header.append("time")
        columns.append(number_cells(images.time_s))
    return _csv(header, columns)


def image_points_csv(observations, default_sigma_px: float) -> str:
    """``image_points.csv`` of an :class:`frame.block.ImageObservationTable`; a ``sigma`` column only
    where a sigma differs from ``default_sigma_px`` (empty cells take the default)."""
    obs = observations
    columns = [_ids(obs.point_ids), _ids(obs.image_ids), number_cells(obs.col_row[:, 0]),
               number_cells(obs.col_row[:, 1])]
    header = ["point", "image", "col", "row"]
    own = np.where(np.asarray(obs.sigma_px, float) == default_sigma_px, np.nan, obs.sigma_px)
    if np.any(np.isfinite(own)):
        header.append("sigma")
        columns.append(number_cells(own))
    return _csv(header, columns)


def ground_points_csv(ground_points) -> str:
    """``ground_points.csv`` of a :class:`frame.block.GroundPointTable` (empty sigma cells: free)."""
    gp = ground_points
    columns = [_ids(gp.ids), *(number_cells(gp.xyz[:, k]) for k in range(3)),
               *(number_cells(gp.sigma[:, k]) for k in range(3)), [str(r) for r in gp.role]]
    corr_header, corr_columns = _correlation_cells(getattr(gp, "covariance", None), gp.sigma)
    return _csv(["point", "x", "y", "z", "sigma_x", "sigma_y", "sigma_z", "role"] + corr_header, columns + corr_columns)


def frame_project_files(block, comment: str = "") -> dict:
    """``project.toml``, ``images.csv``, ``image_points.csv``, ``ground_points.csv`` of ``block`` (a
    :class:`frame.block.FrameBlock` in its own coordinates: a block read from a project in a CRS,
    held in its ENU computation frame, is refused)."""
    if block.computation_frame is not None:
        raise InputError(f"block {block.name!r} is held in the ENU frame of its CRS {block.crs!r}; write it from "
                         "its own coordinates")
    if getattr(block, "gnss_imu", None) is not None:
        raise InputError(f"block {block.name!r} has a [gnss_imu] table, which this writer does not write")
    return {
        "project.toml": frame_project_toml(block, comment),
        "images.csv": images_csv(block.images),
        "image_points.csv": image_points_csv(block.observations, block.default_image_sigma_px),
        "ground_points.csv": ground_points_csv(block.ground_points),
    }
