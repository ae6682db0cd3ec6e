"""The building blocks of the input schema: key paths, number ranges, TOML value specs, CSV cell specs.

:mod:`.schema` declares every key and column of the project folder and of the sensor model files
with these pieces; the readers only ask the declarations to read their values.  Every refusal is
a :class:`~frame.errors.ProjectFormatError` that names the file and the key path
(``cameras[0].focal_length``) or the CSV line and column, what was expected and what was found::

    <file>, column '<key path>': expected <spec>, found <value>

A TOML value is read by a :class:`Spec` (``spec.read(value, at)``), a table by a :class:`Table`
of :class:`Key` declarations (unknown keys refused with a suggestion, required keys named when
missing, defaults filled in), a CSV column by a :class:`Cells` spec over a whole column at once
(no per-row Python loop), a CSV file by a :class:`CsvSchema` (required, optional and alternative
columns).  Numbers are finite and inside a :class:`Range` wherever they are read.
"""

from __future__ import annotations

import difflib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from frame.errors import InputError, ProjectFormatError

from .csv_table import CsvTable, check_header, read_csv

__all__ = [
    "REQUIRED", "describe", "bound_text", "KeyPath", "Range", "Spec", "Number", "Integer", "Boolean", "String",
    "Choice", "Array", "Names", "ParameterTable", "Key", "Table", "TableArray", "Cells", "IdCells", "NumberCells",
    "SigmaCells", "ChoiceCells", "CountCells", "Column", "CsvSchema",
]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: Default of a :class:`Key` that must be given.
REQUIRED = _Required()
_WORDS = {2: "two", 3: "three"}


def describe(value) -> str:
    """How a TOML value reads in an error message: its type and its value."""
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, int):
        text = str(value) if abs(value) < 10 ** 30 else f"{str(value)[:12]}... ({len(str(abs(value)))} digits)"
        return f"the integer {text}"
    if isinstance(value, float):
        return f"the number {value!r}"
    if isinstance(value, str):
        text = json.dumps(value)
        return f"the string {text if len(text) <= 60 else text[:57] + '...'}"
    if isinstance(value, list):
        text = repr(value)
        return f"the array {text if len(text) <= 60 else text[:57] + '...'}"
    if isinstance(value, dict):
        return "a table"
    return f"the {type(value).__name__} {value}"


def bound_text(value) -> str:
    """A bound as a person writes it: ``1e8``, ``1e-30``, ``3600``, ``0.5``."""
    if isinstance(value, int) or not math.isfinite(value):
        return str(value)
    exponent = math.log10(abs(value)) if value else 0.0
    if abs(exponent) >= 4 and exponent == round(exponent):
        return f"{'-' if value < 0 else ''}1e{int(exponent)}"
    text = f"{value:g}"
    mantissa, _, exponent = text.partition("e")
    return mantissa if not exponent else f"{mantissa}e{int(exponent)}"


# ---------------------------------------------------------------------------------------------
# where: the file and the key path


@dataclass(frozen=True)
class KeyPath:
    """A place in a TOML file: the file and the key path (``""`` for the top level).

    ``at.key("cameras").index(0).key("focal_length")`` is ``cameras[0].focal_length``.
    """

    file: Path
    path: str = ""

    def key(self, name: str) -> "KeyPath":
        return KeyPath(self.file, f"{self.path}.{name}" if self.path else name)

    def index(self, i: int) -> "KeyPath":
        return KeyPath(self.file, f"{self.path}[{i}]")

    @property
    def where(self) -> str:
        """``[cameras[0]]``, or ``the top level``."""
        return f"[{self.path}]" if self.path else "the top level"

    def error(self, message: str) -> ProjectFormatError:
        """A :class:`ProjectFormatError` at this key (the file's top when ``path`` is empty)."""
        return ProjectFormatError(message, path=self.file, column=self.path or None)

    def checked(self, build):
        """``build()``, with an :class:`~frame.errors.InputError` of the object it builds (a sensor
        refusing its values) turned into a refusal at this key."""
        try:
            return build()
        except ProjectFormatError:
            raise
        except InputError as exc:
            raise self.error(str(exc)) from None


# ---------------------------------------------------------------------------------------------
# ranges


