"""Build step of the package: the library's own kernels compiled into extension modules.

``pip install .`` (and ``pip wheel .``) runs setuptools with this file: besides the pure-Python
packages, :class:`BuildBuiltinKernels` compiles every unit of ``frame/native/builtin_units.json.gz``
(the residual kinds and kernel sizes of the library's default workloads, see
``frame/native/catalogue.py``) into one shared library per instruction-set level,
``frame/native/_builtin_<level>`` (``frame/native/builtin.py`` picks the one this CPU runs):

- the CasADi Functions are turned into C here (CasADi is a build requirement, see
  pyproject.toml); the hand-written kernels are compiled from the package's C files as they are;
- each unit is its own translation unit, its constants ``#define``d in front and its entry
  points renamed ``pb_<key>_<symbol>`` (the key of ``frame.native.builtin.builtin_key``);
- flags: ``-O3 -ffp-contract=off`` (the same numbers at every level), ``-fopenmp`` where the
  compiler has it (the kernels' threads), ``-march=x86-64-v2`` and ``-march=x86-64-v3`` on x86-64;
- the translation units are compiled in parallel on every core.

The build needs a C compiler; the installed package needs none for its own models.
"""

from __future__ import annotations

import importlib.util
import os
import platform
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent


def _native():
    """``frame/native`` loaded on its own (it needs only the standard library, and CasADi for the kinds),
    without importing ``frame`` and its run-time dependencies."""
    name = "_pushbroom_native_build"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, ROOT / "frame" / "native" / "__init__.py",
                                                      submodule_search_locations=[str(ROOT / "frame" / "native")])
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


#: The flags of every level (GCC and Clang); a level adds its -march.
COMMON_FLAGS = ["-O3", "-fPIC", "-ffp-contract=off"]
OPENMP_FLAGS = ["-fopenmp"]
LEVEL_FLAGS = {"x86-64-v2": ["-march=x86-64-v2"], "x86-64-v3": ["-march=x86-64-v3"], "generic": []}

CPU_PROBE = r"""
/* Which level this CPU runs (frame.native.builtin.cpu_supports), and an empty module: the library
   is called through ctypes, but importing it (pkgutil.walk_packages, documentation tools) works. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
int pb_builtin_cpu_supports_x86_64_v3(void) {
#if (defined(__GNUC__) || defined(__clang__)) && defined(__x86_64__)
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi")
      && __builtin_cpu_supports("bmi2");
#else
  return 0;
#endif
}
static struct PyModuleDef pb_module = {
  PyModuleDef_HEAD_INIT, "frame.native.%(module)s",
  "The built-in kernels of frame.native for one instruction-set level, called through ctypes "
  "(frame.native.builtin); the module itself holds nothing.", 0, NULL};
PyMODINIT_FUNC PyInit_%(module)s(void) { return PyModuleDef_Init(&pb_module); }
"""


class BuildBuiltinKernels(build_ext):
    """build_ext for the built-in kernel libraries (one per level), compiled in parallel."""

    def run(self):
        self._units = None
        super().run()

    def _prepare(self):
        """Generate the translation units once: (key, stem, C text) of every unit of the catalogue."""
        if self._units is None:
            native = _native()
            catalogue = native.catalogue.read(ROOT / "frame" / "native" / "builtin_units.json.gz")
            units = []
            for unit, symbols in native.catalogue.units(catalogue, ROOT):
                key = native.builtin.builtin_key(unit)
                head = [f"/* {unit.stem}: built into the package (setup.py) */"]
                head += [f"#define {name} {value}" for name, value in unit.defines]
                head += [f"#define {symbol} pb_{key}_{symbol}" for symbol in symbols]
                units.append((key, unit.stem, "\n".join(head) + "\n" + unit.text()))
            self._units = units
        return self._units

    def _works(self, flags, source="int main(void) { return 0; }\n", link=False) -> bool:
        """True when the compiler compiles ``source`` with ``flags`` (and links it, with ``link``)."""
        with tempfile.TemporaryDirectory() as scratch:
            path = Path(scratch) / "probe.c"
            path.write_text(source)
            try:
                objects = self.compiler.compile([str(path)], output_dir=scratch, extra_postargs=flags)
                if link:
                    self.compiler.link_executable(objects, "probe", output_dir=scratch, extra_postargs=flags)
            except Exception:  # noqa: BLE001 - any failure means: not these flags
                return False
        return True

    def build_extension(self, ext):
        if not ext.name.startswith("frame.native._builtin_"):
            return super().build_extension(ext)
        level = ext.name.rsplit("_builtin_", 1)[1].replace("_", "-")
        flags = COMMON_FLAGS + LEVEL_FLAGS[level]
        if not self._works(flags):
            print(f"setup.py: the compiler does not build {level} ({' '.join(flags)}); {ext.name} left out",
                  file=sys.stderr)
            return
        openmp = OPENMP_FLAGS if self._works(OPENMP_FLAGS, "#include <omp.h>\nint main(void) "
                                             "{ return omp_get_max_threads() > 0 ? 0 : 1; }\n", link=True) else []
        if not openmp:
            print("setup.py: no OpenMP in this compiler; the built-in kernels run on one thread", file=sys.stderr)
        folder = Path(self.build_temp) / "builtin" / level
        folder.mkdir(parents=True, exist_ok=True)
        module = ext.name.rsplit(".", 1)[1]
        sources = []
        for key, stem, text in self._prepare():
            path = folder / f"{stem}-{key}.c"
            if not path.is_file() or path.read_text() != text:
                path.write_text(text)
            sources.append(path)
        probe = folder / "cpu_probe.c"
        probe.write_text(CPU_PROBE % {"module": module})
        sources.append(probe)

        def compile_one(path):
            return self.compiler.compile([str(path)], output_dir=str(folder / "objects"),
                                         extra_postargs=flags + openmp)[0]

        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            objects = list(pool.map(compile_one, sources))
        target = self.get_ext_fullpath(ext.name)
        Path(target).parent.mkdir(parents=True, exist_ok=True)
        self.compiler.link_shared_object(objects, target, libraries=["m"], extra_postargs=openmp)


def _extensions() -> list:
    native = _native()
    return [Extension(f"frame.native.{native.builtin.module_name(level)}", sources=[])
            for level in native.builtin.levels(platform.machine())]


setup(ext_modules=_extensions(), cmdclass={"build_ext": BuildBuiltinKernels})
