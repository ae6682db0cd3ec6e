"""The library's default workloads, whose kernels the package builds in (frame.native.catalogue).

Each workload runs a command as a user would, with default options: the demo, a BAL problem,
the simulated frame block, ADS blocks of every trajectory model, RPC and rigorous satellite
blocks, and the comparison of rigorous and empirical models.  Every residual kind and kernel
size they ask for is what ``pip install .`` compiles into ``frame/native/_builtin_*``::

    python -m pushbroom.commands.builtin_workloads          # rewrite frame/native/builtin_units.json.gz
    python -m pushbroom.commands.builtin_workloads --check  # say which units the built-in library lacks

(``--check`` is what ``tests/pushbroom/test_builtin_workloads_command.py`` asserts.)
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
from pathlib import Path

__all__ = ["WORKLOADS", "missing_units", "record", "run_workloads"]


def _bal(folder: Path) -> list:
    from frame.bal import simulate_bal, write_bal

    truth, start = simulate_bal(n_cameras=6, n_points=60, seed=0, noise_px=0.5)
    path = folder / "problem.txt"
    write_bal(path, start)
    return ["bal", str(path)]


def _simulated(kind: str, *options: str):
    def commands(folder: Path) -> list:
        name = "_".join([kind, *options]).replace("-", "")
        project = folder / name
        return [["simulate", kind, "--out", str(project), *options], ["adjust", str(project), "--quiet"]]

    return commands


#: name -> function of a scratch folder returning the command lines (one, or a list of them).
WORKLOADS = {
    "demo": lambda folder: ["demo"],
    "bal": _bal,
    "frame block": _simulated("frame"),
    "ADS block, GNSS/IMU": _simulated("ads"),
    "ADS block, orientation fixes": _simulated("ads", "--model", "orientation_fixes"),
    "ADS block, polynomial": _simulated("ads", "--model", "polynomial"),
    "RPC block": _simulated("satellite", "--kind", "rpc"),
    "satellite block": _simulated("satellite", "--kind", "satellite"),
    "comparison of models": lambda folder: [
        *_simulated("ads", "--seed", "11")(folder)[:1],
        ["compare", str(folder / "ads_seed_11"), "--control-counts", "3", "--out", str(folder / "compare"),
         "--quiet"]],
}


def run_workloads(folder: Path, names=None) -> None:
    """Run the workloads ``names`` (default all) in ``folder``, their output swallowed; raises on failure."""
    from ..cli import main

    for name in names or WORKLOADS:
        lines = WORKLOADS[name](Path(folder))
        for argv in lines if isinstance(lines[0], list) else [lines]:
            with contextlib.redirect_stdout(io.StringIO()):
                status = main(argv)
            if status:
                raise RuntimeError(f"workload {name!r}: pushbroom {' '.join(argv)} exited with {status}")


def record(names=None) -> list:
    """The ``(unit, symbol)`` pairs the workloads ask for (run in a scratch folder)."""
    from frame.native.registry import recording

    with tempfile.TemporaryDirectory(prefix="pushbroom-workloads-") as folder, recording() as asked:
        run_workloads(Path(folder), names)
    return asked


def missing_units(asked) -> list:
    """Stems and symbols of the recorded units that the built-in library of this process lacks."""
    from frame.native import builtin

    return sorted({f"{unit.stem}:{symbol}" for unit, symbol in asked if builtin.lookup(unit, symbol) is None})


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pushbroom.commands.builtin_workloads", description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="list the units the built-in library lacks")
    args = parser.parse_args(argv)
    from frame.native import catalogue

    asked = record()
    if args.check:
        missing = missing_units(asked)
        print("\n".join(missing) if missing else "every unit of the workloads is built in")
        return 1 if missing else 0
    entries = catalogue.entries(asked)
    catalogue.write(entries)
    print(f"{len(entries)} units written to {catalogue.CATALOGUE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
