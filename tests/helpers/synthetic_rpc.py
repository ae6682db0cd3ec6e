"""A small synthetic RPC00B (no real data needed) and writers of it in RPC file formats."""

import numpy as np

from pushbroom.rpc import RPC


def plane_rpc(**changes) -> RPC:
    """col = 500 + 500 L, row = 500 - 500 P about lon 10, lat 45 (+- 0.01 deg), h 100 +- 500 m."""
    unit = np.zeros(20)
    unit[0] = 1.0
    samp_num, line_num = np.zeros(20), np.zeros(20)
    samp_num[1], line_num[2] = 1.0, -1.0
    values = dict(line_num=line_num, line_den=unit, samp_num=samp_num, samp_den=unit, line_off=500.0,
                  samp_off=500.0, lat_off=45.0, lon_off=10.0, height_off=100.0, line_scale=500.0, samp_scale=500.0,
                  lat_scale=0.01, lon_scale=0.01, height_scale=500.0)
    values.update(changes)
    return RPC(**values)


def gdal_text(rpc: RPC, **replace) -> str:
    """GDAL's RPC metadata domain as KEY=VALUE lines, with some values replaced by text."""
    metadata = {**rpc.to_gdal(), **replace}
    return "".join(f"{key}={value}\n" for key, value in metadata.items())


def gdal_vrt(rpc: RPC, **replace) -> str:
    """A 1000 x 1000 px GDAL virtual raster (no pixels) carrying the RPC in its metadata domain."""
    metadata = {**rpc.to_gdal(), **replace}
    items = "".join(f'    <MDI key="{key}">{value}</MDI>\n' for key, value in metadata.items())
    return ('<VRTDataset rasterXSize="1000" rasterYSize="1000">\n  <Metadata domain="RPC">\n' + items
            + '  </Metadata>\n  <VRTRasterBand dataType="Byte" band="1"/>\n</VRTDataset>\n')


def ikonos_text(rpc: RPC) -> str:
    """IKONOS-style ``KEY: value`` lines with the 20 numbered coefficients of each polynomial."""
    metadata = rpc.to_gdal()
    lines = []
    for key, value in metadata.items():
        if key.endswith("_COEFF"):
            lines += [f"{key}_{i}: {v}" for i, v in enumerate(value.split(), start=1)]
        else:
            lines.append(f"{key}: {value}")
    return "\n".join(lines) + "\n"


def json_text(rpc: RPC) -> str:
    """GDAL's RPC metadata domain as JSON under "RPC", with the image size."""
    import json

    return json.dumps({"RPC": rpc.to_gdal(), "size": [1000, 1000]}, indent=1) + "\n"


def dimap_xml(rpc: RPC) -> str:
    """A DIMAP v2 document holding the model as its inverse RFM (first pixel (1, 1))."""
    metadata = rpc.to_gdal()
    coefficients = "".join(f"<{key}_{i}>{v}</{key}_{i}>" for key in ("LINE_NUM_COEFF", "LINE_DEN_COEFF",
                                                                        "SAMP_NUM_COEFF", "SAMP_DEN_COEFF")
                           for i, v in enumerate(metadata[key].split(), start=1))
    shifted = {**metadata, "LINE_OFF": repr(rpc.line_off + 1.0), "SAMP_OFF": repr(rpc.samp_off + 1.0)}
    validity = "".join(f"<{key}>{shifted[key]}</{key}>" for key in ("LINE_OFF", "SAMP_OFF", "LAT_OFF", "LONG_OFF",
                                                                      "HEIGHT_OFF", "LINE_SCALE", "SAMP_SCALE",
                                                                      "LAT_SCALE", "LONG_SCALE", "HEIGHT_SCALE"))
    return ('<?xml version="1.0"?>\n<Dimap_Document><Rational_Function_Model>\n'
            f"<Inverse_Model>{coefficients}</Inverse_Model>\n<RFM_Validity>\n"
            "<Direct_Model_Validity_Domain><LAST_COL>1000</LAST_COL><LAST_ROW>1000</LAST_ROW>"
            f"</Direct_Model_Validity_Domain>\n{validity}\n</RFM_Validity>\n"
            "</Rational_Function_Model></Dimap_Document>\n")


def digitalglobe_xml(rpc: RPC) -> str:
    """A DigitalGlobe ``isd`` document with the model in its RPB element and the image size in IMD."""
    metadata = rpc.to_gdal()
    tags = {"LINEOFFSET": "LINE_OFF", "SAMPOFFSET": "SAMP_OFF", "LATOFFSET": "LAT_OFF", "LONGOFFSET": "LONG_OFF",
            "HEIGHTOFFSET": "HEIGHT_OFF", "LINESCALE": "LINE_SCALE", "SAMPSCALE": "SAMP_SCALE",
            "LATSCALE": "LAT_SCALE", "LONGSCALE": "LONG_SCALE", "HEIGHTSCALE": "HEIGHT_SCALE"}
    scalars = "".join(f"<{tag}>{metadata[key]}</{tag}>" for tag, key in tags.items())
    lists = "".join(f"<{tag}List><{tag}>{metadata[key]}</{tag}></{tag}List>" for tag, key in (
        ("LINENUMCOEF", "LINE_NUM_COEFF"), ("LINEDENCOEF", "LINE_DEN_COEFF"), ("SAMPNUMCOEF", "SAMP_NUM_COEFF"),
        ("SAMPDENCOEF", "SAMP_DEN_COEFF")))
    return ('<?xml version="1.0"?>\n<isd><IMD><NUMROWS>1000</NUMROWS><NUMCOLUMNS>1000</NUMCOLUMNS></IMD>\n'
            f"<RPB><IMAGE>{scalars}\n{lists}</IMAGE></RPB></isd>\n")
