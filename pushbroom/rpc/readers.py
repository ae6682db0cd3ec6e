"""Readers of RPC files, one function per format, and :func:`read_rpc` that recognises them.

Formats (recognised by content; GDAL rasters by their file name extension):

- GDAL rasters (``.tif``, ``.tiff``, ``.vrt``, ``.ntf``, ``.jp2``, ``.img``): the RPC metadata
  GDAL finds (GeoTIFF RPC tags, NITF RPC00B, RPB/_RPC.TXT side files), through rasterio;
- IKONOS-style text ``KEY: value [unit]`` with ``LINE_NUM_COEFF_1`` ... ``_20`` (also the
  SkySat ``.rpc`` and ``_RPC.TXT`` files);
- GDAL RPC metadata domain as ``KEY=VALUE`` lines (coefficient lists blank-separated);
- DigitalGlobe RPB text (``lineOffset = ...;`` and ``lineNumCoef = (...);``);
- JSON holding GDAL's RPC metadata domain (at the top, under ``"RPC"`` or under
  ``"metadata" -> "RPC"`` as ``gdalinfo -json`` writes it);
- DIMAP XML (Pleiades, SPOT 6/7: ``Dimap_Document`` with ``Rational_Function_Model``); its
  inverse model is RPC00B with the first pixel counted as (1, 1), so 1 is subtracted from the
  line and sample offsets;
- DigitalGlobe XML (``isd`` holding an ``RPB`` element).

The satellite's name is kept where the format has it: RPB ``satId``, DigitalGlobe ``SATID``, and
``satellite_id`` of the JSON this package writes.

Anything else is refused with :class:`frame.errors.InputError` naming the file and what was found.
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np

from frame.errors import InputError, ProjectFormatError

from .model import RPC

__all__ = [
    "read_rpc",
    "is_raster_file",
    "rpc_from_mapping",
    "read_gdal_raster",
    "read_ikonos_text",
    "read_gdal_text",
    "read_rpb",
    "read_json",
    "read_dimap",
    "read_digitalglobe_xml",
]

GDAL_RASTER_SUFFIXES = (".tif", ".tiff", ".vrt", ".ntf", ".nitf", ".jp2", ".img")

_SCALAR_KEYS = {
    "LINE_OFF": "line_off", "SAMP_OFF": "samp_off", "LAT_OFF": "lat_off", "LONG_OFF": "lon_off",
    "HEIGHT_OFF": "height_off", "LINE_SCALE": "line_scale", "SAMP_SCALE": "samp_scale",
    "LAT_SCALE": "lat_scale", "LONG_SCALE": "lon_scale", "HEIGHT_SCALE": "height_scale",
}  # fmt: skip
_COEFFICIENT_KEYS = {
    "LINE_NUM_COEFF": "line_num", "LINE_DEN_COEFF": "line_den",
    "SAMP_NUM_COEFF": "samp_num", "SAMP_DEN_COEFF": "samp_den",
}  # fmt: skip


def read_rpc(path) -> RPC:
    """Read an RPC00B model from ``path`` in any of the formats of this module.

    Raises
    ------
    InputError
        The file does not exist, is of no known RPC format, or lacks a required value (the
        message names the file, the key and what was found).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such RPC file")
    if is_raster_file(path):
        return read_gdal_raster(path)
    raw = path.read_bytes()
    text = _decoded(raw)
    stripped = text.lstrip()
    if stripped.startswith("<"):
        return _read_xml(path, raw)
    if stripped.startswith("{"):
        return read_json(path, text)
    if re.search(r"^\s*(BEGIN_GROUP\s*=\s*IMAGE|lineOffset\s*=)", text, flags=re.MULTILINE | re.IGNORECASE):
        return read_rpb(path, text)
    if re.search(r"^\s*LINE_NUM_COEFF_1\s*:", text, flags=re.MULTILINE):
        return read_ikonos_text(path, text)
    if re.search(r"^\s*LINE_NUM_COEFF\s*=", text, flags=re.MULTILINE):
        return read_gdal_text(path, text)
    first = stripped.splitlines()[0][:60] if stripped else "an empty file"
    raise InputError(
        f"{path}: not an RPC file of a known format (GeoTIFF/NITF/VRT, IKONOS _rpc.txt, RPB, GDAL KEY=VALUE, "
        f"JSON, DIMAP or DigitalGlobe XML); it starts with {first!r}"
    )


_TIFF_MAGIC = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")


def is_raster_file(path) -> bool:
    """True when :func:`read_rpc` reads ``path`` through GDAL as a raster: a raster's file name
    extension (:data:`GDAL_RASTER_SUFFIXES`) or the TIFF magic number."""
    path = Path(path)
    if path.suffix.lower() in GDAL_RASTER_SUFFIXES:
        return True
    try:
        with open(path, "rb") as stream:
            return stream.read(4) in _TIFF_MAGIC
    except OSError:
        return False


