"""How many threads the compiled kernels use: ``PUSHBROOM_THREADS``, else the cores available.

The kernels split their work so that the results do not depend on the number of threads
(``frame/native/src/parallel.h``): observations whose outputs are their own are split into
ranges, and sums into shared blocks are split by output block, each block's terms added in
observation order as on one thread.  ``PUSHBROOM_THREADS=1`` runs the one-thread loops.
The setting is read on every call, so it may change between calls.

Waiting threads sleep (:func:`prefer_passive_waiting`, OpenMP's ``OMP_WAIT_POLICY=passive``
unless it is set): OpenMP's default lets a thread that waits for its team, or for the next
parallel region, spin on its core for a while.  That costs nothing on an idle machine and a lot
on a busy one: with other processes on the cores (a Dask cluster's workers, a test suite run
beside) a spinning thread takes the core from the thread it waits for, and a BAL solve on two
threads of a two-core machine under such load measured 2.2 times slower than on one thread
(with sleeping waiters: as fast).
"""

from __future__ import annotations

import os

__all__ = ["THREADS_VARIABLE", "WAIT_POLICY_VARIABLE", "available_cores", "prefer_passive_waiting", "thread_count"]

#: The environment variable of the setting.
THREADS_VARIABLE = "PUSHBROOM_THREADS"
#: OpenMP's (standard) setting of what waiting threads do, read once when the OpenMP runtime loads.
WAIT_POLICY_VARIABLE = "OMP_WAIT_POLICY"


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


def prefer_passive_waiting() -> None:
    """Set ``OMP_WAIT_POLICY=passive`` in this process's environment unless it is set (see the module docstring).

    Called before a kernel library is loaded: the OpenMP runtime reads the setting when it is
    loaded into the process (with the first library that needs it), so a later change has no
    effect, and a runtime another package loaded before keeps its own setting.  Child processes
    inherit the setting.
    """
    os.environ.setdefault(WAIT_POLICY_VARIABLE, "passive")
