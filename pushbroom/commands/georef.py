"""``pushbroom georef``: ground <-> image with the rigorous model of a satellite or planetary image.

    pushbroom georef MODEL                       # summary: size, timing, corners, the model's accuracy
    pushbroom georef MODEL --to-image GROUND.csv [--crs CRS] [--out FILE]
    pushbroom georef MODEL --to-ground PIXELS.csv [--crs CRS] [--out FILE]

MODEL is a WorldView ``.XML`` (IMD, EPH, ATT, GEO), a Pleiades/SPOT 6-7 ``DIM_*.XML`` or a CSM
line-scan ISD (``.json``, any body).

- ``--to-image``: CSV ``x,y,z`` of ground points in ``--crs`` -> ``point,col,row,status``.
- ``--to-ground``: CSV ``col,row,h_ellipsoidal`` (pixel coordinates with (0, 0) the centre
  of the top-left pixel, heights above the body's ellipsoid in metres) -> ``point,x,y,z,status``.

The point files are those of every point command (:mod:`.point_files`): an optional ``point``
column, further columns kept after ``status``, numbers with the decimals of their quantity.

``--crs``: for the Earth any CRS pyproj accepts (default ``EPSG:4979``: lon, lat in degrees,
ellipsoidal h; a compound CRS with a geoid gives orthometric heights); ``body-fixed`` for
Cartesian X, Y, Z (m) fixed to the image's body (ECEF for the Earth; the default for other
bodies); or a CRS of the image's body that pyproj knows (``IAU_2015:49900`` for Mars ...).
``status`` is one of :data:`pushbroom.linesensor.STATUS_NAMES` (``ok``, ``outside_time``,
``outside_detector``, ``behind``, ``missed``, ``not_converged``); the numbers of rows that are
not ``ok`` are empty.  ``--no-aberration``, ``--no-light-time`` and ``--no-refraction`` switch the
physical corrections of Earth images off (to compare with products that ignore them).
"""

from __future__ import annotations

import numpy as np

__all__ = ["register", "command_georef", "satellite_model"]


def register(commands, simulate_kinds) -> None:
    p = commands.add_parser(
        "georef", help="ground <-> image with a satellite or planetary image's rigorous model",
        description="Project ground points into a satellite or planetary image, or localise image points at given "
                    "ellipsoidal heights, with the rigorous model of its metadata (WorldView XML, DIMAP v2, or a CSM "
                    "line-scan ISD of any body).")
    p.add_argument("metadata", help="WorldView .XML, DIMAP DIM_*.XML or CSM ISD .json")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--to-image", metavar="GROUND_CSV",
                       help="CSV x,y,z in --crs (optional point, further columns kept) -> point,col,row,status")
    group.add_argument("--to-ground", metavar="PIXELS_CSV",
                       help="CSV col,row,h_ellipsoidal (optional point, further columns kept) -> point,x,y,z,status "
                            "in --crs")
    p.add_argument("--crs", default=None,
                   help="CRS of ground coordinates: for the Earth default EPSG:4979 (lon, lat, ellipsoidal h); "
                        "'body-fixed' for Cartesian X, Y, Z fixed to the body (the default for other bodies); or a "
                        "CRS of the image's body that pyproj knows (e.g. IAU_2015:49900)")
    p.add_argument("--out", help="output CSV (default: standard output)")
    p.add_argument("--no-aberration", action="store_true", help="ignore velocity aberration (Earth images)")
    p.add_argument("--no-light-time", action="store_true", help="ignore the light time (Earth images)")
    p.add_argument("--no-refraction", action="store_true", help="ignore atmospheric refraction (Earth images)")
    p.set_defaults(func=command_georef)


def command_georef(args) -> int:
    from pushbroom.cli import run_guarded

    return run_guarded(lambda: _georef(args))


def satellite_model(path, no_aberration=False, no_light_time=False, no_refraction=False):
    """The metadata of a satellite or planetary image and its line-sensor model, as MODEL of georef and rpc fit.

    ``path``: WorldView XML, DIMAP or a CSM ISD (:func:`pushbroom.satellite.read_satellite_metadata`);
    the switches turn the physical corrections of vendor (Earth) metadata off; an ISD's model has
    none unless its reader gives them.

    Returns
    -------
    metadata, LineSensorModel
    """
    from pushbroom.linesensor import Corrections
    from pushbroom.satellite import read_satellite_metadata
    from pushbroom.satellite.csm_isd import CsmIsd

    metadata = read_satellite_metadata(path)
    if isinstance(metadata, CsmIsd):
        return metadata, metadata.sensor()
    return metadata, metadata.sensor(Corrections(aberration=not no_aberration, light_time=not no_light_time,
                                                 refraction=not no_refraction))


