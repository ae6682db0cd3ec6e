"""``pushbroom rpc fit MODEL OUT``: an RPC00B fitted to a rigorous sensor model, with its fit report.

For tools that read only RPCs.  MODEL is addressed as ``pushbroom georef`` and ``pushbroom
ortho`` address models (one loader each):

- satellite or planetary metadata: WorldView ``.XML``, DIMAP ``DIM_*.XML``, a CSM line-scan ISD
  ``.json`` of any body (:func:`pushbroom.commands.georef.satellite_model`, with
  ``--no-aberration``, ``--no-light-time``, ``--no-refraction`` for vendor metadata);
- a sensor model file (``.toml``, :func:`pushbroom.georef.model_file.load_sensor_model`) of type
  ``linescan``, ``satellite`` or ``frame``;
- a project folder with ``--image ID``: a line image of a strip or a frame image, with the
  adjusted orientation of ``out/`` when present (``--eo``;
  :func:`pushbroom.commands.ortho.sensor_from_project`).

The RPC's ground coordinates are longitude (east), geodetic latitude (degrees) and the height
above the ellipsoid (m): WGS 84 (or the project CRS's datum) for the Earth; for another body
(a CSM ISD of Mars ...) the body's own geodetic coordinates on the ISD's ellipsoid, which an RPC
file cannot state: the report says so.  A sensor in a Cartesian frame is seen through a
:class:`pushbroom.compare.geodetic.GeodeticMapping` (a local frame as east-north-up at
``--local-origin``, a project's ENU computation frame, a projected CRS's map grid).

The fit is :func:`pushbroom.rpc.fit.fit_rpc_to_sensor`: a grid of the image's pixels localised on
height layers between the two ``--heights``; their defaults: the range of the RPC a WorldView/DIMAP file carries itself
(offset -+ scale), a CSM ISD's ``reference_height``, or a project's control and check points
(widened by 10 %, at least 20 m each side); other models need ``--heights``.

OUT in ``--format`` (default from its extension: ``.rpb``, ``.json``, ``.txt`` for
``_RPC.TXT``, ``.tif``); the report beside it as ``OUT.fit.json``, both written only when the
fit succeeded, together (a GeoTIFF is written first).  Exit codes: 0; 1 when the check grid's
maximum error exceeds ``--max-error-px`` (the files are written: a cubic rational function
cannot follow every trajectory); 2 bad input; 3 when the model does not see the ground at the
heights or projects too few grid points.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from frame.errors import InputError

__all__ = ["register_fit", "FitSource", "fit_source", "DEFAULT_MAX_ERROR_PX"]

#: largest check-grid error (px) of a fit called good (exit code 1 above it)
DEFAULT_MAX_ERROR_PX = 0.5

_SWITCHES = ("no_aberration", "no_light_time", "no_refraction")


@dataclass
class FitSource:
    """What ``rpc fit`` fits: a sensor with geodetic ground coordinates and what they mean.

    Attributes
    ----------
    sensor : object
        ``width``, ``height``, ``project(lon, lat, h)`` and ``localize(col, row, h)`` (degrees, m).
    label : str
        What the model is (for the report).
    ground : dict
        The meaning of the RPC's lon, lat, h: body, ellipsoid, CRS (None where pyproj has none),
        and the mapping of a Cartesian sensor.
    heights_m : (float, float) or None
        The model's own height range, where it states one.
    heights_from : str
        Where ``heights_m`` comes from.
    corrections : dict or None
        The physical corrections of a line-sensor model.
    """

    sensor: object
    label: str
    ground: dict
    heights_m: tuple | None = None
    heights_from: str = ""
    corrections: dict | None = field(default=None)


def _ground(body_name, ellipsoid, crs, note=None, mapping=None) -> dict:
    ground = {"body": body_name, "longitude": "degrees east", "latitude": "geodetic degrees",
              "height": "metres above the ellipsoid",
              "ellipsoid": {"semi_major_m": float(ellipsoid.a_m), "semi_minor_m": float(ellipsoid.b_m)},
              "crs": crs}
    if mapping is not None:
        ground["mapping"] = mapping
    if note:
        ground["note"] = note
    return ground


def _body_ground(model) -> dict:
    body = model.body
    note = None
    if not body.is_earth:
        note = (f"the RPC's longitude, latitude and height are {body.name}'s own geodetic coordinates on the "
                f"ellipsoid {body.ellipsoid.a_m:.1f} x {body.ellipsoid.b_m:.1f} m (planetographic latitude, "
                "east longitude); an RPC file cannot say so, and tools that take it for WGS 84 misplace the image")
    return _ground(body.name, body.ellipsoid, body.geodetic_crs or ("EPSG:4979" if body.is_earth else None), note)


def _corrections(model) -> dict:
    c = model.corrections
    return {"aberration": bool(c.aberration), "light_time": bool(c.light_time), "refraction": bool(c.refraction)}


def _own_rpc_heights(path):
    """offset -+ scale of the RPC that satellite metadata carries itself (WorldView ``<RPB>``), or None."""
    from ..rpc import read_rpc

    try:
        rpc = read_rpc(path)
    except (InputError, OSError):
        return None
    return rpc.height_off - abs(rpc.height_scale), rpc.height_off + abs(rpc.height_scale)


def _metadata_heights(metadata):
    from ..satellite.csm_isd import CsmIsd

    if isinstance(metadata, CsmIsd):
        heights = metadata.reference_heights_m
        return heights, f"reference_height of {metadata.path.name}" if heights else ""
    heights = _own_rpc_heights(metadata.path)
    return heights, f"the height range of the RPC in {metadata.path.name}" if heights else ""


def _metadata_label(metadata) -> str:
    from ..satellite import CsmIsd, DimapMetadata, WorldViewMetadata

    if isinstance(metadata, WorldViewMetadata):
        return f"WorldView metadata ({metadata.satellite}) {metadata.path.name}"
    if isinstance(metadata, DimapMetadata):
        return f"DIMAP metadata {metadata.path.name}"
    if isinstance(metadata, CsmIsd):
        return f"CSM line-scan ISD ({' '.join(v for v in (metadata.platform, metadata.sensor_name) if v)}) " \
               f"{metadata.path.name}"
    return metadata.path.name


def _from_metadata(path, args) -> FitSource:
    from ..georef.adapters import BodyGeodeticSensor, SatelliteSensor
    from .georef import satellite_model

    metadata, model = satellite_model(path, args.no_aberration, args.no_light_time, args.no_refraction)
    sensor = SatelliteSensor(model) if model.body.is_earth else BodyGeodeticSensor(model)
    heights, heights_from = _metadata_heights(metadata)
    return FitSource(sensor, _metadata_label(metadata), _body_ground(model), heights, heights_from,
                     _corrections(model))


def _cartesian(sensor, mapping, label, heights=None, heights_from="") -> FitSource:
    """A Cartesian sensor (a line image, a frame image) in geodetic coordinates through ``mapping``."""
    from ..georef.adapters import GeodeticSensor

    frame = mapping.frame
    crs = frame.crs.geodetic_crs.to_3d()
    ground = _ground("Earth", frame.ellipsoid, crs.to_string() if crs.to_epsg() else crs.name,
                     mapping=mapping.description)
    return FitSource(GeodeticSensor(sensor, mapping), label, ground, heights, heights_from)


def _mapping_of(sensor, local_origin):
    """The GeodeticMapping of a Cartesian sensor: its local frame at the origin, or its map CRS."""
    from ..compare.geodetic import GeodeticMapping

    if sensor.crs is None:
        return GeodeticMapping.for_local(local_origin)
    return GeodeticMapping.for_map_crs(sensor.crs)


def _from_model_file(path, args) -> FitSource:
    from ..georef import FrameSensor
    from ..georef.adapters import LineScanSensor, SatelliteSensor
    from ..georef.model_file import load_sensor_model

    sensor = load_sensor_model(path)
    if isinstance(sensor, SatelliteSensor):
        heights, heights_from = _metadata_heights_of_model_file(path)
        return FitSource(sensor, f"satellite model file {Path(path).name}", _body_ground(sensor.model), heights,
                         heights_from, _corrections(sensor.model))
    if isinstance(sensor, (LineScanSensor, FrameSensor)):
        kind = "line-scanner" if isinstance(sensor, LineScanSensor) else "frame"
        return _cartesian(sensor, _mapping_of(sensor, args.local_origin), f"{kind} model file {Path(path).name}")
    from ..georef.adapters import RPCSensor

    kind = "an RPC" if isinstance(sensor, RPCSensor) else "an empirical model (DLT, affine)"
    raise InputError(f"{path}: the model file describes {kind}; rpc fit takes rigorous models (types linescan, "
                     "satellite, frame)" + ("; `pushbroom rpc convert` writes an RPC in another format"
                                            if isinstance(sensor, RPCSensor) else ""))


def _metadata_heights_of_model_file(path):
    """The default heights of the metadata a ``type = "satellite"`` model file names."""
    from ..project.toml_file import load_toml
    from ..satellite import read_satellite_metadata

    # the loader has validated the file and found the metadata
    metadata = read_satellite_metadata(Path(path).parent / load_toml(path)["metadata"])
    return _metadata_heights(metadata)


def _from_project(folder, args) -> FitSource:
    from ..rpc.fit import height_range
    from ..compare.geodetic import GeodeticMapping
    from ..georef.adapters import InFrameSensor
    from ..project import read_project
    from .ortho import sensor_from_project

    if not args.image:
        raise InputError(f"{folder}: a project folder needs --image ID (a line image of strips.csv or a frame image "
                         "of images.csv)")
    block = read_project(folder)
    sensor, used = sensor_from_project(folder, args.image, args.eo, rows=args.rows, block=block)
    if isinstance(sensor, InFrameSensor):
        sensor = sensor.inner  # in the block's ENU computation frame: the block's mapping below
    mapping = GeodeticMapping.for_block(block, args.local_origin)
    z = block.ground_points.xyz
    heights, heights_from = None, ""
    if len(z) and np.isfinite(z).all(axis=1).any():
        heights = height_range(mapping.to_geodetic(z)[2])
        heights_from = f"the {len(z)} ground points of {Path(folder).name} (+10 %, at least 20 m)"
    kind = "line image" if hasattr(sensor, "line_id") else "frame image"
    return _cartesian(sensor, mapping, f"{kind} {args.image} of project {Path(folder).name} (orientation from {used})",
                      heights, heights_from)


def fit_source(args) -> FitSource:
    """The model MODEL of the command line in geodetic coordinates (module docstring)."""
    path = Path(args.model)
    switches = [f"--{name.replace('_', '-')}" for name in _SWITCHES if getattr(args, name)]
    if path.is_dir():
        if switches:
            raise InputError(f"{', '.join(switches)}: the physical corrections are those of satellite metadata given "
                             f"as MODEL; {path} is a project folder")
        return _from_project(path, args)
    if args.image:
        raise InputError(f"--image: applies to a project folder as MODEL, found the file {path}")
    if path.suffix.lower() == ".toml":
        if switches:
            raise InputError(f"{', '.join(switches)}: a model file states its own corrections (its keys aberration, "
                             f"refraction); found {path}")
        return _from_model_file(path, args)
    return _from_metadata(path, args)


def _parse_local_origin(text):
    from .compare import parse_floats

    return None if text is None else parse_floats(text, "--local-origin", 3)


def _fit(args) -> int:
    from ..cli import EXIT_NOT_CONVERGED, EXIT_OK
    from ..rpc.fit import fit_rpc_to_sensor
    from .rpc import output_format, save_rpc

    out = Path(args.out)
    fmt = output_format(out, args.format)  # refused before any work
    if not (args.max_error_px > 0 and np.isfinite(args.max_error_px)):
        raise InputError(f"--max-error-px: expected a positive number, found {args.max_error_px!r}")
    args.local_origin = _parse_local_origin(args.local_origin)
    source = fit_source(args)
    if args.heights is not None:
        heights, heights_from = tuple(args.heights), "--heights"
    elif source.heights_m is not None:
        heights, heights_from = source.heights_m, source.heights_from
    else:
        raise InputError(f"--heights HMIN HMAX: required for {source.label}, which states no height range of its "
                         "terrain: give the lowest and highest ellipsoidal heights (m) the RPC must cover")
    rpc, report = fit_rpc_to_sensor(source.sensor, heights, grid=tuple(args.grid), check_grid=tuple(args.check_grid))
    within = bool(report.max_error_px <= args.max_error_px)
    box = {"lon_min": rpc.lon_off - rpc.lon_scale, "lon_max": rpc.lon_off + rpc.lon_scale,
           "lat_min": rpc.lat_off - rpc.lat_scale, "lat_max": rpc.lat_off + rpc.lat_scale,
           "h_min": rpc.height_off - rpc.height_scale, "h_max": rpc.height_off + rpc.height_scale}
    numbers = report.as_dict()
    numbers["fit_grid"]["shape"], numbers["check_grid"]["shape"] = list(args.grid), list(args.check_grid)
    document = {
        "format": 1, "model": str(args.model), "image": args.image, "sensor": source.label,
        "width": int(source.sensor.width), "height": int(source.sensor.height),
        "rpc": {"file": out.name, "format": fmt},
        "ground": source.ground, "heights_m": [float(h) for h in heights], "heights_from": heights_from,
        "ground_box": {k: float(v) for k, v in box.items()}, "corrections": source.corrections,
        **numbers, "max_error_px_allowed": float(args.max_error_px), "within_tolerance": within,
    }
    report_name = out.name + ".fit.json"
    save_rpc(rpc, out, fmt, beside={report_name: json.dumps(document, indent=2) + "\n"})
    print(f"rpc fit: {source.label}: {source.sensor.width} x {source.sensor.height} px")
    print(f"  ground: {source.ground['body']} geodetic lon, lat, h"
          + (f" ({source.ground['crs']})" if source.ground["crs"] else "")
          + (f" through {source.ground['mapping']}" if "mapping" in source.ground else "")
          + f"; heights {heights[0]:g} .. {heights[1]:g} m from {heights_from}")
    if "note" in source.ground:
        print(f"  note: {source.ground['note']}")
    print(f"  ground box: lon {box['lon_min']:.8f} .. {box['lon_max']:.8f}, lat {box['lat_min']:.8f} .. "
          f"{box['lat_max']:.8f} deg")
    check, fit = numbers["check_grid"], numbers["fit_grid"]
    print(f"  check grid {'x'.join(map(str, args.check_grid))} ({check['points']} points): max {report.max_error_px:.3g} px, "
          f"RMS {report.rms_error_px:.3g} px; fit grid {'x'.join(map(str, args.grid))} ({fit['points']} points): max "
          f"{report.fit_max_error_px:.3g} px, RMS {report.fit_rms_error_px:.3g} px")
    print(f"written {out} ({fmt}) and {out.parent / report_name}")
    if not within:
        print(f"pushbroom rpc fit: the RPC follows the model to {report.max_error_px:.3g} px only (check grid maximum; "
              f"allowed {args.max_error_px:g} px, --max-error-px): a cubic rational function cannot follow this "
              "image's orientation; the files are written", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return EXIT_OK


def _grid(text):
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, found {text!r}") from None
    if value < 4:
        raise argparse.ArgumentTypeError(f"expected at least 4 nodes per axis, found {value}")
    return value


def register_fit(sub) -> None:
    """Add ``pushbroom rpc fit`` to the ``rpc`` subcommands."""
    from ..cli import run_guarded
    from .rpc import RPC_FORMATS

    p = sub.add_parser(
        "fit", help="an RPC00B fitted to a rigorous model (satellite metadata, ISD, model file, project image)",
        description="Fit an RPC00B to a rigorous sensor model (terrain-independent: a grid of the image's pixels "
                    "localised on height layers) and write it with its fit report (OUT.fit.json), for tools that read "
                    "only RPCs.")
    p.add_argument("model", help="WorldView .XML, DIMAP DIM_*.XML, CSM ISD .json, a sensor model file .toml (linescan, "
                                 "satellite, frame), or a project folder with --image")
    p.add_argument("out", help="RPC to write: .rpb, .json, .txt (_RPC.TXT) or .tif (see --format)")
    p.add_argument("--format", choices=sorted(set(RPC_FORMATS.values())), help="output format (default: from OUT's extension)")
    p.add_argument("--heights", nargs=2, type=float, metavar=("HMIN", "HMAX"),
                   help="lowest and highest height above the ellipsoid (m) the RPC must cover (default: the model's "
                        "own range where it has one)")
    p.add_argument("--image", help="with a project folder: the image id (strips.csv or images.csv)")
    p.add_argument("--eo", default="auto", choices=["auto", "adjusted", "input"],
                   help="with a project folder: the adjusted orientation of PROJECT/out, the input one, or auto = "
                        "adjusted when present (default)")
    p.add_argument("--rows", type=int, help="with a project folder: the line image's height when strips.csv has no rows")
    p.add_argument("--local-origin", metavar="LON,LAT,H", default=None,
                   help="a sensor in a local frame: the geodetic position assumed for its origin (east-north-up, "
                        "WGS 84; default 0,45,0)")
    p.add_argument("--grid", nargs=3, type=_grid, default=[15, 15, 7], metavar=("NCOL", "NROW", "NH"),
                   help="fitting nodes: columns, rows and height layers of the image grid (default 15 15 7)")
    p.add_argument("--check-grid", nargs=3, type=_grid, default=[30, 30, 13], metavar=("NCOL", "NROW", "NH"),
                   help="independent check points at the centres of this grid's cells (default 30 30 13)")
    p.add_argument("--max-error-px", type=float, default=DEFAULT_MAX_ERROR_PX,
                   help=f"exit code 1 when the check grid's maximum error exceeds this (default {DEFAULT_MAX_ERROR_PX})")
    p.add_argument("--no-aberration", action="store_true", help="satellite metadata: ignore velocity aberration")
    p.add_argument("--no-light-time", action="store_true", help="satellite metadata: ignore the light time")
    p.add_argument("--no-refraction", action="store_true", help="satellite metadata: ignore atmospheric refraction")
    p.set_defaults(func=lambda a: run_guarded(lambda: _fit(a)))
