"""``pushbroom convert FROM TO``: a frame project to and from COLMAP models, omega-phi-kappa text files and PAT-B files.

The conversions are :mod:`pushbroom.exchange.conversions`; this module parses the options and
maps the library's errors to the exit codes of docs/project-format.md (2 bad input, 3 not
solvable).  The output is written all or nothing, and an existing file is replaced only with
``--overwrite``.
"""

from __future__ import annotations

import sys

__all__ = ["register", "command_convert"]


def _floats(text: str, count: int, option: str) -> tuple:
    from frame.errors import InputError

    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != count or not all(v >= 0 and v == v and v != float("inf") for v in values):
        raise InputError(f"{option}: expected {count} comma-separated numbers >= 0, found {text!r}")
    return values


def _positive(value, option: str):
    from frame.errors import InputError

    if value is not None and not (0 < value < float("inf")):
        raise InputError(f"{option}: expected a positive number, found {value!r}")
    return value


def _options(args):
    from pathlib import Path

    from ..exchange.conversions import ConvertOptions
    from ..exchange.opk_text import OpkLayout

    layout = OpkLayout(columns=tuple(c.strip() for c in args.columns.split(",")), delimiter=args.delimiter,
                       angle_unit=args.angle_unit)
    return ConvertOptions(
        adjusted=args.adjusted,
        pixel_size_mm=_positive(args.pixel_size, "--pixel-size"),
        image_sigma_px=_positive(args.image_sigma, "--image-sigma"),
        free=tuple(n.strip() for n in args.free.split(",") if n.strip()) if args.free else (),
        name=args.name,
        ground_points=Path(args.ground_points) if args.ground_points else None,
        layout=layout,
        camera=args.camera,
        cameras_file=Path(args.cameras) if args.cameras else None,
        gnss_sigma_m=_positive(args.gnss_sigma, "--gnss-sigma"),
        imu_sigma_deg=_positive(args.imu_sigma, "--imu-sigma"),
        control_sigma_m=_floats(args.control_sigma, 2, "--control-sigma"),
        patb_matrix=args.patb_matrix,
    )


def command_convert(args) -> int:
    from ..cli import EXIT_OK, run_guarded
    from ..exchange.conversions import convert, write_conversion

    def action():
        conversion = convert(args.source, args.target, args.from_format, args.to_format, _options(args))
        written = write_conversion(conversion, overwrite=args.overwrite)
        for note in conversion.notes:
            print(f"note: {note}", file=sys.stderr)
        print(f"converted {args.source} ({conversion.source_format}) to {conversion.folder} "
              f"({conversion.target_format}): {', '.join(p.name for p in written)}")
        return EXIT_OK

    return run_guarded(action)


def register(commands, simulate_kinds) -> None:
    """Add ``pushbroom convert FROM TO [options]``."""
    from ..exchange.conversions import FORMATS
    from ..exchange.opk_text import ANGLE_UNITS, DELIMITERS
    from ..exchange.patb import MATRIX_CONVENTIONS

    p = commands.add_parser(
        "convert", help="convert a frame project to or from a COLMAP model, an omega-phi-kappa text file or PAT-B files",
        description="Convert between a frame project folder and the exchange formats (docs/exchange-formats.md). "
                    "One side is always a project folder; formats are detected from the files where unambiguous.")
    p.add_argument("source", metavar="FROM", help="project folder, COLMAP model folder, OPK text file, or PAT-B "
                                                  "folder or file (.im, .con, .ori)")
    p.add_argument("target", metavar="TO", help="project folder, COLMAP model folder, OPK file (.opk, .txt, .csv) or "
                                                "PAT-B folder")
    p.add_argument("--from-format", choices=FORMATS, help="format of FROM (default: detected)")
    p.add_argument("--to-format", choices=FORMATS, help="format of TO (default: project from an exchange format; from a "
                                                        "project, detected from TO where it shows)")
    p.add_argument("--adjusted", action="store_true", help="from a project: its adjusted results in out/ (default: "
                                                           "the input)")
    p.add_argument("--overwrite", action="store_true", help="replace files that exist in TO (default: refuse)")
    g = p.add_argument_group("COLMAP to project")
    g.add_argument("--pixel-size", type=float, help="pixel size in mm (COLMAP has none; default 0.001)")
    g.add_argument("--image-sigma", type=float, default=0.5, help="[defaults] image_sigma in px (default 0.5)")
    g.add_argument("--ground-points", help="a ground_points.csv whose control and check points join the block")
    g.add_argument("--free", help="comma-separated interior parameters every camera estimates, e.g. "
                                  "focal_length,principal_point,k1 (default: none)")
    g.add_argument("--name", help="name of the block (default: from the source)")
    g = p.add_argument_group("omega-phi-kappa text files")
    g.add_argument("--columns", default="image,x,y,z,omega,phi,kappa",
                   help="fields in order (image, camera, x, y, z, omega, phi, kappa, sigma_x ... sigma_kappa, skip); "
                        "default image,x,y,z,omega,phi,kappa")
    g.add_argument("--delimiter", choices=tuple(DELIMITERS), default="auto", help="field delimiter (default auto)")
    g.add_argument("--angle-unit", choices=tuple(ANGLE_UNITS), default="deg", help="unit of the angles (default deg)")
    g.add_argument("--gnss-sigma", type=float, help="sigma of every position in m (GNSS observations; default: free)")
    g.add_argument("--imu-sigma", type=float, help="sigma of every angle in degrees (IMU observations; default: free)")
    g = p.add_argument_group("omega-phi-kappa and PAT-B to project")
    g.add_argument("--camera", help="camera id of every image (default: the only camera)")
    g.add_argument("--cameras", help="TOML file of [[cameras]] tables for a TO without project.toml (written with them)")
    g.add_argument("--control-sigma", default="0.01,0.01", help="PAT-B control: sigma XY,Z in m (default 0.01,0.01)")
    g.add_argument("--patb-matrix", choices=MATRIX_CONVENTIONS, default="object_from_image",
                   help="PAT-B orientations: the matrix rotates image into object space (default), or the reverse")
    p.set_defaults(func=command_convert)
