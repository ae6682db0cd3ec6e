"""The ``pushbroom`` command line: it only wires reader, adjustment and writers together.

Exit codes (docs/project-format.md): 0 success; 1 the adjustment ran but did not converge (results are still
written); 2 bad input (nothing written); 3 the block is not solvable as given.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from importlib import import_module, resources
from pathlib import Path

import numpy as np

from frame.errors import InputError, NotSolvableError, OrientationError

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT, EXIT_NOT_SOLVABLE = 0, 1, 2, 3


def _adjust(project: Path, out: Path, quiet: bool) -> int:
    """Read a project, adjust it with every kind of image it holds (frame, pushbroom strips, satellite), write every output."""
    from frame.bundle import BundleOptions

    from .block_adjustment import adjust_project_block
    from .linescan.block import LinescanBlock
    from .project import read_project, write_files_atomically

    block = read_project(project)
    options = BundleOptions.from_settings(block.settings)
    options.solver.progress = True
    satellite = getattr(block, "satellite", None)
    parts = []
    if isinstance(block, LinescanBlock):
        from .project.linescan_outputs import linescan_result_files as result_files

        parts.append(f"{len(block.strips)} strips, {len(block.images)} line images ({block.trajectory.model})")
        frame = block.frame
    else:
        from .project.outputs import result_files

        frame = block
    if frame is not None and len(frame.images):
        parts.append(f"{len(frame.images)} frame images")
    if satellite is not None:
        parts.append(f"{len(satellite.images)} satellite images")
    n_obs = len(block.observations) + (len(block.frame.observations) if isinstance(block, LinescanBlock)
                                       and block.frame is not None else 0) + (
        len(satellite.observations) if satellite is not None else 0)
    if not quiet:
        print(f"adjusting {block.name!r}: {', '.join(parts)}, {n_obs} image observations", file=sys.stderr)
    result = adjust_project_block(block, options)
    files = result_files(result)
    write_files_atomically(out, files)
    if not quiet:
        sys.stdout.write(files["report.txt"])
        print(f"results written to {out}", file=sys.stderr)
    return EXIT_OK if result.converged else EXIT_NOT_CONVERGED


def _run(action) -> int:
    try:
        return action()
    except NotSolvableError as exc:
        print(f"pushbroom: not solvable: {exc}", file=sys.stderr)
        return EXIT_NOT_SOLVABLE
    except (InputError, OrientationError) as exc:
        print(f"pushbroom: bad input: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def command_adjust(args) -> int:
    project = Path(args.project)
    out = Path(args.out) if args.out else project / "out"
    return _run(lambda: _adjust(project, out, quiet=args.quiet))


def command_demo(args) -> int:
    """Adjust a bundled demo block (a copy of it, so the package stays untouched)."""
    kind, name, prefix = ("ADS", "demo_ads", "pushbroom-demo-ads-") if args.ads else ("frame", "demo_frame", "pushbroom-demo-")
    source = resources.files("pushbroom") / "data" / name
    work = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix=prefix))
    project = work / "project"
    with resources.as_file(source) as folder:
        shutil.copytree(folder, project, dirs_exist_ok=True, ignore=shutil.ignore_patterns("out", "truth"))
    print(f"demo: bundled {kind} block copied to {project}", file=sys.stderr)
    return _run(lambda: _adjust(project, project / "out", quiet=False))


class DefaultsShownFormatter(argparse.HelpFormatter):
    """Help that states every option's default: ``(default: ...)`` after its help, lists as their
    values, an empty list as ``none``; not for flags (default False), options without a default
    (None) and required ones."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if (not action.option_strings or action.required or default is None or default is False
                or default is argparse.SUPPRESS or "%(default)" in text):
            return text
        if isinstance(default, (list, tuple)):
            shown = " ".join(str(v) for v in default) if default else "none"
        else:
            shown = str(default)
        return f"{text} (default: {shown.replace('%', '%%')})"


def figures_text(figures: dict) -> str:
    """``name value, ...`` of a simulator's figures: numbers to 6 significant digits (307.2, not
    307.20000000000005), whole numbers and text as they are; other values left out."""
    parts = []
    for name, value in figures.items():
        if isinstance(value, bool) or isinstance(value, (int, np.integer)) or isinstance(value, str):
            parts.append(f"{name} {value}")
        elif isinstance(value, (float, np.floating)):
            parts.append(f"{name} {float(value):.6g}")
    return ", ".join(parts)


