"""Geodesy: the project CRS, the Cartesian computation frames (ENU, ECEF) and attitude conversions."""

from .crs import (
    ComputationFrame,
    ecef_from_geodetic,
    enu_from_ecef_rotation,
    geodetic_from_ecef,
    parse_crs,
)
from .attitude import (
    enu_opk_from_map_opk,
    map_opk_from_enu_opk,
    opk_from_navigation,
)

__all__ = [
    "ComputationFrame",
    "ecef_from_geodetic",
    "enu_from_ecef_rotation",
    "geodetic_from_ecef",
    "parse_crs",
    "enu_opk_from_map_opk",
    "map_opk_from_enu_opk",
    "opk_from_navigation",
]
