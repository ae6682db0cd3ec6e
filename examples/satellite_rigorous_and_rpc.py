"""Adjust one simulated satellite triplet twice: rigorously (orbit corrections) and by RPCs (image-space shifts).

The views (``pushbroom.simulate.satellite_block``): three images of one target at pitch -20, 0
and 20 degrees from a 630 km orbit, 3000 x 3000 px at 0.8 m, 64 ground points, 4 corner control
points (1 cm) and 8 check points, 0.1 px image noise.

- rigorous: the views' line-sensor models carry attitude biases of ~2e-5 rad (about 16 m on the
  ground); the adjustment estimates 3 bias angles per image (``correction = "attitude"``);
- RPC: an RPC00B fitted to each view, the measurements shifted by up to 3 px; the adjustment
  estimates a shift per image (``correction = "shift"``).

Printed: the biases recovered against the truth in units of their posterior sigmas, the check
points' RMSE and the RPC00B exports' errors.

Run:  python examples/satellite_rigorous_and_rpc.py
"""

from __future__ import annotations

import numpy as np

from frame.block import FrameBlock, GroundPointTable, ImageObservationTable, ImageTable
from pushbroom.block_adjustment import adjust_project_block
from pushbroom.satellite.block import SatelliteImages, SatelliteImageTable, SatelliteSensorSpec
from pushbroom.simulate.satellite_block import SatelliteBlockSpec, simulate_satellite_block


def block_of(sim, correction):
    """A FrameBlock of the simulated satellite images (no frame images), 4 control and 8 check points."""
    obs = sim.observations
    n = sim.spec.grid
    control = [0, n - 1, n * (n - 1), n * n - 1]
    check = [k for k in range(len(sim.point_ids)) if k not in control][::7][:8]
    rows = control + check
    satellite = SatelliteImages(
        {"sat": SatelliteSensorSpec("sat", sim.spec.kind, correction)},
        SatelliteImageTable(np.array(sim.image_ids), np.array(["sat"] * len(sim.image_ids)), [None] * 3, sim.models),
        ImageObservationTable(np.array([o[0] for o in obs]), np.array([o[1] for o in obs]),
                              np.array([[o[2], o[3]] for o in obs]), np.full(len(obs), np.nan)))
    empty = ImageTable(np.zeros(0, str), np.zeros(0, str), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
                       np.zeros((0, 3)))
    return FrameBlock(
        name=f"simulated {sim.spec.kind} triplet", crs="EPSG:4979", cameras={}, images=empty,
        ground_points=GroundPointTable(sim.point_ids[rows], sim.ground_xyz[rows],
                                       np.where(np.arange(len(rows))[:, None] < 4, 0.01, np.nan) * np.ones((1, 3)),
                                       np.array(["control"] * 4 + ["check"] * len(check))),
        observations=ImageObservationTable(np.zeros(0, str), np.zeros(0, str), np.zeros((0, 2)), np.zeros(0)),
        default_image_sigma_px=sim.spec.noise_px, computation_frame=sim.frame, satellite=satellite)


def main():
    for kind, correction in (("satellite", "attitude"), ("rpc", "shift")):
        sim = simulate_satellite_block(SatelliteBlockSpec(kind=kind, correction=correction, seed=2))
        result = adjust_project_block(block_of(sim, correction))
        part = result.components["satellite"]
        print(f"\n{kind} images, correction {correction!r}: sigma0 {result.sigma0:.3f}, "
              f"{result.iterations} iterations, image RMSE {result.image_residuals['rmse_px']:.3f} px")
        print("  check points RMSE (m): " + ", ".join(f"{a} {v:.3f}" for a, v in result.check["rmse"].items()))
        for image, truth in zip(part.images, sim.truth):
            true = truth.as_vector() if hasattr(truth, "as_vector") else np.asarray(truth)
            free = image.free
            z = (image.values[free] - true[free]) / image.sigma[free]
            names = [n for n, f in zip(image.names, free) if f]
            print(f"  {image.id}: " + ", ".join(f"{n} {v:+.3e} (true {t:+.3e}, {zz:+.1f} sigma)" for n, v, t, zz in
                                                 zip(names, image.values[free], true[free], z))
                  + f"; RPC00B export max error {image.rpc_error_px:.2g} px")


if __name__ == "__main__":
    main()
