"""Reading and writing TOML files: ``project.toml``, ``cameras.toml`` and the sensor model files.

Reading gives a :class:`~frame.errors.ProjectFormatError` naming the file (and the line of a
syntax error); writing goes through ``tomli_w``, so that every written file is valid TOML that
reads back to the same values (strings escaped, floats with all their digits, ``nan`` for an
undetermined sigma).  The values are validated by :mod:`.schema`, not here.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import tomli_w

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

from frame.errors import ProjectFormatError

__all__ = ["load_toml", "toml_text"]


def load_toml(path, missing: str = "expected this file, found none") -> dict:
    """The parsed TOML file ``path``.

    Parameters
    ----------
    path : str or Path
    missing : str
        The message when the file does not exist.

    Raises
    ------
    ProjectFormatError
        Missing file, a directory, text that is not UTF-8, a TOML syntax error (with its line).
    """
    path = Path(path)
    try:
        with open(path, "rb") as stream:
            return tomllib.load(stream)
    except FileNotFoundError:
        raise ProjectFormatError(missing, path=path) from None
    except IsADirectoryError:
        raise ProjectFormatError("expected a file, found a directory", path=path) from None
    except UnicodeDecodeError:
        raise ProjectFormatError("expected UTF-8 text, found undecodable bytes", path=path) from None
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        match = re.search(r"\(at line (\d+), column (\d+)\)", message)
        line = int(match.group(1)) if match else None
        raise ProjectFormatError(f"expected valid TOML, found a syntax error: {message}",
                                 path=path, line=line) from None


def toml_text(document: dict, comment: str = "") -> str:
    """``document`` as TOML text, after the ``comment`` lines (each written as ``# ...``).

    numpy scalars and arrays become TOML numbers and arrays; keys whose value is ``None`` are
    left out (TOML has no null).
    """
    head = "".join(f"# {line}".rstrip() + "\n" for line in comment.splitlines()) if comment else ""
    return head + ("\n" if head else "") + tomli_w.dumps(_plain(document))


def _plain(value):
    """``value`` with numpy types turned into Python ones and ``None`` entries dropped."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
    if isinstance(value, np.generic):
        return value.item()
    return value
