"""glibc's malloc and the batched NumPy engine's temporaries: :func:`keep_freed_memory`.

A batched step makes and frees megabytes of temporary arrays (N = 10,000 boats: a few MB per Runge-Kutta
stage).  glibc gives the top of its heap back to the system as soon as more than twice the largest block
freed so far is free there (its dynamic trim threshold: about 1 MB for the ``(N, 6)`` arrays of N = 10,000
boats), so that every stage faults fresh, zeroed pages in again: on this project's machine a third of a
step's time, where a hand-written loop, by the luck of its allocation order, keeps its pages.
:func:`keep_freed_memory` raises the trim threshold once per process with ``mallopt`` (and sets the mmap
threshold to its 32 MB maximum: setting the first would otherwise freeze the second at 128 kB, and send
every ``(N, 6)`` array to a fresh ``mmap``).  Elsewhere than glibc, or with ``SAILSIM_MALLOPT=0`` in the
environment, it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

__all__ = ["keep_freed_memory"]

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: Free memory (bytes) that the heap keeps at its top, and the size from which blocks are mapped apart.
TRIM_THRESHOLD, MMAP_THRESHOLD = 256 << 20, 32 << 20

_outcome: list[bool] = []  # once tried, whether mallopt took the thresholds
_MEMOS = ("_outcome",)  # a memo: left out of the keys of stored JAX programs (sailsim.sim.programs)


def keep_freed_memory() -> bool:
    """Ask glibc's malloc to keep up to :data:`TRIM_THRESHOLD` of freed memory (module docstring), once per
    process; whether it does."""
    if not _outcome:
        _outcome.append(_mallopt())
    return _outcome[0]


def _mallopt() -> bool:
    if os.environ.get("SAILSIM_MALLOPT") == "0":
        return False
    try:
        mallopt = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").mallopt
    except (OSError, AttributeError):  # no C library of that name, or one without mallopt (not glibc)
        return False
    mapped = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)
    return bool(mapped) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
