"""``physics_jit``: numba's ``njit(cache=True)`` for the world's compiled models, with a cache
that notices edits in *any* of them.

Numba checks only the file of the cached function itself, so the kernel (sim/kernel.py) would
keep running an old copy of a helper edited in, say, sim/foc.py. The locator below stamps the
cache of every function in these modules with one hash over all their sources.
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

from numba import njit
from numba.core.caching import CacheImpl, InTreeCacheLocator

F = TypeVar("F", bound=Callable[..., Any])

_HERE = Path(__file__).resolve().parent
PHYSICS_MODULES = ("brake", "foc", "jit", "kernel", "layout", "load_controller", "losses",
                   "mechanics", "pmsm", "ripple", "sensor", "thermal")
_PATHS = tuple(str(_HERE / f"{name}.py") for name in PHYSICS_MODULES)


@functools.lru_cache(maxsize=8)
def _digest(stats: tuple[tuple[float, int], ...]) -> str:
    sha = hashlib.sha256()
    for path in _PATHS:
        sha.update(Path(path).read_bytes())
    return sha.hexdigest()


def sources_digest() -> str:
    """One hash over the sources of all the compiled physics modules."""
    stats = tuple((os.stat(p).st_mtime, os.stat(p).st_size) for p in _PATHS)
    return _digest(stats)


class PhysicsCacheLocator(InTreeCacheLocator):
    """In-tree cache (``sim/__pycache__``) for the physics modules, stamped by all of them."""

    def get_source_stamp(self) -> str:
        return sources_digest()

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if os.path.abspath(py_file) not in _PATHS:
            return None
        return super().from_function(py_func, py_file)


if PhysicsCacheLocator not in CacheImpl._locator_classes:
    CacheImpl._locator_classes.insert(0, PhysicsCacheLocator)


def physics_jit(func: F) -> F:
    """Compile ``func`` in nopython mode, cached on disk (see the module docstring), without the
    GIL: the kernels take only arrays and numbers, so a real-time world thread advancing a
    chunk of steps does not hold up the control loop's Python code meanwhile."""
    return cast(F, njit(cache=True, nogil=True)(func))  # a Dispatcher, called as ``func``
