"""Result CSV files as text, built column by column with numpy.

:func:`csv_text` writes what ``",".join(cells) + "\\n"`` per row with ``fmt % value`` per cell
writes, byte for byte, without a Python string per cell.  Every column becomes a character
matrix, one row per table row, with the cell's characters and NUL padding (:mod:`.decimal_text`
formats ``%.Nf`` numbers exactly as Python does); the matrices side by side with a column of
commas between them and one of line breaks at the end hold every row of the file, and dropping
the NULs leaves the file's text.  Columns the vectorised formatting does not cover (other
formats, values that are not float64 arrays, numbers beyond ``2^52 / 10^N``) are formatted by
Python cell by cell into such a matrix.  Tables whose cells hold NUL characters or are wider than
:data:`MAX_VECTOR_ROW_WIDTH` together are written row by row in Python (:func:`csv_text_by_rows`,
the definition :func:`csv_text` is tested against).
"""

from __future__ import annotations

import io

import numpy as np

from .decimal_text import FIXED_FORMAT, char_codes, format_fixed

__all__ = ["csv_text", "csv_text_by_rows", "MAX_VECTOR_ROW_WIDTH"]

#: The widest row (sum of the widest cell of every column) built as a character matrix.
MAX_VECTOR_ROW_WIDTH = 512


def csv_text(header, columns, formats) -> str:
    """A result CSV: the ``header`` line, then one row per element of the ``columns``.

    Parameters
    ----------
    header : sequence of str
    columns : sequence of sequences of equal length (numpy arrays or lists)
    formats : sequence of str
        Per column ``"s"`` (``str(value)``), else a %-format; a value that is a float (Python or
        numpy float64) and not finite is an empty cell.

    Returns
    -------
    str
        ``",".join(header) + "\\n"`` followed by ``",".join(cells) + "\\n"`` for every row.
    """
    head = ",".join(header) + "\n"
    n = len(columns[0]) if columns else 0
    if n == 0:
        return head
    matrices = []
    for column, fmt in zip(columns, formats):
        matrix = _cell_matrix(column, fmt)
        if matrix is None:
            return csv_text_by_rows(header, columns, formats)
        matrices.append(matrix)
    if sum(m.shape[1] for m in matrices) > MAX_VECTOR_ROW_WIDTH:
        return csv_text_by_rows(header, columns, formats)
    wide = any(m.dtype != np.uint8 and int(m.max(initial=0)) > 127 for m in matrices)
    dtype = np.uint32 if wide else np.uint8
    commas = np.full((n, 1), ord(","), dtype=dtype)
    parts = []
    for matrix in matrices:
        parts += [matrix.astype(dtype, copy=False), commas]
    parts[-1] = np.full((n, 1), ord("\n"), dtype=dtype)
    table = np.concatenate(parts, axis=1)
    text = table[table != 0]
    return head + (text.astype("<u4").tobytes().decode("utf-32-le") if wide else text.tobytes().decode("ascii"))


def _cell_matrix(column, fmt: str):
    """The cells of one column as a (n, width) character matrix padded with NUL; None when a
    cell holds a NUL character itself."""
    fixed = FIXED_FORMAT.fullmatch(fmt)
    if fixed and isinstance(column, np.ndarray) and column.dtype == np.float64 and column.ndim == 1:
        chars, exact = format_fixed(column, int(fixed.group(1)))
        beyond = np.flatnonzero(~exact & np.isfinite(column))
        if beyond.size == 0:
            return chars
        # Numbers too large for the exact integer path: Python formats them.
        extra = _string_matrix([fmt % v for v in column[beyond].tolist()])
        width = max(chars.shape[1], extra.shape[1])
        merged = np.zeros((len(column), width), dtype=np.uint32)
        merged[:, width - chars.shape[1]:] = chars
        merged[beyond] = 0
        merged[beyond, :extra.shape[1]] = extra
        return merged
    if fmt == "s" and isinstance(column, np.ndarray) and column.dtype.kind == "U" and column.ndim == 1:
        chars = char_codes(column)
        return None if _holds_nul(chars) else chars
    if fmt == "s":
        strings = [str(v) for v in column]
    else:
        strings = [(fmt % v) if not (isinstance(v, float) and not np.isfinite(v)) else "" for v in column]
    if any("\x00" in s for s in strings):
        return None
    return _string_matrix(strings)


def _string_matrix(strings: list) -> np.ndarray:
    """Python strings without NUL as a (n, width) code point matrix."""
    chars = char_codes(np.array(strings, dtype=str))
    return chars if chars.shape[1] else np.zeros((len(strings), 1), dtype=np.uint32)


def _holds_nul(chars: np.ndarray) -> bool:
    """True when a row of ``chars`` has a NUL before a later character (numpy strings keep
    NULs inside, and those are part of the text)."""
    return bool(chars.shape[1] > 1 and ((chars[:, :-1] == 0) & (chars[:, 1:] != 0)).any())


def csv_text_by_rows(header, columns, formats) -> str:
    """:func:`csv_text` with one Python string per cell and per row: its definition, and the way
    for the tables the character matrices do not cover."""
    buffer = io.StringIO()
    buffer.write(",".join(header) + "\n")
    cells = [[(fmt % v) if not (isinstance(v, float) and not np.isfinite(v)) else "" for v in col]
             if fmt != "s" else [str(v) for v in col] for col, fmt in zip(columns, formats)]
    for i in range(len(cells[0]) if cells else 0):
        buffer.write(",".join(c[i] for c in cells) + "\n")
    return buffer.getvalue()
