"""A frame block given in the user's CRS, moved into the ENU computation frame and back.

``to_computation_frame`` is what the project reader does for ``crs != "local"``:

- the frame is the east-north-up tangent frame at the centre of all given coordinates (image
  positions and ground points): origin below the mean of their ECEF coordinates, at their mean
  ellipsoidal height;
- positions (perspective centres, ground points) go through pyproj and the closed-form ECEF/ENU
  conversions; attitudes given in the map (omega, phi, kappa relative to grid east, grid north
  and the local vertical at the camera) become ENU attitudes by the rigorous rotation of
  :func:`~pushbroom.geodesy.attitude.enu_opk_from_map_opk` (meridian convergence and vertical
  tilt);
- sigmas are kept per axis: east, north, up of the map and of the ENU frame differ by the
  meridian convergence (about the vertical) and the tilt of the vertical (well under a
  milliradian over a block of a few kilometres), so the per-axis sigmas are unchanged for
  horizontally isotropic sigmas (sigma_x = sigma_y), the usual case for GNSS and control; the
  covariances of correlated coordinates (``GroundPointTable.covariance``,
  ``ImageTable.position_covariance``) are kept per axis likewise.

The writers convert the adjusted results back with :func:`points_to_user` and
:func:`eo_to_user`.  Differences at control and check points (report.json) are computed in the
ENU frame: true metres along east, north and up at the block centre, not grid metres.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from frame.errors import InputError, ProjectFormatError

from .attitude import map_opk_from_enu_opk, enu_opk_from_map_opk
from .crs import ComputationFrame, geodetic_from_ecef, parse_crs

__all__ = ["to_computation_frame", "enu_at_centre_of", "images_to_frame", "points_to_frame", "ecef_of_rows",
           "points_to_user", "eo_to_user", "validate_crs"]


def validate_crs(value: str, path=None):
    """Parse a project ``crs`` value, raising :class:`ProjectFormatError` on ``project.toml``."""
    try:
        return parse_crs(value)
    except InputError as exc:
        raise ProjectFormatError(str(exc).removeprefix("crs: "), path=path, column="crs") from None


def to_computation_frame(block, *, folder=None):
    """The same block with coordinates and attitudes in the ENU frame at its centre.

    Parameters
    ----------
    block : frame.block.FrameBlock
        As read, with positions, ground coordinates and omega, phi, kappa in the user's CRS
        (``block.crs``).
    folder : Path, optional
        Project folder, for error messages.

    Returns
    -------
    FrameBlock with ``computation_frame`` set (a :class:`ComputationFrame` of kind ``"enu"``).
    """
    crs = parse_crs(block.crs)
    if crs is None:
        return block
    images, points = block.images, block.ground_points
    probe = ComputationFrame.ecef(crs)
    positions_ecef = _convert(probe, images.position, images.ids, "images.csv", folder)
    points_ecef = _convert(probe, points.xyz, points.ids, "ground_points.csv", folder)
    frame = enu_at_centre_of(crs, [positions_ecef, points_ecef], folder)
    return replace(block, images=images_to_frame(frame, images, positions_ecef),
                   ground_points=points_to_frame(frame, points, points_ecef),
                   computation_frame=frame)


def enu_at_centre_of(crs, ecef_arrays, folder=None) -> ComputationFrame:
    """ENU frame below the mean ECEF position of all given points, at their mean ellipsoidal height.

    Parameters
    ----------
    crs : pyproj.CRS
        The user's CRS (3D).
    ecef_arrays : list of ndarray (n_i, 3)
        ECEF coordinates (m) of everything the block gives (positions, ground points).
    """
    given = np.concatenate([np.asarray(a, dtype=float).reshape(-1, 3) for a in ecef_arrays])
    if given.shape[0] == 0:
        raise ProjectFormatError("no image positions or ground points to place the "
                                 "computation frame", path=folder)
    ellipsoid = ComputationFrame.ecef(crs).ellipsoid
    lon, lat, _ = geodetic_from_ecef(given.mean(axis=0), ellipsoid)
    _, _, h = geodetic_from_ecef(given, ellipsoid)
    return ComputationFrame.enu_at(crs, float(lon), float(lat), float(np.mean(h)))


def images_to_frame(frame, images, positions_ecef):
    """An ImageTable (user CRS, map attitudes) in the computation frame; sigmas kept per axis."""
    if len(images) == 0:
        return images
    return replace(images, position=frame.frame_from_ecef_points(positions_ecef),
                   opk_rad=enu_opk_from_map_opk(frame, images.position, images.opk_rad))


def points_to_frame(frame, points, points_ecef):
    """A GroundPointTable (user CRS) in the computation frame; sigmas kept per axis."""
    if len(points) == 0:
        return points
    return replace(points, xyz=frame.frame_from_ecef_points(points_ecef))


def ecef_of_rows(frame, coords, ids, name, folder):
    """ECEF (n, 3) of user-CRS rows of a project file, naming the first row outside the CRS's domain."""
    return _convert(frame, coords, ids, name, folder)


def _convert(frame, coords, ids, name, folder):
    coords = np.asarray(coords, dtype=float).reshape(-1, 3)
    if coords.shape[0] == 0:
        return coords
    try:
        return frame.ecef_from_crs(coords)
    except InputError:
        for i in range(coords.shape[0]):  # only to name the offending row in the error
            try:
                frame.ecef_from_crs(coords[i])
            except InputError:
                raise ProjectFormatError(
                    f"data row {i + 1} ({ids[i]!r}): coordinates x, y, z = {coords[i].tolist()} "
                    f"lie outside the domain of the crs {frame.crs.name!r}",
                    path=None if folder is None else folder / name, column="x") from None
        raise


def points_to_user(block, xyz):
    """Computation-frame points (n, 3) in the block's CRS (unchanged for ``local``)."""
    frame = getattr(block, "computation_frame", None)
    return np.asarray(xyz, dtype=float) if frame is None else frame.from_frame(xyz)


def eo_to_user(block, position, opk_rad):
    """Computation-frame EO (positions (n, 3), omega-phi-kappa (n, 3)) in the block's CRS."""
    frame = getattr(block, "computation_frame", None)
    if frame is None or len(position) == 0:
        return np.asarray(position, float), np.asarray(opk_rad, float)
    position_user = frame.from_frame(position)
    return position_user, map_opk_from_enu_opk(frame, position_user, opk_rad)


def coordinate_format(block) -> str:
    """printf format of user coordinates: degrees need more decimals than metres."""
    frame = getattr(block, "computation_frame", None)
    if frame is None or frame.crs is None:
        return "%.4f"
    geographic = frame.crs.is_geographic or (
        frame.crs.is_compound and frame.crs.sub_crs_list[0].is_geographic)
    return "%.10f" if geographic else "%.4f"
