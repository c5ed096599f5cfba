"""numba kernels compiled twice, on the calling thread and split over numba's threads.

A kernel that loops over robots with `prange` runs that loop as a plain one when compiled
without `parallel=True`: one source for one robot and for a batch. numba's on-disk cache keys a
compiled function by its module, name, line and signature but not by its options, so the threaded
compilation is made from a copy of the function under its own name (`<name>_parallel`), or the
two would overwrite each other's cache entry and a process would load either for both.
"""

from __future__ import annotations

import contextlib
import os
import types
from collections.abc import Callable, Iterator
from typing import Any

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before numba loads its OpenMP layer: see below
import numba

PARALLEL_ROBOTS = 512
"""From this many robots a kernel over robots runs its threaded compilation (one thread per core):
below, the threads' start-up per time base costs more than they save, and one robot never pays it."""

CHUNK = 128
"""Robots a thread takes at a time. On a machine whose cores are busy with other work a thread
may get its core late: with the robots split in halves up front the other thread would wait for
it (and spin, with OpenMP's default wait policy, which is therefore passive here); in chunks the
thread that runs takes the work of the one that does not. Measured at load 4–7 on 2 cores:
threads with halves and spinning ran a batch at 0.7× one thread, in chunks and passive at 1.0×."""


@contextlib.contextmanager
def chunked() -> Iterator[None]:
    """Around a call of a threaded kernel: the robots in chunks of CHUNK (`CHUNK` says why)."""
    with numba.parallel_chunksize(CHUNK):
        yield


def threaded(func: Callable[..., Any]) -> Callable[..., Any]:
    """`func` compiled with `parallel=True` (and the cache, without the GIL), cached apart."""
    name = f"{func.__name__}_parallel"
    code = func.__code__.replace(co_name=name, co_qualname=f"{func.__qualname__}_parallel")
    copy = types.FunctionType(code, func.__globals__, name, func.__defaults__, func.__closure__)
    copy.__qualname__ = code.co_qualname
    copy.__module__ = func.__module__
    compiled: Callable[..., Any] = numba.njit(cache=True, nogil=True, parallel=True)(copy)
    return compiled