def rpc_from_mapping(metadata: dict, source=None, width=None, height=None, satellite_id=None) -> RPC:
    """An :class:`RPC` from GDAL RPC-domain keys (case-insensitive); values strings or numbers."""
    upper = {str(k).strip().upper(): v for k, v in metadata.items()}
    where = f"{source}: " if source else ""
    values = {}
    for key, name in _SCALAR_KEYS.items():
        if key not in upper:
            raise InputError(f"{where}RPC key {key} is missing (found {sorted(upper)})")
        values[name] = _number(upper[key], key, source)
    for key, name in _COEFFICIENT_KEYS.items():
        if key not in upper:
            raise InputError(f"{where}RPC key {key} is missing (found {sorted(upper)})")
        values[name] = _coefficients(upper[key], key, source)
    for key in ("ERR_BIAS", "ERR_RAND"):
        if key in upper:
            value = _number(upper[key], key, source)
            values[key.lower()] = value if value >= 0 else float("nan")
    return RPC(**values, width=width, height=height, satellite_id=satellite_id or None,
               source=None if source is None else str(source))


def _number(value, key, source, line=None):
    text = value if isinstance(value, str) else None
    try:
        if text is not None:
            # Units after the number (IKONOS: "+005124.00 pixels").
            text = text.strip().split()[0] if text.strip() else text
            return float(text)
        return float(value)
    except (TypeError, ValueError, IndexError):
        raise ProjectFormatError(f"expected a number, found {value!r}", path=source, line=line, column=key) from None


def _coefficients(value, key, source, line=None):
    items = value.replace(",", " ").split() if isinstance(value, str) else list(value)
    try:
        array = np.array([float(v) for v in items])
    except (TypeError, ValueError):
        raise ProjectFormatError(f"expected 20 numbers, found {value!r}", path=source, line=line, column=key) from None
    if array.shape != (20,):
        raise ProjectFormatError(f"expected 20 numbers, found {array.size}", path=source, line=line, column=key)
    return array


# -- GDAL rasters ---------------------------------------------------------------------------------
def _decoded(raw: bytes) -> str:
    """The text of an RPC text file: UTF-8 (a byte-order mark allowed), else Latin-1.

    Vendor text files are not always UTF-8; Latin-1 decodes every byte, so a stray byte becomes
    a character that the value's check then refuses, naming the line and the key.
    """
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def _text(path, text) -> str:
    """``text``, or the decoded content of the file ``path`` (the readers called on a file)."""
    if text is not None:
        return text
    try:
        return _decoded(Path(path).read_bytes())
    except OSError as exc:
        raise InputError(f"{path}: cannot read the RPC file ({exc.strerror or exc})") from None


def _refuse_undecodable_xml(path: Path) -> None:
    """A GDAL virtual raster is XML, and XML is UTF-8 here: refuse other bytes naming the line.

    GDAL itself would hand their text on to Python undecoded (a bare UnicodeDecodeError out of
    rasterio, and a traceback printed from its error handler).
    """
    data = path.read_bytes()
    try:
        data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ProjectFormatError(f"expected a GDAL virtual raster in UTF-8 text (XML), found the byte "
                                 f"0x{data[exc.start]:02x}", path=path, line=line) from None


def read_gdal_raster(path) -> RPC:
    """The RPC GDAL attaches to a raster (GeoTIFF tags, NITF, RPB or _RPC.TXT side files, VRT)."""
    import warnings

    import rasterio
    from rasterio.errors import NotGeoreferencedWarning, RasterioIOError

    path = Path(path)
    if path.suffix.lower() == ".vrt":
        _refuse_undecodable_xml(path)
    try:
        with warnings.catch_warnings():
            # Only the RPC is wanted here; a raster without one gets a clear error below.
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(path) as dataset:
                # GDAL's RPC metadata domain as text, checked here key by key: rasterio's own
                # parsing (dataset.rpcs) fails with a bare ValueError on a value that is not a number.
                metadata, width, height = dataset.tags(ns="RPC"), dataset.width, dataset.height
    except RasterioIOError as exc:
        raise InputError(f"{path}: GDAL cannot open this raster: {exc}") from None
    except UnicodeDecodeError as exc:  # metadata (or a GDAL message) that is not UTF-8 text
        raise InputError(f"{path}: GDAL returned text of this raster that is not UTF-8 (byte "
                         f"0x{exc.object[exc.start]:02x}); its RPC metadata cannot be read") from None
    if not metadata:
        raise InputError(f"{path}: the raster carries no RPC (no RPC tags, RPB or _RPC.TXT found by GDAL)")
    return rpc_from_mapping(metadata, source=path, width=width, height=height)


