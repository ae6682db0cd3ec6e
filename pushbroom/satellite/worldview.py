"""Reader of DigitalGlobe/Maxar WorldView XML metadata (IMD, EPH, ATT, GEO sections).

What is read, and how it becomes a :class:`pushbroom.linesensor.LineSensorModel`:

- ``IMD/NUMROWS``, ``IMD/NUMCOLUMNS``; ``IMD/IMAGE/FIRSTLINETIME`` and ``AVGLINERATE``
  (lines per second): t(row) = FIRSTLINETIME + row / AVGLINERATE.
- ``EPH``: ``STARTTIME``, ``TIMEINTERVAL`` and ``EPHEMLIST`` rows
  ``index X Y Z VX VY VZ`` + covariances (ECEF metres, m/s); sample ``index`` (1-based) is at
  STARTTIME + (index - 1) * TIMEINTERVAL.  Positions are interpolated by Lagrange polynomials of
  degree 7.
- ``ATT``: the same timing, ``ATTLIST`` rows ``index q1 q2 q3 q4`` + covariances; q4 is the
  scalar part and the quaternion rotates body vectors to ECEF (Lagrange of degree 3).
- ``GEO``: ``PRINCIPAL_DISTANCE/PD`` (mm), ``PERSPECTIVE_CENTER/CX, CY, CZ`` (body frame, m),
  ``CAMERA_ATTITUDE/QCS1..QCS4`` (camera to body, scalar last) and the first
  ``DETECTOR_MOUNTING/BAND_*/DETECTOR_ARRAY`` (``DETORIGINX``, ``DETORIGINY``, ``DETPITCH`` mm,
  ``DETROTANGLE`` degrees): detector ``col`` sits at (DETORIGINX, DETORIGINY - col * DETPITCH)
  in the camera frame (:class:`~pushbroom.linesensor.DetectorArray`), looking along (x, y, PD).
- ``OPTICAL_DISTORTION``: ``POLYORDER`` n and the coefficient lists ``ALIST`` / ``BLIST``
  (single elements, or ``ALISTList`` / ``BLISTList`` of them): -1 means no distortion (empty
  lists); n >= 0 gives the polynomials dx = sum a_k m_k(x, y), dy = sum b_k m_k(x, y) of the
  detector's focal-plane position over the (n + 1)(n + 2) / 2 monomials of total degree <= n in
  graded order (1; x, y; x^2, x y, y^2; ...): :class:`~pushbroom.linesensor.FocalPlanePolynomials`.
  The order of the terms is this reader's reading of the lists; the products at hand have n <= 0.

Times are seconds from FIRSTLINETIME (:attr:`WorldViewMetadata.epoch`).  The model applies
velocity aberration (with the satellite's inertial velocity), light time and atmospheric
refraction (:mod:`pushbroom.linesensor.corrections`): with all three the rigorous model of the
shared WorldView-1 scene agrees with the vendor's RPC to 0.06 px on average, without them it is
some 20 pixels off it (docs/satellite.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from frame.errors import InputError, ProjectFormatError
from frame.rotation import rotation_from_quaternion

from ..linesensor.body import EARTH
from ..linesensor.corrections import Corrections
from ..linesensor.datation import LineDatation
from ..linesensor.lines_of_sight import DetectorArray, FocalPlanePolynomials
from ..linesensor.model import LineSensorModel
from ..linesensor.trajectories import OrbitTrajectory
from .xml_file import parse_xml

__all__ = ["WorldViewMetadata", "read_worldview", "parse_utc", "seconds_between", "DEFAULT_CORRECTIONS"]

#: the physics of a spaceborne line of sight: velocity aberration, light time, atmospheric refraction
DEFAULT_CORRECTIONS = Corrections(aberration=True, light_time=True, refraction=True)


def parse_utc(text: str, *, path=None, tag=None) -> np.datetime64:
    """ISO-8601 UTC time ``2012-02-12T05:33:43.088646Z`` as a nanosecond datetime64."""
    value = text.strip()
    if value.endswith("Z"):
        value = value[:-1]
    try:
        return np.datetime64(value, "ns")
    except ValueError:
        raise ProjectFormatError(f"expected an ISO-8601 UTC time, found {text!r}", path=path,
                                 column=tag) from None


def seconds_between(later: np.datetime64, earlier: np.datetime64) -> float:
    return float((later - earlier) / np.timedelta64(1, "ns")) * 1e-9


@dataclass
class WorldViewMetadata:
    """The geometric content of a WorldView XML file.

    Attributes
    ----------
    satellite : str
    n_rows, n_cols : int
    epoch : numpy.datetime64
        FIRSTLINETIME; every time below is seconds from it.
    line_rate_hz : float
    trajectory : OrbitTrajectory
        Ephemeris and attitude with the camera mounting and perspective centre.
    detector : DetectorArray
    path : Path
    """

    satellite: str
    n_rows: int
    n_cols: int
    epoch: np.datetime64
    line_rate_hz: float
    trajectory: OrbitTrajectory
    detector: DetectorArray
    path: Path

    def sensor(self, corrections: Corrections = DEFAULT_CORRECTIONS) -> LineSensorModel:
        """The rigorous line-sensor model of this image."""
        datation = LineDatation.constant_rate(0.0, 1.0 / self.line_rate_hz, self.n_rows)
        return LineSensorModel(datation, self.detector, self.trajectory, body=EARTH, corrections=corrections)


class _Section:
    """Element lookups that fail with a message naming the file and the element path."""

    def __init__(self, element, path, name):
        self.element, self.path, self.name = element, path, name

    def find(self, tag):
        found = self.element.find(tag)
        if found is None:
            raise ProjectFormatError(f"missing element <{self.name}/{tag}>", path=self.path,
                                     column=f"{self.name}/{tag}")
        return _Section(found, self.path, f"{self.name}/{tag}")

    def text(self, tag):
        return (self.find(tag).element.text or "").strip()

    def number(self, tag):
        text = self.text(tag)
        try:
            return float(text)
        except ValueError:
            raise ProjectFormatError(f"expected a number, found {text!r}", path=self.path,
                                     column=f"{self.name}/{tag}") from None

    def integer(self, tag):
        value = self.number(tag)
        if value != int(value):
            raise ProjectFormatError(f"expected an integer, found {value}", path=self.path,
                                     column=f"{self.name}/{tag}")
        return int(value)

    def numbers(self, list_tag, item_tag):
        """The numbers of ``<item_tag>`` elements, directly here or inside ``<list_tag>`` (may be none)."""
        holder = self.element.find(list_tag)
        items = (holder if holder is not None else self.element).findall(item_tag)
        values = []
        for item in items:
            try:
                values.extend(float(v) for v in (item.text or "").split())
            except ValueError:
                raise ProjectFormatError(f"expected numbers, found {(item.text or '')[:60]!r}", path=self.path,
                                         column=f"{self.name}/{item_tag}") from None
        return np.array(values, dtype=float)

    def rows(self, list_tag, row_tag, min_columns):
        rows = self.find(list_tag).element.findall(row_tag)
        where = f"{self.name}/{list_tag}/{row_tag}"
        if not rows:
            raise ProjectFormatError(f"expected at least one <{row_tag}>, found none",
                                     path=self.path, column=where)
        out = []
        for i, row in enumerate(rows):
            try:
                values = [float(v) for v in (row.text or "").split()]
            except ValueError:
                raise ProjectFormatError(f"row {i + 1}: expected numbers, found "
                                         f"{(row.text or '')[:60]!r}", path=self.path,
                                         column=where) from None
            if len(values) < min_columns:
                raise ProjectFormatError(f"row {i + 1}: expected at least {min_columns} numbers, "
                                         f"found {len(values)}", path=self.path, column=where)
            out.append(values[:min_columns])
        return np.array(out)


def _sample_times(section: _Section, index, epoch):
    start = parse_utc(section.text("STARTTIME"), path=section.path,
                      tag=f"{section.name}/STARTTIME")
    interval = section.number("TIMEINTERVAL")
    return seconds_between(start, epoch) + (index - 1.0) * interval


def read_worldview(path) -> WorldViewMetadata:
    """Read the geometric sections of a WorldView ``.XML`` metadata file.

    Raises
    ------
    ProjectFormatError
        Naming the file and the element (``column`` = element path) when a section or value is
        missing or malformed.
    """
    path = Path(path)
    root = parse_xml(path)
    top = _Section(root, path, root.tag)
    imd, eph, att, geo = (top.find(name) for name in ("IMD", "EPH", "ATT", "GEO"))
    image = imd.find("IMAGE")
    epoch = parse_utc(image.text("FIRSTLINETIME"), path=path, tag="IMD/IMAGE/FIRSTLINETIME")
    line_rate = image.number("AVGLINERATE")
    if not line_rate > 0:
        raise ProjectFormatError(f"expected a positive line rate, found {line_rate}", path=path,
                                 column="IMD/IMAGE/AVGLINERATE")

    eph_rows = eph.rows("EPHEMLISTList", "EPHEMLIST", 7)
    att_rows = att.rows("ATTLISTList", "ATTLIST", 5)
    pd_mm = geo.find("PRINCIPAL_DISTANCE").number("PD")
    centre = geo.find("PERSPECTIVE_CENTER")
    qcs = geo.find("CAMERA_ATTITUDE")
    body_from_camera = rotation_from_quaternion([qcs.number(f"QCS{i}") for i in (1, 2, 3, 4)])
    try:
        trajectory = OrbitTrajectory(
            _sample_times(eph, eph_rows[:, 0], epoch), eph_rows[:, 1:4], _sample_times(att, att_rows[:, 0], epoch),
            att_rows[:, 1:5], body_from_camera=body_from_camera,
            perspective_centre_body_m=np.array([centre.number(c) for c in ("CX", "CY", "CZ")]),
            position_degree=min(7, len(eph_rows) - 1), attitude_degree=min(3, len(att_rows) - 1))
    except InputError as exc:
        raise ProjectFormatError(str(exc), path=path, column="EPH/EPHEMLISTList") from None
    mounting = geo.find("DETECTOR_MOUNTING")
    band = next((child for child in mounting.element if child.tag.startswith("BAND_")), None)
    if band is None:
        raise ProjectFormatError("missing element <GEO/DETECTOR_MOUNTING/BAND_*>", path=path,
                                 column="GEO/DETECTOR_MOUNTING")
    array = _Section(band, path, f"GEO/DETECTOR_MOUNTING/{band.tag}").find("DETECTOR_ARRAY")
    n_cols = imd.integer("NUMCOLUMNS")
    try:
        detector = DetectorArray(n_cols, array.number("DETORIGINX"), array.number("DETORIGINY"),
                                 array.number("DETPITCH"), pd_mm, np.radians(array.number("DETROTANGLE")),
                                 _distortion(geo.find("OPTICAL_DISTORTION"), path))
    except InputError as exc:
        raise ProjectFormatError(str(exc), path=path, column="GEO/DETECTOR_MOUNTING") from None
    return WorldViewMetadata(
        satellite=image.text("SATID"), n_rows=imd.integer("NUMROWS"), n_cols=n_cols, epoch=epoch,
        line_rate_hz=line_rate, trajectory=trajectory, detector=detector, path=path)


def _distortion(section: _Section, path) -> FocalPlanePolynomials:
    """The optical distortion polynomials of ``GEO/OPTICAL_DISTORTION`` (module docstring)."""
    order = section.integer("POLYORDER")
    where = "GEO/OPTICAL_DISTORTION/POLYORDER"
    if order < -1:
        raise ProjectFormatError(f"expected POLYORDER -1 (no distortion) or an order >= 0, found {order}", path=path,
                                 column=where)
    a, b = section.numbers("ALISTList", "ALIST"), section.numbers("BLISTList", "BLIST")
    count = (order + 1) * (order + 2) // 2
    if order == -1 and (np.any(a) or np.any(b)):
        raise ProjectFormatError("expected no distortion coefficients with POLYORDER -1, found "
                                 f"{len(a)} and {len(b)}", path=path, column="GEO/OPTICAL_DISTORTION/ALISTList")
    if order >= 0 and (len(a) != count or len(b) != count):
        raise ProjectFormatError(f"expected {count} ALIST and {count} BLIST coefficients for POLYORDER {order}, found "
                                 f"{len(a)} and {len(b)}", path=path, column="GEO/OPTICAL_DISTORTION/ALISTList")
    return FocalPlanePolynomials(order, a if order >= 0 else (), b if order >= 0 else ())
