"""glibc's allocator in a training process: keep freed activation memory instead of returning it to the kernel.

A training step allocates and frees the same activation tensors on every step. By default
glibc serves a block above its mmap threshold with fresh pages from the kernel and unmaps it
again when it is freed; the threshold adapts to the largest block freed, but a block of that
very size is still mapped anew. A network with a wide expansion at the input's resolution
(a 214-channel layer at 32×32 in a batch of 32 is a 28 MB tensor) then faults in and
zeroes tens of megabytes on every step: up to a quarter of such a step was system time.

:func:`keep_freed_memory` fixes the mmap threshold at :data:`MMAP_THRESHOLD_BYTES` (blocks
below it come from the heap and are reused) and raises the trim threshold to
:data:`TRIM_THRESHOLD_BYTES` (freed heap memory up to that size stays with the process).
The price is resident memory: a worker keeps its high-water mark of activations. It is
applied by ``affnas worker``, ``affnas bench-train`` and ``affnas evaluate`` unless
``AFFNAS_WORKER_KEEP_FREED_MEMORY=false``; ``benchmarks/bench_malloc.py`` measures it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging

log = logging.getLogger(__name__)

MMAP_THRESHOLD_BYTES = 32 << 20
"""glibc's largest allowed mmap threshold on 64-bit hosts (``DEFAULT_MMAP_THRESHOLD_MAX``)."""
TRIM_THRESHOLD_BYTES = 512 << 20
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
"""``mallopt`` parameter numbers, from glibc's ``malloc.h``."""


def keep_freed_memory() -> str | None:
    """Apply both settings to this process; ``None`` when applied, else why they could not be.

    Only glibc has ``mallopt`` with these parameters; on another C library nothing changes
    and the reason says so.
    """
    name = ctypes.util.find_library("c")
    if name is None:
        return "no C library found to set malloc options on"
    libc = ctypes.CDLL(name)
    if not hasattr(libc, "gnu_get_libc_version"):
        return f"the C library {name} is not glibc: its malloc options are left as they are"
    libc.mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    libc.mallopt.restype = ctypes.c_int
    for parameter, value in ((M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES), (M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)):
        if libc.mallopt(parameter, value) != 1:
            return f"glibc refused mallopt({parameter}, {value})"
    return None


def configure(enabled: bool) -> None:
    """Apply :func:`keep_freed_memory` when ``enabled``, and log what was done either way."""
    if not enabled:
        log.info("malloc: glibc's defaults (AFFNAS_WORKER_KEEP_FREED_MEMORY is off)")
        return
    problem = keep_freed_memory()
    if problem is None:
        log.info("malloc: freed memory is kept (mmap threshold %d MiB, trim threshold %d MiB)",
                 MMAP_THRESHOLD_BYTES >> 20, TRIM_THRESHOLD_BYTES >> 20)
    else:
        log.warning("malloc: freed memory is not kept: %s", problem)
