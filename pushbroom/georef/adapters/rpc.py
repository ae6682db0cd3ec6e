"""An RPC00B model (:class:`pushbroom.rpc.RPC`) through the sensor interface.

Ground coordinates are geodetic longitude, latitude (degrees) and ellipsoidal height (m) on
WGS 84, i.e. the CRS EPSG:4979:

    col = samp_off + samp_scale * P_samp_num(L, P, H) / P_samp_den(L, P, H),  row likewise,

(L, P, H) the normalised longitude, latitude and height.  ``localize`` is the model's Newton
inverse at a given height; an RPC has no rays, so :func:`pushbroom.dem.localize_on_dem` uses its
height iteration.
"""

from __future__ import annotations

import numpy as np

from frame.errors import InputError

from ...rpc.model import RPC
from ..crs_transforms import as_crs
from ._shapes import flatten, reshape

__all__ = ["RPCSensor"]

#: lon, lat (degrees), ellipsoidal height (m) on WGS 84: the ground of RPC00B
RPC_CRS = "EPSG:4979"


class RPCSensor:
    """An image with an RPC model.

    Parameters
    ----------
    rpc : pushbroom.rpc.RPC
    width, height : int, optional
        Image size in pixels; default the size the RPC's source states (a raster's RPC tags).
    """

    def __init__(self, rpc: RPC, width=None, height=None):
        if not isinstance(rpc, RPC):
            raise InputError(f"RPCSensor: argument 'rpc' must be a pushbroom.rpc.RPC, found {type(rpc).__name__}")
        width = rpc.width if width is None else width
        height = rpc.height if height is None else height
        for name, value in (("width", width), ("height", height)):
            if value is None:
                raise InputError(f"RPCSensor: the RPC{' of ' + rpc.source if rpc.source else ''} does not state the "
                                 f"image {name}; give argument {name!r} (pixels)")
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise InputError(f"RPCSensor: argument {name!r} must be a positive integer, found {value!r}")
        self.rpc, self.width, self.height = rpc, int(width), int(height)
        self.crs = as_crs(RPC_CRS)

    @classmethod
    def from_file(cls, path, width=None, height=None) -> "RPCSensor":
        """From any RPC file :func:`pushbroom.rpc.read_rpc` reads (a raster's tags included)."""
        return cls(RPC.from_file(path), width, height)

    def project(self, lon, lat, h):
        """(lon, lat, h) to (col, row, status); status False where a denominator vanishes."""
        shape, (lon, lat, h) = flatten(lon, lat, h)
        col, row = self.rpc.project(lon, lat, h)
        ok = np.isfinite(col) & np.isfinite(row)
        return reshape(shape, col, row, ok)

    def localize(self, col, row, h):
        """(col, row) at ellipsoidal height h to (lon, lat, status) by the RPC's Newton inverse."""
        shape, (col, row, h) = flatten(col, row, h)
        loc = self.rpc.localize(col, row, h)
        return reshape(shape, loc.lon, loc.lat, loc.converged)
