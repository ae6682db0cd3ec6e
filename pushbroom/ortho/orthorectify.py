"""Orthorectification of any sensor's image onto a DEM, tile by tile, serially or on Dask.

The output is a tiled GeoTIFF on a north-up grid in the chosen CRS and resolution; each tile is
computed by :func:`pushbroom.ortho.tiles.compute_tile` (indirect method) and written as soon
as it is done, so memory is bounded by a few tiles and their source windows, whatever the image
size.  The Dask path runs the very same tile function on the workers of a
``dask.distributed`` cluster (a local one by default) and the client writes the tiles, so both
paths give the identical raster.
"""

from __future__ import annotations

import math
import time
from decimal import Decimal
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rasterio
from rasterio.enums import Resampling
from affine import Affine

from frame.errors import InputError

from ..dem import DEM, localize_on_dem
from ..georef.crs_transforms import as_crs, crs_label, transform_xy
from .progress import Progress
from .resample import RESAMPLING
from .source import SourceImage
from .tiles import TileContext, compute_tile

__all__ = ["OrthoResult", "orthorectify", "image_footprint", "MAX_OUTPUT_PIXELS"]


@dataclass
class OrthoResult:
    """What :func:`orthorectify` wrote.

    Attributes
    ----------
    path : Path
    width, height : int
        Output size in pixels.
    transform : affine.Affine
        Corner-based output geotransform.
    crs : str
        ``"local"`` or the CRS label.
    tiles : int
    seconds : float
    overviews : list of int
        Decimation factors of the internal overviews.
    layout : str
        ``"GTiff"`` (tiled GeoTIFF) or ``"COG"``.
    """

    path: Path
    width: int
    height: int
    transform: Affine
    crs: str
    tiles: int
    seconds: float
    overviews: list = field(default_factory=list)
    layout: str = "GTiff"


def image_footprint(sensor, dem: DEM, crs=None, samples_per_edge: int = 33):
    """Bounds (xmin, ymin, xmax, ymax) in ``crs`` of the image localized on the DEM.

    The image border (``samples_per_edge`` points per edge) and an interior grid are localized
    with :func:`pushbroom.dem.localize_on_dem`; rays that miss the DEM are ignored.

    Raises
    ------
    InputError
        If the sensor can neither give rays nor localize at a height, or no point hits the DEM.
    """
    crs = as_crs(crs)
    n = int(samples_per_edge)
    w, h = sensor.width, sensor.height
    c = np.linspace(-0.5, w - 0.5, n)
    r = np.linspace(-0.5, h - 0.5, n)
    cc, rr = np.meshgrid(c, r)
    x, y, _, ok = localize_on_dem(sensor, cc.ravel(), rr.ravel(), dem)
    if not np.any(ok):
        raise InputError("orthorectify: no pixel of the image localizes on the DEM; check the sensor's orientation, "
                         f"the DEM's extent {dem.bounds} and their CRS")
    ox, oy = transform_xy(sensor.crs, crs, x[ok], y[ok])
    return float(ox.min()), float(oy.min()), float(ox.max()), float(oy.max())


def _resolution(value):
    res = np.atleast_1d(np.asarray(value, dtype=float))
    if res.size == 1:
        res = np.repeat(res, 2)
    if res.shape != (2,) or not np.all(np.isfinite(res)) or np.any(res <= 0):
        raise InputError(f"orthorectify: argument 'resolution' must be one or two positive numbers (x, y), found {value!r}")
    return float(res[0]), float(res[1])


#: Largest output raster accepted by default, width x height in pixels (``max_pixels``,
#: ``--max-pixels``).  It holds a whole satellite scene at its ground sampling distance (a
#: WorldView-1 scene at 0.5 m is 0.85e9 px) or a long aerial strip, and refuses a resolution
#: typed a thousand times too fine (1e10 px over a 100 m footprint at 1 mm), which would
#: otherwise run for days and fill the disk.
MAX_OUTPUT_PIXELS = 4_000_000_000


