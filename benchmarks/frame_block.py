"""Frame block adjustment: wall time, peak memory and the split of the work, against scipy.

Usage::

    python benchmarks/frame_block.py                 # both blocks, scipy peer on the small one
    python benchmarks/frame_block.py --sizes small   # only the 200-image block
    python benchmarks/frame_block.py --no-scipy

Blocks (simulated, DMC camera at GSD 10 cm, GNSS/IMU EO observations, 0.5 px image noise):

- ``small``: 200 images (10 strips x 20), about 20,000 points;
- ``large``: 2,000 images (40 strips x 50), about 200,000 points and 1,000,000 image observations.

Every measurement runs in a fresh subprocess, so that its peak resident memory
(``ru_maxrss``) is that of reading and adjusting one block alone.  "adjust" runs from the block in
memory (file parsing excluded) to the solution: building the problem (approximate points by
intersection included) and Levenberg-Marquardt over the reduced normal equations, without
covariances.  Each process adjusts its block twice and reports both: the first run also pays
the once-per-process start-up (loading the compiled kernels, building the residual kinds), the
second is what each further adjustment costs.  With ``--repeat N`` the median of N processes
is reported, for the core and for the peer alike.  The peer is ``scipy.optimize.least_squares`` (method "trf", a sparse Jacobian by
finite differences over the known sparsity, the standard scipy route for bundle adjustment) on
the same objective, evaluated by an independent numpy implementation of the collinearity
equations and the priors; the run checks that both reach the same final cost.

End to end (``--end-to-end``, default ``large,huge``): ``pushbroom adjust FOLDER --quiet``, the
command line itself, in a fresh process, with seconds per stage and the peak memory:

- ``huge``: 5,000 images (50 strips x 100), about 517,000 points and 2,500,000 image observations.

The stages are timed by wrapping the functions the command calls, in that process only: ``read``
(``read_project``), ``build`` (``build_bundle``: the problem and the approximate points), ``solve``
(``solve_components``: Levenberg-Marquardt, data snooping when asked), ``covariances``
(``cofactors``: the cofactor blocks of the sparse factor, when the block gets them),
``statistics`` (the rest of the adjustment: sigmas, redundancy numbers, residuals, tables),
``format`` (``result_files``: every output as text) and ``write`` (``write_files_atomically``).
A stage whose function the adjustment does not call is reported as null.  Each stage also gets
its process CPU time (``stages_cpu_s``: all threads; on a shared machine the less noisy figure
of a single-threaded stage).  The row also counts
the empty cells of the sigma columns of ``points.csv`` and ``images.csv``: every sigma is filled
only when the block gets its posterior covariances.

Results go to ``benchmarks/results/frame_block.json`` (the rows measured replace their earlier
values; the others are kept).  Targets: the large block in under 60 s and under 4 GB peak; at
least 20x faster than the scipy route on the small one; end to end, the 2,000-image block in
under 15 s and 3 GB, the 5,000-image block in under 60 s and 8 GB, every sigma filled.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

BLOCKS = {
    "small": dict(strips=10, images_per_strip=20, points_per_image=320, control_points=12, check_points=30),
    "large": dict(strips=40, images_per_strip=50, points_per_image=500, side_overlap=0.5, control_points=40, check_points=100),
    "huge": dict(strips=50, images_per_strip=100, points_per_image=500, side_overlap=0.5, control_points=60,
                 check_points=200),
}

#: The stages of ``pushbroom adjust`` and the function that does each: (stage, module, name).
#: ``statistics`` is the adjustment's time outside build, solve and covariances.
END_TO_END_STAGES = (
    ("read", "pushbroom.project", "read_project"),
    ("build", "pushbroom.block_adjustment", "build_bundle"),
    ("solve", "frame.bundle", "solve_components"),
    ("covariances", "frame.bundle", "cofactors"),
    ("adjust", "pushbroom.block_adjustment", "adjust_project_block"),
    ("format", "pushbroom.project.outputs", "result_files"),
    ("write", "pushbroom.project", "write_files_atomically"),
)


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kilobytes


# --- the steps, each run in its own process ------------------------------------------------------


def step_simulate(size: str, folder: str) -> dict:
    from pushbroom.simulate.frame_block import FrameBlockSpec, simulate_frame_block

    start = time.perf_counter()
    simulate_frame_block(FrameBlockSpec(**BLOCKS[size]), folder)
    return {"simulate_s": time.perf_counter() - start}


def step_adjust(folder: str) -> dict:
    """Read the block, then adjust it twice in this process: cold, then warm.

    The cold run includes what a process pays once (loading the compiled kernels, building the
    CasADi residual kinds); the warm run is what every further adjustment costs.
    """
    from frame.adjustment.solver import SolverOptions, solve
    from frame.bundle import build_bundle
    from pushbroom.project.reader import read_project

    start = time.perf_counter()
    block = read_project(folder)
    read_s = time.perf_counter() - start
    runs = []
    for _ in range(2):
        start = time.perf_counter()
        bundle = build_bundle(block)
        build_s = time.perf_counter() - start
        summary = solve(bundle.problem, SolverOptions(function_tolerance=1e-10))
        runs.append((time.perf_counter() - start, build_s, summary))
    adjust_s, build_s, summary = runs[1]
    return {
        "images": len(block.images),
        "points": len(bundle.point_ids),
        "image_observations": int(len(bundle.kept_observations)),
        "read_s": read_s,
        "adjust_cold_s": runs[0][0],
        "adjust_s": adjust_s,
        "build_s": build_s,
        "solve_s": summary.seconds["total"],
        "iterations": summary.iterations,
        "seconds_per_iteration": summary.seconds["total"] / max(summary.iterations, 1),
        "split_s": {k: summary.seconds[k] for k in ("jacobian", "normal_equations", "linear_solve")},
        "initial_cost": summary.initial_cost,
        "final_cost": summary.final_cost,
        "converged": bool(summary.converged),
        "peak_rss_mb": _peak_rss_mb(),
    }


def step_scipy(folder: str) -> dict:
    """The same objective through scipy.optimize.least_squares (trf, sparse finite-difference Jacobian)."""
    import scipy.sparse as sp
    from scipy.optimize import least_squares

    from frame.bundle import build_bundle
    from frame.rotation import opk_from_rotation, rotation_matrix
    from pushbroom.project.reader import read_project

    block = read_project(folder)
    start = time.perf_counter()
    bundle = build_bundle(block)
    problem = bundle.problem
    eo_set, points_set, interior = (problem.parameter_sets[n] for n in ("eo", "points", "interior"))
    n_img, n_pts = len(eo_set), len(points_set)
    image_group = problem.group("image_points")
    obs_img, obs_cam, obs_pt = image_group.indices
    f, x0, y0 = interior.values[obs_cam].T
    xy_measured, sigma_xy = image_group.data, image_group.sigma
    eo_group, cp_group = problem.group("eo_observations"), problem.group("control_points")
    eo_obs_index, cp_obs_index = eo_group.indices[0], cp_group.indices[0]
    x_start = np.concatenate(
        [np.hstack([eo_set.values[:, 0:3], np.stack(opk_from_rotation(eo_set.values[:, 3:12].reshape(-1, 3, 3)), axis=-1)]).ravel(),
         points_set.values.ravel()]
    )

    def residuals(x):
        eo = x[: 6 * n_img].reshape(n_img, 6)
        xyz = x[6 * n_img:].reshape(n_pts, 3)
        m = rotation_matrix(eo[:, 3], eo[:, 4], eo[:, 5])
        uvw = np.einsum("nij,nj->ni", m[obs_img], xyz[obs_pt] - eo[obs_img, 0:3])
        predicted = np.stack([x0 - f * uvw[:, 0] / uvw[:, 2], y0 - f * uvw[:, 1] / uvw[:, 2]], axis=1)
        r_image = (predicted - xy_measured) / sigma_xy
        d_eo = eo[eo_obs_index] - eo_group.data
        d_eo[:, 3:6] = (d_eo[:, 3:6] + np.pi) % (2 * np.pi) - np.pi
        r_eo = d_eo / eo_group.sigma
        r_cp = (xyz[cp_obs_index] - cp_group.data) / cp_group.sigma
        r_all = np.concatenate([r_image.ravel(), r_eo.ravel(), r_cp.ravel()])
        return np.where(np.isfinite(r_all), r_all, 0.0)  # infinite sigma: no observation

    # Sparsity: image rows touch 6 EO + 3 point columns; prior rows their own block.
    n_rows_image = 2 * len(obs_img)
    rows, cols = [], []
    r_index = np.arange(n_rows_image).reshape(-1, 2)
    for k in range(6):
        rows.append(r_index.ravel()); cols.append(np.repeat(6 * obs_img + k, 2))
    for k in range(3):
        rows.append(r_index.ravel()); cols.append(np.repeat(6 * n_img + 3 * obs_pt + k, 2))
    base = n_rows_image
    rows.append(base + np.arange(6 * len(eo_obs_index))); cols.append((6 * eo_obs_index[:, None] + np.arange(6)).ravel())
    base += 6 * len(eo_obs_index)
    rows.append(base + np.arange(3 * len(cp_obs_index)))
    cols.append((6 * n_img + 3 * cp_obs_index[:, None] + np.arange(3)).ravel())
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    sparsity = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(base + 3 * len(cp_obs_index), len(x_start)))
    result = least_squares(
        residuals, x_start, jac_sparsity=sparsity.tocsr(), method="trf", x_scale="jac", tr_solver="lsmr",
        ftol=1e-10, xtol=1e-12, gtol=1e-12, max_nfev=200,
    )
    return {
        "adjust_s": time.perf_counter() - start,
        "initial_cost": 0.5 * float(np.sum(residuals(x_start) ** 2)),
        "final_cost": float(result.cost),
        "function_evaluations": int(result.nfev),
        "status": int(result.status),
        "peak_rss_mb": _peak_rss_mb(),
    }


def _timed(seconds: dict, cpu: dict, stage: str, function):
    """``function`` adding its wall and process CPU time to ``seconds[stage]`` and ``cpu[stage]``
    (calls nested in it included)."""
    def wrapper(*args, **kwargs):
        start, start_cpu = time.perf_counter(), time.process_time()
        try:
            return function(*args, **kwargs)
        finally:
            seconds[stage] = seconds.get(stage, 0.0) + time.perf_counter() - start
            cpu[stage] = cpu.get(stage, 0.0) + time.process_time() - start_cpu
    return wrapper


def _empty_sigma_cells(path: Path) -> tuple:
    """(empty, total) cells of the sigma_* columns of a result CSV."""
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    columns = [k for k, name in enumerate(header) if name.startswith("sigma_")]
    cells = [line.split(",") for line in lines[1:]]
    empty = sum(1 for row in cells for k in columns if row[k] == "")
    return empty, len(cells) * len(columns)


def step_end_to_end(folder: str) -> dict:
    """``pushbroom adjust FOLDER --quiet`` in this process, each stage timed (END_TO_END_STAGES)."""
    import importlib
    import io
    from contextlib import redirect_stderr

    from pushbroom.cli import main as pushbroom_main

    seconds, cpu, missing = {}, {}, []
    for stage, module_name, name in END_TO_END_STAGES:
        module = importlib.import_module(module_name)
        if not hasattr(module, name):
            missing.append(f"{module_name}.{name}")
            continue
        setattr(module, name, _timed(seconds, cpu, stage, getattr(module, name)))
    out = Path(folder) / "out"
    log = io.StringIO()
    start = time.perf_counter()
    with redirect_stderr(log):
        code = pushbroom_main(["adjust", folder, "--quiet"])
    total = time.perf_counter() - start
    def split(times):
        stages = {stage: times.get(stage) for stage, _, _ in END_TO_END_STAGES if stage != "adjust"}
        if "adjust" in times:
            stages["statistics"] = times["adjust"] - sum(times.get(s, 0.0) for s in ("build", "solve", "covariances"))
        return stages

    stages = split(seconds)
    empty, cells = zip(*(_empty_sigma_cells(out / name) for name in ("points.csv", "images.csv")))
    report = json.loads((out / "report.json").read_text())
    return {
        "exit_code": code,
        "images": report["counts"]["images"],
        "points": report["counts"]["points"],
        "image_observations": report["counts"]["image_observations"],
        "iterations": report["iterations"],
        "wall_s": total,
        "stages_s": stages,
        "stages_cpu_s": split(cpu),
        "not_called": [stage for stage, value in stages.items() if value is None],
        "functions_missing": missing,
        "sigma_cells_empty": {"points.csv": empty[0], "images.csv": empty[1]},
        "sigma_cells": {"points.csv": cells[0], "images.csv": cells[1]},
        "peak_rss_mb": _peak_rss_mb(),
    }


STEPS = {"simulate": step_simulate, "adjust": step_adjust, "scipy": step_scipy, "end_to_end": step_end_to_end}


def _in_subprocess(step: str, *args) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run(
        [sys.executable, __file__, "--step", step, *args], capture_output=True, text=True, env=env, check=False
    )
    if out.returncode != 0:
        raise RuntimeError(f"step {step} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="small,large", help="blocks of the core rows ('' for none)")
    parser.add_argument("--end-to-end", default="large,huge", help="blocks of the end-to-end rows ('' for none)")
    parser.add_argument("--no-scipy", action="store_true")
    parser.add_argument("--repeat", type=int, default=1, help="adjustments per block (the median is reported)")
    parser.add_argument("--out", default=str(HERE / "results" / "frame_block.json"))
    parser.add_argument("--step", help=argparse.SUPPRESS)
    args, rest = parser.parse_known_args(argv)
    if args.step:
        print(json.dumps(STEPS[args.step](*rest)))
        return 0

    out_path = Path(args.out)
    results = json.loads(out_path.read_text()) if out_path.exists() else {}
    results["machine"] = {"cpus": os.cpu_count(), "python": platform.python_version()}
    results.setdefault("blocks", {})
    results.setdefault("end_to_end", {})
    with tempfile.TemporaryDirectory(prefix="frame-bench-") as scratch:
        for size in filter(None, args.end_to_end.split(",")):
            folder = str(Path(scratch) / f"e2e-{size}")
            _in_subprocess("simulate", size, folder)
            runs = sorted((_in_subprocess("end_to_end", folder) for _ in range(args.repeat)), key=lambda r: r["wall_s"])
            entry = runs[len(runs) // 2]
            results["end_to_end"][size] = entry
            shown = ", ".join(f"{k} {'-' if v is None else f'{v:.2f}'}" for k, v in entry["stages_s"].items())
            empty = sum(entry["sigma_cells_empty"].values())
            print(
                f"end to end {size}: {entry['images']} images, {entry['image_observations']} image observations: "
                f"pushbroom adjust {entry['wall_s']:.1f} s ({shown} s), peak {entry['peak_rss_mb']:.0f} MB, "
                f"exit code {entry['exit_code']}; empty sigma cells {empty} of {sum(entry['sigma_cells'].values())}"
                + (f"; stages not called: {', '.join(entry['not_called'])}" if entry["not_called"] else ""),
                flush=True,
            )
        for size in filter(None, args.sizes.split(",")):
            folder = str(Path(scratch) / size)
            sim = _in_subprocess("simulate", size, folder)
            runs = [_in_subprocess("adjust", folder) for _ in range(args.repeat)]
            runs.sort(key=lambda r: r["adjust_s"])
            entry = {"simulate_s": sim["simulate_s"], **runs[len(runs) // 2]}
            print(
                f"{size}: {entry['images']} images, {entry['points']} points, {entry['image_observations']} image "
                f"observations: adjust {entry['adjust_s']:.2f} s (first in the process {entry['adjust_cold_s']:.2f} s; build {entry['build_s']:.2f} s, "
                f"{entry['iterations']} iterations, {entry['seconds_per_iteration']:.2f} s each; jacobian "
                f"{entry['split_s']['jacobian']:.2f} s, normal equations {entry['split_s']['normal_equations']:.2f} s, "
                f"linear solve {entry['split_s']['linear_solve']:.2f} s), peak {entry['peak_rss_mb']:.0f} MB, "
                f"final cost {entry['final_cost']:.6e}",
                flush=True,
            )
            if size == "small" and not args.no_scipy:
                peers = sorted((_in_subprocess("scipy", folder) for _ in range(args.repeat)), key=lambda r: r["adjust_s"])
                peer = peers[len(peers) // 2]
                entry["scipy"] = peer
                entry["ratio_scipy_over_core"] = peer["adjust_s"] / entry["adjust_s"]
                entry["ratio_scipy_over_core_cold"] = peer["adjust_s"] / entry["adjust_cold_s"]
                entry["final_cost_relative_difference"] = abs(peer["final_cost"] - entry["final_cost"]) / entry["final_cost"]
                print(
                    f"  scipy least_squares (trf, sparse): {peer['adjust_s']:.1f} s, final cost {peer['final_cost']:.6e} "
                    f"({peer['function_evaluations']} evaluations): the core is {entry['ratio_scipy_over_core']:.0f}x "
                    f"faster ({entry['ratio_scipy_over_core_cold']:.0f}x counting its once-per-process start-up of "
                    f"{entry['adjust_cold_s'] - entry['adjust_s']:.2f} s)",
                    flush=True,
                )
            results["blocks"][size] = entry
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(results, indent=2) + "\n")
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
