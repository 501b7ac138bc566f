"""A roomy C heap while a chunk of Monte Carlo runs is flown (docs/speed.md, "Dispersion").

A chunk's flight allocates and frees a few arrays of 0.1-3 MB every block of steps. glibc's
malloc serves an allocation above its mmap threshold (128 KiB, raised by itself as big
blocks are freed) with fresh pages from the system, and gives the top of its heap back above
its trim threshold: each block then pays its page faults again. A Dask worker's nanny sets
``MALLOC_TRIM_THRESHOLD_=65536`` (so that workers give memory back), which also fixes the
mmap threshold at 128 KiB: measured on a 500-run chunk of the paper pair, 747 000 page faults
and 2.1 s of system time in a 5.8 s chunk, against 6 400 faults and 3.0 s with the roomy
heap (4.1 s in a plain process, 50 000 faults). The numbers flown are the same bits.

:func:`roomy_heap` raises both thresholds for the chunk and, after it, puts back the
process's own (its environment's ``MALLOC_*_`` settings, else glibc's defaults) and trims
the heap, so that a Dask worker keeps no more memory than before. Elsewhere than glibc it
does nothing.
"""

import contextlib
import ctypes
import os
import sys

#: mallopt's parameters (glibc's malloc.h).
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
#: While a chunk flies: allocations up to this come from the heap, ...
ROOMY_MMAP = 64 << 20
#: ... and the heap keeps up to this free at its top.
ROOMY_TRIM = 256 << 20
#: glibc's defaults (its dynamic thresholds start here).
DEFAULT_MMAP = DEFAULT_TRIM = 128 << 10

_LIBC = []


def _libc():
    """The process's C library (its own symbols: no lookup of a file), when it is glibc's."""
    if not _LIBC:
        lib = None
        if sys.platform.startswith("linux"):
            try:
                lib = ctypes.CDLL(None)
                if not (hasattr(lib, "mallopt") and hasattr(lib, "malloc_trim")):
                    lib = None  # not glibc's malloc
            except OSError:
                lib = None
        _LIBC.append(lib)
    return _LIBC[0]


def _env(name, default):
    try:
        return int(os.environ[name])
    except (KeyError, ValueError):
        return default


@contextlib.contextmanager
def roomy_heap():
    """The C heap's thresholds raised for the body, put back after it (glibc only)."""
    lib = _libc()
    if lib is None:
        yield
        return
    lib.mallopt(M_MMAP_THRESHOLD, ROOMY_MMAP)
    lib.mallopt(M_TRIM_THRESHOLD, ROOMY_TRIM)
    try:
        yield
    finally:
        lib.mallopt(M_MMAP_THRESHOLD, _env("MALLOC_MMAP_THRESHOLD_", DEFAULT_MMAP))
        lib.mallopt(M_TRIM_THRESHOLD, _env("MALLOC_TRIM_THRESHOLD_", DEFAULT_TRIM))
        lib.malloc_trim(0)
