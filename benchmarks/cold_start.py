"""A fresh install, then the first and later runs of ``pushbroom demo`` and ``pushbroom bal``, on 1
and 2 threads, with no compiler at run time; writes benchmarks/results/cold_start.json.

    python benchmarks/cold_start.py [BAL FILE] [--warm-runs 3] [--keep FOLDER]

Steps (each timed):
1. ``pip wheel`` of this checkout (the build: CasADi generates the kinds' C, the compiler builds
   the built-in libraries);
2. a new virtual environment with that wheel installed (``pip install WHEEL``, the dependencies
   from the configured indexes);
3. every run in that environment as a new process with ``PATH`` holding only the environment's
   ``bin`` (no ``cc``, ``gcc`` or ``clang``), ``CC=/nonexistent`` and an empty
   ``PUSHBROOM_CACHE_DIR``: the first ("cold") run of each command, then ``--warm-runs`` more;
   a run that prints the slow-fallback note or writes to the kernel cache is reported as such.
Wall-clock seconds of the whole process (imports included), and the BAL solver's own total.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FILE = ROOT / ".." / "shared" / "data" / "bal" / "problem-16-22106-pre.txt.bz2"
NOTE = "compiled kernels are not used"


def timed(command, **kwargs):
    started = time.perf_counter()
    shown = subprocess.run(command, capture_output=True, text=True, **kwargs)
    seconds = time.perf_counter() - started
    if shown.returncode:
        raise RuntimeError(f"{' '.join(map(str, command))} failed ({shown.returncode}):\n{shown.stderr[-3000:]}")
    return seconds, shown


def run(venv: Path, cache: Path, threads: int, *arguments):
    env = {key: value for key, value in os.environ.items() if not key.startswith(("PUSHBROOM_", "VIRTUAL_ENV"))}
    env.update(PATH=str(venv / "bin"), CC="/nonexistent", PUSHBROOM_CACHE_DIR=str(cache),
               PUSHBROOM_THREADS=str(threads))
    seconds, shown = timed([str(venv / "bin" / "pushbroom"), *arguments], env=env, cwd=str(cache.parent))
    result = {"seconds": seconds, "fallback_note": NOTE in shown.stderr, "cache_written": cache.exists()}
    if arguments[0] == "bal":
        result["solver_seconds"] = json.loads(shown.stdout.strip().splitlines()[-1])["seconds"]["total"]
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    parser.add_argument("file", nargs="?", default=str(DEFAULT_FILE))
    parser.add_argument("--warm-runs", type=int, default=3)
    parser.add_argument("--keep", help="build and install in this folder and keep it")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "cold_start.json"))
    args = parser.parse_args(argv)
    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="pushbroom-cold-"))
    folder.mkdir(parents=True, exist_ok=True)
    summary = {"machine": platform.machine(), "cores": os.cpu_count(), "python": platform.python_version(),
               "load_average_1min_before": os.getloadavg()[0]}

    wheels = folder / "wheels"
    seconds, _ = timed([sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", str(wheels), str(ROOT)])
    wheel = sorted(wheels.glob("pushbroom_orientation-*.whl"))[-1]
    summary["wheel"] = {"name": wheel.name, "megabytes": wheel.stat().st_size / 1e6, "build_seconds": seconds}
    print(f"wheel {wheel.name} ({summary['wheel']['megabytes']:.1f} MB) built in {seconds:.1f} s")

    venv = folder / "venv"
    timed([sys.executable, "-m", "venv", "--clear", str(venv)])
    seconds, _ = timed([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", str(wheel)])
    summary["install_seconds"] = seconds
    print(f"installed into a new environment in {seconds:.1f} s")
    shown = subprocess.run([str(venv / "bin" / "python"), "-c",
                            "from frame.native import builtin; import json; print(json.dumps(builtin.status()))"],
                           capture_output=True, text=True, env={"PATH": str(venv / "bin")}, cwd=str(folder))
    summary["builtin"] = json.loads(shown.stdout)

    runs = {}
    for threads in (1, 2):
        for name, arguments in (("demo", ("demo",)), ("bal", ("bal", "--json", str(Path(args.file).resolve())))):
            cache = folder / f"cache-{name}-{threads}"
            subprocess.run(["rm", "-rf", str(cache)], check=True)
            cold = run(venv, cache, threads, *arguments)
            warm = [run(venv, cache, threads, *arguments) for _ in range(args.warm_runs)]
            entry = {"cold": cold, "warm": warm,
                     "warm_median_seconds": statistics.median(w["seconds"] for w in warm)}
            entry["cold_minus_warm_seconds"] = cold["seconds"] - entry["warm_median_seconds"]
            if name == "bal":
                entry["warm_median_solver_seconds"] = statistics.median(w["solver_seconds"] for w in warm)
            runs[f"{name}, {threads} thread{'s' if threads > 1 else ''}"] = entry
            print(f"{name:5s} {threads} thread(s): cold {cold['seconds']:.2f} s, warm {entry['warm_median_seconds']:.2f} s"
                  f" (cold - warm {entry['cold_minus_warm_seconds']:+.2f} s)"
                  + (f", solver {cold['solver_seconds']:.3f} / {entry['warm_median_solver_seconds']:.3f} s"
                     if name == "bal" else "")
                  + ("; FALLBACK NOTE" if cold["fallback_note"] else "") + ("; CACHE WRITTEN" if cold["cache_written"] else ""))
    summary["runs"] = runs
    summary["load_average_1min_after"] = os.getloadavg()[0]  # other processes on the cores, for the record
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(summary, indent=2) + "\n")
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
