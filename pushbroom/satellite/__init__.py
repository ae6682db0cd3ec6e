"""Satellite rigorous models: readers of vendor metadata and CSM ISDs into line-sensor models.

Each reader builds the pieces of a :class:`pushbroom.linesensor.LineSensorModel` (line
datation, line of sight, orbit trajectory, corrections, body) and nothing else:

- :func:`read_worldview`: WorldView XML (IMD, EPH, ATT, GEO);
- :func:`read_dimap`: Pleiades / SPOT 6-7 DIMAP v2 ``DIM_*.XML`` (refined model);
- :func:`read_csm_isd`: CSM line-scan image support data (JSON), any body;
- :func:`read_satellite_metadata`: any of them, recognised by the file.
"""

import xml.etree.ElementTree as ET
from pathlib import Path

from frame.errors import ProjectFormatError

from .csm_isd import CsmIsd, read_csm_isd
from .dimap import DimapMetadata, read_dimap
from .worldview import WorldViewMetadata, read_worldview

__all__ = ["CsmIsd", "DimapMetadata", "WorldViewMetadata", "read_csm_isd", "read_dimap", "read_worldview",
           "read_satellite_metadata"]


def read_satellite_metadata(path):
    """Read WorldView XML, DIMAP v2 metadata or a CSM line-scan ISD, recognised by its content.

    Returns
    -------
    WorldViewMetadata, DimapMetadata or CsmIsd
        Each has ``sensor(corrections)`` returning a :class:`pushbroom.linesensor.LineSensorModel`.
    """
    path = Path(path)
    try:
        with open(path, "rb") as stream:
            head = stream.read(256).lstrip()
    except FileNotFoundError:
        raise ProjectFormatError("file not found", path=path) from None
    except IsADirectoryError:
        raise ProjectFormatError("expected a metadata file, found a directory", path=path) from None
    if head.startswith(b"{"):
        return read_csm_isd(path)
    try:
        root_tag = next(ET.iterparse(path, events=("start",)))[1].tag
    except ET.ParseError as exc:
        raise ProjectFormatError(f"expected WorldView or DIMAP XML, or a CSM ISD (JSON); found a file that is "
                                 f"neither ({exc})", path=path) from None
    if root_tag == "Dimap_Document":
        return read_dimap(path)
    if root_tag == "isd":
        return read_worldview(path)
    raise ProjectFormatError(
        f"expected WorldView metadata (root <isd>) or DIMAP v2 (root <Dimap_Document>), found root <{root_tag}>",
        path=path)
