"""``pushbroom ortho``: orthorectify one image onto a DEM into a tiled GeoTIFF.

The oriented image comes from a project folder (a frame image by its id: the camera of
``project.toml`` and the exterior orientation of ``out/images.csv`` written by ``pushbroom
adjust``, or of the input ``images.csv``; a line image of a pushbroom strip: its sensor, CCD line
and timing, and the trajectory of ``out/trajectory.csv`` or of the input ``trajectory.csv``), from
a sensor model file (:mod:`pushbroom.georef.model_file`), from an RPC (a file, or the image's own
RPC tags) or from satellite metadata (WorldView XML, DIMAP).  See docs/ortho.md.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from frame.errors import InputError, ProjectFormatError

from ..ortho.orthorectify import MAX_OUTPUT_PIXELS

__all__ = ["register", "command_ortho", "sensor_from_project"]


def sensor_from_project(folder, image_id: str, eo: str = "auto", rows=None, block=None):
    """The sensor of an image of a project folder: a frame image, or a line image of a strip.

    Line images (``strips.csv``) are handed to
    :func:`pushbroom.georef.adapters.linescan.strip_image_from_project` (``rows``: the image
    height when ``strips.csv`` does not give it); frame images get a
    :class:`~pushbroom.georef.FrameSensor` as follows (wrapped in an
    :class:`~pushbroom.georef.adapters.InFrameSensor` for a project in a CRS, whose EO lives in
    its ENU computation frame).

    Parameters
    ----------
    folder : str or Path
        Project folder (docs/project-format.md).
    image_id : str
    eo : {"auto", "adjusted", "input"}
        Exterior orientation from ``out/images.csv`` (adjusted), from the input ``images.csv``,
        or ``auto``: the adjusted one when it exists.
    rows : int, optional
        A line image's height when ``strips.csv`` does not give it.
    block : optional
        The project as :func:`pushbroom.project.read_project` read it (read here when not given).

    Returns
    -------
    sensor : FrameSensor
    source : str
        Which EO was used (the file's path).
    """
    from frame.camera import FrameCamera
    from frame.rotation import rotation_matrix

    from ..georef import FrameSensor
    from ..georef.adapters.computation_frame import InFrameSensor
    from ..georef.adapters.linescan import in_computation_frame, strip_image_from_project
    from ..linescan.block import LinescanBlock
    from ..project import read_project
    from ..project.schema import ADJUSTED_IMAGES, EO_COLUMNS, OPK_COLUMNS, coordinate_cells

    folder = Path(folder)
    if eo not in ("auto", "adjusted", "input"):
        raise InputError(f"--eo: expected auto, adjusted or input, found {eo!r}")
    block = read_project(folder) if block is None else block
    if isinstance(block, LinescanBlock):
        if image_id in [str(v) for v in block.images.ids] or block.frame is None:
            return strip_image_from_project(folder, image_id, eo, rows, block=block)
        block = block.frame  # a frame image of a mixed block
    ids = [str(v) for v in block.images.ids]
    if image_id not in ids:
        raise InputError(f"--image: expected an image id of {folder / 'images.csv'}, found {image_id!r} "
                         f"(the block has {', '.join(map(repr, ids[:5]))}{', ...' if len(ids) > 5 else ''})")
    i = ids.index(image_id)
    camera = FrameCamera.from_spec(block.cameras[str(block.images.camera_ids[i])])
    adjusted = folder / "out" / "images.csv"
    if eo == "adjusted" and not adjusted.exists():
        raise InputError(f"--eo adjusted: {adjusted} does not exist; run `pushbroom adjust {folder}` first")
    frame = in_computation_frame(block)
    if eo != "input" and adjusted.exists():
        table = ADJUSTED_IMAGES.read(adjusted)
        rows = np.flatnonzero(ADJUSTED_IMAGES.values(table, "image") == image_id)
        if rows.size == 0:
            raise ProjectFormatError(f"image {image_id!r} is not in the adjusted results", path=adjusted, column="image")
        cells = coordinate_cells(None if frame is None else frame.crs) + (None,) * len(OPK_COLUMNS)
        values = np.array([ADJUSTED_IMAGES.values(table, c, cell)[rows[0]] for c, cell in zip(EO_COLUMNS, cells)])
        position, opk, used = values[:3], np.radians(values[3:]), str(adjusted)
        if frame is not None:  # written in the project's CRS: back into the computation frame
            from ..geodesy.attitude import enu_opk_from_map_opk

            position, opk = frame.to_frame(position[None])[0], enu_opk_from_map_opk(frame, position[None], opk[None])[0]
    else:
        position, opk, used = block.images.position[i], block.images.opk_rad[i], str(folder / "images.csv")
    if frame is not None:
        return InFrameSensor(FrameSensor(camera, position, rotation_matrix(*opk)), frame), used
    return FrameSensor(camera, position, rotation_matrix(*opk), crs=block.crs), used


def _raster_size(path):
    from rasterio.errors import RasterioIOError

    from ..ortho.source import open_source_image

    try:
        with open_source_image(path) as ds:
            return ds.width, ds.height
    except RasterioIOError as exc:
        raise InputError(f"source image {path}: GDAL cannot open it ({exc})") from None


def _sensor(args):
    """The sensor of the one orientation source given on the command line, and where it came from."""
    from ..georef.adapters import RPCSensor, SatelliteSensor
    from ..georef.model_file import load_sensor_model

    given = [name for name in ("project", "model", "rpc", "metadata") if getattr(args, name) is not None]
    if len(given) != 1:
        raise InputError("give exactly one of --project DIR --image ID, --model FILE, --rpc [FILE], --metadata FILE"
                         + (f" (found {', '.join('--' + g for g in given)})" if given else ""))
    if args.project is not None:
        if not args.image:
            raise InputError("--project needs --image ID (the frame or line image to orthorectify)")
        return sensor_from_project(args.project, args.image, args.eo, rows=_raster_size(args.source)[1])
    if args.model is not None:
        return load_sensor_model(args.model), str(args.model)
    if args.rpc is not None:
        # "--rpc" alone: the RPC GDAL finds with the image (GeoTIFF tags, RPB, _RPC.TXT)
        path = args.rpc or args.source
        width, height = _raster_size(args.source)
        return RPCSensor.from_file(path, width, height), f"the RPC of {path}"
    return SatelliteSensor.from_metadata(args.metadata), str(args.metadata)


def _ortho(args) -> int:
    from ..dem import DEM
    from ..georef.crs_transforms import crs_label
    from ..ortho import orthorectify

    sensor, used = _sensor(args)
    if args.geoid is not None and args.geoid_undulation is not None:
        raise InputError("give --geoid FILE or --geoid-undulation N, not both")
    geoid = args.geoid if args.geoid is not None else args.geoid_undulation
    dem = DEM.from_file(args.dem, geoid=geoid)
    say = (lambda *a, **k: None) if args.quiet else print
    if sensor.crs is None and dem.crs is not None:
        # a project in a local frame whose coordinates are those of the DEM's map grid (the
        # usual case while project CRS are not supported): take them as the local frame, and say so
        say(f"ortho: note: the orientation is in a local frame; the DEM's CRS {crs_label(dem.crs)} is ignored "
            "and its map coordinates are taken as that frame's x, y", file=sys.stderr)
        dem = DEM.from_file(args.dem, geoid=geoid, crs="local")
    crs = args.crs if args.crs is not None else sensor.crs
    say(f"ortho: image {args.source} ({sensor.width} x {sensor.height} px), orientation from {used}", file=sys.stderr)
    res = orthorectify(sensor, args.source, dem, args.out, crs=crs, resolution=args.resolution,
                       bounds=args.bounds, tile=args.tile, resampling=args.resampling, nodata=args.nodata,
                       progress=not args.quiet, scheduler=args.dask, workers=args.workers,
                       max_pixels=args.max_pixels, overviews=not args.no_overviews, cog=args.cog)
    levels = ", ".join(str(f) for f in res.overviews) or "none"
    say(f"orthoimage written to {res.path} ({'Cloud Optimized GeoTIFF' if res.layout == 'COG' else 'tiled GeoTIFF'}): "
        f"{res.width} x {res.height} px, {res.crs}, {res.transform.a:g} x {-res.transform.e:g} per pixel, "
        f"{res.tiles} tiles, overviews {levels}, {res.seconds:.1f} s")
    return 0


def command_ortho(args) -> int:
    from ..cli import run_guarded

    return run_guarded(lambda: _ortho(args))


def register(commands, simulate_kinds):
    """Add ``pushbroom ortho`` to the command line."""
    p = commands.add_parser(
        "ortho", help="orthorectify an oriented image onto a DEM (tiled GeoTIFF)",
        description="Orthorectify one image onto a DEM by the indirect method, tile by tile, into a tiled "
                    "GeoTIFF in a chosen CRS and resolution; optionally on a Dask cluster.")
    p.add_argument("source", help="the image raster to orthorectify (its size must be the sensor's)")
    src = p.add_argument_group("oriented image (one of)")
    src.add_argument("--project", help="project folder; with --image, a frame image or a line image of a strip")
    src.add_argument("--image", help="image id in the project's images.csv or strips.csv")
    src.add_argument("--eo", default="auto", choices=["auto", "adjusted", "input"],
                     help="exterior orientation: PROJECT/out/images.csv (adjusted), images.csv (input), or "
                          "auto = adjusted when present (default)")
    src.add_argument("--model", help="sensor model file (TOML: frame, linescan, rpc, dlt, affine, satellite; "
                                     "see docs/ortho.md)")
    src.add_argument("--rpc", nargs="?", const="", metavar="FILE",
                     help="an RPC file of any supported format; alone: the image's own RPC (tags, RPB, _RPC.TXT)")
    src.add_argument("--metadata", help="satellite metadata (WorldView .XML, DIMAP DIM_*.XML): the rigorous model")
    p.add_argument("--dem", required=True, help="DEM raster (GeoTIFF) of heights in metres")
    p.add_argument("--geoid", help="raster of geoid undulations N (m): the DEM holds orthometric heights H, h = H + N")
    p.add_argument("--geoid-undulation", type=float, help="one geoid undulation N (m) for the whole area")
    p.add_argument("--resolution", type=float, nargs="+", required=True, metavar="RES",
                   help="output pixel size in CRS units (one value, or x and y)")
    p.add_argument("--crs", help="output CRS (default the sensor's; 'local' for a local frame)")
    p.add_argument("--bounds", type=float, nargs=4, metavar=("XMIN", "YMIN", "XMAX", "YMAX"),
                   help="output extent in the output CRS (default: the image footprint on the DEM)")
    p.add_argument("--out", required=True, help="GeoTIFF to write")
    p.add_argument("--tile", type=int, default=512, help="tile edge in px, a multiple of 16 (default 512)")
    p.add_argument("--resampling", default="bilinear", choices=["nearest", "bilinear", "cubic"])
    p.add_argument("--nodata", type=float, help="output nodata (default the source's, else nan / 0)")
    p.add_argument("--dask", nargs="?", const="local", metavar="ADDRESS",
                   help="compute the tiles on Dask: a local cluster, or the scheduler at ADDRESS (tcp://host:8786)")
    p.add_argument("--workers", type=int, default=2, help="workers of the local Dask cluster (default 2)")
    p.add_argument("--max-pixels", type=_pixel_count, default=MAX_OUTPUT_PIXELS, metavar="N",
                   help=f"largest output raster, width x height in pixels (default {MAX_OUTPUT_PIXELS:.0e}); a bigger "
                        "one is refused before anything is written")
    p.add_argument("--no-overviews", action="store_true", help="no internal overviews (default: 2, 4, 8, ... down to "
                                                                "one tile, averaged)")
    p.add_argument("--cog", action="store_true", help="write a Cloud Optimized GeoTIFF (GDAL's COG driver)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no messages (errors still go to stderr)")
    p.set_defaults(func=command_ortho)


def _pixel_count(text: str) -> int:
    """``--max-pixels``: a positive whole number, also written as 4e9."""
    import argparse

    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (np.isfinite(value) and value >= 1 and value == int(value)):
        raise argparse.ArgumentTypeError(f"expected a positive whole number of pixels (e.g. 4e9), found {text!r}")
    return int(value)
