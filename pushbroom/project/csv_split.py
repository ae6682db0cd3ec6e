"""The fast path of :func:`.csv_table.read_csv`: a plain CSV file split into columns with numpy.

A *plain* file is printable ASCII with tabs and line breaks only: no quote character, no other
control character, no byte outside ASCII (no BOM), and no field longer than the csv module's
field size limit.  For such a file the rules of docs/project-format.md reduce to byte
positions: lines end at ``\\n`` (``\\r\\n`` and ``\\r`` read as ``\\n``), a line whose first
character after blanks (space, tab) is ``#`` and a line of blanks are skipped, fields end at
``,``, and each field is stripped of surrounding blanks.  That is exactly what the csv module
does with such lines, so :func:`split_plain_csv` finds every field with a few passes over the
bytes instead of a Python object per field.

Everything else (quotes, a BOM, non-ASCII text, control characters, a row with the wrong number of
fields, a file without a header) is left to the general path, which reads it field by field and
names the line of any problem: :func:`split_plain_csv` returns None for it.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass

import numpy as np

__all__ = ["split_plain_csv", "PlainCsv"]

_NEWLINE, _COMMA, _HASH, _SPACE, _TAB = 10, 44, 35, 32, 9
#: Bytes a plain file may hold: tab, line feed, printable ASCII except the quote character.
_PLAIN = np.zeros(256, dtype=bool)
_PLAIN[32:127] = True
_PLAIN[[_TAB, _NEWLINE]] = True
_PLAIN[ord('"')] = False
_BLANK = np.zeros(256, dtype=bool)
_BLANK[[_SPACE, _TAB]] = True
#: Blanks stripped with vectorised steps before the remaining (long) runs go one by one.
_VECTOR_STRIP_STEPS = 8
#: Characters of a cell copied with vectorised steps; the rest of longer cells go one by one.
_VECTOR_CELL_WIDTH = 64
#: Rows gathered at once (bounds the temporary index arrays to a few MB).
_ROWS_PER_CHUNK = 1 << 16
#: Every byte a plain file may hold (``bytes.translate`` deletes them: what remains is not plain).
_PLAIN_BYTES = bytes(b for b in range(256) if _PLAIN[b])


@dataclass(frozen=True)
class PlainCsv:
    """A plain CSV file split into its header and data columns.

    Attributes
    ----------
    line_numbers : ndarray of int64, shape (n + 1,)
        1-based physical line of the header and of every data row.
    header : list of str
        The header fields, stripped.
    columns : list of ndarray of str, each of shape (n,)
        The stripped cells of every column, in header order.
    """

    line_numbers: np.ndarray
    header: list
    columns: list


def split_plain_csv(data: bytes) -> PlainCsv | None:
    """Split ``data``, the bytes of a CSV file, when it is plain (module docstring); else None.

    Also None when the file has no content line or a row's field count differs from the header's:
    the general path names the line at fault.
    """
    if not data.isascii():
        return None
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    if data.translate(None, _PLAIN_BYTES):
        return None
    buffer = np.frombuffer(data, dtype=np.uint8)
    newlines = np.flatnonzero(buffer == _NEWLINE)
    starts = np.concatenate([[0], newlines + 1])
    ends = np.concatenate([newlines, [len(buffer)]])
    if len(buffer) == 0 or buffer[-1] == _NEWLINE:
        starts, ends = starts[:-1], ends[:-1]  # the line break that ends the last line starts no line
    kept = _content_lines(data, buffer, starts, ends)
    if kept.size == 0:
        return None
    starts, ends = starts[kept], ends[kept]
    separators = _separators(buffer, starts, ends)
    if separators is None:
        return None
    width = separators.shape[1] + 1
    blanks = b" " in data or b"\t" in data
    columns = []
    for j in range(width):
        field_starts = starts if j == 0 else separators[:, j - 1] + 1
        field_ends = ends if j == width - 1 else separators[:, j]
        if int((field_ends - field_starts).max()) > csv.field_size_limit():
            return None  # the csv module refuses such a field: the general path says so
        if blanks:
            field_starts, field_ends = _strip(data, buffer, field_starts, field_ends)
        columns.append((field_starts, field_ends))
    header = [data[s[0]:e[0]].decode("ascii") for s, e in columns]
    cells = [_cells(buffer, s[1:], e[1:]) for s, e in columns]
    return PlainCsv(kept.astype(np.int64) + 1, header, cells)


def _separators(buffer: np.ndarray, starts: np.ndarray, ends: np.ndarray):
    """(lines, fields - 1) positions of the commas of each line, None when the lines do not all
    have as many fields as the first."""
    commas = np.flatnonzero(buffer == _COMMA)
    per_line = int(np.searchsorted(commas, ends[0]) - np.searchsorted(commas, starts[0]))
    if per_line == 0:
        return np.zeros((len(starts), 0), dtype=np.int64) if commas.size == 0 else None
    if commas.size == len(starts) * per_line:
        # No commas outside the kept lines (the usual case): each line's are consecutive, if each has its share.
        separators = commas.reshape(len(starts), per_line)
        if (separators[:, 0] >= starts).all() and (separators[:, -1] < ends).all():
            return separators
    first = np.searchsorted(commas, starts)
    if (np.searchsorted(commas, ends) - first != per_line).any():
        return None
    return commas[first[:, None] + np.arange(per_line)]


def _content_lines(data: bytes, buffer: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """0-based indices of the lines that are neither blank nor comments."""
    nonempty = starts < ends
    first = np.where(nonempty, buffer[np.minimum(starts, len(buffer) - 1)], _NEWLINE)
    content = nonempty & (first != _HASH) & ~_BLANK[first]
    indented = np.flatnonzero(nonempty & _BLANK[first])
    for line in indented.tolist():  # rare: a line that starts with blanks
        text = data[starts[line]:ends[line]].lstrip(b" \t")
        content[line] = bool(text) and not text.startswith(b"#")
    return np.flatnonzero(content)


def _strip(data: bytes, buffer: np.ndarray, starts: np.ndarray, ends: np.ndarray):
    """Field bounds without surrounding blanks (an all-blank field becomes empty)."""
    starts, ends = starts.copy(), ends.copy()
    last = len(buffer) - 1
    for bound, step in ((starts, 1), (ends, -1)):
        probe = 0 if step == 1 else -1
        active = np.flatnonzero(starts < ends)
        for _ in range(_VECTOR_STRIP_STEPS):
            if active.size == 0:
                break
            blank = _BLANK[buffer[np.clip(bound[active] + probe, 0, last)]] & (starts[active] < ends[active])
            active = active[blank]
            bound[active] += step
        for i in active.tolist():  # the rare fields with long runs of blanks
            s, e = int(starts[i]), int(ends[i])
            text = data[s:e]
            if step == 1:
                starts[i] = e - len(text.lstrip(b" \t"))
            else:
                ends[i] = s + len(text.rstrip(b" \t"))
    return starts, ends


def _cells(buffer: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """The bytes ``buffer[starts[i]:ends[i]]`` of every field as one ``str_`` array."""
    lengths = ends - starts
    width = max(int(lengths.max(initial=0)), 1)
    short = min(width, _VECTOR_CELL_WIDTH)
    chars = np.zeros((len(starts), width), dtype=np.uint8)
    offsets = np.arange(short)
    last = len(buffer) - 1
    for first in range(0, len(starts), _ROWS_PER_CHUNK):
        rows = slice(first, first + _ROWS_PER_CHUNK)
        gathered = buffer[np.minimum(starts[rows, None] + offsets, last)]
        gathered[offsets >= lengths[rows, None]] = 0
        chars[rows, :short] = gathered
    for i in np.flatnonzero(lengths > _VECTOR_CELL_WIDTH).tolist():
        chars[i, _VECTOR_CELL_WIDTH:lengths[i]] = buffer[starts[i] + _VECTOR_CELL_WIDTH:ends[i]]
    return chars.astype(np.uint32).view(np.dtype(f"U{width}")).reshape(len(starts))
