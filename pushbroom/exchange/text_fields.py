"""Lines and fields of the exchange text files, read with the project's rules for numbers.

Every text reader of :mod:`pushbroom.exchange` gets its lines and converts its fields here, so that
they refuse alike: a missing file, a folder, bytes that are not UTF-8 (with the line), and numbers
that are not ASCII decimals (Python's ``float`` and ``int`` also read ``1_0`` and full-width or
other digits, which the project's files refuse), not finite or out of range, naming the file, the
line and the field.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from frame.errors import ProjectFormatError

__all__ = ["text_lines", "number", "integer", "is_plain_number"]


def text_lines(path, missing: str) -> list:
    """The lines of the UTF-8 file ``path`` (a byte-order mark accepted), without their ends.

    ``missing`` is the message when the file does not exist.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ProjectFormatError(missing, path=path) from None
    except IsADirectoryError:
        raise ProjectFormatError("expected a file, found a directory", path=path) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ProjectFormatError(f"expected UTF-8 text, found the byte 0x{data[exc.start]:02x}", path=path,
                                 line=data.count(b"\n", 0, exc.start) + 1) from None
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if lines and lines[-1] == "":
        lines.pop()  # the end of the last line starts no other
    return lines


def is_plain_number(token: str) -> bool:
    """True for a number in ASCII decimal or exponent notation (``nan`` and ``inf`` included)."""
    if not token.isascii() or "_" in token:
        return False
    try:
        float(token)
    except ValueError:
        return False
    return True


def number(token: str, path, line: int, column: str) -> float:
    """The finite number ``token`` (ASCII digits), or a refusal naming the file, line and field."""
    if not is_plain_number(token):
        raise ProjectFormatError(f"expected a number (ASCII digits), found {token!r}", path=path, line=line,
                                 column=column)
    value = float(token)
    if not np.isfinite(value):
        raise ProjectFormatError(f"expected a finite number, found {token!r}", path=path, line=line, column=column)
    return value


def integer(token: str, path, line: int, column: str, low: int, high: int) -> int:
    """The integer ``token`` (ASCII digits) in ``low .. high``, or a refusal naming the file, line and field."""
    value = None
    if token.isascii() and "_" not in token:
        try:
            value = int(token)
        except ValueError:
            value = None
    if value is None:
        raise ProjectFormatError(f"expected an integer (ASCII digits), found {token!r}", path=path, line=line,
                                 column=column)
    if not low <= value <= high:
        raise ProjectFormatError(f"expected an integer in {low} .. {high}, found {value}", path=path, line=line,
                                 column=column)
    return value
