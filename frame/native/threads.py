"""How many threads the compiled kernels use: ``PUSHBROOM_THREADS``, else the cores available.

The kernels split their work so that the results do not depend on the number of threads
(``frame/native/src/parallel.h``): observations whose outputs are their own are split into
ranges, and sums into shared blocks are split by output block, each block's terms added in
observation order as on one thread.  ``PUSHBROOM_THREADS=1`` runs the one-thread loops.
The setting is read on every call, so it may change between calls.
"""

from __future__ import annotations

import os

__all__ = ["THREADS_VARIABLE", "available_cores", "thread_count"]

#: The environment variable of the setting.
THREADS_VARIABLE = "PUSHBROOM_THREADS"


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the system says, else the CPU count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def thread_count() -> int:
    """Threads of the compiled kernels: ``PUSHBROOM_THREADS`` (a whole number >= 1), else :func:`available_cores`.

    Raises
    ------
    frame.errors.InputError
        When ``PUSHBROOM_THREADS`` is set to anything but a whole number >= 1.
    """
    value = os.environ.get(THREADS_VARIABLE, "").strip()
    if not value:
        return available_cores()
    if not (value.isascii() and value.isdigit()) or int(value) < 1:
        from ..errors import InputError  # here, not at the top: frame.native loads without the rest of frame

        raise InputError(f"{THREADS_VARIABLE} must be a whole number of threads >= 1, found {value!r}")
    return int(value)