@dataclass(frozen=True)
class Range:
    """The numbers a key or a column accepts: finite, with ``minimum <= value <= maximum``.

    ``positive`` adds ``value > 0`` (and says so in messages); ``zero`` accepts 0 besides the
    interval (a sigma: 0 fixes the value, a positive sigma is between the bounds).
    """

    minimum: float = -math.inf
    maximum: float = math.inf
    unit: str = ""
    positive: bool = False
    zero: bool = False

    def accepts(self, values) -> np.ndarray:
        """Boolean mask (same shape as ``values``) of the accepted numbers."""
        values = np.asarray(values, dtype=float)
        inside = np.isfinite(values) & (values >= self.minimum) & (values <= self.maximum)
        if self.positive:
            inside &= values > 0
        if self.zero:
            inside |= values == 0
        return inside

    def phrase(self, noun: str = "number") -> str:
        """What the range accepts, in words (``a positive number <= 1e5``), without the unit."""
        low, high = self.minimum, self.maximum
        bounded_low, bounded_high = math.isfinite(low), math.isfinite(high)
        span = f"from {bound_text(low)} to {bound_text(high)}"
        if self.zero:
            return f"a {noun} >= 0 (0 = fixed, or {span}{' ' + self.unit if self.unit else ''})"
        if self.positive:
            if bounded_low and low > 0 and bounded_high:
                return f"a positive {noun} {span}"
            return f"a positive {noun}" + (f" <= {bound_text(high)}" if bounded_high else "")
        if bounded_low and bounded_high:
            if low == -high:
                return f"a finite {noun} with |value| <= {bound_text(high)}"
            if low == 0:
                return f"a {noun} >= 0 and <= {bound_text(high)}"
            return f"a {noun} {span}"
        if bounded_low:
            return f"a {noun} >= {bound_text(low)}"
        if bounded_high:
            return f"a {noun} <= {bound_text(high)}"
        return f"a finite {noun}"

    def expected(self, noun: str = "number") -> str:
        """:meth:`phrase` with the unit: ``a positive number <= 1e5 (mm)``."""
        return self.phrase(noun) + (f" ({self.unit})" if self.unit and not self.zero else "")


# ---------------------------------------------------------------------------------------------
# TOML values


class Spec:
    """How one TOML value is read: :meth:`read` returns it checked (and converted)."""

    def expected(self) -> str:  # pragma: no cover - every spec overrides it
        raise NotImplementedError

    def read(self, value, at: KeyPath):  # pragma: no cover - every spec overrides it
        raise NotImplementedError


@dataclass(frozen=True)
class Number(Spec):
    """A TOML integer or float in ``range``, returned as a float; ``noun`` names it in messages."""

    range: Range = Range()
    noun: str = "number"

    def expected(self) -> str:
        return self.range.expected(self.noun)

    def read(self, value, at: KeyPath) -> float:
        phrase = self.range.expected(self.noun)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise at.error(f"expected {phrase}, found {describe(value)}")
        try:
            number = float(value)
        except OverflowError:  # an integer beyond the float range
            raise at.error(f"expected {phrase}, found {describe(value)}") from None
        if not self.range.accepts(number):
            raise at.error(f"expected {phrase}, found {number!r}")
        return number


@dataclass(frozen=True)
class Integer(Spec):
    """A TOML integer with ``minimum <= value <= maximum`` (floats such as ``7.0`` are refused)."""

    minimum: int
    maximum: int
    unit: str = ""

    def phrase(self) -> str:
        return f"an integer >= {self.minimum} and <= {self.maximum}"

    def expected(self) -> str:
        return self.phrase() + (f" ({self.unit})" if self.unit else "")

    def read(self, value, at: KeyPath) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise at.error(f"expected {self.expected()}, found {describe(value)}")
        if not self.minimum <= value <= self.maximum:
            raise at.error(f"expected {self.expected()}, found {describe(value).removeprefix('the integer ')}")
        return value


@dataclass(frozen=True)
class Boolean(Spec):
    """``true`` or ``false``."""

    def expected(self) -> str:
        return "true or false"

    def read(self, value, at: KeyPath) -> bool:
        if not isinstance(value, bool):
            raise at.error(f"expected true or false, found {describe(value)}")
        return value


@dataclass(frozen=True)
class String(Spec):
    """A string; ``non_empty`` refuses one that is empty after stripping (an id) and strips it."""

    non_empty: str | None = None  # what the string is, for the message ("camera id")

    def expected(self) -> str:
        return f"a non-empty {self.non_empty}" if self.non_empty else "a string"

    def read(self, value, at: KeyPath) -> str:
        if not isinstance(value, str):
            raise at.error(f"expected a string, found {describe(value)}")
        if self.non_empty is None:
            return value
        if not value.strip():
            raise at.error(f"expected a non-empty {self.non_empty}, found an empty string")
        return value.strip()


