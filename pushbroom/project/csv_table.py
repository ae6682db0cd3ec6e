"""A small, strict CSV reader for the project folder files.

The rules of docs/project-format.md: comma-separated, one header line, lines whose first non-blank character
is ``#`` are comments, blank lines are skipped, every field is stripped of surrounding
whitespace, ids are strings.  :func:`read_csv` returns the columns as arrays of ``str`` together
with the 1-based physical line number of every data row, so that any later check (an unknown id,
a duplicate, a negative sigma) can name the line and column at fault.

Two paths, one result.  A plain file (ASCII without quotes or control characters, the files
the project and its tools write) is split into columns by byte positions
(:mod:`.csv_split`); any other file goes through the csv module line by line, which also names
the line of a syntax error.  Numbers are read a whole column at a time: plain decimals by
:func:`.decimal_text.parse_decimals` (correctly rounded, equal to ``float``), every other cell
by the strict scalar checks (ASCII digits, no ``_``, finite), which are the only ones that can
refuse a cell and so name the first offending cell of the column as before.  A 1,000,000-row
file reads in about a second.
"""

from __future__ import annotations

import csv
import difflib
import gc
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from frame.errors import ProjectFormatError

from .csv_split import split_plain_csv
from .decimal_text import char_codes, parse_decimals

__all__ = ["CsvTable", "read_csv", "check_header"]

_CHUNK = 4096
_COMMENT_OR_BLANK = re.compile(r"^[ \t\f\v]*(?:#[^\n]*)?$", re.MULTILINE)


@dataclass(frozen=True)
class CsvTable:
    """The data rows of one CSV file, column by column.

    Attributes
    ----------
    path : Path
        The file read.
    header : tuple of str
        Column names in file order.
    header_line : int
        1-based physical line number of the header.
    columns : dict of str to ndarray of str, each of shape (n,)
        Stripped cell texts; an empty cell is ``""``.
    line_numbers : ndarray of int, shape (n,)
        1-based physical line number of every data row.
    ascii_only : bool
        The whole file is ASCII (then no cell needs the check for other digits).
    """

    path: Path
    header: tuple
    header_line: int
    columns: dict
    line_numbers: np.ndarray
    ascii_only: bool = False

    def __len__(self) -> int:
        return len(self.line_numbers)

    def has(self, name: str) -> bool:
        """True when the file has column ``name``."""
        return name in self.columns

    def cell(self, name: str, row: int) -> str:
        """The stripped text of column ``name`` at data row index ``row`` (0-based)."""
        return str(self.columns[name][row])

    def error(self, message: str, row: int | None = None, column: str | None = None):
        """A :class:`ProjectFormatError` located at data row index ``row`` (0-based) and ``column``.

        ``row=None`` locates it at the header line.
        """
        line = self.header_line if row is None else int(self.line_numbers[row])
        return ProjectFormatError(message, path=self.path, line=line, column=column)

    def text(self, name: str, *, allow_empty: bool = False) -> np.ndarray:
        """Column ``name`` as stripped strings (ids, roles); empty cells refused unless allowed."""
        values = self.columns[name]
        if not allow_empty:
            empty = np.flatnonzero(values == "")
            if empty.size:
                raise self.error("expected a value, found an empty cell", empty[0], name)
        return values

    def numbers(self, name: str, *, allow_empty: bool = False) -> np.ndarray:
        """Column ``name`` as finite floats, shape (n,).

        Empty cells become ``nan`` when ``allow_empty`` (the sigma convention's "free") and are
        refused otherwise.  Text that is not a number, ``nan``, ``inf``, numbers written with
        ``_`` digit separators and digits other than ASCII (full-width ``１２``, Arabic-Indic ...)
        are refused, naming the first offending cell.
        """
        texts = self.columns[name]
        empty = texts == ""
        if not allow_empty and empty.any():
            raise self.error("expected a number, found an empty cell", int(np.argmax(empty)), name)
        filled = np.flatnonzero(~empty)
        values = np.full(len(texts), np.nan)
        if filled.size == 0:
            return values
        cells = texts if filled.size == len(texts) else texts[filled]
        parsed, regular = parse_decimals(cells)
        values[filled] = parsed
        if regular.all():
            return values
        # The cells that are not plain decimals go the strict scalar way: they are all the
        # cells that can be refused, so the first refusal is that of the whole column.
        irregular = ~regular
        filled, cells = filled[irregular], cells[irregular]
        underscore = np.flatnonzero(np.char.find(cells, "_") >= 0)
        if underscore.size:
            row = filled[underscore[0]]
            raise self.error(f"expected a number, found {str(texts[row])!r}", row, name)
        if not self.ascii_only:
            cells = self._ascii(cells, filled, name)
        values[filled] = self._to_float(cells, filled, name)
        bad = np.flatnonzero(~np.isfinite(values[filled]))
        if bad.size:
            row = filled[bad[0]]
            raise self.error(f"expected a finite number, found {str(texts[row])!r}", row, name)
        return values

    def _ascii(self, cells: np.ndarray, rows: np.ndarray, name: str) -> np.ndarray:
        """``cells`` as ASCII bytes; a cell with any other character (full-width or Arabic-Indic
        digits, which numpy would read as numbers) is refused: numbers are ASCII decimals."""
        try:
            return cells.astype(np.bytes_)
        except UnicodeEncodeError:
            row = rows[next(k for k, cell in enumerate(cells.tolist()) if not cell.isascii())]
            raise self.error(f"expected a number in ASCII digits, found {str(self.columns[name][row])!r}",
                             row, name) from None

    def _to_float(self, cells: np.ndarray, rows: np.ndarray, name: str) -> np.ndarray:
        """Convert ``cells`` at once; on failure find the first cell numpy cannot convert."""
        try:
            return cells.astype(np.float64)
        except ValueError:
            pass
        for start in range(0, len(cells), _CHUNK):
            chunk = cells[start:start + _CHUNK]
            try:
                chunk.astype(np.float64)
                continue
            except ValueError:
                pass
            for k, cell in enumerate(chunk):
                try:
                    np.array([cell]).astype(np.float64)
                except ValueError:
                    row = rows[start + k]
                    raise self.error(f"expected a number, found {self.cell(name, row)!r}", row, name) from None
        raise AssertionError("unreachable: a conversion failed but no cell fails alone")

    def check_unique(self, *names: str, what: str) -> None:
        """Refuse a repeated value (or combination of values) of ``names``, naming both lines."""
        if len(self) < 2:
            return
        keys = _row_keys([self.columns[name] for name in names])
        order = np.lexsort(keys.T[::-1]) if keys.shape[1] > 1 else np.argsort(keys[:, 0], kind="stable")
        ordered = keys[order]
        # Rows of equal keys are consecutive in ``order``, each group in file order (stable sort).
        repeat = np.flatnonzero((ordered[1:] == ordered[:-1]).all(axis=1)) + 1
        if repeat.size == 0:
            return
        position = repeat[np.argmin(order[repeat])]  # the repetition that comes first in the file
        row = int(order[position])
        group_start = position
        while group_start > 0 and (ordered[group_start - 1] == ordered[position]).all():
            group_start -= 1
        first = int(order[group_start])
        value = ", ".join(f"{n}={self.cell(n, row)!r}" for n in names)
        raise self.error(
            f"expected each {what} once, found {value} again (first on line "
            f"{int(self.line_numbers[first])})",
            row,
            names[0] if len(names) == 1 else ",".join(names),
        )


