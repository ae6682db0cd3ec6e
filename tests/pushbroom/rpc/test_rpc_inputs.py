"""Bad and unknown inputs of the RPC model and readers are refused clearly."""

import numpy as np
import pytest

from frame.errors import InputError, ProjectFormatError
from helpers.synthetic_rpc import digitalglobe_xml, dimap_xml, gdal_text, gdal_vrt, ikonos_text, json_text, plane_rpc
from pushbroom.rpc import RPC, read_rpc
from pushbroom.rpc.readers import (read_digitalglobe_xml, read_dimap, read_gdal_text, read_ikonos_text, read_json,
                                   read_rpb)
from pushbroom.rpc.writers import rpb_text


def test_unsupported_xml_is_refused(rpc_data):
    with pytest.raises(InputError, match=r"rpc_unsupported\.xml.*root element <VRTDataset>"):
        RPC.from_file(rpc_data / "rpc_unsupported.xml")


def test_unknown_and_missing_files_are_refused(tmp_path):
    unknown = tmp_path / "notes.txt"
    unknown.write_text("hello world\n")
    with pytest.raises(InputError, match=r"notes\.txt: not an RPC file of a known format.*'hello world'"):
        RPC.from_file(unknown)
    with pytest.raises(InputError, match="no such RPC file"):
        RPC.from_file(tmp_path / "absent.rpb")


def test_missing_key_and_bad_number_name_the_file_and_key(rpc_data, tmp_path):
    text = (rpc_data / "rpc_IKONOS.txt").read_text()
    broken = tmp_path / "broken_rpc.txt"
    broken.write_text(text.replace("HEIGHT_SCALE", "HEIGHT_SCALX"))
    with pytest.raises(InputError, match=r"broken_rpc\.txt: RPC key HEIGHT_SCALE is missing"):
        RPC.from_file(broken)
    broken.write_text(text.replace("LINE_NUM_COEFF_5: -2.314111221699151E-03", "LINE_NUM_COEFF_5: abc"))
    with pytest.raises(ProjectFormatError, match=r"broken_rpc\.txt, line 15, column 'LINE_NUM_COEFF_5'") as info:
        RPC.from_file(broken)
    assert info.value.line == 15
    lines = [l for l in text.splitlines() if not l.startswith("SAMP_DEN_COEFF_20")]
    broken.write_text("\n".join(lines))
    with pytest.raises(InputError, match="SAMP_DEN_COEFF_20 is missing"):
        RPC.from_file(broken)


def test_model_refuses_bad_values(rpc_data):
    rpc = RPC.from_file(rpc_data / "rpc_IKONOS.txt")
    with pytest.raises(ProjectFormatError, match=r"rpc_IKONOS\.txt, column 'LAT_SCALE': expected a scale with 1e-08"):
        rpc.replace(lat_scale=0.0)
    with pytest.raises(ProjectFormatError, match="'LINE_NUM_COEFF': expected 20 coefficients"):
        rpc.replace(line_num=np.ones(19))
    with pytest.raises(ProjectFormatError, match="'SAMP_DEN_COEFF': every coefficient must be a finite number"):
        rpc.replace(samp_den=np.r_[1.0, np.full(19, np.nan)])
    with pytest.raises(InputError, match="lat: NaN"):
        rpc.project(0.0, np.nan, 0.0)
    with pytest.raises(InputError, match="h: NaN"):
        rpc.localize([1.0, 2.0], [1.0, 2.0], [0.0, np.nan])
    with pytest.raises(InputError, match="tolerance_px: expected a finite positive number"):
        rpc.localize(1.0, 1.0, 0.0, tolerance_px=0.0)
    with pytest.raises(InputError, match="max_iterations: expected an integer >= 1"):
        rpc.localize(1.0, 1.0, 0.0, max_iterations=0)
    with pytest.raises(InputError, match="shapes do not broadcast"):
        rpc.project(np.zeros(3), np.zeros(2), 0.0)


def test_scalars_in_scalars_out(rpc_data):
    rpc = RPC.from_file(rpc_data / "rpc_IKONOS.txt")
    col, row = rpc.project(rpc.lon_off, rpc.lat_off, rpc.height_off)
    assert isinstance(col, float) and isinstance(row, float)
    result = rpc.localize(col, row, rpc.height_off)
    assert isinstance(result.converged, bool) and result.converged
    assert abs(result.lon - rpc.lon_off) < 1e-10 and abs(result.lat - rpc.lat_off) < 1e-10


def test_raster_without_rpc_is_refused(tmp_path):
    import warnings

    import rasterio

    path = tmp_path / "plain.tif"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with rasterio.open(path, "w", driver="GTiff", width=4, height=4, count=1, dtype="uint8"):
            pass
    with pytest.raises(InputError, match=r"plain\.tif: the raster carries no RPC"):
        RPC.from_file(path)
    broken = tmp_path / "broken.tif"
    broken.write_bytes(b"II*\x00garbage")
    with pytest.raises(InputError, match=r"broken\.tif: GDAL cannot open this raster"):
        RPC.from_file(broken)


# Issue 11, items 4 and 9: numbers an RPC reader accepted and the model then turned into
# exceptions, inf or NaN.  One validation in the model's construction serves every reader.


