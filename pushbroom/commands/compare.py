"""``pushbroom compare PROJECT``: rigorous and empirical models fitted to the same control.

PROJECT is a frame project or a pushbroom (line-scanner) project.  Every model of ``--models`` is fitted with each number of control points of
``--control-counts`` (well distributed, or ``--repeat N`` random draws per count) and evaluated
at the project's check points; the tables (RMSE and AVMR per axis, control and check, metres
and pixels) are printed and written to ``compare.txt``, every run to ``compare.csv``, and, with
matplotlib (extra ``plots``), the figures ``rmse_vs_control.png`` and ``residual_vectors.png``.
Output folder: ``--out`` (default PROJECT/out/compare), written atomically.
"""

from __future__ import annotations

import sys
from pathlib import Path

from frame.errors import InputError

__all__ = ["register", "command_compare", "parse_list", "parse_floats"]

DEFAULT_MODELS = "rigorous,dlt,affine,poly2d"
DEFAULT_COUNTS = "3,7,14,21,28"


def parse_list(text: str, option: str, integer: bool = False) -> list:
    """Comma-separated values of ``option``; integers when ``integer``."""
    items = [item.strip() for item in str(text).split(",") if item.strip()]
    if not items:
        raise InputError(f"{option}: expected a comma-separated list, found {text!r}")
    if not integer:
        return items
    out = []
    for item in items:
        try:
            value = int(item)
        except ValueError:
            raise InputError(f"{option}: expected integers, found {item!r}") from None
        if value < 1:
            raise InputError(f"{option}: expected positive integers, found {value}")
        out.append(value)
    return out


def parse_floats(text: str, option: str, count: int) -> tuple:
    """``count`` comma-separated numbers of ``option``."""
    items = [item.strip() for item in str(text).split(",")]
    try:
        values = tuple(float(item) for item in items)
    except ValueError:
        raise InputError(f"{option}: expected {count} comma-separated numbers, found {text!r}") from None
    if len(values) != count:
        raise InputError(f"{option}: expected {count} comma-separated numbers, found {len(values)} in {text!r}")
    return values


def _compare(args) -> int:
    from ..cli import EXIT_OK
    from ..compare import block_kind, compare_block, resolve_models
    from ..compare.figures import MISSING_MESSAGE, figure_files, figures_available
    from ..compare.tables import runs_csv, text_report
    from ..project import read_project, write_files_atomically

    models = parse_list(args.models, "--models")
    counts = parse_list(args.control_counts, "--control-counts", integer=True)
    if args.repeat is not None and args.repeat < 1:
        raise InputError(f"--repeat: expected a positive integer, found {args.repeat}")
    project = Path(args.project)
    origin = None
    if args.local_origin is not None:
        origin = parse_floats(args.local_origin, "--local-origin", 3)
    block = read_project(project)
    if block.satellite is not None:  # comparing only the other images would hide the satellite ones
        raise InputError(f"{project}: satellite blocks are read but not yet compared ({len(block.satellite.images)} "
                         "satellite image(s) in satellite_images.csv)")
    entries = resolve_models(models, block_kind(block))
    out = Path(args.out) if args.out else project / "out" / "compare"
    if args.round_control is not None and not (args.round_control > 0):
        raise InputError(f"--round-control: expected a positive number of metres, found {args.round_control}")
    comparison = compare_block(block, entries, counts, repeat=args.repeat, seed=args.seed,
                               round_control=args.round_control, local_origin=origin,
                               rpc_refinement=args.rpc_refinement, rpc_max_fit_error_px=args.rpc_max_fit_error_px,
                               progress=None if args.quiet else (lambda m: print(m, file=sys.stderr)))
    report = text_report(comparison)
    files = {"compare.txt": report, "compare.csv": runs_csv(comparison)}
    if figures_available():
        files.update(figure_files(comparison))
    write_files_atomically(out, files)
    if not args.quiet:
        sys.stdout.write(report)
        print(f"comparison written to {out}: {', '.join(sorted(files))}", file=sys.stderr)
    if not figures_available():
        print(f"pushbroom compare: {MISSING_MESSAGE}", file=sys.stderr)
    return EXIT_OK


def command_compare(args) -> int:
    from ..cli import run_guarded

    return run_guarded(lambda: _compare(args))


def register(commands, simulate_kinds) -> None:
    """Add ``compare`` to the sub-commands."""
    p = commands.add_parser("compare", help="fit rigorous and empirical models with 3, 7, ... control points and "
                                            "compare them at the check points")
    p.add_argument("project", help="project folder (docs/project-format.md); its control points are the pool, its check "
                                   "points the evaluation")
    p.add_argument("--models", default=DEFAULT_MODELS,
                   help=f"comma-separated models (default {DEFAULT_MODELS}; also rpc, poly2d1, poly2d2)")
    p.add_argument("--control-counts", default=DEFAULT_COUNTS,
                   help=f"comma-separated numbers of control points (default {DEFAULT_COUNTS})")
    p.add_argument("--repeat", type=int, default=None,
                   help="random control sets: N draws per count (default: one well-distributed set)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random draws")
    p.add_argument("--round-control", type=float, default=None, metavar="METRES",
                   help="round the control coordinates to this step before fitting (map control, ISPRS 1980 "
                        "Table 2); errors are computed against the unrounded coordinates")
    p.add_argument("--rpc-refinement", choices=("shift", "shift_drift", "affine"), default="affine",
                   help="image-space correction of the rpc model estimated from the control (default affine)")
    p.add_argument("--rpc-max-fit-error-px", type=float, default=0.5, metavar="PX",
                   help="an image's RPC whose fit to its a priori model errs by more (check grid maximum) is unusable "
                        "and left out of the rpc model, with the reason (default 0.5, as rpc fit --max-error-px)")
    p.add_argument("--local-origin", metavar="LON,LAT,H", default=None,
                   help="rpc on a crs-local project: the geodetic position assumed for the origin of the local "
                        "east-north-up coordinates (default 0,45,0)")
    p.add_argument("--out", help="output folder (default PROJECT/out/compare)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors and warnings (no progress, no tables)")
    p.set_defaults(func=command_compare)
