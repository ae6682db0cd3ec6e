"""The DIMAP v2 rigorous-model reader, on a small synthetic file written here."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from frame.errors import ProjectFormatError
from helpers.shared_data import shared_data
from pushbroom.linesensor import OK, Corrections
from pushbroom.satellite.dimap import read_dimap

from .conftest import synthetic_tables

EPOCH = np.datetime64("2020-06-01T10:00:00", "ns")
XLOS = (-0.02, 1.0e-5, 2.0e-11, 0.0)     # psi_x: 0.02 rad across the swath and a bit of curvature
YLOS = (0.003, 0.0, 1.0e-12, 0.0)
PERIOD_MS = 0.25


def _utc(seconds):
    return str(EPOCH + np.timedelta64(int(round(seconds * 1e9)), "ns")) + "Z"


def write_dimap(path, *, reference=True, biases=(0.0, 0.0, 0.0), drop=None):
    t, pos, vel, q = (np.asarray(a).tolist() for a in synthetic_tables())
    points = "".join(
        f"<Point><LOCATION_XYZ>{p[0]} {p[1]} {p[2]}</LOCATION_XYZ>"
        f"<VELOCITY_XYZ>{v[0]} {v[1]} {v[2]}</VELOCITY_XYZ><TIME>{_utc(s)}</TIME></Point>"
        for s, p, v in zip(t, pos, vel))
    quats = "".join(
        f"<Quaternion><TIME>{_utc(s)}</TIME><Q0>{c[3]}</Q0><Q1>{c[0]}</Q1><Q2>{c[1]}</Q2>"
        f"<Q3>{c[2]}</Q3></Quaternion>" for s, c in zip(t, q))
    looks = "".join(f"<XLOS_{k}>{v}</XLOS_{k}>" for k, v in enumerate(XLOS)) + "".join(
        f"<YLOS_{k}>{v}</YLOS_{k}>" for k, v in enumerate(YLOS))
    stamp = f"<LINE_PERIOD>{PERIOD_MS}</LINE_PERIOD>"
    if reference:   # line 1 (DIMAP) at t = -0.4 s
        stamp += f"<REFERENCE_TIME>{_utc(-0.4 + 100 * PERIOD_MS * 1e-3)}</REFERENCE_TIME>"
        stamp += "<REFERENCE_LINE>101</REFERENCE_LINE>"
    text = f"""<?xml version="1.0"?>
<Dimap_Document>
 <Raster_Data><Raster_Dimensions><NROWS>3000</NROWS><NCOLS>2000</NCOLS></Raster_Dimensions></Raster_Data>
 <Geometric_Data>
  <Refined_Model>
   <Time><Time_Range><START>{_utc(-0.4)}</START><END>{_utc(0.4)}</END></Time_Range>
     <Time_Stamp>{stamp}</Time_Stamp></Time>
   <Ephemeris><Point_List>{points}</Point_List></Ephemeris>
   <Attitudes><Quaternion_List>{quats}</Quaternion_List></Attitudes>
   <Geometric_Calibration>
    <Instrument><Instrument_Biases><YAW>{biases[0]}</YAW><PITCH>{biases[1]}</PITCH><ROLL>{biases[2]}</ROLL></Instrument_Biases></Instrument>
    <Instrument_Calibration><Swath_Range><FIRST_COL>1</FIRST_COL></Swath_Range>
     <Band_Calibration><Polynomial_Look_Angles>{looks}</Polynomial_Look_Angles></Band_Calibration>
    </Instrument_Calibration>
   </Geometric_Calibration>
  </Refined_Model>
 </Geometric_Data>
</Dimap_Document>
"""
    if drop:
        start, end = text.index(f"<{drop}>"), text.index(f"</{drop}>") + len(drop) + 3
        text = text[:start] + text[end:]
    path.write_text(text)
    return path


@pytest.mark.parametrize("reference", [True, False])
def test_timing_and_look_vectors(tmp_path, reference):
    md = read_dimap(write_dimap(tmp_path / "DIM.XML", reference=reference))
    assert (md.n_rows, md.n_cols) == (3000, 2000)
    assert md.line_period_s == pytest.approx(PERIOD_MS * 1e-3)
    assert md.first_line_time_s == pytest.approx(0.0, abs=1e-9)   # START = line 1 = row 0
    sensor = md.sensor(Corrections())
    col = np.array([0.0, 999.0, 1999.0])
    row = np.array([0.0, 1500.0, 2999.0])
    ground = sensor.localize(col, row, [0.0, 200.0, 500.0])
    assert np.all(ground.status == OK)
    x = ground.xyz
    # The ray, seen in the body frame of the synthetic attitude at t(row), is (tan psi_y, -tan psi_x, 1).
    t_abs = -0.4 + row * PERIOD_MS * 1e-3
    t, pos, vel, q = synthetic_tables()
    from scipy.spatial.transform import Slerp
    body = Slerp(t, Rotation.from_quat(q))(t_abs)
    centre = np.array([np.interp(t_abs, t, pos[:, i]) for i in range(3)]).T
    ray_body = body.inv().apply(x - centre)
    c = col + 1.0 - 1.0
    psi_x = np.polynomial.polynomial.polyval(c, XLOS)
    psi_y = np.polynomial.polynomial.polyval(c, YLOS)
    np.testing.assert_allclose(ray_body[:, 0] / ray_body[:, 2], np.tan(psi_y), atol=2e-6)
    np.testing.assert_allclose(ray_body[:, 1] / ray_body[:, 2], -np.tan(psi_x), atol=2e-6)


def test_project_inverts_localize(tmp_path):
    sensor = read_dimap(write_dimap(tmp_path / "DIM.XML")).sensor()
    col, row = np.meshgrid(np.linspace(0, 1999, 6), np.linspace(0, 2999, 6))
    col, row = col.ravel(), row.ravel()
    ground = sensor.localize(col, row, 100.0)
    res = sensor.project(ground.xyz)
    assert np.all(res.status == OK)
    np.testing.assert_allclose(res.col, col, atol=1e-6)
    np.testing.assert_allclose(res.row, row, atol=1e-6)


def test_errors_name_the_element(tmp_path):
    with pytest.raises(ProjectFormatError, match="Quaternion_List"):
        read_dimap(write_dimap(tmp_path / "a.xml", drop="Attitudes"))
    with pytest.raises(ProjectFormatError, match="instrument biases"):
        read_dimap(write_dimap(tmp_path / "b.xml", biases=(0.001, 0.0, 0.0)))


@pytest.mark.parametrize("name", ["rpc_PLEIADES.xml", "rpc_SPOT6.xml"])
def test_rpc_only_files_are_refused(name):
    path = shared_data("rpc", name)
    with pytest.raises(ProjectFormatError, match="RPC only"):
        read_dimap(path)