@pytest.mark.parametrize("changes, key, expected", [
    ({"line_den": np.zeros(20)}, "LINE_DEN_COEFF", "identically zero"),
    ({"samp_den": np.zeros(20)}, "SAMP_DEN_COEFF", "identically zero"),
    ({"samp_num": np.r_[1e308, np.zeros(19)]}, "SAMP_NUM_COEFF", "magnitude at most 1e+10, found 1e+308"),
    ({"lat_off": 1e308}, "LAT_OFF", "|offset| <= 90, found 1e+308"),
    ({"line_off": -np.inf}, "LINE_OFF", "|offset| <= 1e+08, found -inf"),
    ({"lon_scale": 1e-320}, "LONG_SCALE", "1e-08 <= |scale| <= 360 (zero, subnormal and absurd scales"),
    ({"height_scale": 0.0}, "HEIGHT_SCALE", "0.001 <= |scale| <= 100000 (zero"),
    ({"samp_scale": 1e300}, "SAMP_SCALE", "<= 1e+08"),
    ({"width": 0}, "width", "positive whole number of pixels"),
])
def test_model_refuses_what_cannot_project_naming_the_key(changes, key, expected):
    with pytest.raises(InputError, match=rf"^RPC \w+ \({key}\): ") as info:
        plane_rpc(**changes)
    assert expected in str(info.value)


def test_a_valid_model_and_a_denominator_with_zeros_are_accepted():
    rpc = plane_rpc()
    assert rpc.project(10.005, 44.995, 100.0) == pytest.approx((750.0, 750.0))
    den = np.zeros(20)
    den[1] = 1.0  # D = L: a pole on the meridian lon_off, not identically zero
    assert not np.isfinite(plane_rpc(samp_den=den).project(10.0, 45.0, 100.0)[0])


@pytest.mark.parametrize("name, text", [("plain.txt", gdal_text), ("raster.vrt", gdal_vrt)])
@pytest.mark.parametrize("value", ["abc", "0x10", "1e308", "nan"])
def test_readers_refuse_a_bad_offset_naming_the_file_and_key(tmp_path, name, text, value):
    path = tmp_path / name
    path.write_text(text(plane_rpc(), LINE_OFF=value))
    with pytest.raises(ProjectFormatError, match=rf"{name}.*'LINE_OFF'") as info:
        RPC.from_file(path)
    assert info.value.path == str(path) and info.value.column == "LINE_OFF"


def test_readers_refuse_zero_denominators_naming_the_file(tmp_path):
    for name, text in (("plain.txt", gdal_text), ("raster.vrt", gdal_vrt)):
        path = tmp_path / name
        path.write_text(text(plane_rpc(), SAMP_DEN_COEFF=" ".join(["0"] * 20)))
        with pytest.raises(ProjectFormatError, match=rf"{name}, column 'SAMP_DEN_COEFF': the denominator is identically"):
            RPC.from_file(path)
    path = tmp_path / "ok.vrt"
    path.write_text(gdal_vrt(plane_rpc()))
    assert RPC.from_file(path) == plane_rpc() and RPC.from_file(path).width == 1000


def _with_bytes(text: str, at: int, inserted: bytes = b"\xc3(") -> bytes:
    """``text`` as UTF-8 with ``inserted`` (invalid UTF-8: 0xc3 starts a two-byte sequence, '(' does not continue it)."""
    data = text.encode()
    return data[:at] + inserted + data[at:]


def test_a_vrt_with_invalid_utf8_is_refused_naming_the_file_and_line(tmp_path):
    """A GDAL virtual raster is XML: a byte that is not UTF-8 is refused before GDAL reads it
    (GDAL would pass it on undecoded: a bare UnicodeDecodeError out of rasterio)."""
    data = _with_bytes(gdal_vrt(plane_rpc()), 432)
    path = tmp_path / "model.vrt"
    path.write_bytes(data)
    with pytest.raises(ProjectFormatError, match=r"model\.vrt, line \d+: expected a GDAL virtual raster in UTF-8 "
                                                 r"text \(XML\), found the byte 0xc3") as info:
        read_rpc(path)
    assert info.value.line == data[:432].count(b"\n") + 1
    assert info.value.path == str(path)


WRITERS = {"rpc.txt": ikonos_text, "rpc_gdal.txt": gdal_text, "model.RPB": rpb_text, "model.json": json_text,
           "DIM_model.XML": dimap_xml, "model.XML": digitalglobe_xml}
READERS = {"rpc.txt": read_ikonos_text, "rpc_gdal.txt": read_gdal_text, "model.RPB": read_rpb,
           "model.json": read_json, "DIM_model.XML": read_dimap, "model.XML": read_digitalglobe_xml}


@pytest.mark.parametrize("name", list(WRITERS))
def test_every_rpc_format_with_invalid_utf8_is_refused_naming_the_file(tmp_path, name):
    """Every text and XML format, through read_rpc and through its own reader, with invalid UTF-8
    at every tenth byte: read (a stray byte in a comment or between values) or refused with an
    InputError naming the file, never a UnicodeDecodeError or an XML ParseError."""
    text = WRITERS[name](plane_rpc())
    path = tmp_path / name
    refused = 0
    for at in range(0, len(text.encode()), 10):
        path.write_bytes(_with_bytes(text, at))
        for read in (read_rpc, READERS[name]):
            try:
                read(path)
            except InputError as exc:
                assert name in str(exc), str(exc)
                refused += 1
    assert refused > 0
