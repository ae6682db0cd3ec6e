"""``pushbroom rpc``: project, localize, refine and convert RPC00B models from the command line.

Subcommands (RPC files in any format :func:`pushbroom.rpc.read_rpc` reads):

- ``project RPC POINTS.csv``: columns ``lon,lat,h`` -> ``point,col,row,status``;
- ``localize RPC POINTS.csv``: columns ``col,row,h`` -> ``point,lon,lat,h,status``;
- ``refine RPC CONTROL.csv OUT``: columns ``lon,lat,h,col,row`` (+ optional ``sigma`` px),
  ``--model shift|shift_drift|affine``, ``--check CHECK.csv``, ``--leave-one-out``; prints the
  residuals before and after, writes the refined RPC00B with its ERR_BIAS and ERR_RAND to OUT;
- ``convert RPC OUT``: writes the model to OUT;
- ``fit MODEL OUT``: an RPC fitted to a rigorous model (:mod:`.rpc_fit`).

The point files (:mod:`.point_files`) have an optional ``point`` column and may have further
columns, kept in the output of project and localize after ``status`` and ignored by refine.

OUT by its extension or ``--format``: ``.tif``/``.tiff`` a new GeoTIFF, a copy of ``--image`` (by
default of RPC when it is a raster) with the RPC replaced, else a carrier without pixels, never
written over the user's image; ``.rpb`` an RPB file, ``.txt`` an ``_RPC.TXT`` file (GDAL reads
``<image>_RPC.TXT`` beside ``<image>.tif``), ``.json`` GDAL RPC metadata as JSON with the image
size and the satellite.  Pixel coordinates are those of docs/project-format.md ((0, 0) = centre of
the top-left pixel); results go to stdout as CSV, or to ``--out``.

``status`` is ``ok``, ``outside_domain`` (the point lies far outside the model's normalised
domain, :data:`pushbroom.rpc.model.DOMAIN_LIMIT`), ``not_finite`` (the projection is not a finite
number) or ``not_converged`` (localize); the numbers of such rows are empty (docs/rpc.md).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from frame.errors import InputError

__all__ = ["register"]


#: output formats by extension (``--format`` overrides)
RPC_FORMATS = {".rpb": "rpb", ".json": "json", ".txt": "txt", ".tif": "tif", ".tiff": "tif"}


def output_format(out, fmt=None) -> str:
    """The RPC format of OUT: ``fmt`` when given, else from the extension (:data:`RPC_FORMATS`)."""
    if fmt is not None:
        if fmt not in RPC_FORMATS.values():
            raise InputError(f"--format: expected one of rpb, json, txt, tif, found {fmt!r}")
        return fmt
    suffix = Path(out).suffix.lower()
    if suffix not in RPC_FORMATS:
        raise InputError(f"{out}: output format from the extension: expected .rpb, .json, .txt, .tif or .tiff "
                         f"(or --format), found {suffix!r}")
    return RPC_FORMATS[suffix]


def save_rpc(rpc, out, fmt=None, beside=None, image=None) -> str:
    """Write ``rpc`` to ``out`` in ``fmt`` (:func:`output_format`), with the files ``beside`` it.

    ``beside``: {file name: text} written into OUT's folder together with a text format, all
    or nothing (:func:`pushbroom.project.write_files_atomically`); after it for a GeoTIFF
    (:func:`pushbroom.rpc.writers.write_geotiff`: a copy of ``image`` with the RPC, else a carrier
    without pixels; written under a temporary name and renamed, never over the user's image).
    Returns the format written.
    """
    from ..project.atomic import write_files_atomically
    from ..rpc.writers import rpb_text, rpc_json_text, rpc_txt_text

    out = Path(out)
    fmt = output_format(out, fmt)
    if image is not None and fmt != "tif":
        raise InputError(f"--image: a copy of the image is written to a GeoTIFF OUT (.tif or --format tif), "
                         f"found the format {fmt!r}")
    files = dict(beside or {})
    if fmt == "tif":
        rpc.to_geotiff(out, image=image)
    else:
        text = {"rpb": rpb_text, "txt": rpc_txt_text, "json": rpc_json_text}[fmt](rpc)
        files = {out.name: text, **files}
    if files:
        write_files_atomically(out.parent, files)
    return fmt


def _image_for(out, fmt, rpc_path, image):
    """The raster whose copy carries the RPC written to ``out``: ``--image``, else the RPC's own
    file when it is a raster; None for text formats or no raster."""
    if image is not None:
        return Path(image)
    if output_format(out, fmt) != "tif":
        return None
    from ..rpc.readers import is_raster_file

    return Path(rpc_path) if is_raster_file(rpc_path) else None


def _note_carrier(out, fmt, image) -> None:
    if image is None and output_format(out, fmt) == "tif":
        print(f"pushbroom rpc: {out} carries the RPC without pixels (a blank raster of the image's size); give "
              "--image IMAGE.tif to write a copy of the image with it", file=sys.stderr)


def _project(args) -> int:
    from ..project.schema import RPC_GROUND_POINTS
    from ..rpc import read_rpc
    from .point_files import PIXEL_FORMAT, point_file_text, read_point_file, write_output

    rpc = read_rpc(args.rpc)
    points = read_point_file(args.points, RPC_GROUND_POINTS)
    col, row, status = rpc.project_status(points.values["lon"], points.values["lat"], points.values["h"])
    write_output(point_file_text(points, [("col", col, PIXEL_FORMAT), ("row", row, PIXEL_FORMAT)],
                                 _status_names(status)), args.out)
    _report_failures("project", status)
    return 0


def _localize(args) -> int:
    from ..project.schema import RPC_IMAGE_POINTS
    from ..rpc import read_rpc
    from .point_files import DEGREE_FORMAT, METRE_FORMAT, point_file_text, read_point_file, write_output

    rpc = read_rpc(args.rpc)
    points = read_point_file(args.points, RPC_IMAGE_POINTS)
    h = points.values["h"]
    lon, lat, status = rpc.localize_status(points.values["col"], points.values["row"], h)
    write_output(point_file_text(points, [("lon", lon, DEGREE_FORMAT), ("lat", lat, DEGREE_FORMAT),
                                          ("h", h, METRE_FORMAT)], _status_names(status)), args.out)
    return 0 if _report_failures("localize", status) == 0 else 1


def _status_names(status) -> list:
    from ..rpc.model import STATUS_NAMES

    return [STATUS_NAMES[int(s)] for s in status]


def _report_failures(verb: str, status) -> int:
    """Say on stderr how many points have which failure status; returns their number."""
    from ..rpc.model import STATUS_NAMES, STATUS_OK

    codes, counts = np.unique(np.asarray(status)[np.asarray(status) != STATUS_OK], return_counts=True)
    if len(codes):
        parts = ", ".join(f"{n} {STATUS_NAMES[int(c)]}" for c, n in zip(codes, counts))
        print(f"pushbroom rpc {verb}: {int(counts.sum())} point(s) without a result ({parts}); their numbers are "
              "empty, the status column says why", file=sys.stderr)
    return int(counts.sum())


def _control_points(path, sigma_px, option):
    """The control (or check) points of ``path`` (:data:`pushbroom.project.schema.RPC_CONTROL`); its
    further columns are not used, which stderr says."""
    from ..project.schema import RPC_CONTROL
    from ..rpc.refine import ControlPoints
    from .point_files import read_point_file

    points = read_point_file(path, RPC_CONTROL)
    if len(points) == 0:
        raise InputError(f"{path}: expected at least one point below the header, found none ({option})")
    if points.extra:
        print(f"pushbroom rpc refine: {option} {path}: columns not used: {', '.join(points.extra)}", file=sys.stderr)
    v = points.values
    sigma = np.where(np.isnan(v["sigma"]), sigma_px, v["sigma"]) if "sigma" in v else sigma_px
    return ControlPoints(v["lon"], v["lat"], v["h"], v["col"], v["row"], sigma_px=sigma, ids=points.ids)


def _statistics_line(label, statistics, exact=False) -> str:
    if exact:
        return f"  {label:<15}{statistics.points:>5}  exact: no redundancy, the residuals are 0 by construction"
    if statistics.points == 0:
        return f"  {label:<15}{0:>5}  (no point predicted)"
    missing = f"  ({statistics.missing} not predicted)" if statistics.missing else ""
    return (f"  {label:<15}{statistics.points:>5}{statistics.rms_col:>11.4f}{statistics.rms_row:>11.4f}"
            f"{statistics.rms_radial:>12.4f}{statistics.max_radial:>12.4f}{missing}")


def _refine(args) -> int:
    from ..rpc import read_rpc
    from ..rpc.refine import ResidualStatistics, leave_one_out, projection_residuals_px, refine

    if args.sigma_px is not None and not (np.isfinite(args.sigma_px) and args.sigma_px > 0):
        raise InputError(f"--sigma-px: expected a positive number of pixels, found {args.sigma_px}")
    output_format(args.out, args.format)  # a bad OUT is refused before any work
    rpc = read_rpc(args.rpc)
    control = _control_points(args.control, args.sigma_px, "CONTROL")
    check = _control_points(args.check, args.sigma_px, "--check") if args.check else None
    image = _image_for(args.out, args.format, args.rpc, args.image)
    result = refine(rpc, control, model=args.model)
    exact = result.redundancy == 0
    lines = [f"refinement '{args.model}' of {args.rpc} with {len(control.ids)} control points: redundancy "
             f"{result.redundancy}, " + ("sigma0 undetermined (no redundancy: the fit is exact)" if exact
                                         else f"sigma0 {result.sigma0:.3f}")]
    names = ("a0", "a1", "a2", "b0", "b1", "b2")
    for axis, part in (("col", slice(0, 3)), ("row", slice(3, 6))):
        lines.append(f"  correction of {axis}: " + ", ".join(
            f"{n} = {v:.4f} +- {s:.4f} px" for n, v, s in zip(names[part], result.correction[part],
                                                               result.correction_sigma[part]) if s > 0))
    lines += ["image residuals (px), predicted - measured: RMS per axis, radial RMS and largest radial",
              f"  {'points':<15}{'n':>5}{'rms_col':>11}{'rms_row':>11}{'rms_radial':>12}{'max_radial':>12}",
              _statistics_line("control before", ResidualStatistics.of(projection_residuals_px(rpc, control))),
              _statistics_line("control after", ResidualStatistics.of(result.residuals_px), exact)]
    if check is not None:
        lines += [_statistics_line("check before", ResidualStatistics.of(projection_residuals_px(rpc, check))),
                  _statistics_line("check after", ResidualStatistics.of(
                      projection_residuals_px(rpc, check, result.correction)))]
    table = []
    if args.leave_one_out:
        loo = leave_one_out(rpc, control, model=args.model)
        lines.append(_statistics_line("leave-one-out", ResidualStatistics.of(loo.residuals_px)))
        table = ["leave-one-out (px): each control point predicted by the refinement of the others",
                 f"  {'point':<16}{'v_col':>11}{'v_row':>11}{'radial':>11}"]
        for point, (dc, dr), reason in zip(loo.ids, loo.residuals_px, loo.reasons):
            table.append(f"  {point:<16}" + (f"{dc:>11.4f}{dr:>11.4f}{np.hypot(dc, dr):>11.4f}" if not reason
                                             else f"  not determined without it: {reason}"))
    refined = result.rpc
    errors = [f"{name} {value:.3f} m" if np.isfinite(value) else f"{name} unknown (no redundancy)"
              for name, value in (("ERR_BIAS", refined.err_bias), ("ERR_RAND", refined.err_rand))]
    lines += table + [f"written with {', '.join(errors)} (per horizontal axis; ground sample distance "
                      f"{result.ground_sample_distance_m:.3f} m); export error {result.export_error_px:.2e} px"]
    save_rpc(refined, args.out, args.format, image=image)
    _note_carrier(args.out, args.format, image)
    lines.append(f"written {args.out}" + (f" (a copy of {image} with the refined RPC)" if image is not None else ""))
    print("\n".join(lines))
    return 0 if result.converged else 1


def _convert(args) -> int:
    from ..rpc import read_rpc

    output_format(args.out, args.format)
    rpc = read_rpc(args.rpc)
    image = _image_for(args.out, args.format, args.rpc, args.image)
    save_rpc(rpc, args.out, args.format, image=image)
    _note_carrier(args.out, args.format, image)
    print(f"written {args.out}" + (f" (a copy of {image} with the RPC)" if image is not None else ""))
    return 0


def register(commands, simulate_kinds) -> None:
    """Add ``pushbroom rpc ...`` to the command line."""
    from ..cli import DefaultsShownFormatter, run_guarded

    parser = commands.add_parser("rpc", help="RPC00B models: project, localize, refine, convert, fit")
    sub = parser.add_subparsers(dest="rpc_command", required=True)

    p = sub.add_parser("project", help="ground (lon, lat, h) to image (col, row) with a status per point")
    p.add_argument("rpc", help="RPC file (GeoTIFF, _rpc.txt, RPB, DIMAP, DigitalGlobe XML, ...)")
    p.add_argument("points", help="CSV with lon,lat,h (degrees, metres), optional point and further columns (kept)")
    p.add_argument("--out", help="CSV to write: point,col,row,status and the further columns (default stdout)")
    p.set_defaults(func=lambda a: run_guarded(lambda: _project(a)))

    p = sub.add_parser("localize", help="image (col, row) and height h to ground (lon, lat) with a status per point")
    p.add_argument("rpc", help="RPC file (any format of 'rpc project')")
    p.add_argument("points", help="CSV with col,row,h (pixels, metres), optional point and further columns (kept)")
    p.add_argument("--out", help="CSV to write: point,lon,lat,h,status and the further columns (default stdout)")
    p.set_defaults(func=lambda a: run_guarded(lambda: _localize(a)))

    p = sub.add_parser("refine", help="estimate an image-space correction from control points",
                       formatter_class=DefaultsShownFormatter)
    p.add_argument("rpc", help="RPC file (any format of 'rpc project'); a raster's copy carries a .tif OUT")
    p.add_argument("control", help="CSV with lon,lat,h,col,row, optional point and sigma (px); further columns ignored")
    p.add_argument("out", help="refined RPC to write: .tif, .rpb, .txt (_RPC.TXT) or .json")
    p.add_argument("--format", choices=sorted(set(RPC_FORMATS.values())), help="output format (default: from OUT's extension)")
    p.add_argument("--model", choices=("shift", "shift_drift", "affine"), default="affine",
                   help="image-space correction to estimate")
    p.add_argument("--sigma-px", type=float, default=1.0, help="image sigma (px) of points without a sigma")
    p.add_argument("--check", metavar="CHECK_CSV",
                   help="check points (the columns of CONTROL): residuals before and after, not used in the fit")
    p.add_argument("--leave-one-out", action="store_true",
                   help="predict each control point by the refinement of the others: a table and its RMS")
    p.add_argument("--image", metavar="IMAGE",
                   help="raster whose copy, with the refined RPC, is written to a .tif OUT (default: RPC when it is "
                        "a raster); the image itself is never changed")
    p.set_defaults(func=lambda a: run_guarded(lambda: _refine(a)))

    p = sub.add_parser("convert", help="write an RPC in another format")
    p.add_argument("rpc", help="RPC file (any format of 'rpc project')")
    p.add_argument("out", help=".tif, .rpb, .txt (_RPC.TXT) or .json")
    p.add_argument("--format", choices=sorted(set(RPC_FORMATS.values())), help="output format (default: from OUT's extension)")
    p.add_argument("--image", metavar="IMAGE",
                   help="raster whose copy, with the RPC, is written to a .tif OUT (default: RPC when it is a "
                        "raster); the image itself is never changed")
    p.set_defaults(func=lambda a: run_guarded(lambda: _convert(a)))

    from .rpc_fit import register_fit

    register_fit(sub)