def _sensor(args):
    return satellite_model(args.metadata, args.no_aberration, args.no_light_time, args.no_refraction)


def _georef(args) -> int:
    from pushbroom.geodesy.crs import BODY_FIXED, body_fixed_converter
    from pushbroom.linesensor import STATUS_NAMES
    from pushbroom.project.schema import GEOREF_PIXELS, georef_ground_points

    from .point_files import DEGREE_FORMAT, METRE_FORMAT, PIXEL_FORMAT, point_file_text, read_point_file, write_output

    metadata, sensor = _sensor(args)
    body = sensor.body
    crs = args.crs if args.crs is not None else ("EPSG:4979" if body.is_earth else BODY_FIXED)
    to_body, from_body, geographic, label = body_fixed_converter(crs, body.ellipsoid, body.name, body.is_earth)
    horizontal = DEGREE_FORMAT if geographic else METRE_FORMAT
    if args.to_image:
        points = read_point_file(args.to_image, georef_ground_points(geographic))
        xyz = np.column_stack([points.values[c] for c in "xyz"]).reshape(len(points), 3)
        result = sensor.project(to_body(xyz) if len(points) else xyz)
        text = point_file_text(points, [("col", result.col, PIXEL_FORMAT), ("row", result.row, PIXEL_FORMAT)],
                               [STATUS_NAMES[int(s)] for s in result.status])
    elif args.to_ground:
        points = read_point_file(args.to_ground, GEOREF_PIXELS)
        result = sensor.localize(points.values["col"], points.values["row"], points.values["h_ellipsoidal"])
        ok = result.status == 0
        xyz = np.full((len(points), 3), np.nan)
        if np.any(ok):
            xyz[ok] = from_body(result.xyz[ok])
        text = point_file_text(points, [("x", xyz[:, 0], horizontal), ("y", xyz[:, 1], horizontal),
                                        ("z", xyz[:, 2], METRE_FORMAT)], [STATUS_NAMES[int(s)] for s in result.status])
    else:
        text = _summary(metadata, sensor, from_body, label, geographic)
    write_output(text, args.out)
    return 0


def _summary(metadata, sensor, from_body, label, geographic) -> str:
    from pushbroom.linesensor import STATUS_NAMES

    n_cols, n_rows = sensor.n_cols, sensor.n_rows
    corners = np.array([[0, 0], [n_cols - 1, 0], [n_cols - 1, n_rows - 1], [0, n_rows - 1]], dtype=float)
    result = sensor.localize(corners[:, 0], corners[:, 1], np.zeros(4))
    t0, t1 = sensor.datation.time_span
    c = sensor.corrections
    kind = type(metadata).__name__.removesuffix("Metadata")
    lines = [f"{kind} image {metadata.path.name} of {sensor.body.name}: {n_cols} columns x {n_rows} rows",
             f"  rows recorded from t = {t0:.6f} s to {t1:.6f} s, line period "
             f"{float(np.min(sensor.datation.periods_s)) * 1e3:.6f} ms",
             f"  corrections: aberration {c.aberration}, light time {c.light_time}, refraction {c.refraction}",
             f"  ground to image verified within {sensor.tolerance_px:g} px; tables certified to "
             f"{sensor.pose_table.rotation_error_rad:.1e} rad, {sensor.pose_table.position_error_m:.1e} m (pose) and "
             f"{sensor.detector_table.error_px:.1e} px (detector)",
             f"  corners at h = 0 m above the ellipsoid, in {label}:"]
    digits = "{:.8f}, {:.8f}, {:.3f}" if geographic else "{:.3f}, {:.3f}, {:.3f}"
    for (col, row), xyz, status in zip(corners, result.xyz, result.status):
        if status == 0:
            a, b, z = from_body(xyz[None, :])[0]
            lines.append(f"    col {col:8.1f} row {row:8.1f}: " + digits.format(a, b, z + 0.0))
        else:
            lines.append(f"    col {col:8.1f} row {row:8.1f}: {STATUS_NAMES[int(status)]}")
    return "\n".join(lines) + "\n"
