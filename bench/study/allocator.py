"""The C allocator of a study worker, tuned for a point's many short-lived large arrays.

A Dask nanny starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536``. Under glibc, any
explicit malloc threshold turns off the adaptive mmap threshold, so every array over 128 KiB
(a 5 s trace at 10 kHz is 400 KiB) is an ``mmap`` that is page-faulted in and ``munmap``-ed
again: a vibration point then costs about 3x its time in one plain process, most of it in the
kernel (measured: 120 ms against 43 ms). :func:`tune_allocator` sets fixed thresholds large
enough for a point's arrays to come from the heap and stay there. Without glibc it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

M_TRIM_THRESHOLD = -1  # glibc's mallopt parameters (malloc.h)
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD_BYTES = 32 << 20  # larger than any array of a point (a 60 s trace: 4.8 MB)
TRIM_THRESHOLD_BYTES = 64 << 20  # free heap kept before it is given back to the system


@functools.cache
def tune_allocator() -> bool:
    """Set this process's malloc thresholds (once); True when glibc took them."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError):  # not glibc (musl, macOS): nothing to tune
        return False
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)
                and mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES))