@dataclass(frozen=True)
class Choice(Spec):
    """One string of ``choices``."""

    choices: tuple

    def expected(self) -> str:
        return " | ".join(json.dumps(c) for c in self.choices)

    def read(self, value, at: KeyPath) -> str:
        if not isinstance(value, str) or value not in self.choices:
            raise at.error(f"expected {self.expected()}, found {describe(value)}")
        return value


@dataclass(frozen=True)
class Array(Spec):
    """An array of ``length`` items (any length if None), each read by ``item`` at ``key[i]``."""

    item: Spec
    length: int | None = None
    phrase: str | None = None  # overrides the generated description

    def expected(self) -> str:
        if self.phrase:
            return self.phrase
        count = "" if self.length is None else f"{_WORDS.get(self.length, self.length)} "
        kind = self.item.range.unit if isinstance(self.item, Number) else ""
        noun = "numbers" if isinstance(self.item, Number) else "values"
        return f"an array of {count}{noun}" + (f" ({kind})" if kind else "")

    def read(self, value, at: KeyPath) -> list:
        if not isinstance(value, list) or (self.length is not None and len(value) != self.length):
            raise at.error(f"expected {self.expected()}, found {describe(value)}")
        return [self.item.read(v, at.index(i)) for i, v in enumerate(value)]


@dataclass(frozen=True)
class Names(Spec):
    """An array of strings, each one of ``choices`` (``free = ["focal_length", ...]``)."""

    choices: tuple

    def allowed(self) -> str:
        return ", ".join(json.dumps(c) for c in self.choices)

    def expected(self) -> str:
        return f"an array of names from [{self.allowed()}]"

    def read(self, value, at: KeyPath, hint: str = "") -> list:
        if not isinstance(value, list):
            raise at.error(f"expected {self.expected()}, found {describe(value)}")
        for index, name in enumerate(value):
            if not isinstance(name, str) or name not in self.choices:
                raise at.error(f"expected names from [{self.allowed()}], found {describe(name)} at index {index}{hint}")
        return list(value)


@dataclass(frozen=True)
class ParameterTable(Spec):
    """A table of ``parameter = number`` whose names are ``names`` (self-calibration values, sigmas).

    ``what`` names a parameter in the refusal of an unknown one (``parameter 'kk1' of the set
    "brown"``); ``listing`` is the list of allowed names shown (default: the names).
    """

    names: tuple
    item: Number
    what: str = "parameter"
    listing: str | None = None

    def expected(self) -> str:
        return "a table of parameter = number"

    def read(self, value, at: KeyPath) -> dict:
        if not isinstance(value, dict):
            raise at.error(f"expected a table [{at.path}] of parameter = number, found {describe(value)}")
        out = {}
        for name, number in value.items():
            if name not in self.names:
                hint = difflib.get_close_matches(name, self.names, n=1)
                raise at.key(name).error(
                    f"unknown {self.what.format(name=repr(name))}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
                    + f"; expected one of: {self.listing or ', '.join(self.names)}")
            out[name] = self.item.read(number, at.key(name))
        return out


@dataclass(frozen=True)
class Key:
    """One key of a table: its spec (None: read by the reader with context), default, missing text.

    ``default`` is :data:`REQUIRED` for a key that must be given; an absent key with another
    default reads as that default (an absent sub-table as the table of its defaults).
    ``expected`` overrides the spec's description in the message for a missing key.
    """

    name: str
    spec: Spec | None = None
    default: object = None
    expected: str | None = None

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


