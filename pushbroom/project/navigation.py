"""Attitude columns of ``images.csv`` and ``trajectory.csv``: omega-phi-kappa or navigation angles.

A file gives either ``omega,phi,kappa`` (docs/project-format.md) or ``roll,pitch,heading`` (degrees, the
navigation system's body angles: body x forward, y right, z down, ``ned_from_body =
R_z(heading) R_y(pitch) R_x(roll)``, heading from true north), each with its optional sigma
columns.  Navigation angles are converted here, at read time, to omega, phi, kappa relative to
the map's axes at each camera (:func:`pushbroom.geodesy.attitude.map_opk_from_navigation`), with
the mounting of the ``[navigation]`` table of ``project.toml``:

- ``boresight = [bx, by, bz]`` (degrees, default 0): the known misalignment of the camera
  against the body axes, ``body_from_mount = R_x(bx) R_y(by) R_z(bz)``;
- ``body_from_camera`` (3 x 3, rows, default ``[[1, 0, 0], [0, -1, 0], [0, 0, -1]]``): the
  nominal mounting, its columns the camera's x, y, z axes in body coordinates (the default:
  image x forward, image y to the left, the camera looking down its -z axis).

Sigmas ``sigma_roll, sigma_pitch, sigma_heading`` follow the sigma convention; a row gives all
three of one kind (all positive, all 0 or all empty).  Positive sigmas are propagated to omega,
phi, kappa, Sigma_opk = J diag(sigma^2) J^T with J the derivative of the conversion, and only
the diagonal is kept (the core's attitude observations are uncorrelated per angle): exact for
sigma_roll = sigma_pitch with a nadir camera, the usual case.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geodesy.attitude import CAMERA_AXES_IN_BODY_ALONG_TRACK, map_from_local_enu_rotation, map_opk_from_navigation
from ..geodesy.block_frame import ecef_of_rows
from ..geodesy.crs import ComputationFrame, parse_crs
from .schema import OPK_COLUMNS, PROJECT
from .validation import KeyPath

__all__ = ["NavigationMounting", "read_navigation", "read_attitudes"]


@dataclass(frozen=True)
class NavigationMounting:
    """The ``[navigation]`` table: boresight (rad, body x, y, z) and body_from_camera (3 x 3)."""

    boresight_rad: np.ndarray = field(default_factory=lambda: np.zeros(3))
    body_from_camera: np.ndarray = field(default_factory=lambda: CAMERA_AXES_IN_BODY_ALONG_TRACK.copy())


def read_navigation(config: dict, at: KeyPath) -> NavigationMounting:
    """Validate the optional ``[navigation]`` table of ``project.toml`` (``at``: its top level)."""
    values = PROJECT.get(config, "navigation", at)
    boresight = np.radians(values["boresight"])
    axes = CAMERA_AXES_IN_BODY_ALONG_TRACK.copy()
    if values["body_from_camera"] is not None:
        axes = np.array(values["body_from_camera"])
        if not np.allclose(axes @ axes.T, np.eye(3), atol=1e-6) or np.linalg.det(axes) < 0:
            raise at.key("navigation").key("body_from_camera").error(
                f"expected a rotation matrix (orthonormal, determinant +1; columns: the camera axes in body "
                f"coordinates), found {axes.tolist()} with determinant {np.linalg.det(axes):.6g}")
    return NavigationMounting(boresight, axes)


def read_attitudes(table, schema, names, *, crs: str, positions, ids, mounting: NavigationMounting,
                   folder=None):
    """omega, phi, kappa (n, 3) and their sigmas (n, 3) in radians, relative to the map axes.

    Parameters
    ----------
    table : CsvTable
    schema : CsvSchema
        The file's declaration (:mod:`.schema`): how its angle and sigma columns are read.
    names : tuple
        The attitude columns of the file (``schema.alternative(table)``).
    crs : str
        The project crs; ``positions`` (n, 3) are in it (for the meridian convergence and the
        local vertical at each camera).
    """
    n = len(table)
    angles = np.radians(np.column_stack([schema.values(table, c) for c in names]).reshape(n, 3))
    sigma = np.radians(np.column_stack([schema.values(table, f"sigma_{c}") for c in names]).reshape(n, 3))
    if names == OPK_COLUMNS:
        return angles, sigma
    parsed = parse_crs(crs)
    if parsed is not None and n:
        ecef_of_rows(ComputationFrame.ecef(parsed), positions, ids, table.path.name, folder)  # names a bad row
    map_from_enu = map_from_local_enu_rotation(parsed, positions)

    def convert(a, rotation):
        return map_opk_from_navigation(a[:, 0], a[:, 1], a[:, 2], map_from_enu=rotation,
                                       boresight_rad=mounting.boresight_rad,
                                       camera_axes_in_body=mounting.body_from_camera)

    opk = convert(angles, map_from_enu) if n else np.zeros((0, 3))
    kind = np.where(np.isnan(sigma), 0, np.where(sigma == 0, 1, 2))
    mixed = np.flatnonzero(np.any(kind != kind[:, :1], axis=1))
    if mixed.size:
        row = int(mixed[0])
        raise table.error(f"expected sigma_roll, sigma_pitch, sigma_heading of one kind per row (all > 0, all 0 or all "
                          f"empty: they are propagated to omega, phi, kappa together), found "
                          f"{', '.join(repr(table.cell(f'sigma_{c}', row)) if table.has(f'sigma_{c}') else 'none' for c in names)}",
                          row, f"sigma_{names[0]}")
    out_sigma = sigma.copy()
    weighted = np.flatnonzero(kind[:, 0] == 2)
    if weighted.size:
        # J by central differences (the conversion is smooth), Sigma_opk = J diag(sigma^2) J^T.
        h = 1e-6
        sub = angles[weighted]
        jac = np.empty((len(weighted), 3, 3))
        rotation = map_from_enu[weighted]
        for k in range(3):
            step = np.zeros(3)
            step[k] = h
            d = convert(sub + step, rotation) - convert(sub - step, rotation)
            jac[:, :, k] = np.arctan2(np.sin(d), np.cos(d)) / (2 * h)
        variance = np.einsum("nik,nk->ni", jac ** 2, sigma[weighted] ** 2)
        out_sigma[weighted] = np.sqrt(variance)
    return opk, out_sigma