def _grid(bounds, resolution, max_pixels=MAX_OUTPUT_PIXELS):
    """The output grid: affine transform, width and height; refused before anything is written
    when its size is not finite or exceeds ``max_pixels``."""
    try:
        xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    except (TypeError, ValueError):
        raise InputError(f"orthorectify: argument 'bounds' must be four numbers (xmin, ymin, xmax, ymax), "
                         f"found {bounds!r}") from None
    if not (xmax > xmin and ymax > ymin):
        raise InputError(f"orthorectify: argument 'bounds' must be (xmin, ymin, xmax, ymax) with max > min, found {bounds!r}")
    rx, ry = resolution
    # A tiny resolution or an infinite bound is refused here, before the alignment overflows.
    with np.errstate(over="ignore"):
        columns, rows = (xmax - xmin) / rx, (ymax - ymin) / ry
    if not all(math.isfinite(v) for v in (columns, rows, xmin / rx, ymax / ry)):
        raise InputError(_too_large(f"{columns:.4g} x {rows:.4g}", "inf", (xmin, ymin, xmax, ymax), resolution,
                                    max_pixels))
    # target-aligned pixels: edges on multiples of the resolution (exact integers, however many)
    x0, y1 = math.floor(xmin / rx) * rx, math.ceil(ymax / ry) * ry
    width = max(1, int(math.ceil((xmax - x0) / rx - 1e-9)))
    height = max(1, int(math.ceil((y1 - ymin) / ry - 1e-9)))
    if width * height > max_pixels:
        raise InputError(_too_large(f"{width} x {height}", format(Decimal(width * height), ".6g"),
                                    (xmin, ymin, xmax, ymax), resolution, max_pixels))
    return Affine(rx, 0.0, x0, 0.0, -ry, y1), width, height


def _too_large(size: str, total: str, bounds, resolution, max_pixels) -> str:
    return (f"orthorectify: the output would be {size} = {total} pixels (bounds {tuple(bounds)}, resolution "
            f"{resolution[0]:g} x {resolution[1]:g}), more than the limit of {max_pixels:.4g} pixels; give a coarser "
            "resolution or smaller bounds, or raise the limit (max_pixels, --max-pixels)")


def _check_nodata(nodata, dtype: np.dtype):
    """The output nodata as a value of ``dtype``; refused when it does not fit (e.g. -5 for uint8)."""
    try:
        value = float(nodata)
    except (TypeError, ValueError):
        raise InputError(f"orthorectify: argument 'nodata' must be a number, found {nodata!r}") from None
    if np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        if not (np.isfinite(value) and value == math.floor(value) and info.min <= value <= info.max):
            raise InputError(f"orthorectify: argument 'nodata' must be a whole number from {info.min} to {info.max} "
                             f"for an image of type {dtype}, found {nodata!r}")
        return int(value)
    info = np.finfo(dtype)
    if np.isfinite(value) and abs(value) > info.max:
        raise InputError(f"orthorectify: argument 'nodata' must fit an image of type {dtype} (|nodata| <= "
                         f"{float(info.max):.4g}, or nan), found {nodata!r}")
    return value


def _windows(width, height, tile):
    return [(r, c, min(tile, height - r), min(tile, width - c))
            for r in range(0, height, tile) for c in range(0, width, tile)]


def _client(scheduler, workers):
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - depends on the environment
        raise InputError("orthorectify: the Dask path needs dask[distributed]; install the 'dask' extra "
                         "(pip install pushbroom-orientation[dask])") from None
    if isinstance(scheduler, Client):
        return scheduler, None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        return Client(cluster), cluster
    if isinstance(scheduler, str):
        return Client(scheduler), None
    raise InputError(f"orthorectify: argument 'scheduler' must be None, 'local', a scheduler address or a Client, found {scheduler!r}")


def _run_dask(ctx, windows, write, progress, scheduler, workers):
    from dask.distributed import as_completed

    client, cluster = _client(scheduler, workers)
    try:
        ctx_future = client.scatter(ctx, broadcast=True)
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        in_flight = 2 * n_workers  # bounds the tiles held in memory by the client
        pending = iter(windows)
        queue = as_completed()
        for _ in range(in_flight):
            w = next(pending, None)
            if w is None:
                break
            fut = client.submit(compute_tile, ctx_future, w, pure=False)
            fut.window = w
            queue.add(fut)
        for fut in queue:
            write(fut.window, fut.result())
            progress.update()
            fut.release()
            w = next(pending, None)
            if w is not None:
                nxt = client.submit(compute_tile, ctx_future, w, pure=False)
                nxt.window = w
                queue.add(nxt)
    finally:
        if cluster is not None:
            client.close()
            cluster.close()


