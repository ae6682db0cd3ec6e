"""Writers of RPC models that GDAL reads back identically: GeoTIFF RPC tags, RPB, ``_RPC.TXT`` and JSON files.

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

__all__ = ["write_geotiff", "WRITTEN_BY_ITEM", "write_rpb", "rpb_text", "rpc_txt_text", "write_rpc_txt",
           "rpc_json_text"]


#: GeoTIFF metadata item that marks a raster written by :func:`write_geotiff`: only such a file
#: is replaced by a later write (any other raster at the output path may be the user's image).
WRITTEN_BY_ITEM = "PUSHBROOM_RPC"
#: GeoTIFF compressions kept from a copied image (lossless); any other becomes deflate.
LOSSLESS_COMPRESSIONS = ("DEFLATE", "LZW", "ZSTD", "LZMA", "PACKBITS", "NONE")


def write_geotiff(rpc: RPC, path, width=None, height=None, image=None) -> Path:
    """Write ``rpc`` into the RPC tag of a new GeoTIFF: a copy of ``image``, or a carrier without pixels.

    - ``image`` given (any raster GDAL reads): its bands, data type, georeferencing, nodata and
      colour interpretation copied by GDAL, tiled (256 x 256) and compressed as the source is
      when that is lossless (else deflate: the pixels are the source's), its overviews too; its own RPC (tag or side-car) replaced by ``rpc``.
      ``image`` itself is never written: ``path`` must be another file, and an RPC that states
      an image size must state that of ``image``.
    - no ``image``: a sparse, tiled, one-band 8-bit raster of ``width`` x ``height`` pixels (by
      default the size the RPC states, else ``samp_off + samp_scale`` by ``line_off +
      line_scale``): unwritten tiles take no room, so it is a small carrier of the model for
      tools that take a raster.

    The file is written under a temporary name beside ``path`` and renamed over it, so a failure
    leaves what was there.  It carries the metadata item :data:`WRITTEN_BY_ITEM`; an existing
    ``path`` is replaced only when it carries it too (a file this function wrote), any other
    existing file is refused: it could be the user's image.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        ``path`` is ``image``, or exists and was not written here; ``image`` cannot be read or
        has another size than the RPC states; a non-positive carrier size.
    """
    import rasterio

    path = Path(path)
    source = Path(image) if image is not None else None
    if source is not None:
        if not source.is_file():
            raise InputError(f"{source}: no such image to copy the refined RPC onto")
        if path.exists() and os.path.samefile(path, source):
            raise InputError(f"{path}: the output is the image itself, which is never updated in place; write the "
                             "copy with the new RPC under another name")
    _refuse_foreign_raster(path)
    rpcs = rpc.to_rasterio()
    # written beside its name and moved over it: a failure leaves no half-written file
    descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp.tif")
    os.close(descriptor)
    try:
        os.chmod(temporary, new_file_mode())  # the mode of a new file, not mkstemp's 0600
        if source is None:
            _write_carrier(rpc, rpcs, temporary, width, height)
        else:
            _write_copy(rpc, rpcs, source, temporary)
        os.replace(temporary, path)
    finally:
        for leftover in (temporary, temporary + ".aux.xml"):
            if os.path.exists(leftover):
                os.remove(leftover)
    return path


def _refuse_foreign_raster(path: Path) -> None:
    """Refuse to replace an existing ``path`` that :func:`write_geotiff` did not write."""
    if not path.exists():
        return
    import warnings

    import rasterio
    from rasterio.errors import RasterioIOError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with rasterio.open(path) as dataset:
                ours = WRITTEN_BY_ITEM in dataset.tags()
    except (RasterioIOError, UnicodeDecodeError):
        ours = False
    if not ours:
        raise InputError(f"{path}: exists and was not written by pushbroom (it may be the image itself, which is "
                         "never overwritten); give the image with --image and another output name, or remove it")


def _write_carrier(rpc: RPC, rpcs, temporary: str, width, height) -> None:
    import rasterio

    width = int(width or rpc.width or math.ceil(rpc.samp_off + abs(rpc.samp_scale)) + 1)
    height = int(height or rpc.height or math.ceil(rpc.line_off + abs(rpc.line_scale)) + 1)
    if width < 1 or height < 1:
        raise InputError(f"write_geotiff: width and height must be positive, found {width} x {height}")
    profile = dict(
        driver="GTiff", width=width, height=height, count=1, dtype="uint8",
        tiled=True, blockxsize=256, blockysize=256, sparse_ok=True, compress="deflate", rpcs=rpcs,
    )  # fmt: skip
    with rasterio.open(temporary, "w", **profile) as dataset:
        dataset.update_tags(**{WRITTEN_BY_ITEM: "carrier of the RPC, without pixels"})


def _write_copy(rpc: RPC, rpcs, source: Path, temporary: str) -> None:
    """GDAL's copy of ``source`` into the GeoTIFF ``temporary``, then its RPC replaced."""
    import warnings

    import rasterio
    import rasterio.shutil
    from rasterio.errors import RasterioIOError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # NotGeoreferencedWarning: an image with an RPC often has no transform
            with rasterio.open(source) as dataset:
                size = (dataset.width, dataset.height)
                compression = dataset.compression.value.upper() if dataset.compression is not None else ""
                if compression not in LOSSLESS_COMPRESSIONS:  # a lossy codec would change the pixels
                    compression = "DEFLATE"
                overviews = bool(dataset.count and dataset.overviews(1))
                if rpc.width and rpc.height and (rpc.width, rpc.height) != size:
                    raise InputError(f"{source}: the image is {size[0]} x {size[1]} pixels, the RPC is of an image of "
                                     f"{rpc.width} x {rpc.height}: not the image of this RPC")
                # SPARSE_OK: blocks all at nodata (or 0) are not written and read back as such
                options = dict(TILED="YES", BLOCKXSIZE=256, BLOCKYSIZE=256, COMPRESS=compression, BIGTIFF="IF_SAFER",
                               SPARSE_OK="TRUE")
                if overviews:
                    options["COPY_SRC_OVERVIEWS"] = "YES"
                rasterio.shutil.copy(dataset, temporary, driver="GTiff", **options)
            # the copy of an image with overviews has GDAL's cloud-optimised layout, which a new tag
            # breaks (the tag goes to the end of the file): still a valid GeoTIFF with the image's overviews
            with rasterio.open(temporary, "r+", IGNORE_COG_LAYOUT_BREAK="YES") as copy:
                copy.rpcs = rpcs
                copy.update_tags(**{WRITTEN_BY_ITEM: f"copy of {source.name} with its RPC replaced"})
    except RasterioIOError as exc:
        raise InputError(f"{source}: GDAL cannot copy this image: {exc}") from None


def _number(value: float) -> str:
    return repr(float(value))


def rpb_text(rpc: RPC, satellite_id: str | None = None, band_id: str = "P") -> str:
    """The DigitalGlobe RPB text of ``rpc`` (``key = value;`` statements, ``BEGIN_GROUP = IMAGE``).

    ``satId`` is ``satellite_id``, else the model's own (:attr:`RPC.satellite_id`), else
    ``UNKNOWN``; ``errBias``/``errRand`` are the model's, -1 when unknown.
    """
    satellite_id = satellite_id or rpc.satellite_id or "UNKNOWN"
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


def write_rpb(rpc: RPC, path, satellite_id: str | None = None, band_id: str = "P") -> Path:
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


def rpc_json_text(rpc: RPC) -> str:
    """JSON of ``rpc``: GDAL's RPC metadata domain under ``"RPC"``, with ``width`` and ``height``
    (the image size, null when unknown) and ``satellite_id`` (null when unknown), which
    :func:`pushbroom.rpc.readers.read_json` reads back."""
    import json

    return json.dumps({"width": rpc.width, "height": rpc.height, "satellite_id": rpc.satellite_id,
                       "RPC": rpc.to_gdal()}, indent=1) + "\n"
