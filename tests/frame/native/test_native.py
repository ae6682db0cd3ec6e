"""frame.native: the cache key names what a library was built from and for, foreign or stale
entries are rebuilt instead of loaded, each library is built once per process even from two
threads, and the slow fallback is announced once per process with its reason."""

from __future__ import annotations

import ctypes
import fnmatch
import json
import sys
import threading
import time
from pathlib import Path

import pytest

from frame import native
from frame.native import build, registry, toolchain

needs_compiler = pytest.mark.skipif(toolchain.find_compiler() is None, reason="no C compiler")

VALUE_SOURCE = "int value(void) { return VALUE; }\n"


def value_unit(value=None, stem="value_test", source=VALUE_SOURCE):
    return native.BuildUnit(stem, source, defines=() if value is None else (("VALUE", value),))


def value_of(unit):
    return native.function(unit, "value", [], ctypes.c_int)()


def fake_toolchain(**changes):
    fields = dict(compiler="/usr/bin/cc", identity=("gcc version 12.2.0", "Target: x86_64-linux-gnu"),
                  target=("-march=znver3", "-mavx2", "-mfma"))
    fields.update(changes)
    return toolchain.Toolchain(**fields)


# ----------------------------------------------------------------------------- the key
def test_the_key_changes_with_every_input_of_the_build():
    unit = value_unit(2)
    reference = build.cache_key(build.build_description(unit, fake_toolchain()))
    assert reference == build.cache_key(build.build_description(value_unit(2), fake_toolchain()))  # deterministic
    variants = {
        "CPU target": build.build_description(unit, fake_toolchain(target=("-march=skylake-avx512", "-mavx512f"))),
        "one ISA flag": build.build_description(unit, fake_toolchain(target=("-march=znver3", "-mavx2", "-mno-fma"))),
        "compiler version": build.build_description(unit, fake_toolchain(identity=("gcc version 13.1.0",))),
        "compiler": build.build_description(unit, fake_toolchain(compiler="/usr/bin/clang")),
        "define": build.build_description(value_unit(3), fake_toolchain()),
        "source": build.build_description(value_unit(2, source=VALUE_SOURCE + "\n"), fake_toolchain()),
        "rounding flag": build.build_description(
            native.BuildUnit("value_test", VALUE_SOURCE, defines=(("VALUE", 2),), exact_rounding=True), fake_toolchain()),
    }
    keys = {name: build.cache_key(d) for name, d in variants.items()}
    assert all(key != reference for key in keys.values()), keys
    assert len(set(keys.values())) == len(keys)


def test_the_key_records_every_flag_of_the_compile_command(monkeypatch):
    """A flag added to the one flag set is in the description, hence in the key."""
    unit = value_unit(2)
    before = build.build_description(unit, fake_toolchain())
    monkeypatch.setattr(toolchain, "BASE_FLAGS", toolchain.BASE_FLAGS + ("-fopenmp",))
    after = build.build_description(unit, fake_toolchain())
    assert "-fopenmp" in after["flags"] and "-fopenmp" not in before["flags"]
    assert build.cache_key(after) != build.cache_key(before)
    command = toolchain.compile_command("cc", "k.c", "k.so", unit.defines)
    assert all(flag in command for flag in after["flags"])


GCC_SHOWN = '''Using built-in specs.
Target: x86_64-linux-gnu
gcc version 12.2.0 (Debian 12.2.0-14+deb12u1)
COLLECT_GCC_OPTIONS='-march=native' '-c' '-o' '/dev/null'
 /usr/lib/gcc/x86_64-linux-gnu/12/cc1 -quiet -imultiarch x86_64-linux-gnu /dev/null "-march=znver3" -mmmx -mavx2 -mno-avx512f --param l1-cache-size=32 -mtune=znver3 -dumpbase null -o /tmp/ccX.s
 as --64 -o /dev/null /tmp/ccX.s
'''
CLANG_SHOWN = '''clang version 16.0.6
Target: x86_64-pc-linux-gnu
 "/usr/lib/llvm-16/bin/clang" "-cc1" "-triple" "x86_64-pc-linux-gnu" "-emit-obj" "-main-file-name" "null" "-target-cpu" "znver3" "-target-feature" "+avx2" "-target-feature" "-avx512f" "-o" "/dev/null" "-x" "c" "/dev/null"
'''


def test_the_resolved_target_is_read_from_gcc_and_clang():
    assert toolchain._resolved_target(GCC_SHOWN) == (
        "-march=znver3", "-mmmx", "-mavx2", "-mno-avx512f", "--param", "l1-cache-size=32", "-mtune=znver3")
    assert toolchain._resolved_target(CLANG_SHOWN) == (
        "-triple", "x86_64-pc-linux-gnu", "-target-cpu", "znver3", "-target-feature", "+avx2",
        "-target-feature", "-avx512f")
    assert toolchain._resolved_target("cc: unknown option -###\n") == ()


