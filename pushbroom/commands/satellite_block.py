"""``pushbroom simulate satellite --out DIR``: a block of satellite images over one target, with its truth.

Three views of one target (pitch -20, 0, 20 degrees by default) written as a project folder
(:func:`pushbroom.simulate.satellite_block.write_satellite_project`): RPC images (``--kind rpc``,
RPB files with image-space biases) or rigorous images (``--kind satellite``, CSM ISDs with orbit
corrections), control and check points; ``pushbroom adjust DIR`` recovers the biases (truth in
``DIR/truth/satellite_truth.csv``).
"""

from __future__ import annotations

from pathlib import Path

from ..cli import EXIT_OK, DefaultsShownFormatter, run_guarded

__all__ = ["register"]

_CORRECTIONS = {"rpc": ("shift", "shift_drift", "affine"), "satellite": ("attitude", "attitude_rate", "attitude_position")}


def command_simulate_satellite(args) -> int:
    from frame.errors import InputError

    from ..simulate.satellite_block import SatelliteBlockSpec, write_satellite_project

    def action():
        correction = args.correction or _CORRECTIONS[args.kind][0]
        if correction not in _CORRECTIONS[args.kind]:
            raise InputError(f"--correction: expected one of {', '.join(_CORRECTIONS[args.kind])} for --kind {args.kind}, "
                             f"found {correction!r}")
        if args.grid < 3:
            raise InputError(f"--grid: expected at least 3 points per side, found {args.grid}")
        spec = SatelliteBlockSpec(kind=args.kind, correction=correction, pitch_deg=tuple(args.pitch),
                                  target_lon_deg=args.lon, target_lat_deg=args.lat, grid=args.grid,
                                  noise_px=args.sigma_px, seed=args.seed)
        sim = write_satellite_project(Path(args.out), spec, check_points=args.check_points)
        print(f"simulated {args.kind} block written to {args.out} (truth in {Path(args.out) / 'truth'}): "
              f"{len(sim.image_ids)} images, {len(sim.point_ids)} points, {len(sim.observations)} image points, "
              f"correction {correction}")
        return EXIT_OK

    return run_guarded(action)


def register(commands, simulate_kinds) -> None:
    """Add ``simulate satellite``."""
    p = simulate_kinds.add_parser("satellite", help="satellite images (RPC or rigorous) of one target with known biases",
                                  description="Write a block of satellite views of one target with known biases, and "
                                              "its truth in OUT/truth.", formatter_class=DefaultsShownFormatter)
    p.add_argument("--out", required=True, help="project folder to write")
    p.add_argument("--kind", choices=("rpc", "satellite"), default="rpc",
                   help="rpc: RPB files with image-space biases; satellite: CSM ISDs with orbit corrections")
    p.add_argument("--correction", help="the correction of the sensor (rpc: shift, shift_drift, affine; satellite: "
                                        "attitude, attitude_rate, attitude_position) (default: the first of the kind)")
    p.add_argument("--pitch", type=float, nargs="+", default=[-20.0, 0.0, 20.0], metavar="DEG",
                   help="pitch angle of each view (deg)")
    p.add_argument("--lon", type=float, default=13.5, help="target longitude (deg)")
    p.add_argument("--lat", type=float, default=39.75, help="target latitude (deg)")
    p.add_argument("--grid", type=int, default=8, help="ground points per side of the grid")
    p.add_argument("--check-points", type=int, default=8, help="ground points of the grid written as check points")
    p.add_argument("--sigma-px", type=float, default=0.1, help="image noise (px)")
    p.add_argument("--seed", type=int, default=1, help="seed of the random numbers (the same seed, the same block)")
    p.set_defaults(func=command_simulate_satellite)