def command_simulate(args) -> int:
    from .simulate import FrameBlockSpec, simulate_frame_block

    def action():
        spec = FrameBlockSpec(
            strips=args.strips,
            images_per_strip=args.images_per_strip,
            points_per_image=args.points_per_image,
            control_points=args.control_points,
            check_points=args.check_points,
            sigma_px=args.sigma_px,
            gnss_imu=not args.no_gnss_imu,
            gnss_sigma_m=args.gnss_sigma,
            imu_sigma_deg=args.imu_sigma,
            blunders=args.blunders,
            lever_arm_m=tuple(args.lever_arm),
            imu_boresight_deg=tuple(args.boresight),
            gnss_strip_shift_m=args.strip_shift,
            gnss_strip_drift_m_s=args.strip_drift,
            gnss_imu_free=tuple(args.free),
            strip_correction=args.strip_correction,
            seed=args.seed,
        )
        block = simulate_frame_block(spec, Path(args.out))
        stats = block.stats if isinstance(block.stats, dict) else {}
        print(f"simulated frame block written to {args.out} (truth in {Path(args.out) / 'truth'}): "
              + figures_text(stats))
        return EXIT_OK

    return _run(action)


#: Modules of further commands: each has ``register(subparsers)`` adding its parser(s) with
#: ``set_defaults(func=...)``; their functions return an exit code and may use ``run_guarded``.
COMMAND_MODULES: list = [
    "pushbroom.commands.ads",
    "pushbroom.commands.bal",
    "pushbroom.commands.compare",
    "pushbroom.commands.convert",
    "pushbroom.commands.georef",
    "pushbroom.commands.ortho",
    "pushbroom.commands.rpc",
    "pushbroom.commands.satellite_block",
]


def run_guarded(action) -> int:
    """Run ``action()`` mapping the library's errors to the exit codes of docs/project-format.md."""
    return _run(action)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pushbroom",
        description="Orientation of pushbroom, satellite and frame images: block adjustment with one sparse core.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("adjust", help="adjust a project folder (frame or pushbroom) and write its results")
    p.add_argument("project", help="project folder (project.toml and CSV files)")
    p.add_argument("--out", help="output folder (default PROJECT/out)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors and warnings (no progress, no report)")
    p.set_defaults(func=command_adjust)

    p = sub.add_parser("demo", help="adjust the bundled example block and print its report")
    p.add_argument("--out", help="work folder (default: a new temporary folder)")
    p.add_argument("--ads", action="store_true", help="adjust the bundled three-line ADS block instead")
    p.set_defaults(func=command_demo)

    p = sub.add_parser("simulate", help="write a synthetic block with its truth")
    kinds = p.add_subparsers(dest="kind", required=True)  # `simulate KIND`: modules add kinds too
    f = kinds.add_parser("frame", help="an aerial frame block: strips with 60/30 overlap",
                         description="Write a synthetic aerial frame block (a DMC camera at GSD 10 cm, 60 % "
                                     "forward and 30 % side overlap, sine-wave terrain) with its truth in OUT/truth.",
                         formatter_class=DefaultsShownFormatter)
    f.add_argument("--out", required=True, help="project folder to write")
    f.add_argument("--strips", type=int, default=4, help="parallel strips, flown alternately in opposite directions")
    f.add_argument("--images-per-strip", type=int, default=10, help="images of each strip")
    f.add_argument("--points-per-image", type=float, default=100,
                   help="tie-point grid density: grid points per image footprint")
    f.add_argument("--control-points", type=int, default=8,
                   help="full control points: block corners, strip ends, then inside and random")
    f.add_argument("--check-points", type=int, default=20, help="check points, stratified random over the block")
    f.add_argument("--sigma-px", type=float, default=0.5, help="image noise (px)")
    f.add_argument("--gnss-sigma", type=float, default=0.05, help="GNSS position noise (m)")
    f.add_argument("--imu-sigma", type=float, default=0.005, help="IMU attitude noise (deg)")
    f.add_argument("--no-gnss-imu", action="store_true", help="approximate EO only (no EO observations)")
    f.add_argument("--blunders", type=int, default=0, help="image observations to corrupt by 20 px")
    f.add_argument("--lever-arm", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("X", "Y", "Z"),
                   help="GNSS antenna in the camera's image system (m); images.csv then holds the antenna ([gnss_imu])")
    f.add_argument("--boresight", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("OMEGA", "PHI", "KAPPA"),
                   help="IMU boresight (deg, M = dM M_imu); images.csv then holds the IMU's attitude")
    f.add_argument("--strip-shift", type=float, default=0.0, metavar="M", help="sigma of each strip's GNSS shift (m)")
    f.add_argument("--strip-drift", type=float, default=0.0, metavar="M_S", help="sigma of each strip's GNSS drift (m/s)")
    f.add_argument("--free", nargs="*", default=[], choices=("lever_arm", "boresight"),
                   help="written free in [gnss_imu] (a priori zero) instead of known at the true values")
    f.add_argument("--strip-correction", choices=("none", "shift", "shift_drift"), default="none",
                   help="[gnss_imu] strip_correction written")
    f.add_argument("--seed", type=int, default=1, help="seed of the random numbers (the same seed, the same block)")
    f.set_defaults(func=command_simulate)
    for module_name in COMMAND_MODULES:
        import_module(module_name).register(sub, kinds)  # (commands, simulate kinds)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
