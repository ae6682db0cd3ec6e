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
