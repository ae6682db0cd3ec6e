"""Reader of CSM line-scan image support data (ISD, JSON, the usgscsm line-scanner model).

What is read, and how it becomes a :class:`pushbroom.linesensor.LineSensorModel` (conventions of
docs/line-sensor.md, checked against the values of usgscsm's own tests):

- ``image_lines``, ``image_samples``: the image size.  CSM pixels (line, sample) have the
  centre of the upper-left pixel at (0.5, 0.5): col = sample - 0.5, row = line - 0.5.
- ``line_scan_rate``: rows [start_line, start_time, integration_time] (start_line 0.5-based,
  times relative to ``center_ephemeris_time``): t(line) = start_time + integration_time
  (line - start_line + 0.5), i.e. segments of :class:`~pushbroom.linesensor.LineDatation`
  starting at row start_line - 1.  Every time of the model is relative to
  ``center_ephemeris_time`` (ephemeris times are ~1e8 s; seconds from the centre keep the
  microsecond digits).
- the focal plane: ``focal_length_model.focal_length`` (mm), ``focal2pixel_lines``,
  ``focal2pixel_samples``, ``detector_center``, ``starting_detector_line``,
  ``starting_detector_sample``, ``detector_sample_summing``, ``optical_distortion``
  (``radial`` coefficients, or ``transverse`` x and y coefficients):
  :class:`~pushbroom.linesensor.CsmFocalPlane`; the look vector is (-x, -y, -f).  The CSM
  line-scan model intersects the whole line through the sensor along it and keeps the root
  nearer the sensor, so a sensor frame whose boresight is +z (the convention of real
  instruments, e.g. the MRO CTX of the shared data) images through the root behind the look
  vector.  This reader turns the look vector toward the body instead (sign -1: (x, y, f)),
  tested at the middle of the image: the same ground points, with rays that run forward, so
  that ``behind`` keeps its meaning.
- ``instrument_position`` (positions and velocities, km unless ``unit`` says m, in J2000) and
  ``body_rotation`` (quaternions [w, x, y, z] from J2000 to the body-fixed frame, interpolated
  spherically): positions and velocities in the body frame at each sample time,
  p_b = R p, v_b = R v + dR/dt p; then resampled onto max(25, n) equally spaced times by cubic
  Hermite interpolation with those velocities.
- ``instrument_pointing`` (quaternions [w, x, y, z] from J2000 to the sensor frame): the
  sensor-to-body rotation R_j2b R_j2s^T at the union of the pointing and body-rotation times,
  resampled spherically onto as many equally spaced times.
- both resampled tables are interpolated by Lagrange polynomials of degree 7 whose windows
  shrink near the ends (:func:`pushbroom.linesensor.interpolation.lagrange_window`).
- ``radii`` (semimajor, semiminor; km unless ``unit`` says m): the body's ellipsoid; its name
  from ``naif_keywords.BODY_CODE`` where known (the Earth, 399, with the WGS 84 radii is
  :data:`pushbroom.linesensor.EARTH`).

No physical correction is applied (ISD ephemerides come corrected for light time and
aberration).  Every error is a :class:`~frame.errors.ProjectFormatError` naming the file and
the key path.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from frame.errors import InputError, ProjectFormatError

from ..linesensor.body import EARTH, Body, body_from_radii
from ..linesensor.corrections import Corrections
from ..linesensor.datation import LineDatation
from ..linesensor.interpolation import hermite_resample, slerp_resample, uniform_times
from ..linesensor.lines_of_sight import CsmFocalPlane, RadialDistortion, TransverseDistortion
from ..linesensor.model import LineSensorModel
from ..linesensor.trajectories import OrbitTrajectory

__all__ = ["CsmIsd", "read_csm_isd", "LINE_SCANNER_MODEL"]

LINE_SCANNER_MODEL = "USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL"

#: NAIF body codes of the bodies CSM ISDs usually describe
NAIF_BODIES = {10: "Sun", 199: "Mercury", 299: "Venus", 399: "Earth", 301: "Moon", 499: "Mars", 401: "Phobos",
               402: "Deimos", 599: "Jupiter", 502: "Europa", 503: "Ganymede", 504: "Callisto", 699: "Saturn",
               606: "Titan", 2000001: "Ceres", 2000004: "Vesta"}

#: resampled ephemeris nodes at least (the CSM line-scan convention)
MIN_EPHEMERIS_NODES = 25
INTERPOLATION_DEGREE = 7


class _Isd:
    """Key lookups in the parsed JSON that fail with a message naming the file and the key path."""

    def __init__(self, data, path):
        self.data, self.path = data, path

    def error(self, key, message):
        return ProjectFormatError(message, path=self.path, column=key)

    def get(self, key, default=None, required=True):
        node = self.data
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                if not required:
                    return default
                raise self.error(key, f"missing key {key!r}")
            node = node[part]
        return node

    def number(self, key, default=None, positive=False):
        value = self.get(key, default, required=default is None)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or (
                positive and value <= 0):
            raise self.error(key, f"expected a finite{' positive' if positive else ''} number, found {value!r}")
        return float(value)

    def integer(self, key):
        value = self.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise self.error(key, f"expected a positive integer, found {value!r}")
        return int(value)

    def array(self, key, shape_tail=(), minimum=1):
        value = self.get(key)
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise self.error(key, f"expected an array of numbers, found {str(value)[:60]!r}") from None
        if array.ndim != 1 + len(shape_tail) or array.shape[1:] != tuple(shape_tail) or len(array) < minimum:
            expected = f"({minimum}+{''.join(f', {s}' for s in shape_tail)})"
            raise self.error(key, f"expected an array of shape {expected}, found shape {array.shape}")
        if not np.all(np.isfinite(array)):
            raise self.error(key, "expected finite numbers, found NaN or infinity")
        return array

    def unit_factor(self, key, default="km"):
        unit = self.get(key, default, required=False)
        if unit not in ("km", "m"):
            raise self.error(key, f"expected the unit 'km' or 'm', found {unit!r}")
        return 1000.0 if unit == "km" else 1.0


def _increasing(isd: _Isd, key, times):
    if np.any(np.diff(times) <= 0):
        i = int(np.flatnonzero(np.diff(times) <= 0)[0])
        raise isd.error(key, f"expected strictly increasing times, found {times[i + 1]!r} after {times[i]!r}")
    return times


@dataclass
class CsmIsd:
    """The geometric content of a CSM line-scan ISD.

    Attributes
    ----------
    path : Path
    platform, sensor_name : str
    n_rows, n_cols : int
    center_ephemeris_time_s : float
        Ephemeris time of the image centre; every time of the model is relative to it.
    body : Body
    datation : LineDatation
    focal_plane : CsmFocalPlane
    trajectory : OrbitTrajectory
    reference_heights_m : (float, float) or None
        ``reference_height`` (``minheight``, ``maxheight``, in its ``unit``, default m): the
        heights above the ellipsoid the image's terrain spans, where the ISD states them.
    """

    path: Path
    platform: str
    sensor_name: str
    n_rows: int
    n_cols: int
    center_ephemeris_time_s: float
    body: Body
    datation: LineDatation
    focal_plane: CsmFocalPlane
    trajectory: OrbitTrajectory
    reference_heights_m: tuple | None = None

    def sensor(self, corrections: Corrections | None = None) -> LineSensorModel:
        """The line-sensor model of the image (no physical corrections unless asked)."""
        return LineSensorModel(self.datation, self.focal_plane, self.trajectory, body=self.body,
                               corrections=corrections or Corrections())


def _distortion(isd: _Isd):
    model = isd.get("optical_distortion", {}, required=False)
    if not isinstance(model, dict) or len(model) > 1:
        raise isd.error("optical_distortion", f"expected one distortion model, found {str(model)[:60]!r}")
    if not model:
        return None
    (name, values), = model.items()
    if name == "radial":
        return RadialDistortion(isd.array("optical_distortion.radial.coefficients"))
    if name == "transverse":
        return TransverseDistortion(isd.array("optical_distortion.transverse.x"),
                                    isd.array("optical_distortion.transverse.y"))
    raise isd.error(f"optical_distortion.{name}",
                    f"the distortion model {name!r} is not supported; supported: 'radial', 'transverse'")


def _body(isd: _Isd) -> Body:
    factor = isd.unit_factor("radii.unit")
    a = isd.number("radii.semimajor", positive=True) * factor
    b = isd.number("radii.semiminor", positive=True) * factor
    code = isd.get("naif_keywords.BODY_CODE", None, required=False)
    name = NAIF_BODIES.get(code, f"body of {isd.path.name}") if isinstance(code, int) else f"body of {isd.path.name}"
    if name == "Earth" and abs(a - EARTH.ellipsoid.a_m) < 1.0 and abs(b - EARTH.ellipsoid.b_m) < 1.0:
        return EARTH  # WGS 84 with the Earth's spin and its geodetic CRSs
    try:
        return body_from_radii(name, a, b)
    except InputError as exc:
        raise isd.error("radii", str(exc)) from None


def _reference_heights(isd: _Isd):
    """(minheight, maxheight) in metres of ``reference_height``, or None when the ISD has none."""
    if isd.get("reference_height", None, required=False) is None:
        return None
    factor = isd.unit_factor("reference_height.unit", default="m")
    low = isd.number("reference_height.minheight") * factor
    high = isd.number("reference_height.maxheight") * factor
    if not high > low:
        raise isd.error("reference_height", f"expected minheight < maxheight, found {low:g} .. {high:g} m")
    return low, high


def _rotations(isd: _Isd, key, center):
    times = _increasing(isd, f"{key}.ephemeris_times", isd.array(f"{key}.ephemeris_times") - center)
    q = isd.array(f"{key}.quaternions", (4,), minimum=len(times))
    if len(q) != len(times):
        raise isd.error(f"{key}.quaternions", f"expected {len(times)} quaternions (one per time), found {len(q)}")
    norms = np.linalg.norm(q, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-3):
        raise isd.error(f"{key}.quaternions", f"expected unit quaternions, found a norm of {norms.max():.6f}")
    xyzw = np.column_stack([q[:, 1:], q[:, :1]])  # the ISD's [w, x, y, z], scalar last here
    return times, xyzw


def _rotation_at(times, xyzw, t):
    """The rotation matrices (n, 3, 3) of a quaternion table at times t (spherical; one sample: constant)."""
    if len(times) == 1:
        return np.repeat(Rotation.from_quat(xyzw).as_matrix(), len(np.atleast_1d(t)), axis=0)
    return Rotation.from_quat(slerp_resample(times, xyzw, t)).as_matrix()


def _trajectory(isd: _Isd, center) -> OrbitTrajectory:
    body_times, body_q = _rotations(isd, "body_rotation", center)
    factor = isd.unit_factor("instrument_position.unit")
    times = _increasing(isd, "instrument_position.ephemeris_times",
                        isd.array("instrument_position.ephemeris_times", minimum=2) - center)
    positions = isd.array("instrument_position.positions", (3,), minimum=len(times)) * factor
    velocities = isd.array("instrument_position.velocities", (3,), minimum=len(times)) * factor
    if len(positions) != len(times) or len(velocities) != len(times):
        raise isd.error("instrument_position", f"expected {len(times)} positions and velocities (one per time), found "
                        f"{len(positions)} and {len(velocities)}")
    # into the body frame at each sample time: p_b = R p, v_b = R v + dR/dt p
    rotation = _rotation_at(body_times, body_q, times)
    h = 1e-3
    rate = (_rotation_at(body_times, body_q, times + h) - _rotation_at(body_times, body_q, times - h)) / (2 * h)
    p_body = np.einsum("nij,nj->ni", rotation, positions)
    v_body = np.einsum("nij,nj->ni", rotation, velocities) + np.einsum("nij,nj->ni", rate, positions)
    nodes = uniform_times(times[0], times[-1], max(MIN_EPHEMERIS_NODES, len(times)))
    node_positions, _ = hermite_resample(times, p_body, v_body, nodes)

    pointing_times, pointing_q = _rotations(isd, "instrument_pointing", center)
    merged = np.union1d(pointing_times, body_times)
    merged = merged[(merged >= pointing_times[0]) & (merged <= pointing_times[-1])]
    body_from_sensor = _rotation_at(body_times, body_q, merged) @ np.swapaxes(
        _rotation_at(pointing_times, pointing_q, merged), -1, -2)
    attitude_nodes = uniform_times(merged[0], merged[-1], len(merged))
    attitude = slerp_resample(merged, Rotation.from_matrix(body_from_sensor).as_quat(), attitude_nodes)
    degree = min(INTERPOLATION_DEGREE, len(nodes) - 1 - (len(nodes) % 2 == 1 and False))
    attitude_degree = min(INTERPOLATION_DEGREE, len(attitude_nodes) - 1)
    attitude_degree -= (attitude_degree + 1) % 2  # odd degree: an even number of samples
    try:
        return OrbitTrajectory(nodes, node_positions, attitude_nodes, attitude, position_degree=degree,
                               attitude_degree=max(attitude_degree, 1), ends="shrink")
    except InputError as exc:
        raise isd.error("instrument_position", str(exc)) from None


def read_csm_isd(path) -> CsmIsd:
    """Read a CSM line-scan ISD (JSON) into the pieces of a line-sensor model.

    Raises
    ------
    ProjectFormatError
        Naming the file and the key when something is missing, malformed or unsupported (a frame
        or SAR ISD, an unknown distortion model).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ProjectFormatError("file not found", path=path) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        line = getattr(exc, "lineno", None)
        raise ProjectFormatError(f"expected a JSON image support data file, found {type(exc).__name__}: {exc}",
                                 path=path, line=line) from None
    if not isinstance(data, dict):
        raise ProjectFormatError("expected a JSON object at the top level", path=path)
    isd = _Isd(data, path)
    model = isd.get("name_model")
    if model != LINE_SCANNER_MODEL:
        raise isd.error("name_model", f"expected {LINE_SCANNER_MODEL!r} (a line-scan ISD), found {model!r}")
    n_rows, n_cols = isd.integer("image_lines"), isd.integer("image_samples")
    center = isd.number("center_ephemeris_time")
    rates = isd.array("line_scan_rate", (3,))
    try:
        datation = LineDatation(rates[:, 0] - 1.0, rates[:, 1], rates[:, 2], n_rows)
    except InputError as exc:
        raise isd.error("line_scan_rate", str(exc)) from None
    try:
        focal_plane = CsmFocalPlane(
            n_cols, isd.number("focal_length_model.focal_length", positive=True), isd.array("focal2pixel_lines"),
            isd.array("focal2pixel_samples"), isd.number("detector_center.line"), isd.number("detector_center.sample"),
            isd.number("starting_detector_line", 0.0), isd.number("starting_detector_sample", 0.0),
            isd.number("detector_sample_summing", 1.0, positive=True), _distortion(isd))
    except InputError as exc:
        raise isd.error("focal2pixel_lines", str(exc)) from None
    body, trajectory = _body(isd), _trajectory(isd, center)
    focal_plane = _toward_the_body(focal_plane, datation, trajectory, body, n_rows, isd)
    return CsmIsd(path=path, platform=str(isd.get("name_platform", "", required=False)),
                  sensor_name=str(isd.get("name_sensor", "", required=False)), n_rows=n_rows, n_cols=n_cols,
                  center_ephemeris_time_s=center, body=body, datation=datation, focal_plane=focal_plane,
                  trajectory=trajectory, reference_heights_m=_reference_heights(isd))


def _toward_the_body(focal_plane: CsmFocalPlane, datation, trajectory, body, n_rows, isd) -> CsmFocalPlane:
    """The focal plane with its look vector turned toward the body (see the module docstring)."""
    t = np.clip(datation.time(np.array([(n_rows - 1) / 2.0])), *trajectory.time_span)
    centre, camera_from_world = trajectory.pose(t)
    look = camera_from_world[0].T @ focal_plane.directions(np.array([(focal_plane.n_cols - 1) / 2.0]))[0]
    if look @ centre[0] < 0:  # already toward the body's centre side
        return focal_plane
    flipped = copy.copy(focal_plane)
    flipped.look_sign = -focal_plane.look_sign
    reverse = camera_from_world[0].T @ flipped.directions(np.array([(focal_plane.n_cols - 1) / 2.0]))[0]
    if reverse @ centre[0] >= 0:
        raise isd.error("instrument_pointing", "neither way of the look vector at the middle of the image points "
                        f"toward the body {body.name!r}: the pointing and the positions do not belong together")
    return flipped