@dataclass(frozen=True)
class Table(Spec):
    """A TOML table with the declared keys; any other key is refused."""

    keys: tuple

    @property
    def names(self) -> tuple:
        return tuple(k.name for k in self.keys)

    def key(self, name: str) -> Key:
        return next(k for k in self.keys if k.name == name)

    def expected(self) -> str:
        return "a table"

    def check(self, value, at: KeyPath) -> dict:
        """Refuse a value that is not a table, and any key not declared (with a suggestion)."""
        if not isinstance(value, dict):
            raise at.error(f"expected a table {at.where}, found {describe(value)}")
        names = self.names
        for key in value:
            if key not in names:
                hint = difflib.get_close_matches(key, names, n=1)
                if hint and self.key(hint[0]).required and hint[0] not in value:  # a misspelt required key
                    self.get(value, hint[0], at, found=key)
                raise at.key(key).error(
                    f"unknown key {key!r} in {at.where}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
                    + f"; expected one of: {', '.join(names)}")
        return value

    def get(self, table: dict, name: str, at: KeyPath, found: str | None = None):
        """The value of key ``name`` of a checked ``table``, read by its spec, or its default.

        ``found``: a key of the table that looks like a misspelling of a missing ``name``.
        """
        key = self.key(name)
        if name not in table:
            if key.required:
                expected = key.expected or (key.spec.expected() if key.spec is not None else "a value")
                where = f" in [{at.path}]" if at.path else ""
                near = f" (found {found!r}: misspelt?)" if found else ""
                raise at.key(name).error(f"missing required key {name!r}{where}{near}: expected {expected}")
            if isinstance(key.spec, Table):
                return key.spec.read({}, at.key(name))
            return key.default
        if key.spec is None:
            return table[name]
        return key.spec.read(table[name], at.key(name))

    def read(self, value, at: KeyPath) -> dict:
        """Every declared key of ``value``, read (or defaulted), by name."""
        table = self.check(value, at)
        return {k.name: self.get(table, k.name, at) for k in self.keys}


@dataclass(frozen=True)
class TableArray(Spec):
    """An array of tables (``[[cameras]]``), at least ``minimum`` of them; returns the raw tables."""

    label: str
    minimum: int = 1

    def expected(self) -> str:
        return f"at least {'one' if self.minimum == 1 else self.minimum} [[{self.label}]] table"

    def read(self, value, at: KeyPath) -> list:
        if not isinstance(value, list) or not all(isinstance(t, dict) for t in value):
            raise at.error(f"expected an array of tables ([[{self.label}]]), found {describe(value)}")
        if len(value) < self.minimum:
            raise at.error(f"expected {self.expected()}, found none")
        return value


# ---------------------------------------------------------------------------------------------
# CSV cells: a whole column at once


class Cells:
    """How the cells of one CSV column are read: :meth:`read` returns the column as an array."""

    def read(self, table: CsvTable, name: str) -> np.ndarray:  # pragma: no cover - overridden
        raise NotImplementedError


def _first(mask: np.ndarray):
    rows = np.flatnonzero(mask)
    return int(rows[0]) if rows.size else None


@dataclass(frozen=True)
class IdCells(Cells):
    """Ids (and other text): stripped strings, never empty (unless ``allow_empty``: then ``""``)."""

    allow_empty: bool = False

    def read(self, table: CsvTable, name: str) -> np.ndarray:
        return table.text(name, allow_empty=self.allow_empty)


@dataclass(frozen=True)
class ChoiceCells(Cells):
    """Text that is one of ``choices`` (``role``: ``control`` or ``check``)."""

    choices: tuple

    def read(self, table: CsvTable, name: str) -> np.ndarray:
        values = table.text(name)
        row = _first(~np.isin(values, self.choices))
        if row is not None:
            listed = " or ".join(repr(c) for c in self.choices)
            raise table.error(f"expected {listed}, found {table.cell(name, row)!r}", row, name)
        return values


@dataclass(frozen=True)
class NumberCells(Cells):
    """ASCII decimal numbers in ``range``; empty cells are ``nan`` when ``allow_empty``."""

    range: Range
    allow_empty: bool = False

    def read(self, table: CsvTable, name: str) -> np.ndarray:
        values = table.numbers(name, allow_empty=self.allow_empty)
        row = _first(~self.range.accepts(values) & ~(self.allow_empty & np.isnan(values)))
        if row is not None:
            raise table.error(f"expected {self.range.expected()}, found {table.cell(name, row)!r}", row, name)
        return values


@dataclass(frozen=True)
class SigmaCells(Cells):
    """A sigma column (docs/project-format.md): empty = free (``nan``), 0 = fixed, > 0 = weighted.

    ``range`` bounds the weighted values (and says whether 0 is accepted).  ``phrase`` replaces
    the description of what is expected, with ``{span}`` standing for the range of the weighted
    values (image points: a positive sigma or the default).
    """

    range: Range
    phrase: str | None = None

    def expected(self) -> str:
        span = f"from {bound_text(self.range.minimum)} to {bound_text(self.range.maximum)} {self.range.unit}".rstrip()
        if self.phrase:
            return self.phrase.format(span=span)
        return f"a sigma >= 0 (empty = free, 0 = fixed, > 0 = weighted: {span})"

    def read(self, table: CsvTable, name: str) -> np.ndarray:
        values = table.numbers(name, allow_empty=True)
        row = _first(~self.range.accepts(values) & ~np.isnan(values))
        if row is not None:
            raise table.error(f"expected {self.expected()}, found {table.cell(name, row)!r}", row, name)
        return values


