"""Whether a run's output fits in memory, judged before the run starts (a refusal names the size).

A trajectory row is held as float64 columns (the model's states, the two angles, the diagnostics and the
controller's outputs: at most about 40 for the 6-DOF model) twice over while it is joined into columns,
and once more as CSV text: :data:`ROW_BYTES` bounds it.
"""

from __future__ import annotations

import os

__all__ = ["ROW_BYTES", "available_bytes", "shortfall", "size_words"]

#: Bytes a run needs per output row and boat, at most: 40 float64 columns, three copies.
ROW_BYTES = 40 * 8 * 3


def available_bytes() -> int:
    """Memory a new allocation can have without swapping: ``MemAvailable`` of ``/proc/meminfo`` where
    Linux gives it, else the physical memory."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def size_words(n_bytes: float) -> str:
    """``n_bytes`` in words: ``"37.3 GiB"``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n_bytes < 1024 or unit == "PiB":
            return f"{n_bytes:.3g} {unit}"
        n_bytes /= 1024
    raise AssertionError("unreachable")


def shortfall(rows: float) -> str:
    """``""`` when ``rows`` output rows (a float: it may be astronomically large) fit in the memory
    available, else words for an error message: the size they would need and the size available."""
    need, have = float(rows) * ROW_BYTES, available_bytes()
    return "" if need <= have else (f"{rows:.3g} output rows would need {size_words(need)}, and "
                                    f"{size_words(have)} of memory is available")
