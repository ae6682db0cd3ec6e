"""Benchmark of the line-scanner model: project() throughput and a large pushbroom block adjustment.

1. ``project()`` of N ground points into one CCD line image of a strip whose trajectory is the
   ``gnss_imu`` model (interpolated 200 Hz GNSS/IMU + corrections + boresight), the line image's
   :class:`pushbroom.linesensor.LineSensorModel` (:func:`pushbroom.linescan.line_image_model`):
   points per second, best of ``--repeat`` runs; the same with a calibrated sensor (every CCD
   line offset, scaled, rotated and bent, focal length changed:
   :mod:`pushbroom.linescan.calibration`).  ``benchmarks/line_sensor.py`` measures the same search
   on satellite images too, against its peers.
2. The adjustment of a simulated block of 10 strips x 3 lines with about 100,000 tie points
   (``gnss_imu``, offset + drift per strip, boresight, 4 corner control points): time to build the
   problem, the solver's split into Jacobian, normal equations and linear solve, covariances and
   the rest.

Writes ``benchmarks/results/linescan.json``.  Run:  python benchmarks/linescan.py [--quick]
[--part project|adjustment] (one part only: its entry of the existing results file is replaced,
the other kept).  From a checkout other than the installed one, run it with PYTHONPATH=. so that
the checkout's code is measured.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from pushbroom.linescan.bundle import adjust_linescan_block, build_linescan_bundle
from pushbroom.linescan.calibration import LineCalibration
from pushbroom.linescan.image_model import line_image_model
from pushbroom.linesensor.ground_to_image import compiled_available
from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block


def bench_project(n_points: int, repeat: int) -> dict:
    sim = simulate_ads_block(AdsBlockSpec(strips=1, tie_spacing_m=400.0, check_points=2))
    bundle = build_linescan_bundle(sim.block)
    trajectory = bundle.model.trajectory(0)
    sensor = sim.block.sensors["ads"]
    rng = np.random.default_rng(1)
    xyz = np.column_stack([rng.uniform(0, 2000, n_points), rng.uniform(-1200, 1200, n_points),
                           rng.uniform(280, 320, n_points)])
    time0 = float(sim.block.images.time0_s[1])
    calibrated = sensor.with_calibration(62.52, {
        line: LineCalibration(0.002, -0.001, 30e-6, np.radians(0.01), 0.004, -0.002) for line in sensor.lines})
    # compiled_kernels: the compiled ground-to-image search (else its numpy twin).  The line image is
    # a LineSensorModel (its certified pose and detector tables are built on the first call, timed
    # apart as tables_seconds); benchmarks/line_sensor.py compares it with its peers.
    out = {"points": n_points, "repeat": repeat, "compiled_kernels": compiled_available()}
    for name, which in (("", sensor), ("_calibrated", calibrated)):
        model = line_image_model(which, "N02", time0, trajectory)
        started = time.perf_counter()
        model.project(xyz[:10])
        tables = time.perf_counter() - started
        best = np.inf
        for _ in range(repeat):
            started = time.perf_counter()
            result = model.project(xyz)
            best = min(best, time.perf_counter() - started)
        out.update({f"seconds_best{name}": best, f"points_per_second{name}": n_points / best,
                    f"fraction_ok{name}": float(np.mean(result.ok)), f"tables_seconds{name}": tables})
    return out


def bench_adjustment(strips: int, length_m: float, tie_spacing_m: float) -> dict:
    started = time.perf_counter()
    sim = simulate_ads_block(AdsBlockSpec(strips=strips, length_m=length_m, tie_spacing_m=tie_spacing_m,
                                          check_points=50))
    simulate_s = time.perf_counter() - started
    started = time.perf_counter()
    bundle = build_linescan_bundle(sim.block)
    build_s = time.perf_counter() - started
    result = adjust_linescan_block(sim.block, bundle=bundle)
    solver = result.summary.seconds
    tie = int(np.sum(bundle.point_role == "tie"))
    return {
        "strips": strips, "lines_per_strip": 3, "tie_points": tie, "points": int(len(bundle.point_ids)),
        "image_observations": int(len(bundle.line_obs["point"])),
        "reduced_unknowns": int(sum(p.free.sum() for p in bundle.problem.parameter_sets.values() if not p.eliminate)),
        "simulate_seconds": simulate_s, "build_seconds": build_s,
        "adjust_seconds_after_build": result.seconds,
        "solver_seconds": {k: float(v) for k, v in solver.items()},
        "iterations": result.iterations, "converged": result.converged, "sigma0": result.sigma0,
        "check_rmse_gsd": {k: v / sim.gsd_m for k, v in result.check["rmse"].items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (a smoke test)")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "linescan.json"))
    parser.add_argument("--part", choices=("all", "project", "adjustment"), default="all",
                        help="run one part only and replace its entry in --out (default: both)")
    args = parser.parse_args()
    out = Path(args.out)
    doc = json.loads(out.read_text()) if args.part != "all" and out.exists() else {}
    doc["machine"] = {"python": platform.python_version(), "processor": platform.processor() or platform.machine(),
                      "cpus": os.cpu_count(), "load_average": os.getloadavg()}
    if args.part in ("all", "project"):
        doc["project"] = bench_project(50_000, 2) if args.quick else bench_project(500_000, 3)
        doc["project"]["load_average"] = os.getloadavg()
    if args.part in ("all", "adjustment"):
        doc["adjustment"] = bench_adjustment(3, 1000.0, 100.0) if args.quick else bench_adjustment(10, 4000.0, 20.5)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2) + "\n")
    print(json.dumps(doc, indent=2))


if __name__ == "__main__":
    main()
