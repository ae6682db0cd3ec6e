"""A pushbroom block given in the user's CRS, moved into the ENU computation frame and back.

What the pushbroom project reader does for ``crs != "local"`` (the frame-block counterpart is
:func:`pushbroom.geodesy.block_frame.to_computation_frame`):

- the frame is the east-north-up tangent frame at the centre of everything the block gives
  (trajectory samples of every strip, frame-image positions of a mixed block, ground points):
  origin below the mean of their ECEF coordinates, at their mean ellipsoidal height;
- every trajectory sample (position and omega, phi, kappa relative to the map's axes at the
  sample) is converted on its own: positions through pyproj and the closed-form ECEF/ENU chain,
  attitudes by the rigorous change of basis M_enu = M_map . map_from_enu(sample)
  (:func:`~pushbroom.geodesy.attitude.enu_opk_from_map_opk`), because the meridian convergence and
  the tilt of the vertical change along a long strip (about 1e-4 rad per km each, away from the
  central meridian);
- sample sigmas are kept per axis, as for frame blocks.

The interpolation of the samples, the trajectory models and the boresight (on the left of M,
body to camera axes, independent of the object frame) then all work in the ENU frame.  The
writers convert the adjusted trajectories and points back with
:func:`~pushbroom.geodesy.block_frame.eo_to_user` and
:func:`~pushbroom.geodesy.block_frame.points_to_user`.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .attitude import enu_opk_from_map_opk
from .block_frame import ecef_of_rows, enu_at_centre_of, images_to_frame, points_to_frame
from .crs import ComputationFrame, parse_crs

__all__ = ["linescan_to_computation_frame"]


def linescan_to_computation_frame(block, *, folder=None):
    """The same pushbroom block with samples, points and frame images in the ENU frame at its centre.

    Parameters
    ----------
    block : pushbroom.linescan.block.LinescanBlock
        As read: trajectory samples (positions, omega-phi-kappa relative to the map axes at each
        sample), ground points and the optional frame part in the user's CRS (``block.crs``).
    folder : Path, optional
        Project folder, for error messages.

    Returns
    -------
    LinescanBlock with ``computation_frame`` set (kind ``"enu"``), and its frame part (if any)
    with the same ``computation_frame``.  Unchanged for ``crs = "local"``.
    """
    crs = parse_crs(block.crs)
    if crs is None:
        return block
    probe = ComputationFrame.ecef(crs)
    strip_ecef = []
    for strip in block.strips:
        strip_ecef.append(ecef_of_rows(probe, strip.positions_m, np.full(len(strip.times_s), strip.id),
                                       "trajectory.csv", folder))
    points = block.ground_points
    points_ecef = ecef_of_rows(probe, points.xyz, points.ids, "ground_points.csv", folder)
    frame_part = block.frame
    images_ecef = None
    if frame_part is not None:
        images_ecef = ecef_of_rows(probe, frame_part.images.position, frame_part.images.ids, "images.csv", folder)
    frame = enu_at_centre_of(crs, strip_ecef + [points_ecef] + ([images_ecef] if images_ecef is not None else []),
                             folder)
    strips = [replace(strip, positions_m=frame.frame_from_ecef_points(ecef),
                      opk_rad=enu_opk_from_map_opk(frame, strip.positions_m, strip.opk_rad))
              for strip, ecef in zip(block.strips, strip_ecef)]
    if frame_part is not None:
        frame_part = replace(frame_part, images=images_to_frame(frame, frame_part.images, images_ecef),
                             computation_frame=frame)
    return replace(block, strips=strips, ground_points=points_to_frame(frame, points, points_ecef),
                   frame=frame_part, computation_frame=frame)
