"""numba kernels compiled twice, on the calling thread and split over numba's threads.

A kernel that loops over robots with `prange` runs that loop as a plain one when compiled
without `parallel=True`: one source for one robot and for a batch. numba's on-disk cache keys a
compiled function by its module, name, line and signature but not by its options, so the threaded
compilation is made from a copy of the function under its own name (`<name>_parallel`), or the
two would overwrite each other's cache entry and a process would load either for both.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any

import numba


def threaded(func: Callable[..., Any]) -> Callable[..., Any]:
    """`func` compiled with `parallel=True` (and the cache, without the GIL), cached apart."""
    name = f"{func.__name__}_parallel"
    code = func.__code__.replace(co_name=name, co_qualname=f"{func.__qualname__}_parallel")
    copy = types.FunctionType(code, func.__globals__, name, func.__defaults__, func.__closure__)
    copy.__qualname__ = code.co_qualname
    copy.__module__ = func.__module__
    compiled: Callable[..., Any] = numba.njit(cache=True, nogil=True, parallel=True)(copy)
    return compiled
