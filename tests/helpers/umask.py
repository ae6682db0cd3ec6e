"""Run a piece of a test under another umask (issue 11, item 14: outputs follow the umask)."""

import os
import stat
from contextlib import contextmanager

from pushbroom.project.atomic import new_file_mode

#: A private and a group-shared umask: results must be 0600 & ... resp. readable by the group.
UMASKS = (0o022, 0o007)


@contextmanager
def process_umask(mask: int):
    """Set the process's umask (and forget the one the writers read once); yields 0o666 & ~mask."""
    old = os.umask(mask)
    new_file_mode.cache_clear()
    try:
        yield 0o666 & ~mask
    finally:
        os.umask(old)
        new_file_mode.cache_clear()


def mode(path) -> int:
    """Permission bits of a file."""
    return stat.S_IMODE(os.stat(path).st_mode)
