"""Writers of RPC models that GDAL reads back identically: GeoTIFF RPC tags, RPB and ``_RPC.TXT`` files.

All three hold raw RPC00B coefficients and offsets: (col, row) = (0, 0) is the centre of the
top-left pixel, as in :class:`pushbroom.rpc.RPC`, so nothing is shifted on the way out.  Numbers
are written with 17 significant digits, enough to read back the same binary doubles.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np

from frame.errors import InputError

from ..project.atomic import new_file_mode, write_files_atomically
from .model import RPC

__all__ = ["write_geotiff", "write_rpb", "rpb_text", "rpc_txt_text", "write_rpc_txt"]


def write_geotiff(rpc: RPC, path, width=None, height=None) -> Path:
    """Attach ``rpc`` to a GeoTIFF (RPC tag, through GDAL).

    If ``path`` exists it is updated in place (pixels untouched, the RPC replaced).  Otherwise a
    new (written under a temporary name beside it, then renamed) sparse, tiled, one-band 8-bit GeoTIFF of ``width`` x ``height`` pixels is created (by
    default the size the RPC states, else ``samp_off + samp_scale`` by ``line_off + line_scale``):
    unwritten tiles take no room, so it is a small carrier of the model for tools that take a
    raster.

    Returns
    -------
    Path
    """
    import rasterio

    path = Path(path)
    rpcs = rpc.to_rasterio()
    if path.exists():
        with rasterio.open(path, "r+") as dataset:
            dataset.rpcs = rpcs
        return path
    width = int(width or rpc.width or math.ceil(rpc.samp_off + abs(rpc.samp_scale)) + 1)
    height = int(height or rpc.height or math.ceil(rpc.line_off + abs(rpc.line_scale)) + 1)
    if width < 1 or height < 1:
        raise InputError(f"write_geotiff: width and height must be positive, found {width} x {height}")
    profile = dict(
        driver="GTiff", width=width, height=height, count=1, dtype="uint8",
        tiled=True, blockxsize=256, blockysize=256, sparse_ok=True, compress="deflate", rpcs=rpcs,
    )  # fmt: skip
    # written beside its name and moved over it: a failure leaves no half-written carrier
    descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(descriptor)
    try:
        os.chmod(temporary, new_file_mode())  # the mode of a new file, not mkstemp's 0600
        with rasterio.open(temporary, "w", **profile):
            pass
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.remove(temporary)
    return path


def _number(value: float) -> str:
    return repr(float(value))


def rpb_text(rpc: RPC, satellite_id: str = "UNKNOWN", band_id: str = "P") -> str:
    """The DigitalGlobe RPB text of ``rpc`` (``key = value;`` statements, ``BEGIN_GROUP = IMAGE``)."""
    err_bias = rpc.err_bias if np.isfinite(rpc.err_bias) else -1.0
    err_rand = rpc.err_rand if np.isfinite(rpc.err_rand) else -1.0
    lines = [f'satId = "{satellite_id}";', f'bandId = "{band_id}";', 'SpecId = "RPC00B";', "BEGIN_GROUP = IMAGE"]
    for key, value in (
        ("errBias", err_bias), ("errRand", err_rand),
        ("lineOffset", rpc.line_off), ("sampOffset", rpc.samp_off),
        ("latOffset", rpc.lat_off), ("longOffset", rpc.lon_off), ("heightOffset", rpc.height_off),
        ("lineScale", rpc.line_scale), ("sampScale", rpc.samp_scale),
        ("latScale", rpc.lat_scale), ("longScale", rpc.lon_scale), ("heightScale", rpc.height_scale),
    ):  # fmt: skip
        lines.append(f"\t{key} = {_number(value)};")
    for key, coefficients in (
        ("lineNumCoef", rpc.line_num), ("lineDenCoef", rpc.line_den),
        ("sampNumCoef", rpc.samp_num), ("sampDenCoef", rpc.samp_den),
    ):  # fmt: skip
        body = ",\n".join(f"\t\t\t{_number(c)}" for c in coefficients)
        lines.append(f"\t{key} = (\n{body});")
    lines += ["END_GROUP = IMAGE", "END;", ""]
    return "\n".join(lines)


def write_rpb(rpc: RPC, path, satellite_id: str = "UNKNOWN", band_id: str = "P") -> Path:
    """Write ``rpc`` as an RPB file (atomically).

    GDAL reads ``<image>.RPB`` beside a raster that has no RPC of its own.
    """
    path = Path(path)
    write_files_atomically(path.parent, {path.name: rpb_text(rpc, satellite_id, band_id)})
    return path


def rpc_txt_text(rpc: RPC) -> str:
    """The ``KEY: value`` text of ``rpc`` that GDAL reads as ``<image>_RPC.TXT`` beside a raster.

    The keys of the GDAL RPC metadata domain (``LINE_OFF``, ..., ``HEIGHT_SCALE``), each
    polynomial as ``LINE_NUM_COEFF_1`` .. ``_20`` and ``ERR_BIAS``/``ERR_RAND`` (-1: unknown);
    numbers without units, 17 significant digits (the IKONOS-style reader
    :func:`pushbroom.rpc.readers.read_ikonos_text` reads it back too).
    """
    lines = []
    for key, value in rpc.to_gdal().items():
        values = value.split()
        if len(values) == 1:
            lines.append(f"{key}: {value}")
        else:
            lines.extend(f"{key}_{k}: {v}" for k, v in enumerate(values, start=1))
    return "\n".join(lines) + "\n"


def write_rpc_txt(rpc: RPC, path) -> Path:
    """Write ``rpc`` as an ``_RPC.TXT`` file (atomically); GDAL reads ``<image>_RPC.TXT`` beside ``<image>.tif``."""
    path = Path(path)
    write_files_atomically(path.parent, {path.name: rpc_txt_text(rpc)})
    return path
