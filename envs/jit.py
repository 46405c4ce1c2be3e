"""The project's ``njit``: numba's, with the kernels cached in ``envs.jit_cache.cache_folder``.

Every kernel module imports ``njit`` from here, so the cache locator below is installed before
its first ``@njit(cache=True)`` (numba picks a function's cache location when it decorates it).
The locator claims only the files of this install's ``envs/`` and ``policies/``; every other
function keeps numba's own locations. ``NUMBA_CACHE_LOCATOR_CLASSES``, when set, replaces numba's
list and this locator with it (numba's rule).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from numba import njit
from numba.core import caching

from forcetrack.envs.jit_cache import cache_path

__all__ = ["ProjectCacheLocator", "njit"]

# Recent numba names them without the underscore (0.59 has the underscored names).
_UserProvided: Any = (
    getattr(caching, "UserProvidedCacheLocator", None) or caching._UserProvidedCacheLocator
)
_Impl: Any = getattr(caching, "CacheImpl", None) or caching._CacheImpl


class ProjectCacheLocator(_UserProvided):
    """Caches a kernel of the packages in ``cache_path(its source)`` (numba's user-provided
    locator with our folder: same source stamp, same index format)."""

    def __init__(self, py_func: Any, py_file: str) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(cache_path(Path(py_file)))

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if cache_path(Path(py_file)) is None:
            return None  # not ours: the next locator in numba's list
        # The source-file locator's checks: the file exists and the folder is writable.
        return super(_UserProvided, cls).from_function(py_func, py_file)


if ProjectCacheLocator not in _Impl._locator_classes:
    _Impl._locator_classes.insert(0, ProjectCacheLocator)