# -- text formats --------------------------------------------------------------------------------
def _key_values(path, text, separator):
    """{KEY: (value, line number)} of ``KEY<separator>value`` lines; comments and blanks skipped."""
    out = {}
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        if separator not in line:
            raise ProjectFormatError(f"expected KEY{separator} value, found {line[:60]!r}", path=path, line=number)
        key, value = line.split(separator, 1)
        out[key.strip().upper()] = (value.strip(), number)
    return out


def read_ikonos_text(path, text=None) -> RPC:
    """IKONOS-style ``KEY: value [unit]`` lines with 20 numbered coefficients per polynomial."""
    text = _text(path, text)
    pairs = _key_values(path, text, ":")
    metadata = {}
    for key, (value, number) in pairs.items():
        match = re.fullmatch(r"((?:LINE|SAMP)_(?:NUM|DEN)_COEFF)_(\d+)", key)
        if match:
            index = int(match.group(2))
            if not 1 <= index <= 20:
                raise ProjectFormatError(f"coefficient index must be 1..20, found {index}", path=path, line=number, column=key)
            metadata.setdefault(match.group(1), [None] * 20)[index - 1] = _number(value, key, path, number)
        elif key in _SCALAR_KEYS or key in ("ERR_BIAS", "ERR_RAND"):
            metadata[key] = _number(value, key, path, number)
    for key in _COEFFICIENT_KEYS:
        missing = [i + 1 for i, v in enumerate(metadata.get(key, [None] * 20)) if v is None]
        if missing:
            raise InputError(f"{path}: {key}_{missing[0]} is missing ({len(missing)} of the 20 coefficients)")
    return rpc_from_mapping(metadata, source=path)


def read_gdal_text(path, text=None) -> RPC:
    """GDAL RPC metadata domain as ``KEY=VALUE`` lines."""
    text = _text(path, text)
    pairs = _key_values(path, text, "=")
    return rpc_from_mapping({k: v for k, (v, _) in pairs.items()}, source=path)


_RPB_KEYS = {
    "LINEOFFSET": "LINE_OFF", "SAMPOFFSET": "SAMP_OFF", "LATOFFSET": "LAT_OFF", "LONGOFFSET": "LONG_OFF",
    "HEIGHTOFFSET": "HEIGHT_OFF", "LINESCALE": "LINE_SCALE", "SAMPSCALE": "SAMP_SCALE", "LATSCALE": "LAT_SCALE",
    "LONGSCALE": "LONG_SCALE", "HEIGHTSCALE": "HEIGHT_SCALE", "LINENUMCOEF": "LINE_NUM_COEFF",
    "LINEDENCOEF": "LINE_DEN_COEFF", "SAMPNUMCOEF": "SAMP_NUM_COEFF", "SAMPDENCOEF": "SAMP_DEN_COEFF",
    "ERRBIAS": "ERR_BIAS", "ERRRAND": "ERR_RAND",
}  # fmt: skip


def read_rpb(path, text=None) -> RPC:
    """DigitalGlobe RPB: ``key = value;`` statements, coefficient lists as ``( a, b, ... );``."""
    text = _text(path, text)
    metadata, satellite_id = {}, None
    for match in re.finditer(r"(\w+)\s*=\s*(\([^)]*\)|[^;\n]*)\s*;", text):
        key = match.group(1).upper()
        if key in _RPB_KEYS:
            metadata[_RPB_KEYS[key]] = match.group(2).strip().strip("()").strip('"')
        elif key == "SATID":
            satellite_id = _satellite_id(match.group(2).strip().strip('"'))
    return rpc_from_mapping(metadata, source=path, satellite_id=satellite_id)


def _satellite_id(text):
    """A satellite name as read, None when the file says it is unknown (RPB writers put ``UNKNOWN``)."""
    text = (text or "").strip()
    return None if not text or text.upper() == "UNKNOWN" else text


def read_json(path, text=None) -> RPC:
    """JSON with GDAL RPC-domain keys at the top, under ``"RPC"`` or ``"metadata" -> "RPC"``."""
    text = _text(path, text)
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ProjectFormatError(f"invalid JSON: {exc.msg}", path=path, line=exc.lineno) from None
    if not isinstance(document, dict):
        raise InputError(f"{path}: expected a JSON object, found {type(document).__name__}")
    for candidate in (document.get("RPC"), (document.get("metadata") or {}).get("RPC"), document):
        if isinstance(candidate, dict) and any(str(k).upper() == "LINE_NUM_COEFF" for k in candidate):
            width, height = document.get("width"), document.get("height")
            if width is None and isinstance(document.get("size"), list) and len(document["size"]) == 2:
                width, height = document["size"]
            satellite_id = document.get("satellite_id")
            if satellite_id is not None and not isinstance(satellite_id, str):
                raise ProjectFormatError(f"expected the satellite's name as text, found {satellite_id!r}", path=path,
                                         column="satellite_id")
            return rpc_from_mapping(candidate, source=path, width=width, height=height,
                                    satellite_id=_satellite_id(satellite_id))
    raise InputError(f"{path}: JSON without GDAL RPC keys (looked at the top, 'RPC' and 'metadata'/'RPC')")