@dataclass(frozen=True)
class CountCells(Cells):
    """Whole numbers ``minimum <= n <= maximum`` (``1e3`` is 1000); empty cells -1 when allowed."""

    minimum: int
    maximum: int
    allow_empty: bool = False
    what: str = "an integer"

    def read(self, table: CsvTable, name: str) -> np.ndarray:
        values = table.numbers(name, allow_empty=self.allow_empty)
        given = ~np.isnan(values)
        bad = given & ((values < self.minimum) | (values > self.maximum) | (values != np.round(values)))
        row = _first(bad)
        if row is not None:
            empty = " (or an empty cell)" if self.allow_empty else ""
            raise table.error(f"expected {self.what} from {self.minimum} to {self.maximum}{empty}, found "
                              f"{table.cell(name, row)!r}", row, name)
        return np.where(given, values, -1).astype(np.int64)


# ---------------------------------------------------------------------------------------------
# CSV files


@dataclass(frozen=True)
class Column:
    """A CSV column: its name, how its cells are read, and whether the file must have it."""

    name: str
    cells: Cells
    required: bool = True


@dataclass(frozen=True)
class CsvSchema:
    """The columns of one project CSV file.

    ``alternatives`` are groups of columns of which a file gives exactly one (its first group
    by default): attitudes as ``omega,phi,kappa`` (+ their sigmas) or as ``roll,pitch,heading``.
    A group's first three columns are required once it is chosen, the rest optional.
    ``extra_columns``: columns of other names are accepted (:meth:`extra_names`) instead of
    refused, for the point files of the command line that keep or ignore them.
    """

    file: str
    columns: tuple
    alternatives: tuple = ()
    extra_columns: bool = False

    def column(self, name: str) -> Column:
        return next(c for c in self.columns if c.name == name)

    @property
    def required(self) -> tuple:
        grouped = {n for group in self.alternatives for n in group}
        return tuple(c.name for c in self.columns if c.required and c.name not in grouped)

    @property
    def optional(self) -> tuple:
        return tuple(c.name for c in self.columns if not c.required or c.name in
                     {n for group in self.alternatives for n in group})

    def read(self, folder) -> CsvTable:
        """Read ``folder / file`` (or the file itself) and check its header against the columns."""
        path = Path(folder)
        path = path / self.file if path.is_dir() else path
        return self._checked(read_csv(path, required=self.required, optional=self.optional, extra=self.extra_columns))

    def read_file(self, path) -> CsvTable:
        """Read the CSV file ``path`` named on the command line (``file`` is only its placeholder
        name) and check its header against the columns."""
        path = Path(path)
        if not path.exists():
            raise ProjectFormatError("expected a CSV file, found none", path=path)
        return self._checked(read_csv(path, required=self.required, optional=self.optional, extra=self.extra_columns))

    def extra_names(self, table: CsvTable) -> tuple:
        """The columns of ``table`` that are none of :attr:`columns`, in file order."""
        known = {c.name for c in self.columns}
        return tuple(name for name in table.header if name not in known)

    def _checked(self, table: CsvTable) -> CsvTable:
        """The table, once its header gives exactly one group of the :attr:`alternatives`."""
        if self.alternatives:
            group = self.alternative(table)
            others = {n for g in self.alternatives if g is not group for n in g}
            check_header(table.path, table.header_line, table.header, self.required + group[:3],
                         tuple(n for n in self.optional if n not in others and n not in group[:3]),
                         extra=self.extra_columns)
        return table

    def alternative(self, table: CsvTable) -> tuple:
        """The group of :attr:`alternatives` the file gives; both given is refused."""
        present = [g for g in self.alternatives if any(n in table.header for n in g)]
        if len(present) > 1:
            first = next(c for c in table.header if c in present[1])
            names = " or as ".join(",".join(g[:3]) for g in self.alternatives)
            raise table.error(f"expected the attitude as {names} (navigation angles), found both "
                              f"({','.join(table.header)})", None, first)
        return present[0] if present else self.alternatives[0]

    def values(self, table: CsvTable, name: str, cells: Cells | None = None) -> np.ndarray:
        """Column ``name`` read by its declared cells (or ``cells``); an absent optional column
        of numbers or sigmas reads as empty cells (``nan``)."""
        cells = cells or self.column(name).cells
        if not table.has(name):
            return np.full(len(table), np.nan)
        return cells.read(table, name)
