"""What the package's build compiles in: the catalogue of built-in units, and how it is recorded.

The library's own residual kinds are many parametrised families (self-calibration sets,
trajectory degrees, priors of any dimension), and the hand-written kernels are built per block
size.  The catalogue (``frame/native/builtin_units.json.gz``, package data) lists the units that
the library's default workloads ask for, each as its recipe:

- ``file``: a C file of the package (its path from the package's root) and its constants; the
  build compiles the file as it is then, so an edited kernel is built in as edited;
- ``casadi``: a CasADi Function, serialised; the build generates its C (:mod:`.casadi_source`);
- ``text``: C text given as a string by a module (recorded as it is).

:func:`frame.native.registry.recording` collects every unit asked of :func:`frame.native.function`
while it is open; ``python -m pushbroom.commands.builtin_workloads`` runs the workloads under it
and rewrites the catalogue (the test ``tests/pushbroom/test_builtin_workloads_command.py`` fails
when a workload asks for a unit the built-in library does not hold, e.g. after an equation
changed).  Kinds and sizes
not in the catalogue (a user's own residual kinds, unusual block sizes) are built at run time.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

from .build import BuildUnit, inline_headers
from .builtin import builtin_key

__all__ = ["CATALOGUE", "entries", "read", "units", "write"]

#: The catalogue file of the package.
CATALOGUE = Path(__file__).with_name("builtin_units.json.gz")
#: Version of the catalogue's layout.
CATALOGUE_FORMAT = 1


def entries(asked) -> list:
    """Catalogue entries of recorded ``(unit, symbol)`` pairs: one per unit, with all its symbols, sorted."""
    by_key: dict = {}
    for unit, symbol in asked:
        key = builtin_key(unit)
        entry = by_key.get(key)
        if entry is None:
            entry = {"stem": unit.stem, "key": key, "symbols": [],
                     "defines": [[str(name), str(value)] for name, value in unit.defines]}
            kind = unit.recipe[0] if unit.recipe else "text"
            entry[kind] = unit.recipe[1] if unit.recipe else unit.text()
            by_key[key] = entry
        if symbol not in entry["symbols"]:
            entry["symbols"] = sorted([*entry["symbols"], symbol])
    return sorted(by_key.values(), key=lambda e: (e["stem"], e["key"]))


def write(catalogue: list, path: Path = CATALOGUE) -> None:
    """Write ``catalogue`` (gzip'd JSON, reproducible: no time stamp)."""
    text = json.dumps({"format": CATALOGUE_FORMAT, "units": catalogue}, indent=0, sort_keys=True) + "\n"
    with open(path, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0, filename="") as out:
        out.write(text.encode())


def read(path: Path = CATALOGUE) -> list:
    """The entries of the catalogue at ``path`` (empty when there is none)."""
    try:
        with gzip.open(path, "rt", encoding="utf-8") as handle:
            document = json.load(handle)
    except FileNotFoundError:
        return []
    if document.get("format") != CATALOGUE_FORMAT:
        raise ValueError(f"{path}: catalogue format {document.get('format')!r}, expected {CATALOGUE_FORMAT}")
    return document["units"]


def units(catalogue: list, root: Path) -> list:
    """The ``(BuildUnit, symbols)`` of every entry, as the package's build compiles them.

    ``root``: the package's source root (``file`` entries are read from it, as they are now);
    ``casadi`` entries need CasADi to generate their C.
    """
    built = []
    for entry in catalogue:
        defines = tuple((name, value) for name, value in entry["defines"])
        if "file" in entry:
            text = inline_headers((Path(root) / entry["file"]).read_text(encoding="utf-8"))
            unit = BuildUnit(entry["stem"], text, defines=defines, recipe=("file", entry["file"]))
        elif "casadi" in entry:
            import casadi as ca

            from .casadi_source import batch_unit

            unit, _ = batch_unit(ca.Function.deserialize(entry["casadi"]), entry["casadi"])
        else:
            unit = BuildUnit(entry["stem"], entry["text"], defines=defines)
        built.append((unit, list(entry["symbols"])))
    return built