def _row_keys(columns: list) -> np.ndarray:
    """One row of ``uint64`` words per table row that are equal exactly when the rows' texts in
    ``columns`` (``str_`` arrays of equal length) are: the code points of every column at its
    fixed width side by side (bytes when all are below 256), packed eight bytes to a word."""
    codes = [char_codes(column) for column in columns]
    narrow = all(c.size == 0 or int(c.max()) < 256 for c in codes)
    parts = [c.astype(np.uint8) if narrow else c.view(np.uint8) for c in codes]
    packed = np.concatenate(parts, axis=1) if len(parts) > 1 else parts[0]
    padding = -packed.shape[1] % 8
    if padding or packed.shape[1] == 0:
        packed = np.concatenate([packed, np.zeros((len(packed), padding or 8), dtype=np.uint8)], axis=1)
    return np.ascontiguousarray(packed).view(np.uint64)


def read_csv(path, *, required, optional=(), extra=False) -> CsvTable:
    """Read a project CSV file and check its header.

    Parameters
    ----------
    path : str or Path
        The file.
    required : sequence of str
        Columns that must be present.
    optional : sequence of str
        Further columns that may be present; any other column is refused unless ``extra``.
    extra : bool
        Accept columns of other names too (the point files of the command line, whose further
        columns are kept or ignored by the command); empty, repeated and missing names are
        still refused.

    Returns
    -------
    CsvTable

    Raises
    ------
    ProjectFormatError
        Missing or undecodable file, no header, a missing, unknown, empty or repeated column
        name, a row with the wrong number of fields, a quoted field spanning lines.
    """
    path = Path(path)
    data = _file_bytes(path)
    plain = split_plain_csv(data)
    if plain is not None:
        header = tuple(plain.header)
        check_header(path, int(plain.line_numbers[0]), header, tuple(required), tuple(optional), extra=extra)
        return CsvTable(path, header, int(plain.line_numbers[0]), dict(zip(header, plain.columns)),
                        plain.line_numbers[1:], ascii_only=True)
    numbers, lines, ascii_only = _content_lines(path, data)
    if not lines:
        raise ProjectFormatError(
            f"expected a header line with the columns {','.join(required)}, found no content",
            path=path,
        )
    rows = _parse_rows(path, numbers, lines)
    header = tuple(name.strip() for name in rows[0])
    header_line = int(numbers[0])
    check_header(path, header_line, header, tuple(required), tuple(optional), extra=extra)
    body = rows[1:]
    _check_field_counts(path, numbers[1:], body, header)
    columns = _columns(header, body)
    return CsvTable(path, header, header_line, columns, numbers[1:], ascii_only)


