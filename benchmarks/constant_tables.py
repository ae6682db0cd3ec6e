"""Constant sets against per-observation copies: memory and time of the RPC image-point residuals.

The RPC image-point kinds read each image's 90 RPC coefficients and 4 image-frame numbers (and,
in a computation frame, 12 numbers of the frame) from constant sets indexed by the observations
(:class:`frame.adjustment.problem.ConstantSet`).  The peer is the same equation with those numbers
copied into every observation's data row, as the kinds did before: 96 or 108 doubles per
observation instead of 2.  Both run in one process on the same observations; the ratios are
peer / constant sets.

Measured per layout: the bytes of the group's data and index arrays, the time to build them
(packing the rows), and the median time of one evaluation of residuals and Jacobians of the whole
group through the generated code (what every iteration of the solver pays).

    python benchmarks/constant_tables.py [--observations 400000] [--images 4] [--repeat 7]

Writes ``benchmarks/results/constant_tables.json``.  From a checkout other than the installed one,
run it with PYTHONPATH=. so that the checkout's code is measured.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import casadi as ca
import numpy as np

from frame.adjustment.data_layout import DataLayout
from frame.adjustment.manifolds import Euclidean
from frame.adjustment.problem import ConstantSet, ParameterSet, Problem, ResidualGroup, ResidualKind
from frame.rotation import rotation_from_elements_sx
from pushbroom.geodesy.crs import ComputationFrame, geodetic_from_ecef_sx, parse_crs
from pushbroom.rpc import RPC
from pushbroom.rpc.residuals import (COMPUTATION_FRAME_ROW, RPC_MODEL_ROW, RPC_POINT_DATA, corrected_projection_sx,
                                     rpc_frame_point_kind, rpc_model_rows)

HERE = Path(__file__).resolve().parent

#: The peer's data row: everything copied into every observation (the kinds' former layout).
COPIED = DataLayout([("observed", 2), ("rpc", 90), ("image_frame", 4), ("frame_from_ecef", 9), ("frame_origin", 3)])


def copied_kind() -> ResidualKind:
    """rpc_frame_point with every constant in the observation's data row (the peer)."""

    def residual(blocks, data):
        f = COPIED.fields(data)
        x = ca.mtimes(rotation_from_elements_sx(f.frame_from_ecef).T, blocks[1]) + f.frame_origin
        lon, lat, h = geodetic_from_ecef_sx(x[0], x[1], x[2])
        lon = f.rpc[83] + ca.fmod(lon - f.rpc[83] + 540.0, 360.0) - 180.0
        return corrected_projection_sx(blocks[0], f.rpc, f.image_frame, ca.vertcat(lon, lat, h)) - f.observed

    return ResidualKind("rpc_frame_point_copied", [Euclidean(6), Euclidean(3)], COPIED.size, residual)


def synthetic_rpc(rng, k: int) -> RPC:
    """An RPC about (lon 10.02 k, lat 45) with small terms of every order (all 80 coefficients used)."""
    line_num, line_den, samp_num, samp_den = (rng.normal(0, 1e-3, 20) for _ in range(4))
    samp_num[1], line_num[2], line_den[0], samp_den[0] = 1.0, -1.0, 1.0, 1.0
    return RPC(line_num=line_num, line_den=line_den, samp_num=samp_num, samp_den=samp_den, line_off=5000.0,
               samp_off=5000.0, lat_off=45.0, lon_off=10.0 + 0.02 * k, height_off=100.0, line_scale=5000.0,
               samp_scale=5000.0, lat_scale=0.05, lon_scale=0.05, height_scale=500.0)


def _median_seconds(function, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        function()
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def run(n_obs: int, n_images: int, repeat: int) -> dict:
    rng = np.random.default_rng(0)
    rpcs = [synthetic_rpc(rng, k) for k in range(n_images)]
    frame = ComputationFrame.enu_at(parse_crs("EPSG:4979"), 10.03, 45.0, 100.0)
    rotation, origin = frame.frame_from_ecef, frame.origin_ecef_m
    n_points = n_obs // 2
    points = np.column_stack([rng.uniform(-2000, 2000, n_points), rng.uniform(-2000, 2000, n_points),
                              rng.uniform(0, 200, n_points)])
    image = rng.integers(0, n_images, n_obs)
    point = rng.integers(0, n_points, n_obs)
    observed = rng.uniform(0, 10000, (n_obs, 2))
    out = {"observations": n_obs, "images": n_images, "repeat": repeat, "machine": platform.machine()}
    for layout in ("constant_sets", "copied"):
        problem = Problem()
        problem.add_parameter_set(ParameterSet("corrections", Euclidean(6), np.zeros((n_images, 6))))
        problem.add_parameter_set(ParameterSet("points", Euclidean(3), points, eliminate=True))
        started = time.perf_counter()
        if layout == "constant_sets":
            problem.add_constant_set(ConstantSet("rpc_models", rpc_model_rows(rpcs)))
            problem.add_constant_set(ConstantSet("computation_frame", COMPUTATION_FRAME_ROW.pack(
                1, frame_from_ecef=rotation.ravel(), frame_origin=origin)))
            group = ResidualGroup("rpc", rpc_frame_point_kind(), ["corrections", "points"], [image, point],
                                  RPC_POINT_DATA.pack(n_obs, observed=observed), 0.5,
                                  constant_sets=["rpc_models", "computation_frame"],
                                  constant_indices=[image, np.zeros(n_obs, dtype=np.int64)])
            stored = group.data.nbytes + sum(i.nbytes for i in group.constant_indices) + sum(
                c.values.nbytes for c in problem.constant_sets.values())
        else:
            rows = rpc_model_rows(rpcs)[image]
            data = COPIED.pack(n_obs, observed=observed, rpc=rows[:, RPC_MODEL_ROW.slices["rpc"]],
                               image_frame=rows[:, RPC_MODEL_ROW.slices["image_frame"]],
                               frame_from_ecef=rotation.ravel(), frame_origin=origin)
            group = ResidualGroup("rpc", copied_kind(), ["corrections", "points"], [image, point], data, 0.5)
            stored = group.data.nbytes
        build = time.perf_counter() - started
        problem.add_residual_group(group)
        group.evaluate(problem)  # compile and warm up
        residual, _ = group.evaluate(problem)
        seconds = _median_seconds(lambda: group.evaluate(problem), repeat)
        out[layout] = {"data_bytes": int(stored), "bytes_per_observation": stored / n_obs, "build_s": build,
                       "evaluate_s": seconds, "residual_checksum": float(np.sum(residual))}
    out["ratio_copied_over_constant_sets"] = {
        key: out["copied"][key] / out["constant_sets"][key] for key in ("data_bytes", "build_s", "evaluate_s")}
    same = np.isclose(out["copied"]["residual_checksum"], out["constant_sets"]["residual_checksum"], rtol=1e-9)
    out["same_residuals"] = bool(same)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--observations", type=int, default=400_000)
    parser.add_argument("--images", type=int, default=4)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--out", default=str(HERE / "results" / "constant_tables.json"))
    args = parser.parse_args(argv)
    result = run(args.observations, args.images, args.repeat)
    for layout in ("constant_sets", "copied"):
        r = result[layout]
        print(f"{layout:14s} {r['bytes_per_observation']:7.1f} bytes/observation, build {r['build_s']:.3f} s, "
              f"evaluate {r['evaluate_s']:.3f} s")
    print("ratios copied / constant sets:", {k: round(v, 2) for k, v in result["ratio_copied_over_constant_sets"].items()},
          "same residuals:", result["same_residuals"])
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    return 0 if result["same_residuals"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
