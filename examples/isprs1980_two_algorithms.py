"""The two bundle-adjustment algorithms of the ISPRS 1980 paper as two configurations of one core.

A synthetic block stands in for space photography with poor control: control coordinates are
"read from a map" by rounding them to the nearest ``ROUND_M`` metres, and enter the adjustment as
weighted observations with sigma = ROUND_M / sqrt(12) (the standard deviation of a rounding
error).  The camera's focal length is known only roughly.

- First algorithm: camera (interior) parameters unknown, control coordinates weighted
  observations, pass points unknown.
- Second algorithm: the camera parameters also enter as weighted observations, here with the
  posterior of the first run (as the paper did with the SKYLAB camera).

Both runs print the paper's Table 2 layout: RMSE and AVMR (absolute value of the maximum
residual) of control and pass points, against the true coordinates, in metres.

Run:  python examples/isprs1980_two_algorithms.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from frame.adjustment.accuracy import difference_table
from frame.bundle import adjust_block
from pushbroom.project import read_project
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block

ROUND_M = 5.0
WRONG_FOCAL_LENGTH_MM = 120.4  # the true one is 120.0


def table_row(label, result, truth):
    index = {p: i for i, p in enumerate(truth.point_ids)}
    true_xyz = truth.point_xyz_true[[index[p] for p in result.bundle.point_ids]]
    control = result.bundle.point_role == "control"
    passes = ~control
    c = difference_table(result.points_xyz[control], true_xyz[control])
    p = difference_table(result.points_xyz[passes], true_xyz[passes])
    cells = [c["rmse"][a] for a in "xyz"] + [c["max_abs"][a] for a in "xyz"]
    cells += [p["rmse"][a] for a in "xyz"] + [p["max_abs"][a] for a in "xyz"]
    return f"{label:<22s}" + "".join(f"{v:7.2f}" for v in cells)


def main():
    folder = Path(tempfile.mkdtemp(prefix="isprs1980-")) / "block"
    spec = FrameBlockSpec(strips=4, images_per_strip=10, control_points=28, check_points=20, gnss_imu=False, seed=1980)
    truth = simulate_frame_block(spec, folder)
    block = read_project(folder)

    # Control "from a map": rounded coordinates, weighted by the rounding error's sigma.
    gp = block.ground_points
    control = gp.role == "control"
    gp.xyz[control] = np.round(gp.xyz[control] / ROUND_M) * ROUND_M
    gp.sigma[control] = ROUND_M / np.sqrt(12.0)
    index = {p: i for i, p in enumerate(truth.point_ids)}
    rounded_error = gp.xyz[control] - truth.point_xyz_true[[index[p] for p in gp.ids[control]]]
    print(f"control coordinates rounded to {ROUND_M:g} m: RMSE of the rounding "
          f"{np.sqrt(np.mean(rounded_error**2, axis=0)).round(2)} m (expected {ROUND_M / np.sqrt(12):.2f})")

    camera = block.cameras[spec.camera_id]
    camera.focal_length_mm = WRONG_FOCAL_LENGTH_MM
    camera.interior_sigma_mm = np.array([np.nan, np.nan, np.nan])  # first algorithm: unknowns
    first = adjust_block(block)
    f1, s1 = first.interior[0], first.interior_sigma[0]
    print(f"first algorithm:  f = {f1[0]:.4f} +- {s1[0]:.4f} mm, x0 = {f1[1]:.4f} +- {s1[1]:.4f}, "
          f"y0 = {f1[2]:.4f} +- {s1[2]:.4f} (true f = 120.0000), sigma0 = {first.sigma0:.3f}")

    camera.focal_length_mm, camera.principal_point_mm = f1[0], (f1[1], f1[2])
    camera.interior_sigma_mm = s1.copy()  # second algorithm: weighted observations
    second = adjust_block(block)
    f2, s2 = second.interior[0], second.interior_sigma[0]
    print(f"second algorithm: f = {f2[0]:.4f} +- {s2[0]:.4f} mm, sigma0 = {second.sigma0:.3f}")

    print("\n" + " " * 22 + "".join(f"{h:^21s}" for h in ("RMSE control", "AVMR control", "RMSE pass", "AVMR pass")))
    print(" " * 22 + "".join(f"{a:>7s}" for a in ["X", "Y", "Z"] * 4))
    print(table_row("first algorithm", first, truth))
    print(table_row("second algorithm", second, truth))


if __name__ == "__main__":
    main()
