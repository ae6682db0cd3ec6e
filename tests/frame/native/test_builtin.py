"""The kernels built into the package (setup.py, frame.native.builtin): found by a key of what
they are, for the CPU's instruction-set level, with the same numbers at every level, and used
without any compiler at run time; the catalogue of what is built in round-trips."""

from __future__ import annotations

import numpy as np
import pytest

from frame import native
from frame.native import builtin, catalogue, registry, toolchain

ROOT = __import__("pathlib").Path(native.__file__).parents[2]


def require_builtin():
    status = builtin.status()
    if status["level"] is None:
        pytest.fail(f"the built-in kernels are not there ({status['reason']}): install the package "
                    "(pip install -e . builds them in place)")
    return status


def test_the_key_is_what_the_code_is_not_how_it_was_built():
    unit = native.BuildUnit("t", "int f(void) { return N; }", defines=(("N", 2),))
    assert builtin.builtin_key(unit) == builtin.builtin_key(native.BuildUnit("other stem", unit.source, unit.defines,
                                                                              exact_rounding=True, generator="x 1"))
    assert builtin.builtin_key(unit) != builtin.builtin_key(native.BuildUnit("t", unit.source, (("N", 3),)))
    assert builtin.builtin_key(unit) != builtin.builtin_key(native.BuildUnit("t", unit.source + " ", unit.defines))
    assert builtin.exported_name(unit, "f") == f"pb_{builtin.builtin_key(unit)}_f"


def test_a_kind_finds_its_code_by_its_serialisation():
    """The identity of a generated kind leaves out the CasADi version (it is in the run-time key only)."""
    import casadi as ca

    x = ca.SX.sym("x", 2)
    function = ca.Function("key_test", [x], [ca.sin(x) * x[0]])
    unit, symbol = native.casadi_source.batch_unit(function)
    again, _ = native.casadi_source.batch_unit(ca.Function.deserialize(function.serialize()))
    assert builtin.builtin_key(unit) == builtin.builtin_key(again) and symbol.endswith("_batch")
    assert ca.__version__ not in unit.identity and unit.generator == f"casadi {ca.__version__}"
    description = native.build.build_description(unit, toolchain.Toolchain("/usr/bin/cc", ("gcc",), ("-march=x",)))
    assert description["generator"] == unit.generator


def test_the_library_of_the_cpus_level_is_loaded():
    status = require_builtin()
    assert status["levels"] == builtin.levels()
    baseline = __import__("ctypes").CDLL(str(builtin._library_file(status["levels"][0])))
    best = [level for level in status["levels"] if builtin.cpu_supports(level, baseline)][-1]
    assert status["level"] == best
    flags = open("/proc/cpuinfo").read() if __import__("os").path.exists("/proc/cpuinfo") else ""
    if "x86-64-v3" in status["levels"] and flags:
        has_v3 = all(f" {flag}" in flags for flag in ("avx2", "fma", "bmi1", "bmi2"))
        assert builtin.cpu_supports("x86-64-v3", baseline) == has_v3


def test_the_library_s_own_kernels_are_built_in():
    require_builtin()
    from frame.adjustment import kernels

    unit = kernels._unit("pair_products", (("S1", 6), ("S2", 6), ("S3", 3)))  # the frame EO's Schur products
    assert builtin.lookup(unit, "pair_products") is not None
    unknown = kernels._unit("gram_scatter", (("S1", 7), ("S2", 11), ("S3", 13)))  # a size no model uses
    assert builtin.lookup(unknown, "gram_scatter") is None


def _solve_small_bal():
    from frame.bal import simulate_bal
    from pushbroom.commands.bal import solve_bal

    _, start = simulate_bal(n_cameras=6, n_points=300, seed=5, noise_px=0.5)
    result = solve_bal(start, max_iterations=5)
    return [result["cameras_solution"], result["points_solution"]]


def test_every_level_gives_the_same_numbers(monkeypatch):
    """Built without contraction at every level: a solve on x86-64-v2 and on v3 agrees to the last bit."""
    status = require_builtin()
    if len(status["levels"]) < 2:
        pytest.skip("one level only on this machine")
    monkeypatch.setattr(toolchain, "find_compiler", lambda: None)  # only built-in code can run
    solutions = []
    for level in status["levels"]:
        monkeypatch.setenv(builtin.TARGET_VARIABLE, level)
        registry.reset()
        assert builtin.status()["level"] == level
        solutions.append(_solve_small_bal())
    registry.reset()
    for a, b in zip(*solutions):
        assert np.array_equal(a, b)


