"""Write a set of result files so that a failed run leaves earlier results untouched.

docs/project-format.md: the outputs of ``pushbroom adjust`` are "written only when the run succeeds, each file
replaced atomically: a failed run leaves earlier results untouched".  Writing a file in place
cannot give that: a crash, a full disk or an encoding error half-way leaves a truncated file, and
a failure on the third of seven files leaves two new files next to five old ones, a mixture that
looks like a valid result but belongs to no run.

So :func:`write_files_atomically` works in two phases:

1. every file is written to a temporary name in the output folder itself (the same file system,
   so that the rename below is atomic), flushed and ``fsync``-ed, so that its content is on disk
   before any name points at it;
2. only when all of them were written, each is moved over its final name with
   :func:`os.replace`, which on POSIX and Windows replaces the target atomically: a reader sees
   the old file or the new one, never a partial one.  The folder itself is then ``fsync``-ed so
   that the renames survive a crash.

If anything fails in phase 1, the temporaries are removed and no existing file was touched.  If
a rename fails in phase 2 (rare: same folder, same file system), the files already replaced are
restored from hard-link (or copy) backups taken just before, so the folder is again as it was.
Only a crash of the machine in the middle of phase 2 can leave a mixture of old and new files,
each of them complete.

The files get the permissions of any file a program creates, 0666 less the process's umask
(0644 with the usual umask 022, 0664 with 002 on a shared server), not the 0600 of
:func:`tempfile.mkstemp`, whose temporaries become the results.
"""

from __future__ import annotations

import functools
import os
import shutil
import tempfile
from pathlib import Path

from frame.errors import InputError

__all__ = ["write_files_atomically", "new_file_mode"]


@functools.lru_cache(maxsize=None)
def new_file_mode() -> int:
    """0666 less the process's umask: the mode a new file of this program gets.

    The umask is read once per process (``os.umask`` can only be read by setting it, which is
    not safe while other threads create files; Linux states it in /proc/self/status, read first).
    """
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def write_files_atomically(out_dir, files: dict) -> list:
    """Write ``files`` into ``out_dir``, all or nothing.

    Parameters
    ----------
    out_dir : str or Path
        Output folder, created (with its parents) if needed.
    files : dict of str to (str or bytes)
        File name to content; ``str`` is written as UTF-8.  A name may be a relative path of
        plain names (``models/a.rpb``): its folders are created below ``out_dir``.

    Returns
    -------
    list of Path
        The files written, in the order of ``files``.

    Raises
    ------
    InputError
        A file name that is empty, absolute or leaves the folder (``..``), or a content that is neither ``str`` nor ``bytes``
        (checked before anything is written).
    OSError, UnicodeEncodeError
        Whatever made the writing fail; the temporaries are removed and the files that existed
        before are unchanged.
    """
    out_dir = Path(out_dir)
    _check_names_and_contents(files)
    out_dir.mkdir(parents=True, exist_ok=True)
    temporaries = {}
    try:
        for name, content in files.items():
            temporaries[name] = _write_temporary(out_dir, name, content)
        _replace_all(out_dir, temporaries)
    finally:
        for temporary in temporaries.values():
            _remove_quietly(temporary)
    for folder in {(out_dir / name).parent for name in files} | {out_dir}:
        _fsync_directory(folder)
    return [out_dir / name for name in files]


def _check_names_and_contents(files: dict) -> None:
    for name, content in files.items():
        parts = name.split("/") if isinstance(name, str) else []
        if not parts or any(not part or part in (".", "..") or "\\" in part for part in parts):
            raise InputError(f"files: expected file names, or relative paths of plain names below the output folder "
                             f"(models/a.rpb), found {name!r}")
        if not isinstance(content, (str, bytes, bytearray, memoryview)):
            raise InputError(
                f"files[{name!r}]: expected str or bytes, found {type(content).__name__}")


def _write_temporary(out_dir: Path, name: str, content) -> Path:
    """Write ``content`` to a new temporary file beside ``name`` and fsync it."""
    data = content.encode("utf-8") if isinstance(content, str) else bytes(content)
    target = out_dir / name
    target.parent.mkdir(parents=True, exist_ok=True)  # a subfolder (models/): created, never removed
    descriptor, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    temporary = Path(temporary)
    try:
        if hasattr(os, "fchmod"):  # POSIX: the mode of a new file, not mkstemp's 0600
            os.fchmod(descriptor, new_file_mode())
        with os.fdopen(descriptor, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
    except BaseException:
        _remove_quietly(temporary)
        raise
    return temporary


def _replace_all(out_dir: Path, temporaries: dict) -> None:
    """Move every temporary over its final name; on failure restore what was replaced."""
    backups = {}  # final path -> backup path, or None when the file did not exist
    try:
        for name, temporary in temporaries.items():
            target = out_dir / name
            backups[target] = _backup(target)
            os.replace(temporary, target)
    except BaseException:
        _restore(backups)
        raise
    finally:
        for backup in backups.values():
            if backup is not None:
                _remove_quietly(backup)


def _backup(target: Path):
    """A second name for the current ``target`` (hard link, else a copy), or None."""
    if not target.exists():
        return None
    descriptor, backup = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.",
                                          suffix=".bak")
    os.close(descriptor)
    os.unlink(backup)
    try:
        os.link(target, backup)
    except OSError:
        shutil.copy2(target, backup)
    return Path(backup)


def _restore(backups: dict) -> None:
    for target, backup in backups.items():
        try:
            if backup is None:
                if target.exists():
                    target.unlink()
            else:
                os.replace(backup, target)
        except OSError:
            pass


def _remove_quietly(path: Path) -> None:
    try:
        os.unlink(path)
    except OSError:  # already gone, or not removable: nothing more to do
        pass


def _fsync_directory(directory: Path) -> None:
    """Make the renames durable (POSIX); a no-op where folders cannot be opened."""
    try:
        descriptor = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)