@needs_compiler
def test_this_machines_compiler_resolves_march_native():
    """The key holds what -march=native means here, not the word 'native'."""
    tools = toolchain.describe(toolchain.find_compiler())
    assert tools.target and not any("native" in t for t in tools.target)
    assert tools.identity
    if any(t.startswith("-march=") for t in tools.target):  # GCC
        assert any(t.startswith("-m") and t != "-march=" for t in tools.target[1:])


def test_without_a_compiler_target_the_cpu_is_described():
    description = toolchain._cpu_description()
    assert description[0] in ("cpuinfo", "processor") and len(description) >= 2
    if Path("/proc/cpuinfo").exists():
        assert any(item.startswith(("flags:", "Features:")) for item in description)


# ----------------------------------------------------------------------------- the cache
@needs_compiler
def test_a_library_is_built_once_and_found_again(fresh_native, monkeypatch):
    assert value_of(value_unit(2)) == 2
    entries = sorted(p.name for p in fresh_native.iterdir())
    assert len(entries) == 2 and entries[0].endswith(".json") and entries[1].endswith(".so")
    manifest = json.loads((fresh_native / entries[0]).read_text())
    assert manifest["target"] == list(registry._toolchain().target)
    assert "-DVALUE=2" in manifest["flags"] and "-march=native" in manifest["flags"]

    registry.reset()  # a new process: the entry is loaded, not compiled

    def no_compiler(command):
        raise AssertionError(f"compiled again: {command}")

    monkeypatch.setattr(build, "run_compiler", no_compiler)
    assert value_of(value_unit(2)) == 2
    assert sorted(p.name for p in fresh_native.iterdir()) == entries  # no scratch left behind


@needs_compiler
def test_defines_are_applied_and_a_failed_build_says_why(fresh_native):
    assert value_of(value_unit(2)) == 2 and value_of(value_unit(3)) == 3
    assert len(list(fresh_native.glob("value_test-*.so"))) == 2
    with pytest.raises(native.NativeCodeUnavailable, match="compiling value_undefined failed.*VALUE"):
        value_of(value_unit(stem="value_undefined"))  # VALUE undefined: the compiler's error
    assert "VALUE" in native.failure("value_undefined")


@needs_compiler
def test_an_entry_built_for_another_cpu_is_not_loaded(fresh_native, monkeypatch):
    """Another machine's library sits under this machine's name (a shared network home, or a copied
    cache): its manifest names another target, so it is rebuilt, never loaded."""
    unit = value_unit(7)
    here = registry._toolchain()
    description = build.build_description(unit, here)
    library = build.library_path(description)
    # The foreign entry: other code (returns 99) described as built for another CPU.
    foreign = build.build(value_unit(99, stem="foreign"), here)
    library.parent.mkdir(parents=True, exist_ok=True)
    library.write_bytes(foreign.read_bytes())
    other = dict(description, target=["-march=skylake-avx512", "-mavx512f"])
    library.with_suffix(".json").write_text(json.dumps(other))
    assert value_of(unit) == 7
    assert json.loads(library.with_suffix(".json").read_text()) == description


@needs_compiler
def test_an_entry_without_its_manifest_is_rebuilt(fresh_native, monkeypatch):
    """A library whose manifest is missing (an interrupted build, an older layout) is not trusted."""
    unit = value_unit(5)
    library = build.build(unit, registry._toolchain())
    library.with_suffix(".json").unlink()
    library.write_bytes(build.build(value_unit(6, stem="other"), registry._toolchain()).read_bytes())
    assert value_of(unit) == 5


@needs_compiler
def test_another_cpu_target_builds_its_own_entry(fresh_native, monkeypatch):
    """The same source on a machine whose -march=native resolves differently gets a new library."""
    assert value_of(value_unit(4)) == 4
    compiled = []
    original = build.run_compiler
    monkeypatch.setattr(build, "run_compiler", lambda command: compiled.append(command) or original(command))
    registry.reset()
    real = toolchain.describe(toolchain.find_compiler())
    monkeypatch.setattr(toolchain, "describe", lambda compiler: fake_toolchain(
        compiler=real.compiler, identity=real.identity, target=real.target + ("-mfictional-extension",)))
    assert value_of(value_unit(4)) == 4
    assert len(compiled) == 1
    assert len(list(fresh_native.glob("value_test-*.so"))) == 2


@needs_compiler
def test_a_damaged_entry_is_rebuilt(fresh_native):
    unit = value_unit(8)
    library = build.build(unit, registry._toolchain())
    library.write_bytes(library.read_bytes()[:100])  # truncated, manifest intact
    assert value_of(unit) == 8