def test_no_compiler_is_needed_for_the_library_s_own_models(fresh_native, monkeypatch, capsys):
    """No compiler, an empty cache: the BAL and frame models run compiled, silently, writing nothing."""
    require_builtin()
    monkeypatch.setattr(toolchain, "find_compiler", lambda: None)
    from frame.adjustment.problem import _KIND_CACHE

    _solve_small_bal()
    assert "compiled kernels are not used" not in capsys.readouterr().err
    assert not fresh_native.exists()  # nothing was compiled into the cache
    kinds = [kind for kind in _KIND_CACHE.values() if "bal" in kind.name]
    assert kinds and all(kind.batch.backend == "c" for kind in kinds)


def test_forced_level_and_switching_off(monkeypatch):
    require_builtin()
    from frame.adjustment import kernels

    unit = kernels._unit("scatter_rows")
    monkeypatch.setenv(builtin.TARGET_VARIABLE, "none")
    builtin.reset()
    assert builtin.lookup(unit, "scatter_rows") is None and "none" in builtin.status()["reason"]
    monkeypatch.setenv(builtin.TARGET_VARIABLE, "pentium-mmx")
    builtin.reset()
    assert builtin.lookup(unit, "scatter_rows") is None and "pentium-mmx" in builtin.status()["reason"]
    monkeypatch.delenv(builtin.TARGET_VARIABLE)
    builtin.reset()
    assert builtin.lookup(unit, "scatter_rows") is not None


def test_the_catalogue_round_trips(tmp_path):
    """Recorded units written and read back give the units the build compiles, under the same keys."""
    import casadi as ca

    from frame.adjustment import kernels

    x = ca.SX.sym("x", 3)
    generated, symbol = native.casadi_source.batch_unit(ca.Function("catalogue_test", [x], [x * x[1]]))
    file_unit = kernels._unit("pair_products", (("S1", 6), ("S2", 6), ("S3", 3)))
    text_unit = native.BuildUnit("text_test", "int value(void) { return 4; }\n", exact_rounding=True)
    asked = [(generated, symbol), (file_unit, "pair_products"), (text_unit, "value"), (text_unit, "value")]
    entries = catalogue.entries(asked)
    assert len(entries) == 3 and {tuple(e["symbols"]) for e in entries} == {(symbol,), ("pair_products",), ("value",)}
    path = tmp_path / "units.json.gz"
    catalogue.write(entries, path)
    first = path.read_bytes()
    catalogue.write(entries, path)
    assert path.read_bytes() == first  # reproducible
    rebuilt = catalogue.units(catalogue.read(path), ROOT)
    assert sorted(builtin.builtin_key(u) for u, _ in rebuilt) == sorted(builtin.builtin_key(u) for u, _ in asked[:3])
    assert catalogue.read(tmp_path / "absent.json.gz") == []


def test_the_package_s_catalogue_is_readable_and_small():
    entries = catalogue.read()
    assert len(entries) > 50
    kinds = {next(k for k in ("file", "casadi", "text") if k in e) for e in entries}
    assert kinds == {"file", "casadi", "text"}
    assert all((ROOT / e["file"]).is_file() for e in entries if "file" in e)
    assert catalogue.CATALOGUE.stat().st_size < 500_000


def test_the_demo_runs_compiled_in_a_process_without_a_compiler(tmp_path):
    """A new process with no compiler on its PATH, CC pointing nowhere and an empty cache: the demo
    runs on the built-in kernels (no fallback note, nothing compiled, nothing written to the cache)."""
    import os
    import subprocess
    import sys

    require_builtin()
    bin_folder = tmp_path / "bin"  # an empty PATH: no cc, gcc or clang
    bin_folder.mkdir()
    env = {key: value for key, value in os.environ.items() if not key.startswith("PUSHBROOM_")}
    env.update(PATH=str(bin_folder), CC="/nonexistent", PUSHBROOM_CACHE_DIR=str(tmp_path / "cache"),
               TMPDIR=str(tmp_path))
    code = ("import sys; from frame.native import registry, toolchain; from pushbroom.cli import main; "
            "assert toolchain.find_compiler() is None; status = main(['demo']); "
            "print('compiler probed:', registry._state['probed'], file=sys.stderr); sys.exit(status)")
    shown = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True,
                           text=True, timeout=300)
    assert shown.returncode == 0, shown.stderr
    assert "compiled kernels are not used" not in shown.stderr
    assert "compiler probed: False" in shown.stderr  # every kernel the demo asked for was built in
    assert not (tmp_path / "cache").exists()
