"""Ground to image of the line-sensor model: points per second of ``LineSensorModel.project``.

Four images, each searched by the compiled pass and by its numpy twin (the peer measured in the
same run, ``compiled=False``):

- ``aerial_strip``: the line image N02 of the simulated ADS strip of ``benchmarks/linescan.py``
  (``gnss_imu`` trajectory: 200 Hz samples with attitude noise, corrections, boresight), random
  ground points over the strip (x 0..2000 m, y -1200..1200 m, z 280..320 m);
- ``ctx``: the MRO CTX image of ``../shared/data/usgscsm/ctxLineScan.json`` (CSM ISD, Mars);
- ``worldview1``: the WorldView-1 image of ``../shared/data/worldview`` with velocity
  aberration, light time and atmospheric refraction;
- ``simulated_satellite``: ``pushbroom.simulate.orbit.simulated_satellite`` (15 degree roll,
  with the same three corrections).

The satellite points are random pixels and heights of the image (0..500 m) localised by the
model itself, so that every point has a root.  Each case is measured ``--rounds`` times, each
round the best of ``--repeat`` calls, alternating compiled and numpy; the best round, the median
and the worst are reported (the machine is shared: the spread says how much).  Wall-clock and
process CPU time are both given: on a loaded machine the CPU time is the steadier figure.
The tables of a model (its certified pose and detector tables, built once per image) are
built before the timing; their time is reported apart.

A second peer, ``--legacy DIR``: the ground-to-image of an earlier checkout of the project (a
source tree, e.g. ``git archive fb8342c^ | tar -x -C DIR``, the last one with
``pushbroom.linescan.project``), on the same aerial points, in a subprocess with
``PYTHONPATH=DIR``, one measurement before and one after the rounds of the compiled search.

Targets (issue 10): at least the speed of the former ``pushbroom.linescan.project`` (1.15 M
points/s when it was recorded) for aerial strips, at least 1 M points/s for satellite images.
Writes ``benchmarks/results/line_sensor.json``.  Run:  python benchmarks/line_sensor.py
[--quick] [--legacy DIR]; from a checkout other than the installed one with PYTHONPATH=.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SHARED_DATA = HERE.parent.parent / "shared" / "data"

TARGETS = {"aerial_strip": 1.15e6, "ctx": 1e6, "worldview1": 1e6, "simulated_satellite": 1e6}


def aerial_strip(n_points: int, legacy: bool = False):
    """The line image N02 of the benchmark's ADS strip and random ground points over it.

    ``legacy``: a callable ``project(xyz)`` of the former ``pushbroom.linescan.project`` instead
    of the model (for the subprocess of ``--legacy``).
    """
    from pushbroom.linescan.bundle import build_linescan_bundle
    from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block

    sim = simulate_ads_block(AdsBlockSpec(strips=1, tie_spacing_m=400.0, check_points=2))
    trajectory = build_linescan_bundle(sim.block).model.trajectory(0)
    sensor = sim.block.sensors["ads"]
    time0 = float(sim.block.images.time0_s[1])
    rng = np.random.default_rng(1)
    xyz = np.column_stack([rng.uniform(0, 2000, n_points), rng.uniform(-1200, 1200, n_points),
                           rng.uniform(280, 320, n_points)])
    if legacy:
        from pushbroom.linescan import project

        return (lambda points: project(sensor, "N02", time0, trajectory, points)), xyz
    from pushbroom.linescan.image_model import line_image_model

    return line_image_model(sensor, "N02", time0, trajectory), xyz


def _satellite_points(model, n_points: int, seed: int):
    rng = np.random.default_rng(seed)
    res = model.localize(rng.uniform(0, model.n_cols - 1, n_points), rng.uniform(0, model.n_rows - 1, n_points),
                         rng.uniform(0.0, 500.0, n_points))
    return res.xyz[res.ok]


def satellite_cases(n_points: int):
    """(name, model, points) of the satellite images whose data are at hand."""
    from pushbroom.satellite import read_satellite_metadata
    from pushbroom.simulate.orbit import OrbitSpec, simulated_satellite

    cases = []
    for name, path in (("ctx", SHARED_DATA / "usgscsm" / "ctxLineScan.json"),
                       ("worldview1", SHARED_DATA / "worldview" / "WV01_2012_full_metadata.xml")):
        if path.exists():
            model = read_satellite_metadata(path).sensor()
            cases.append((name, model, _satellite_points(model, n_points, 7)))
        else:
            print(f"line_sensor: {path} not found, case {name} skipped", file=sys.stderr)
    model = simulated_satellite(OrbitSpec(roll_deg=15.0))
    cases.append(("simulated_satellite", model, _satellite_points(model, n_points, 7)))
    return cases


def _best_of(call, repeat: int):
    """(best wall s, best CPU s, last result) of ``repeat`` calls."""
    wall = cpu = np.inf
    result = None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        result = call()
        wall, cpu = min(wall, time.perf_counter() - w0), min(cpu, time.process_time() - c0)
    return wall, cpu, result


def _spread(points: int, seconds: list) -> dict:
    rates = points / np.asarray(seconds)
    return {"best": float(rates.max()), "median": float(np.median(rates)), "worst": float(rates.min())}


def measure(model, xyz, rounds: int, repeat: int, numpy_repeat: int) -> dict:
    """Compiled and numpy searches of one image, ``rounds`` rounds, alternating."""
    started = time.perf_counter()
    model.project(xyz[:10])  # the certified tables and the compiled kernel, once
    build = time.perf_counter() - started
    times = {"compiled": ([], []), "numpy": ([], [])}
    for _ in range(rounds):
        for name, compiled, n_repeat in (("compiled", True, repeat), ("numpy", False, numpy_repeat)):
            wall, cpu, result = _best_of(lambda: model.project(xyz, compiled=compiled), n_repeat)
            times[name][0].append(wall)
            times[name][1].append(cpu)
            if name == "compiled":
                fraction_ok = float(np.mean(result.ok))
    out = {"points": int(len(xyz)), "tables_and_kernel_seconds": build, "fraction_ok": fraction_ok}
    for name, (wall, cpu) in times.items():
        out[name] = {"points_per_second": _spread(len(xyz), wall), "cpu_points_per_second": _spread(len(xyz), cpu)}
    out["ratio_compiled_to_numpy"] = {
        "wall": out["compiled"]["points_per_second"]["median"] / out["numpy"]["points_per_second"]["median"],
        "cpu": out["compiled"]["cpu_points_per_second"]["median"] / out["numpy"]["cpu_points_per_second"]["median"]}
    return out


_LEGACY_SCRIPT = """
import json, sys, time
sys.path.insert(0, {benchmarks!r})
import numpy as np
from line_sensor import aerial_strip, _best_of
project, xyz = aerial_strip({points}, legacy=True)
project(xyz[:10])
wall, cpu, result = _best_of(lambda: project(xyz), {repeat})
print(json.dumps({{"wall": wall, "cpu": cpu, "fraction_ok": float(np.mean(result.status == 0))}}))
"""


def legacy(checkout: Path, points: int, repeat: int) -> dict:
    """The former pushbroom.linescan.project of ``checkout`` on the aerial points (a subprocess)."""
    script = _LEGACY_SCRIPT.format(benchmarks=str(HERE), points=points, repeat=repeat)
    environment = dict(os.environ, PYTHONPATH=str(checkout))
    # run in the checkout: the current folder comes first on sys.path and must not be this one
    done = subprocess.run([sys.executable, "-c", script], env=environment, cwd=str(checkout), capture_output=True,
                          text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (a smoke test)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--repeat", type=int, default=3, help="calls per round of the compiled search")
    parser.add_argument("--legacy", type=Path, help="source tree of an earlier checkout with pushbroom.linescan.project")
    parser.add_argument("--out", default=str(HERE / "results" / "line_sensor.json"))
    args = parser.parse_args()
    from pushbroom.linesensor.ground_to_image import compiled_available

    if not compiled_available():
        raise SystemExit("line_sensor: the compiled search is not available (no C compiler, or PUSHBROOM_NO_CODEGEN)")
    aerial_points, satellite_points = (50_000, 20_000) if args.quick else (500_000, 300_000)
    rounds = 2 if args.quick else args.rounds
    doc = {"machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine(),
                       "cpus": os.cpu_count(), "load_average_start": os.getloadavg()},
           "rounds": rounds, "repeat": args.repeat, "numpy_repeat": 1, "cases": {}}
    legacy_runs = []
    if args.legacy:
        legacy_runs.append(legacy(args.legacy, aerial_points, args.repeat))
    model, xyz = aerial_strip(aerial_points)
    cases = [("aerial_strip", model, xyz)] + satellite_cases(satellite_points)
    for name, model, xyz in cases:
        doc["cases"][name] = measure(model, xyz, rounds, args.repeat, 1)
        print(f"{name}: {json.dumps(doc['cases'][name])}", flush=True)
    if args.legacy:
        legacy_runs.append(legacy(args.legacy, aerial_points, args.repeat))
        aerial = doc["cases"]["aerial_strip"]
        aerial["legacy"] = {
            "checkout": str(args.legacy), "fraction_ok": legacy_runs[-1]["fraction_ok"],
            "points_per_second": _spread(aerial_points, [r["wall"] for r in legacy_runs]),
            "cpu_points_per_second": _spread(aerial_points, [r["cpu"] for r in legacy_runs])}
        aerial["ratio_compiled_to_legacy"] = {
            "wall": aerial["compiled"]["points_per_second"]["median"] / aerial["legacy"]["points_per_second"]["median"],
            "cpu": aerial["compiled"]["cpu_points_per_second"]["median"]
            / aerial["legacy"]["cpu_points_per_second"]["median"]}
    doc["targets_points_per_second"] = {k: v for k, v in TARGETS.items() if k in doc["cases"]}
    doc["targets_met_best_round"] = {
        k: doc["cases"][k]["compiled"]["points_per_second"]["best"] >= v for k, v in doc["targets_points_per_second"].items()}
    doc["machine"]["load_average_end"] = os.getloadavg()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2) + "\n")
    print(json.dumps(doc, indent=2))


if __name__ == "__main__":
    main()
