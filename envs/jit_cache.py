"""Keep numba's on-disk caches honest across edits of the project's sources.

Numba keys a cached function (``@njit(cache=True)``) on its *own* source file only, but our
kernels compile in functions from other files: ``step_arm`` inlines the arm model, the
controller kernel inlines the outer and inner loops. After an edit of ``envs/arm.py`` a cached
``step_arm`` would silently keep the old physics. So at import of ``envs`` (which every other
package of the project imports first) a digest of all ``*.py`` files of ``envs/`` and
``policies/``, subpackages included, is compared with the one stamped next to the caches; on a
mismatch every cache file of both packages is removed, and the kernels recompile on first use.

Only numba's default cache location (``__pycache__`` beside the sources) is handled; with
``NUMBA_CACHE_DIR`` set, clear that directory yourself after editing the sources.
"""

from __future__ import annotations

import contextlib
import hashlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

PACKAGES = ("envs", "policies")
STAMP = "forcetrack-sources.sha1"


def source_digest(root: Path) -> str:
    """SHA-1 of the names and contents of every ``*.py`` of the project's numba packages."""
    digest = hashlib.sha1()
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):  # subpackages too
            digest.update(path.relative_to(root).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def invalidate_stale_caches(root: Path | None = None) -> bool:
    """Remove the packages' numba cache files if the sources changed; True if it removed any."""
    root = root or Path(__file__).resolve().parent.parent
    fingerprint = source_digest(root)
    stamp = root / PACKAGES[0] / "__pycache__" / STAMP
    with contextlib.suppress(OSError):
        if stamp.read_text() == fingerprint:
            return False
    removed = False
    for package in PACKAGES:
        for cache_file in (root / package).rglob("__pycache__/*.nb[ic]"):
            with contextlib.suppress(OSError):
                cache_file.unlink()
                removed = True
    with contextlib.suppress(OSError):  # read-only install: numba then caches elsewhere or not
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(fingerprint)
    return removed


COMPILING_MESSAGE = "forcetrack: compiling kernels (first run only)…"


def caches_missing(root: Path | None = None) -> bool:
    """True if the packages hold no numba cache yet: the first kernel calls will compile."""
    root = root or Path(__file__).resolve().parent.parent
    return not any(any((root / p).rglob("__pycache__/*.nbi")) for p in PACKAGES)


def announce_compilation(root: Path | None = None) -> bool:
    """Say on stderr that the kernels are about to compile (~10 s, once); True if it did."""
    if not caches_missing(root):
        return False
    print(COMPILING_MESSAGE, file=sys.stderr, flush=True)
    return True


def entry_point(kernel: Any, *args: Any) -> Callable[..., Any]:
    """``kernel``'s compiled entry for the numba types of ``args`` (compiled or loaded if needed).

    Calling a dispatcher types every argument on each call; for a NamedTuple numba does that in
    Python (~1.5 µs per call), more than a whole ``env.step`` may take. The entry point skips the
    dispatch, so every later call must pass arguments of exactly these types (same dtypes, ranks,
    layouts and tuple classes): hot paths build their argument bundles once and keep them.
    """
    signature = tuple(kernel.typeof_pyval(arg) for arg in args)
    return kernel.compile(signature)