def orthorectify(sensor, image, dem: DEM, out_path, crs=None, resolution=1.0, bounds=None, tile=512,
                 resampling="bilinear", nodata=None, progress=True, scheduler=None, workers=2,
                 gdal_cache_mb=64, max_source_pixels=4_000_000, compress="deflate",
                 max_pixels=MAX_OUTPUT_PIXELS, overviews=True, cog=False) -> OrthoResult:
    """Orthorectify an image onto a DEM into a tiled GeoTIFF.

    Indirect method per output pixel centre (x, y): h = DEM(x, y) (ellipsoidal, geoid applied
    by the DEM), (col, row) = sensor.project(x, y, h), value = source resampled at (col, row).

    Parameters
    ----------
    sensor : GroundSensor
        Any model of :mod:`pushbroom.georef.sensor` (``project``; for automatic bounds also
        ``line_of_sight`` or ``localize``).
    image : str, Path or ndarray
        Source raster file (read by windows) or array (rows, cols) / (bands, rows, cols); its
        size must be the sensor's (width, height).
    dem : DEM
    out_path : str or Path
        GeoTIFF to write (replaced).
    crs : pyproj.CRS, str or None
        Output CRS; ``None``/``"local"``: the local frame of a local sensor and DEM.
    resolution : float or (float, float)
        Output pixel size (x, y) in units of ``crs``.
    bounds : (xmin, ymin, xmax, ymax), optional
        Output extent in ``crs``; default: the image footprint on the DEM.  Edges are aligned to
        multiples of the resolution.
    tile : int
        Output tile edge in pixels (a multiple of 16: it is also the GeoTIFF block size).
    resampling : {"nearest", "bilinear", "cubic"}
    nodata : float, optional
        Output nodata; default the source's, else nan for float and 0 for integer images.
    progress : bool
        Progress bar on stderr.
    scheduler : None, "local", str or dask.distributed.Client
        None: serial in this process.  "local": a ``LocalCluster`` of ``workers`` processes.  An
        address ("tcp://host:8786") or a Client: that cluster (its workers must read the image
        and DEM paths).
    workers : int
        Workers of the local cluster.
    gdal_cache_mb : int
        GDAL block cache for this run; bounded so that reading a large image does not grow it.
    max_source_pixels : int
        Largest source window read for one tile; bigger tiles are split.
    max_pixels : int
        Largest output raster, width x height (default :data:`MAX_OUTPUT_PIXELS`, 4e9): a bigger
        one is refused before anything is written.
    overviews : bool
        Internal overviews (reduced-resolution copies, factors 2, 4, 8, ... down to one tile,
        averaged over valid pixels) for fast display.
    cog : bool
        Write a Cloud Optimized GeoTIFF (GDAL's COG driver: tiled, overviews, the layout that
        readers over HTTP range requests expect) instead of a plain tiled GeoTIFF.

    Raises
    ------
    InputError
        Bad arguments (a resolution that is not finite and positive, a ``nodata`` that does not
        fit the image's type, an output beyond ``max_pixels``), and a source image, DEM or geoid
        raster that cannot be read (naming the file); a failed run leaves no output behind.

    Returns
    -------
    OrthoResult
    """
    t_start = time.perf_counter()
    for name, value in (("tile", tile), ("workers", workers), ("gdal_cache_mb", gdal_cache_mb),
                        ("max_source_pixels", max_source_pixels), ("max_pixels", max_pixels)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
            raise InputError(f"orthorectify: argument {name!r} must be a positive integer, found {value!r}")
    if tile % 16:
        raise InputError(f"orthorectify: argument 'tile' must be a multiple of 16 (GeoTIFF blocks), found {tile}")
    if resampling not in RESAMPLING:
        raise InputError(f"orthorectify: argument 'resampling' must be one of {RESAMPLING}, found {resampling!r}")
    if not isinstance(dem, DEM):
        raise InputError(f"orthorectify: argument 'dem' must be a pushbroom.dem.DEM, found {type(dem).__name__}")
    if not callable(getattr(sensor, "project", None)):
        raise InputError(f"orthorectify: argument 'sensor' must have a project(x, y, z) method, found {type(sensor).__name__}")
    crs = as_crs(crs)
    res = _resolution(resolution)
    source = SourceImage(image)
    if (source.width, source.height) != (sensor.width, sensor.height):
        raise InputError(f"orthorectify: the image is {source.width} x {source.height} px but the sensor expects "
                         f"{sensor.width} x {sensor.height} (width x height)")
    if bounds is None:
        bounds = image_footprint(sensor, dem, crs)
    transform, width, height = _grid(bounds, res, max_pixels)
    out_dtype = np.dtype(source.dtype)
    if nodata is None:
        nodata = source.nodata if source.nodata is not None else (np.nan if np.issubdtype(out_dtype, np.floating) else 0)
    nodata = _check_nodata(nodata, out_dtype)
    ctx = TileContext(sensor=sensor, source=source, dem=dem, crs=crs, transform=transform, resampling=resampling,
                      out_dtype=out_dtype, out_nodata=nodata, max_source_pixels=int(max_source_pixels))
    windows = _windows(width, height, tile)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(out_path.name + ".partial")
    profile = dict(driver="GTiff", width=width, height=height, count=source.count, dtype=out_dtype.name,
                   crs=None if crs is None else crs.to_wkt(), transform=transform, nodata=nodata,
                   tiled=True, blockxsize=tile, blockysize=tile, compress=compress, BIGTIFF="IF_SAFER")
    bar = Progress(len(windows), f"ortho {width}x{height} px", enabled=progress)
    try:
        with rasterio.Env(GDAL_CACHEMAX=int(gdal_cache_mb) * 1024 * 1024):
            with rasterio.open(tmp, "w", **profile) as dst:
                def write(w, data):
                    dst.write(data, window=rasterio.windows.Window(w[1], w[0], w[3], w[2]))

                if scheduler is None:
                    for w in windows:
                        write(w, compute_tile(ctx, w))
                        bar.update()
                else:
                    _run_dask(ctx, windows, write, bar, scheduler, int(workers))
    except BaseException:
        tmp.unlink(missing_ok=True)  # no half-written orthoimage is left behind
        raise
    finally:
        bar.close()
    try:
        factors = overview_factors(width, height, tile) if (overviews or cog) else []
        if cog:
            tmp = _as_cog(tmp, tile, compress)
        elif factors:
            with rasterio.open(tmp, "r+") as dst:
                dst.build_overviews(factors, Resampling.average)
                dst.update_tags(ns="rio_overview", resampling="average")
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(out_path)  # a failed run leaves an earlier orthoimage untouched
    return OrthoResult(out_path, width, height, transform, crs_label(crs), len(windows), time.perf_counter() - t_start,
                       factors, "COG" if cog else "GTiff")


def overview_factors(width: int, height: int, tile: int) -> list:
    """Overview decimation factors 2, 4, 8, ... until the image fits in one tile."""
    factors, factor = [], 2
    while max(width, height) / factor > tile / 2 and min(width, height) / factor >= 1:
        factors.append(factor)
        factor *= 2
    return factors


def _as_cog(tiled: Path, tile: int, compress: str) -> Path:
    """A Cloud Optimized GeoTIFF copy (GDAL's COG driver) of a tiled GeoTIFF, beside it; the tiled one is removed."""
    import rasterio.shutil

    cog = tiled.with_name(tiled.name + ".cog")
    try:
        rasterio.shutil.copy(tiled, cog, driver="COG", COMPRESS=compress.upper(), BLOCKSIZE=tile,
                             OVERVIEW_RESAMPLING="AVERAGE", BIGTIFF="IF_SAFER")
    except BaseException:
        cog.unlink(missing_ok=True)
        raise
    finally:
        tiled.unlink(missing_ok=True)
    return cog
