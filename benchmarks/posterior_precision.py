"""Posterior precision of a frame block: selected inversion of the factor against the dense inverse.

Usage::

    python benchmarks/posterior_precision.py                    # 200- and 2,000-image blocks
    python benchmarks/posterior_precision.py --sizes large,huge  # huge: 5,000 images
    python benchmarks/posterior_precision.py --no-dense

The blocks are those of ``benchmarks/frame_block.py`` (``small``: 200 images, ``large``: 2,000
images and about 1,000,000 image observations) and ``huge`` (5,000 images, 50 strips x 100).
Each measurement runs in a fresh subprocess (peak resident memory ``ru_maxrss`` of that step
alone) that reads the block, adjusts it, and then measures:

- ``selected``: the core's cofactors (:func:`frame.adjustment.covariance.cofactors`: the undamped
  reduced system, its Cholesky factor, Takahashi's selected inversion on the factor's pattern,
  Q_rr on the blocks of S, the point cofactors) and the statistics
  (:func:`frame.adjustment.statistics.adjustment_statistics`: redundancy numbers, w-tests,
  minimal detectable blunders and their effects on the points of every observation, the group
  table, the cofactor blocks of every set), with the factor's size;
- ``dense`` (the peer, the method the core used before): the same reduced system inverted
  densely with the same factorisation, one solve per column in chunks of 512 (what the 16,000
  unknown limit was for), followed by the same point cofactors.

Reported: seconds per stage, peak memory, and the ratio dense / selected of the inversion.
Results go to ``benchmarks/results/posterior_precision.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from frame_block import BLOCKS as FRAME_BLOCKS  # noqa: E402
from frame_block import _peak_rss_mb  # noqa: E402  (the benchmarks' one reading of ru_maxrss)

BLOCKS = {**FRAME_BLOCKS,
          "huge": dict(strips=50, images_per_strip=100, points_per_image=500, side_overlap=0.5, control_points=60,
                       check_points=150)}


def step_simulate(size: str, folder: str) -> dict:
    from pushbroom.simulate.frame_block import FrameBlockSpec, simulate_frame_block

    simulate_frame_block(FrameBlockSpec(**BLOCKS[size]), folder)
    return {}


def _solved(folder: str):
    from frame.adjustment.normal_equations import Linearization, NormalEquationStructure
    from frame.adjustment.solver import SolverOptions, solve
    from frame.bundle import build_bundle
    from pushbroom.project.reader import read_project

    block = read_project(folder)
    bundle = build_bundle(block)
    structure = NormalEquationStructure(bundle.problem)
    start = time.perf_counter()
    summary = solve(bundle.problem, SolverOptions(function_tolerance=1e-10), structure)
    solve_s = time.perf_counter() - start
    return structure, Linearization(structure), summary, solve_s, {"images": len(block.images),
                                                                   "points": len(bundle.point_ids),
                                                                   "image_observations": len(bundle.kept_observations)}


def step_selected(folder: str) -> dict:
    from frame.adjustment.covariance import cofactors
    from frame.adjustment.linear_solvers import cholesky_factor, default_backend
    from frame.adjustment.normal_equations import ReducedSystem
    from frame.adjustment.statistics import adjustment_statistics

    structure, lin, summary, solve_s, sizes = _solved(folder)
    rss_after_solve = _peak_rss_mb()
    start = time.perf_counter()
    q = cofactors(structure, lin)
    cofactors_s = time.perf_counter() - start
    start = time.perf_counter()
    stats = adjustment_statistics(structure, lin, q, weights=summary.weights)
    statistics_s = time.perf_counter() - start
    # The split of the cofactors: the factor alone, and the selected inversion's size.
    S = ReducedSystem(structure, lin).reduce(0.0)[0]
    start = time.perf_counter()
    lower, _ = cholesky_factor(S)
    factor_s = time.perf_counter() - start
    sigma = stats.sigmas("points")
    return {**sizes, "reduced_unknowns": structure.n_reduced, "nnz_S": int(S.nnz), "nnz_L": int(lower.nnz),
            "supernodes": int(len(q.inverse.width)), "nnz_selected_inverse": int(q.inverse.nnz),
            "backend": default_backend(), "solve_s": solve_s, "cofactors_s": cofactors_s, "factor_s": factor_s,
            "statistics_s": statistics_s, "every_point_sigma": bool(np.all(np.isfinite(sigma))),
            "every_eo_sigma": bool(np.all(np.isfinite(stats.sigmas("eo")))), "sigma0": stats.sigma0,
            "peak_rss_after_solve_mb": rss_after_solve, "peak_rss_mb": _peak_rss_mb()}


def step_dense(folder: str) -> dict:
    """The dense inverse of the reduced system with the same factor (the former path), then the point cofactors."""
    from frame.adjustment.linear_solvers import factorize
    from frame.adjustment.normal_equations import ReducedSystem

    structure, lin, _, solve_s, sizes = _solved(folder)
    start = time.perf_counter()
    S = ReducedSystem(structure, lin).reduce(0.0)[0]
    factor = factorize(S)
    n = structure.n_reduced
    q_rr = np.zeros((n, n))
    chunk = 512
    for a in range(0, n, chunk):
        b = min(a + chunk, n)
        rhs = np.zeros((n, b - a))
        rhs[np.arange(a, b), np.arange(b - a)] = 1.0
        q_rr[:, a:b] = factor.solve(rhs).reshape(n, -1)
    inverse_s = time.perf_counter() - start
    return {**sizes, "reduced_unknowns": n, "solve_s": solve_s, "dense_inverse_s": inverse_s,
            "dense_bytes_mb": q_rr.nbytes / 2**20, "peak_rss_mb": _peak_rss_mb()}


STEPS = {"simulate": step_simulate, "selected": step_selected, "dense": step_dense}


def _in_subprocess(step: str, *args) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, __file__, "--step", step, *args], capture_output=True, text=True, env=env,
                         check=False)
    if out.returncode != 0:
        raise RuntimeError(f"step {step} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="small,large")
    parser.add_argument("--no-dense", action="store_true", help="skip the dense peer")
    parser.add_argument("--out", default=str(HERE / "results" / "posterior_precision.json"))
    parser.add_argument("--step", help=argparse.SUPPRESS)
    args, rest = parser.parse_known_args(argv)
    if args.step:
        print(json.dumps(STEPS[args.step](*rest)))
        return 0
    results = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                           "load_average": os.getloadavg()}, "blocks": {}}
    with tempfile.TemporaryDirectory(prefix="precision-bench-") as scratch:
        for size in args.sizes.split(","):
            folder = str(Path(scratch) / size)
            _in_subprocess("simulate", size, folder)
            entry = {"selected": _in_subprocess("selected", folder)}
            s = entry["selected"]
            print(f"{size}: {s['images']} images, {s['image_observations']} image observations, "
                  f"{s['reduced_unknowns']} reduced unknowns (nnz S {s['nnz_S']}, nnz L {s['nnz_L']}, "
                  f"{s['supernodes']} supernodes): solve {s['solve_s']:.2f} s; cofactors by selected inversion "
                  f"{s['cofactors_s']:.2f} s (factor alone {s['factor_s']:.2f} s); statistics {s['statistics_s']:.2f} s; "
                  f"peak {s['peak_rss_mb']:.0f} MB (after the solve {s['peak_rss_after_solve_mb']:.0f} MB); every "
                  f"sigma: {s['every_point_sigma'] and s['every_eo_sigma']}", flush=True)
            if not args.no_dense:
                d = entry["dense"] = _in_subprocess("dense", folder)
                entry["ratio_dense_inverse_over_selected_cofactors"] = d["dense_inverse_s"] / s["cofactors_s"]
                print(f"  dense inverse of the reduced system (peer): {d['dense_inverse_s']:.2f} s, "
                      f"{d['dense_bytes_mb']:.0f} MB for Q_rr, peak {d['peak_rss_mb']:.0f} MB: the selected "
                      f"inversion (all cofactors) is {entry['ratio_dense_inverse_over_selected_cofactors']:.1f}x "
                      f"faster than the dense Q_rr alone", flush=True)
            results["blocks"][size] = entry
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=2) + "\n")
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
