"""``pushbroom rpc``: project, localize, refine and convert RPC00B models from the command line.

Subcommands (RPC files in any format :func:`pushbroom.rpc.read_rpc` reads):

- ``project RPC POINTS.csv``: columns ``lon,lat,h`` (+ optional ``point``) -> ``point,col,row,status``;
- ``localize RPC POINTS.csv``: columns ``col,row,h`` (+ optional ``point``) ->
  ``point,lon,lat,status``;
- ``refine RPC CONTROL.csv OUT``: columns ``lon,lat,h,col,row`` (+ optional ``point``,
  ``sigma`` px), ``--model shift|shift_drift|affine``; writes the refined RPC00B to OUT;
- ``convert RPC OUT``: writes the model to OUT;
- ``fit MODEL OUT``: an RPC fitted to a rigorous model (:mod:`.rpc_fit`).

OUT by its extension or ``--format``: ``.tif``/``.tiff`` a GeoTIFF (updated in place when it exists),
``.rpb`` an RPB file, ``.txt`` an ``_RPC.TXT`` file (GDAL reads ``<image>_RPC.TXT`` beside
``<image>.tif``), ``.json`` GDAL RPC metadata as JSON.  Pixel coordinates are those of docs/project-format.md
((0, 0) = centre of the top-left pixel); results go to stdout as CSV, or to ``--out``.

``status`` is ``ok``, ``outside_domain`` (the point lies far outside the model's normalised
domain, :data:`pushbroom.rpc.model.DOMAIN_LIMIT`), ``not_finite`` (the projection is not a finite
number) or ``not_converged`` (localize); the numbers of such rows are empty (docs/rpc.md).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from frame.errors import InputError

__all__ = ["register"]


def _cell(value) -> str:
    """Text as it is; a number with 17 significant digits, empty when it is not finite (the
    status column says why)."""
    if isinstance(value, str):
        return value
    value = float(value)
    return repr(value) if np.isfinite(value) else ""


def _write_csv(header, columns, out):
    lines = [",".join(header)]
    for row in zip(*columns):
        lines.append(",".join(_cell(v) for v in row))
    text = "\n".join(lines) + "\n"
    if out:
        from ..project.atomic import write_files_atomically

        out = Path(out)
        write_files_atomically(out.parent, {out.name: text})
    else:
        sys.stdout.write(text)


def _table(path, schema):
    """The CSV file ``path`` read by ``schema`` (:mod:`pushbroom.project.schema`) as {column: values},
    and the point ids (the row numbers, from 0, without a ``point`` column)."""
    table = schema.read_file(path)
    values = {c.name: schema.values(table, c.name) for c in schema.columns if table.has(c.name)}
    ids = values.pop("point", np.array([str(i) for i in range(len(table))]))
    return values, ids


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


def save_rpc(rpc, out, fmt=None, beside=None) -> str:
    """Write ``rpc`` to ``out`` in ``fmt`` (:func:`output_format`), with the files ``beside`` it.

    ``beside``: {file name: text} written into OUT's folder together with a text format, all
    or nothing (:func:`pushbroom.project.write_files_atomically`); after it for a GeoTIFF, whose
    RPC tag GDAL writes (an existing GeoTIFF is updated in place, its pixels untouched).
    Returns the format written.
    """
    from ..project.atomic import write_files_atomically
    from ..rpc.writers import rpb_text, rpc_txt_text

    out = Path(out)
    fmt = output_format(out, fmt)
    files = dict(beside or {})
    if fmt == "tif":
        rpc.to_geotiff(out)
    else:
        text = {"rpb": rpb_text, "txt": rpc_txt_text,
                "json": lambda r: json.dumps({"RPC": r.to_gdal()}, indent=1) + "\n"}[fmt](rpc)
        files = {out.name: text, **files}
    if files:
        write_files_atomically(out.parent, files)
    return fmt


def _project(args) -> int:
    from ..rpc import read_rpc

    from ..project.schema import RPC_GROUND_POINTS

    rpc = read_rpc(args.rpc)
    points, ids = _table(args.points, RPC_GROUND_POINTS)
    col, row, status = rpc.project_status(points["lon"], points["lat"], points["h"])
    _write_csv(("point", "col", "row", "status"), (ids, col, row, _status_names(status)), args.out)
    _report_failures("project", status)
    return 0


def _localize(args) -> int:
    from ..rpc import read_rpc

    from ..project.schema import RPC_IMAGE_POINTS

    rpc = read_rpc(args.rpc)
    points, ids = _table(args.points, RPC_IMAGE_POINTS)
    lon, lat, status = rpc.localize_status(points["col"], points["row"], points["h"])
    _write_csv(("point", "lon", "lat", "status"), (ids, lon, lat, _status_names(status)), args.out)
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


def _refine(args) -> int:
    from ..project.schema import RPC_CONTROL
    from ..rpc import read_rpc
    from ..rpc.refine import ControlPoints, refine

    rpc = read_rpc(args.rpc)
    points, ids = _table(args.control, RPC_CONTROL)
    sigma = np.where(np.isnan(points["sigma"]), args.sigma_px, points["sigma"]) if "sigma" in points else args.sigma_px
    control = ControlPoints(points["lon"], points["lat"], points["h"], points["col"], points["row"], sigma_px=sigma,
                            ids=ids)
    result = refine(rpc, control, model=args.model)
    save_rpc(result.rpc, args.out, args.format)
    names = ("a0", "a1", "a2", "b0", "b1", "b2")
    print(f"model {args.model}: " + ", ".join(
        f"{n} = {v:.4f} +- {s:.4f} px" for n, v, s in zip(names, result.correction, result.correction_sigma) if s > 0
    ))  # fmt: skip
    print(f"control residuals: RMSE {result.rmse_px:.4f} px, max {np.abs(result.residuals_px).max():.4f} px; "
          f"sigma0 {result.sigma0:.3f}; export error {result.export_error_px:.2e} px; written {args.out}")
    return 0 if result.converged else 1


def _convert(args) -> int:
    from ..rpc import read_rpc

    save_rpc(read_rpc(args.rpc), args.out, args.format)
    print(f"written {args.out}")
    return 0


def register(commands, simulate_kinds) -> None:
    """Add ``pushbroom rpc ...`` to the command line."""
    from ..cli import run_guarded

    parser = commands.add_parser("rpc", help="RPC00B models: project, localize, refine, convert, fit")
    sub = parser.add_subparsers(dest="rpc_command", required=True)

    p = sub.add_parser("project", help="ground (lon, lat, h) to image (col, row) with a status per point")
    p.add_argument("rpc", help="RPC file (GeoTIFF, _rpc.txt, RPB, DIMAP, DigitalGlobe XML, ...)")
    p.add_argument("points", help="CSV with lon,lat,h (degrees, metres) and optional point")
    p.add_argument("--out", help="CSV to write (default stdout)")
    p.set_defaults(func=lambda a: run_guarded(lambda: _project(a)))

    p = sub.add_parser("localize", help="image (col, row) and height h to ground (lon, lat) with a status per point")
    p.add_argument("rpc")
    p.add_argument("points", help="CSV with col,row,h and optional point")
    p.add_argument("--out", help="CSV to write (default stdout)")
    p.set_defaults(func=lambda a: run_guarded(lambda: _localize(a)))

    p = sub.add_parser("refine", help="estimate an image-space correction from control points")
    p.add_argument("rpc")
    p.add_argument("control", help="CSV with lon,lat,h,col,row and optional point, sigma (px)")
    p.add_argument("out", help="refined RPC to write: .tif, .rpb, .txt (_RPC.TXT) or .json")
    p.add_argument("--format", choices=sorted(set(RPC_FORMATS.values())), help="output format (default: from OUT's extension)")
    p.add_argument("--model", choices=("shift", "shift_drift", "affine"), default="affine")
    p.add_argument("--sigma-px", type=float, default=1.0, help="image sigma when the CSV has no sigma column")
    p.set_defaults(func=lambda a: run_guarded(lambda: _refine(a)))

    p = sub.add_parser("convert", help="write an RPC in another format")
    p.add_argument("rpc")
    p.add_argument("out", help=".tif, .rpb, .txt (_RPC.TXT) or .json")
    p.add_argument("--format", choices=sorted(set(RPC_FORMATS.values())), help="output format (default: from OUT's extension)")
    p.set_defaults(func=lambda a: run_guarded(lambda: _convert(a)))

    from .rpc_fit import register_fit

    register_fit(sub)
