"""Rational polynomial camera models (RPC00B): reading, projection and localization, writing,
refinement from control points, block adjustment and fitting to rigorous sensors.

See docs/rpc.md.  Pixel coordinates are those of docs/project-format.md ((0, 0) = centre of the top-left
pixel), which RPC00B shares; GDAL's transformer pixel/line are col + 0.5, row + 0.5.
"""

from .block import GroundControl, ImagePoints, RPCBlockResult, adjust_rpc_block
from .fit import FitReport, fit_rpc
from .model import RPC, Localization
from .readers import read_rpc
from .refine import ControlPoints, LeaveOneOut, Refinement, ResidualStatistics, leave_one_out, refine

__all__ = [
    "RPC",
    "Localization",
    "read_rpc",
    "refine",
    "ControlPoints",
    "Refinement",
    "ResidualStatistics",
    "leave_one_out",
    "LeaveOneOut",
    "adjust_rpc_block",
    "ImagePoints",
    "GroundControl",
    "RPCBlockResult",
    "fit_rpc",
    "FitReport",
]