def _file_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise ProjectFormatError("expected this file in the project folder, found none",
                                 path=path) from None
    except IsADirectoryError:
        raise ProjectFormatError("expected a file, found a directory", path=path) from None


def _content_lines(path: Path, data: bytes):
    """The non-blank, non-comment lines of ``data`` (the bytes of ``path``), their 1-based line
    numbers, and whether the file is all ASCII."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ProjectFormatError(
            f"expected UTF-8 text, found the byte 0x{data[exc.start]:02x}", path=path, line=line
        ) from None
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    lines = text.split("\n")
    if lines[-1] == "":
        lines.pop()  # the newline that ends the last line does not start another one
    skipped = _comment_or_blank_lines(text, len(lines))
    numbers = np.delete(np.arange(1, len(lines) + 1, dtype=np.int64), skipped)
    if skipped:
        kept = []
        bounds = [-1, *skipped, len(lines)]
        for before, after in zip(bounds[:-1], bounds[1:]):
            kept.extend(lines[before + 1:after])
        lines = kept
    return numbers, lines, text.isascii()


def _comment_or_blank_lines(text: str, count: int) -> list:
    """0-based indices of the lines of ``text`` that are blank or comments (found by one regex
    scan, so that files without comments cost no Python loop over their lines)."""
    indices = []
    line = 0
    position = 0
    for match in _COMMENT_OR_BLANK.finditer(text):
        line += text.count("\n", position, match.start())
        position = match.start()
        if line < count:
            indices.append(line)
    return indices


def _parse_rows(path: Path, numbers: list, lines: list) -> list:
    """Split ``lines`` into fields with the csv module, one record per line."""
    enabled = gc.isenabled()
    gc.disable()  # millions of small lists: the cyclic collector only slows this down
    try:
        reader = csv.reader(lines)
        try:
            rows = list(reader)
        except csv.Error as exc:
            line = int(numbers[min(max(reader.line_num, 1), len(numbers)) - 1])
            raise ProjectFormatError(f"expected CSV text, found a syntax error ({exc})",
                                     path=path, line=line) from None
    finally:
        if enabled:
            gc.enable()
    if len(rows) != len(lines):
        _raise_multiline_record(path, numbers, lines)
    return rows


def _raise_multiline_record(path: Path, numbers: list, lines: list):
    reader = csv.reader(lines)
    for index, _ in enumerate(reader):
        if reader.line_num != index + 1:
            break
    else:  # pragma: no cover - the counts differed, so some record spans lines
        index = 0
    raise ProjectFormatError(
        "expected one record per line, found a quoted field that continues onto the next line",
        path=path,
        line=int(numbers[index]),
    )


def check_header(path: Path, line: int, header: tuple, required: tuple, optional: tuple, extra: bool = False):
    """Refuse empty, repeated, unknown (unless ``extra``) and missing column names."""
    found = ",".join(header)
    allowed = required + optional
    seen = set()
    for name in header:
        if not name:
            raise ProjectFormatError(
                f"expected a column name in every header field, found an empty one in {found!r}",
                path=path, line=line,
            )
        if name in seen:
            raise ProjectFormatError(f"expected each column once, found {name!r} twice",
                                     path=path, line=line, column=name)
        seen.add(name)
        if name not in allowed and not extra:
            hint = difflib.get_close_matches(name, allowed, n=1)
            raise ProjectFormatError(
                f"unknown column {name!r}"
                + (f" (did you mean {hint[0]!r}?)" if hint else "")
                + f"; expected the columns {','.join(required)}"
                + (f" and optionally {','.join(optional)}" if optional else "")
                + f", found the header {found!r}",
                path=path, line=line, column=name,
            )
    for name in required:
        if name not in seen:
            raise ProjectFormatError(
                f"missing required column {name!r}; expected the columns {','.join(required)}"
                + (f" (optional: {','.join(optional)})" if optional else "")
                + f", found the header {found!r}",
                path=path, line=line, column=name,
            )


def _check_field_counts(path: Path, numbers: list, rows: list, header: tuple):
    width = len(header)
    if set(map(len, rows)) <= {width}:
        return
    index = next(i for i, row in enumerate(rows) if len(row) != width)
    raise ProjectFormatError(
        f"expected {width} comma-separated fields ({','.join(header)}), "
        f"found {len(rows[index])}",
        path=path, line=int(numbers[index]),
    )


def _columns(header: tuple, rows: list) -> dict:
    """Transpose ``rows`` into one stripped ``str`` array per column."""
    if not rows:
        return {name: np.array([], dtype=str) for name in header}
    enabled = gc.isenabled()
    gc.disable()
    try:
        transposed = list(zip(*rows))
    finally:
        if enabled:
            gc.enable()
    return {name: np.char.strip(np.array(cells, dtype=str))
            for name, cells in zip(header, transposed)}