# -- XML formats ---------------------------------------------------------------------------------
def _xml_root(path, raw=None):
    """The root element of the XML ``raw`` (else of the file ``path``), or an error naming the line."""
    try:
        return ElementTree.fromstring(Path(path).read_bytes() if raw is None else raw)
    except ElementTree.ParseError as exc:
        line = exc.position[0] if exc.position else None
        raise ProjectFormatError(f"invalid XML: {exc}", path=path, line=line) from None


def _read_xml(path, raw) -> RPC:
    root = _xml_root(path, raw)
    tag = root.tag.split("}")[-1]
    if tag == "Dimap_Document":
        return read_dimap(path, root)
    if tag == "isd":
        return read_digitalglobe_xml(path, root)
    raise InputError(
        f"{path}: XML with root element <{tag}> is not an RPC format read here (expected <Dimap_Document> of "
        f"DIMAP or <isd> of DigitalGlobe; a GDAL virtual raster is read through GDAL when named *.vrt)"
    )


def _find_text(element, tag, path, context):
    found = element.find(f".//{tag}")
    if found is None or found.text is None or not found.text.strip():
        raise InputError(f"{path}: <{tag}> is missing in {context}")
    return found.text.strip()


def read_dimap(path, root=None) -> RPC:
    """DIMAP v2 RPC (Pleiades, SPOT 6/7): the inverse (ground to image) model, first pixel (1, 1)."""
    root = _xml_root(path) if root is None else root
    model = root.find(".//Rational_Function_Model")
    if model is None:
        raise InputError(f"{path}: DIMAP document without <Rational_Function_Model>")
    inverse = model.find(".//Inverse_Model")
    validity = model.find(".//RFM_Validity")
    if inverse is None or validity is None:
        raise InputError(f"{path}: DIMAP <Rational_Function_Model> needs <Inverse_Model> and <RFM_Validity>")
    metadata = {}
    for key in _COEFFICIENT_KEYS:
        metadata[key] = [_find_text(inverse, f"{key}_{i}", path, "<Inverse_Model>") for i in range(1, 21)]
    for key in _SCALAR_KEYS:
        metadata[key] = _find_text(validity, key, path, "<RFM_Validity>")
    rpc = rpc_from_mapping(metadata, source=path)
    width = height = None
    domain = validity.find("Direct_Model_Validity_Domain")
    if domain is not None and domain.find("LAST_COL") is not None and domain.find("LAST_ROW") is not None:
        width, height = (_number(domain.find(tag).text, tag, path) for tag in ("LAST_COL", "LAST_ROW"))
    # The first pixel is (1, 1) in DIMAP: pixel (1, 1) is our (0, 0).
    return rpc.replace(line_off=rpc.line_off - 1.0, samp_off=rpc.samp_off - 1.0, width=width, height=height)


def read_digitalglobe_xml(path, root=None) -> RPC:
    """DigitalGlobe XML (``isd``): the RPB element, image size from IMD NUMCOLUMNS/NUMROWS."""
    root = _xml_root(path) if root is None else root
    rpb = root.find("RPB")
    if rpb is None:
        raise InputError(f"{path}: DigitalGlobe <isd> without <RPB>")
    image = rpb.find("IMAGE")
    if image is None:
        raise InputError(f"{path}: <RPB> without <IMAGE>")
    metadata = {}
    for tag, key in _RPB_KEYS.items():
        element = image.find(f".//{tag}")
        if element is not None and element.text is not None:
            metadata[key] = element.text.strip()
    width = height = None
    imd = root.find("IMD")
    if imd is not None and imd.find("NUMCOLUMNS") is not None and imd.find("NUMROWS") is not None:
        width, height = (_number(imd.find(tag).text, tag, path) for tag in ("NUMCOLUMNS", "NUMROWS"))
    satellite = rpb.find("SATID")
    if satellite is None and imd is not None:
        satellite = imd.find("IMAGE/SATID")
    satellite_id = _satellite_id(satellite.text) if satellite is not None else None
    return rpc_from_mapping(metadata, source=path, width=width, height=height, satellite_id=satellite_id)
