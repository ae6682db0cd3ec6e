"""``pushbroom simulate ads --out DIR``: a three-line ADS block with its truth (``DIR/truth``).

Pushbroom projects are adjusted by ``pushbroom adjust`` itself (:mod:`pushbroom.cli` picks the
model from the block the reader returns), and ``pushbroom demo --ads`` adjusts the bundled ADS
block.
"""

from __future__ import annotations

from pathlib import Path

from ..cli import EXIT_OK, DefaultsShownFormatter, figures_text, run_guarded

__all__ = ["register"]


def command_simulate_ads(args) -> int:
    from ..simulate.ads_block import AdsBlockSpec, simulate_ads_block, write_ads_project

    def action():
        options = dict(strips=args.strips, length_m=args.length, strip_spacing_m=args.strip_spacing,
                       height_m=args.height, tie_spacing_m=args.tie_spacing, check_points=args.check_points,
                       control_points=args.control_points, terrain_amplitude_m=args.relief,
                       sigma_px=args.sigma_px, boresight_deg=tuple(args.boresight), model=args.model, seed=args.seed)
        if args.bending or args.focal_error:
            from ..simulate.ads_block import bent_line_spec

            spec = bent_line_spec(args.bending, args.focal_error, **options)
        else:
            spec = AdsBlockSpec(**options)
        sim = simulate_ads_block(spec)
        write_ads_project(sim, Path(args.out))
        print(f"simulated ADS block written to {args.out} (truth in {Path(args.out) / 'truth'}): "
              + figures_text(sim.stats))
        return EXIT_OK

    return run_guarded(action)


def register(commands, simulate_kinds) -> None:
    """Add ``simulate ads``."""
    p = simulate_kinds.add_parser("ads", help="a three-line ADS block: strips with GNSS/IMU, control and check points",
                                  description="Write a synthetic three-line (ADS) block with its truth in OUT/truth.",
                                  formatter_class=DefaultsShownFormatter)
    p.add_argument("--out", required=True, help="project folder to write")
    p.add_argument("--strips", type=int, default=3, help="parallel strips")
    p.add_argument("--length", type=float, default=2000.0, help="ground length of the strips (m)")
    p.add_argument("--strip-spacing", type=float, default=1000.0, help="distance between strips (m)")
    p.add_argument("--height", type=float, default=2000.0, help="flying height above ground (m)")
    p.add_argument("--tie-spacing", type=float, default=120.0, help="tie point grid spacing (m)")
    p.add_argument("--check-points", type=int, default=20, help="check points, random over the block")
    p.add_argument("--control-points", type=int, default=4,
                   help="control points: the 4 block corners and, beyond 4, random ones over the block")
    p.add_argument("--relief", type=float, default=25.0, help="amplitude of the terrain's sine waves (m)")
    p.add_argument("--sigma-px", type=float, default=0.3, help="image noise (px)")
    p.add_argument("--boresight", type=float, nargs=3, default=(0.05, -0.04, 0.03), metavar=("OMEGA", "PHI", "KAPPA"),
                   help="true boresight misalignment (deg)")
    p.add_argument("--model", choices=("gnss_imu", "orientation_fixes", "polynomial"), default="gnss_imu",
                   help="trajectory model written to [trajectory]")
    p.add_argument("--seed", type=int, default=7, help="seed of the random numbers (the same seed, the same block)")
    p.add_argument("--bending", type=float, default=0.0, metavar="PX",
                   help="bend the CCD lines by about PX pixels at their ends (truth in truth/calibration.json)")
    p.add_argument("--focal-error", type=float, default=0.0, metavar="MM",
                   help="true focal length minus the nominal one (mm), e.g. 0.02")
    p.set_defaults(func=command_simulate_ads)
