"""Build one native library into the kernel cache, under a key of everything it was built from and for.

A :class:`BuildUnit` is one C translation unit: its text (the hand-written kernels of
``frame/native/src/``, or code generated at run time), the compile-time constants passed as
``-D`` flags, and whether it must round like numpy.  :func:`build` turns it into a shared library
in :func:`cache_directory`:

- the file is ``<stem>-<key>.so``, the key a hash of the :func:`build_description`: the source
  (its SHA-256), every flag, the compiler's path, version and target triple, the resolved CPU
  target and the platform;
- beside it ``<stem>-<key>.json`` holds that description; a library is loaded only when its
  description equals the one this process would build, so an entry written by another machine,
  another compiler or an interrupted build is rebuilt, never loaded;
- the library is compiled in a scratch directory of the cache and moved into place with
  :func:`os.replace`, so processes that share the cache never see a half-written file.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import re
import subprocess
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from . import toolchain

__all__ = ["BuildUnit", "build", "build_description", "cache_directory", "cache_key", "cached", "discard",
           "inline_headers", "library_path", "run_compiler", "source_file", "source_unit"]

#: Version of the key and manifest layout; raised when their meaning changes.
KEY_FORMAT = 1


def cache_directory() -> Path:
    """Where compiled kernels live: ``$PUSHBROOM_CACHE_DIR``, else ``$XDG_CACHE_HOME/pushbroom-orientation``,
    else ``~/.cache/pushbroom-orientation``."""
    base = os.environ.get("PUSHBROOM_CACHE_DIR")
    if base:
        return Path(base)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "pushbroom-orientation"


@functools.lru_cache(maxsize=None)
def source_file(name: str) -> str:
    """Text of the hand-written C file ``name`` shipped in ``frame/native/src/`` (package data), with
    the headers of that folder it includes (``#include "parallel.h"``) written out in place, so
    that the text is complete and its hash covers them."""
    return inline_headers(resources.files(__package__).joinpath("src", name).read_text(encoding="utf-8"))


_LOCAL_INCLUDE = re.compile(r'^#include "([A-Za-z0-9_]+\.h)"[ \t]*$', re.MULTILINE)


def inline_headers(text: str) -> str:
    """``text`` with every ``#include "name.h"`` of ``frame/native/src/`` replaced by that header's text."""
    return _LOCAL_INCLUDE.sub(lambda match: source_file(match.group(1)).rstrip("\n"), text)


@dataclass(frozen=True)
class BuildUnit:
    """One C translation unit to build.

    Attributes
    ----------
    stem : str
        Readable prefix of the cached file's name (e.g. ``gram_scatter_2x6x6``).
    source : str or callable
        The C text, or a function returning it (called only when the library must be built;
        then ``identity`` must determine its result, e.g. a serialised CasADi Function).
    defines : tuple of (name, value)
        Compile-time constants (``-Dname=value``): block sizes, names of generated functions.
    exact_rounding : bool
        Build without floating-point contraction, for kernels that must round like numpy.
    identity : str or None
        What the source text is a function of; None: the text itself.
    generator : str or None
        The program that writes the text from its identity (``casadi 3.8.2``): part of the key of
        a library built at run time, not of a library built into the package (:mod:`.builtin`).
    recipe : tuple
        How the package's build makes the same text (:mod:`.catalogue`): ``("file", path)`` of a
        C file of the package (relative to its root), ``("casadi", serialised Function)``, or
        empty (the text itself is recorded).
    """

    stem: str
    source: object
    defines: tuple = ()
    exact_rounding: bool = False
    identity: str | None = None
    generator: str | None = None
    recipe: tuple = ()

    def __post_init__(self):
        if callable(self.source) and self.identity is None:
            raise ValueError(f"build unit {self.stem!r}: a generated source needs the identity it is a function of")

    def text(self) -> str:
        """The C text (generated now when ``source`` is a function)."""
        return self.source() if callable(self.source) else self.source

    def source_digest(self) -> str:
        """SHA-256 of the identity, or of the text."""
        if self.identity is not None:
            return "identity:" + hashlib.sha256(self.identity.encode()).hexdigest()
        return "sha256:" + hashlib.sha256(self.text().encode()).hexdigest()


def source_unit(stem: str, name: str, defines: tuple = (), exact_rounding: bool = False) -> BuildUnit:
    """The :class:`BuildUnit` of the hand-written kernel ``frame/native/src/<name>`` with ``defines``."""
    return BuildUnit(stem, source_file(name), defines=tuple(defines), exact_rounding=exact_rounding,
                     recipe=("file", f"frame/native/src/{name}"))


def build_description(unit: BuildUnit, tools: toolchain.Toolchain) -> dict:
    """Everything the library of ``unit`` is built from and for (the cache key's contents)."""
    return {
        "format": KEY_FORMAT,
        "stem": unit.stem,
        "source": unit.source_digest(),
        **({"generator": unit.generator} if unit.generator else {}),
        "flags": toolchain.flags(unit.defines, unit.exact_rounding, tools.openmp) + list(toolchain.LINK_LIBRARIES),
        **tools.description(),
    }


def cache_key(description: dict) -> str:
    """32 hex digits of the SHA-256 of the canonical JSON of ``description``."""
    canonical = json.dumps(description, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:32]


def library_path(description: dict) -> Path:
    """``<cache>/<stem>-<key>.so``."""
    return cache_directory() / f"{description['stem']}-{cache_key(description)}.so"


def _manifest_path(library: Path) -> Path:
    return library.with_suffix(".json")


def cached(description: dict) -> Path | None:
    """The cached library of ``description`` if it exists and its manifest matches, else None."""
    library = library_path(description)
    try:
        recorded = json.loads(_manifest_path(library).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return library if recorded == description and library.is_file() else None


def discard(library: Path) -> None:
    """Remove a cache entry (its manifest first, so that it is never taken as valid meanwhile)."""
    for path in (_manifest_path(library), library):
        try:
            path.unlink()
        except FileNotFoundError:
            pass


def run_compiler(command: list) -> None:
    """Run one compile command; raises subprocess.CalledProcessError with the compiler's output."""
    subprocess.run(command, check=True, capture_output=True, text=True)


def build(unit: BuildUnit, tools: toolchain.Toolchain) -> Path:
    """The cached library of ``unit`` for ``tools``, compiled first if no matching entry exists.

    Raises OSError (cache not writable) or subprocess.CalledProcessError (the compiler failed).
    """
    description = build_description(unit, tools)
    library = cached(description)
    if library is not None:
        return library
    library = library_path(description)
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent, prefix=".build-") as scratch:
        c_file = Path(scratch) / f"{unit.stem}.c"
        c_file.write_text(unit.text(), encoding="utf-8")
        built = Path(scratch) / library.name
        run_compiler(toolchain.compile_command(tools.compiler, str(c_file), str(built), unit.defines,
                                               unit.exact_rounding, tools.openmp))
        manifest = Path(scratch) / "manifest.json"
        manifest.write_text(json.dumps(description, sort_keys=True, indent=1) + "\n", encoding="utf-8")
        # The library first, then its manifest: a reader that sees the manifest sees the library.
        os.replace(built, library)
        os.replace(manifest, _manifest_path(library))
    return library
