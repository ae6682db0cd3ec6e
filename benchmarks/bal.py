"""BAL Dubrovnik-16 (or any BAL file): this library against pycolmap's Ceres bundle adjuster and
scipy.optimize.least_squares, in one run, several repetitions each; prints medians and ratios and
writes benchmarks/results/bal.json.

    python benchmarks/bal.py [FILE] [--repetitions 5] [--scipy-repetitions 5] [--pycolmap-threads 1]
                             [--threads 1 2]

Every solver stops at a relative decrease of the cost of 1e-6 (Ceres' function_tolerance, set
for pycolmap too; scipy's ftol).  This library runs on each of ``--threads`` (PUSHBROOM_THREADS;
the results are the same to the last bit, which is checked), pycolmap single-threaded (the
ratio that matters) and, for information, on every core.
Timings run from the problem in memory to the solution (file parsing excluded, each solver's
own problem setup included).  The BAL camera goes onto COLMAP's RADIAL model (f, cx, cy, k1, k2;
the same radial polynomial u (1 + k1 r^2 + k2 r^4)) with cx = cy = 0: COLMAP's camera looks down
+z and BAL's down -z, so the camera axes are turned by 180 degrees about x (R' = diag(1, -1, -1) R,
t' = diag(1, -1, -1) t), which maps BAL's p = -P[:2]/P[2] onto COLMAP's (x/z, -y/z); the measured
y is negated to match.  Costs are 1/2 the sum of squared residuals (px^2) in every solver.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from frame.bal import read_bal  # noqa: E402
from frame.rotation import rotation_from_rotvec  # noqa: E402
from pushbroom.commands.bal import solve_bal  # noqa: E402

DEFAULT_FILE = ROOT / ".." / "shared" / "data" / "bal" / "problem-16-22106-pre.txt.bz2"
FLIP = np.diag([1.0, -1.0, -1.0])


def run_library(data, threads: int):
    os.environ["PUSHBROOM_THREADS"] = str(threads)
    result = solve_bal(data)
    return {
        "threads": threads,
        "solution": (result["cameras_solution"], result["points_solution"]),
        "seconds": result["seconds"]["total"],
        "initial_cost": result["initial_cost"],
        "final_cost": result["final_cost"],
        "iterations": result["iterations"],
        "split": result["seconds"],
    }


# -- pycolmap -------------------------------------------------------------------------------
def _write_colmap_text(data, folder: Path):
    """COLMAP text model of a BAL problem (one RADIAL camera per BAL camera)."""
    from scipy.spatial.transform import Rotation

    rotation = FLIP @ rotation_from_rotvec(data.cameras[:, 0:3])
    translation = data.cameras[:, 3:6] @ FLIP.T
    quat_xyzw = Rotation.from_matrix(rotation).as_quat()
    with open(folder / "cameras.txt", "w") as out:
        for c, (f, k1, k2) in enumerate(data.cameras[:, 6:9]):
            out.write(f"{c + 1} RADIAL 2000 2000 {f:.17g} 0 0 {k1:.17g} {k2:.17g}\n")
    order = np.argsort(data.camera_index, kind="stable")
    point2d_index = np.empty(len(order), dtype=np.int64)
    with open(folder / "images.txt", "w") as out:
        starts = np.searchsorted(data.camera_index[order], np.arange(data.n_cameras + 1))
        for c in range(data.n_cameras):
            rows = order[starts[c] : starts[c + 1]]
            point2d_index[rows] = np.arange(len(rows))
            qx, qy, qz, qw = quat_xyzw[c]
            tx, ty, tz = translation[c]
            out.write(f"{c + 1} {qw:.17g} {qx:.17g} {qy:.17g} {qz:.17g} {tx:.17g} {ty:.17g} {tz:.17g} {c + 1} image{c}\n")
            xy = data.observations[rows]
            out.write(" ".join(f"{x:.17g} {-y:.17g} {p + 1}" for (x, y), p in zip(xy, data.point_index[rows])) + "\n")
    order_p = np.argsort(data.point_index, kind="stable")
    starts_p = np.searchsorted(data.point_index[order_p], np.arange(data.n_points + 1))
    with open(folder / "points3D.txt", "w") as out:
        for p in range(data.n_points):
            rows = order_p[starts_p[p] : starts_p[p + 1]]
            track = " ".join(f"{data.camera_index[r] + 1} {point2d_index[r]}" for r in rows)
            x, y, z = data.points[p]
            out.write(f"{p + 1} {x:.17g} {y:.17g} {z:.17g} 128 128 128 0 {track}\n")


def run_pycolmap(data, folder: Path, threads: int):
    import pycolmap

    reconstruction = pycolmap.Reconstruction()
    reconstruction.read_text(str(folder))
    options = pycolmap.BundleAdjustmentOptions()
    options.print_summary = False
    options.refine_principal_point = False
    options.refine_focal_length = True
    options.refine_extra_params = True
    solver = options.ceres.solver_options
    solver.function_tolerance = 1e-6  # the relative decrease at which this library stops too
    solver.num_threads = threads
    config = pycolmap.BundleAdjustmentConfig()
    for image_id in reconstruction.reg_image_ids():
        config.add_image(image_id)
    started = time.perf_counter()
    adjuster = pycolmap.create_default_bundle_adjuster(options, config, reconstruction)
    summary = adjuster.solve()
    seconds = time.perf_counter() - started
    report = summary.brief_report()  # "Ceres Solver Report: Iterations: 7, Initial cost: ..., Final cost: ..."
    numbers = {key: re.search(rf"{key}: ([-+0-9.eE]+)", report) for key in ("Iterations", "Initial cost", "Final cost")}
    value = {key: float(match.group(1)) if match else None for key, match in numbers.items()}
    return {
        "seconds": seconds,
        "initial_cost": value["Initial cost"],
        "final_cost": value["Final cost"],
        "iterations": int(value["Iterations"]) if value["Iterations"] is not None else None,
        "report": report,
    }


# -- scipy ----------------------------------------------------------------------------------
def _bal_residuals(x, data):
    n_c, n_p = data.n_cameras, data.n_points
    cams = x[: 9 * n_c].reshape(n_c, 9)
    pts = x[9 * n_c :].reshape(n_p, 3)
    c = cams[data.camera_index]
    rotation = rotation_from_rotvec(c[:, 0:3])
    P = np.einsum("nij,nj->ni", rotation, pts[data.point_index]) + c[:, 3:6]
    p = -P[:, :2] / P[:, 2:3]
    r2 = np.sum(p * p, axis=1)
    radial = 1.0 + c[:, 7] * r2 + c[:, 8] * r2 * r2
    return ((c[:, 6] * radial)[:, None] * p - data.observations).ravel()


def run_scipy(data):
    from scipy.optimize import least_squares
    from scipy.sparse import lil_matrix

    n_c, n_obs = data.n_cameras, data.n_observations
    sparsity = lil_matrix((2 * n_obs, 9 * n_c + 3 * data.n_points), dtype=int)
    rows = np.arange(n_obs)
    for k in range(9):
        sparsity[2 * rows, 9 * data.camera_index + k] = 1
        sparsity[2 * rows + 1, 9 * data.camera_index + k] = 1
    for k in range(3):
        sparsity[2 * rows, 9 * n_c + 3 * data.point_index + k] = 1
        sparsity[2 * rows + 1, 9 * n_c + 3 * data.point_index + k] = 1
    x0 = np.hstack([data.cameras.ravel(), data.points.ravel()])
    started = time.perf_counter()
    result = least_squares(
        _bal_residuals, x0, jac_sparsity=sparsity, x_scale="jac", ftol=1e-6, method="trf", args=(data,)
    )
    seconds = time.perf_counter() - started
    return {
        "seconds": seconds,
        "initial_cost": 0.5 * float(np.sum(_bal_residuals(x0, data) ** 2)),
        "final_cost": float(result.cost),
        "iterations": int(result.nfev),
    }


def _median(runs, key):
    values = [r[key] for r in runs if r.get(key) is not None]
    return statistics.median(values) if values else None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file", nargs="?", default=str(DEFAULT_FILE))
    parser.add_argument("--repetitions", type=int, default=5)
    parser.add_argument("--scipy-repetitions", type=int, default=5)
    parser.add_argument("--pycolmap-threads", type=int, default=1)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="this library's thread counts")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bal.json"))
    args = parser.parse_args(argv)

    load_before = os.getloadavg()[0]  # other processes on the cores, for the record
    data = read_bal(args.file)
    print(f"{args.file}: {data.n_cameras} cameras, {data.n_points} points, {data.n_observations} observations")
    results = {}
    run_library(data, args.threads[0])  # warm-up: loads the kernels
    library_names = []
    for threads in args.threads:
        name = f"library_{threads}_thread" + ("s" if threads > 1 else "")
        library_names.append(name)
        results[name] = [run_library(data, threads) for _ in range(args.repetitions)]
    reference = results[library_names[0]][0]["solution"]
    same_bits = all(np.array_equal(a, b) for name in library_names for run in results[name]
                    for a, b in zip(run["solution"], reference))
    try:
        import pycolmap

        with tempfile.TemporaryDirectory() as folder:
            _write_colmap_text(data, Path(folder))
            results["pycolmap"] = [run_pycolmap(data, Path(folder), args.pycolmap_threads) for _ in range(args.repetitions)]
            # For information: Ceres with every core of the machine.
            results["pycolmap_all_threads"] = [run_pycolmap(data, Path(folder), -1) for _ in range(args.repetitions)]
        pycolmap_version = pycolmap.__version__
    except Exception as exc:  # report, and still compare against scipy
        print(f"pycolmap unavailable: {type(exc).__name__}: {exc}")
        results["pycolmap_error"] = f"{type(exc).__name__}: {exc}"
        pycolmap_version = None
    results["scipy"] = [run_scipy(data) for _ in range(args.scipy_repetitions)]

    from frame.native import builtin

    summary = {"file": Path(args.file).name, "pycolmap_version": pycolmap_version, "pycolmap_threads": args.pycolmap_threads,
               "builtin_level": builtin.status()["level"], "library_results_equal_on_every_thread_count": same_bits,
               "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"), "cores": os.cpu_count(),
               "load_average_1min_before": load_before, "load_average_1min_after": os.getloadavg()[0]}
    names = [*library_names, "pycolmap", "pycolmap_all_threads", "scipy"]
    for name in names:
        runs = results.get(name)
        if not runs:
            continue
        summary[name] = {
            "median_seconds": _median(runs, "seconds"),
            "initial_cost": runs[0]["initial_cost"],
            "final_cost": _median(runs, "final_cost"),
            "iterations": runs[0]["iterations"],
            "runs_seconds": [r["seconds"] for r in runs],
        }
        if name.startswith("library"):
            summary[name]["median_split"] = {k: statistics.median(r["split"][k] for r in runs) for k in runs[0]["split"]}
        if name.startswith("pycolmap"):
            summary[name]["report"] = runs[0].get("report")
    if "pycolmap_error" in results:
        summary["pycolmap_error"] = results["pycolmap_error"]
    for ours in library_names:
        for name in ("pycolmap", "pycolmap_all_threads", "scipy"):
            if name in summary:
                summary[f"ratio_{ours}_to_{name}"] = summary[ours]["median_seconds"] / summary[name]["median_seconds"]
    if "pycolmap" in summary and summary["pycolmap"]["final_cost"]:
        ceres = summary["pycolmap"]["final_cost"]
        summary["final_cost_relative_to_ceres"] = {name: summary[name]["final_cost"] / ceres - 1 for name in library_names}
    for name in names:
        if name in summary:
            s = summary[name]
            cost = f"{s['final_cost']:.6e}" if s["final_cost"] is not None else "?"
            print(f"{name:20s} median {s['median_seconds']:.3f} s  initial cost {s['initial_cost']:.6e}  final cost {cost}  iterations {s['iterations']}")
    for key, value in summary.items():
        if key.startswith("ratio_"):
            print(f"{key}: {value:.3f}")
    print(f"results equal on every thread count: {same_bits}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(summary, indent=2, default=str) + "\n")
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