# ----------------------------------------------------------------------------- the registry
@needs_compiler
def test_two_threads_loading_one_kernel_compile_it_once(fresh_native, monkeypatch):
    compiled = []
    original = build.run_compiler

    def slow_compiler(command):
        compiled.append(command)
        time.sleep(0.3)  # both threads are waiting for the same unit meanwhile
        original(command)

    monkeypatch.setattr(build, "run_compiler", slow_compiler)
    start = threading.Barrier(2)
    results = []

    def load():
        start.wait()
        results.append(native.function(value_unit(11), "value", [], ctypes.c_int))

    threads = [threading.Thread(target=load) for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(compiled) == 1
    assert len(results) == 2 and results[0] is results[1] and results[0]() == 11


def test_the_fallback_note_is_printed_once_per_process(fresh_native, monkeypatch, capsys):
    from frame.adjustment import kernels
    from frame.adjustment.codegen import BatchFunction
    from frame import intersection_kernel
    import casadi as ca

    monkeypatch.setenv("PUSHBROOM_NO_CODEGEN", "1")
    assert native.function_or_none(value_unit(2), "value", []) is None
    assert not kernels.available() and not kernels.available()
    assert intersection_kernel._kernel("linear_sums") is None
    x = ca.SX.sym("x")
    assert BatchFunction(ca.Function("note_test", [x], [x * x])).backend == "vm"
    assert native.load_kernel(VALUE_SOURCE, "load_kernel_test", "value", []) is None
    err = capsys.readouterr().err
    assert err.count("pushbroom-orientation: compiled kernels are not used") == 1, err
    assert "PUSHBROOM_NO_CODEGEN is set" in err and "slower numpy" in err
    with pytest.raises(native.NativeCodeUnavailable, match="PUSHBROOM_NO_CODEGEN"):
        native.function(value_unit(2), "value", [])


def test_without_a_compiler_the_note_names_the_reason(fresh_native, monkeypatch, capsys):
    monkeypatch.setattr(toolchain, "find_compiler", lambda: None)
    assert not native.compiler_available()
    assert native.function_or_none(value_unit(2), "value", []) is None
    assert native.function_or_none(value_unit(3), "value", []) is None
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no C compiler found" in err
    assert not fresh_native.exists()  # nothing was written


@needs_compiler
def test_a_failed_build_falls_back_and_is_not_retried(fresh_native, monkeypatch, capsys):
    broken = native.BuildUnit("broken_test", "int value(void) { return }\n")
    assert native.function_or_none(broken, "value", []) is None
    monkeypatch.setattr(build, "run_compiler", lambda command: pytest.fail("retried"))
    assert native.function_or_none(broken, "value", []) is None
    err = capsys.readouterr().err
    assert err.count("compiled kernels are not used") == 1 and "compiling broken_test failed" in err


@needs_compiler
def test_no_codegen_holds_for_libraries_loaded_before(fresh_native, monkeypatch):
    assert native.function_or_none(value_unit(2), "value", [], ctypes.c_int)() == 2
    monkeypatch.setenv("PUSHBROOM_NO_CODEGEN", "1")
    assert native.function_or_none(value_unit(2), "value", [], ctypes.c_int) is None


def test_cache_directory_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("PUSHBROOM_CACHE_DIR", str(tmp_path / "a"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert native.cache_directory() == tmp_path / "a"
    monkeypatch.delenv("PUSHBROOM_CACHE_DIR")
    assert native.cache_directory() == tmp_path / "xdg" / "pushbroom-orientation"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert native.cache_directory() == Path.home() / ".cache" / "pushbroom-orientation"


def test_every_c_source_is_package_data():
    """The kernels are read from the installed package: pyproject's package-data must ship every C file."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    root = Path(native.__file__).parents[2]
    package_data = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    missing = []
    for package in ("frame", "pushbroom"):
        patterns = package_data.get(package, [])
        for path in [*(root / package).rglob("*.c"), *(root / package).rglob("*.h")]:
            name = path.relative_to(root / package).as_posix()
            if not any(fnmatch.fnmatch(name, p) for p in patterns):
                missing.append(f"{package}/{name}")
    assert missing == []
    sources = sorted((root / "frame" / "native" / "src").glob("*.c"))
    # through importlib.resources, with the headers of the folder written out in place
    assert sources and all(native.source_file(p.name) == build.inline_headers(p.read_text()) for p in sources)
    header = (root / "frame" / "native" / "src" / "parallel.h").read_text()
    assert header.rstrip("\n") in native.source_file("gram_scatter.c") and "#include \"" not in native.source_file("gram_scatter.c")
