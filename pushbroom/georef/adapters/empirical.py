"""The fitted empirical ground-to-image models (:mod:`pushbroom.empirical` DLT, affine with
elevation) through the sensor interface.

    x_k = (a_k . g) / (l . g),  g = (X, Y, Z, 1) normalised, k = col, row   (l = (0, 0, 0, 1): affine)

``project`` evaluates it, ``localize`` solves it for X, Y at a given Z (the models' closed form);
no rays, so :func:`pushbroom.dem.localize_on_dem` uses its height iteration.  The ground
coordinates are those of the control the model was fitted to, in ``crs``.
"""

from __future__ import annotations

import numpy as np

from frame.errors import InputError

from ...empirical import status as st
from ...empirical.ground_to_image import GroundToImageModel
from ..crs_transforms import as_crs
from ._shapes import flatten, reshape

__all__ = ["EmpiricalSensor"]


class EmpiricalSensor:
    """An image with a fitted DLT or affine model.

    Parameters
    ----------
    model : pushbroom.empirical.DLTModel or AffineModel
    width, height : int
        Image size in pixels (a fitted model does not know it).
    crs : pyproj.CRS, str or None
        CRS of the control the model was fitted in (``None``/``"local"``: a local frame).
    """

    def __init__(self, model: GroundToImageModel, width: int, height: int, crs=None):
        if not isinstance(model, GroundToImageModel):
            raise InputError(f"EmpiricalSensor: argument 'model' must be a fitted DLTModel or AffineModel, found "
                             f"{type(model).__name__}")
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise InputError(f"EmpiricalSensor: argument {name!r} must be a positive integer, found {value!r}")
        self.model, self.width, self.height = model, int(width), int(height)
        self.crs = as_crs(crs, "crs")

    def project(self, x, y, z):
        """Ground to (col, row, status)."""
        shape, (x, y, z) = flatten(x, y, z)
        p = self.model.project(np.stack([x, y, z], axis=1))
        return reshape(shape, p.col_row[:, 0], p.col_row[:, 1], p.status == st.OK)

    def localize(self, col, row, h):
        """(col, row) at height Z = h to ground (x, y, status)."""
        shape, (col, row, h) = flatten(col, row, h)
        loc = self.model.localize(np.stack([col, row], axis=1), h)
        return reshape(shape, loc.xyz[:, 0], loc.xyz[:, 1], loc.status == st.OK)
