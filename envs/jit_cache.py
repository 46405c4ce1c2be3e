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
import importlib
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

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


# A call of `entry_point` on a kernel in the packages' sources (its first argument): the kernels
# a run may compile.
_ENTRY_CALL = re.compile(r"(?<!def )\bentry_point\(\s*([A-Za-z_]\w*)")


def entry_kernels(root: Path | None = None) -> set[str]:
    """The names of the kernels the packages compile through ``entry_point`` (read from the
    sources, not imported: ``envs`` may not import ``policies``)."""
    root = root or Path(__file__).resolve().parent.parent
    names: set[str] = set()
    for package in PACKAGES:
        for path in (root / package).rglob("*.py"):
            names.update(_ENTRY_CALL.findall(path.read_text(encoding="utf-8")))
    return names


def kernels_to_compile(root: Path | None = None) -> int:
    """How many entry kernels have no numba cache index (``<module>.<name>-<line>.py*.nbi``)
    yet: at most this many compile in this run (fewer if the run uses only some)."""
    root = root or Path(__file__).resolve().parent.parent
    return sum(
        not any(any((root / p).rglob(f"__pycache__/*.{name}-*.nbi")) for p in PACKAGES)
        for name in entry_kernels(root)
    )


# A first run: each entry kernel says when it compiles, n of (up to) ``total``. ``checked``: the
# first ``entry_point`` of the process has looked for caches (``announce_compilation``).
_progress = {"on": False, "checked": False, "done": 0, "total": 0}


def announce_compilation(root: Path | None = None) -> bool:
    """Say on stderr that the kernels are about to compile (10 s to minutes, once); True if it
    did. Each kernel compiled then says which it is, n of how many, and how long it took
    (``entry_point``)."""
    if not caches_missing(root):
        return False
    print(COMPILING_MESSAGE, file=sys.stderr, flush=True)
    _progress.update(on=True, total=kernels_to_compile(root))
    return True


def compiling_line(done: int, total: int, name: str) -> str:
    """``compiling kernel n of up to m (name)…``; ``n`` alone once past the estimate (a kernel
    compiled for a second signature), never a wrong count."""
    count = f"{done} of up to {total}" if done <= total else f"{done}"
    return f"forcetrack: compiling kernel {count} ({name})…"


def entry_point(kernel: Any, *args: Any) -> Callable[..., Any]:
    """``kernel``'s compiled entry for the numba types of ``args`` (compiled or loaded if needed).

    Calling a dispatcher types every argument on each call; for a NamedTuple numba does that in
    Python (~1.5 µs per call), more than a whole ``env.step`` may take. The entry point skips the
    dispatch, so every later call must pass arguments of exactly these types (same dtypes, ranks,
    layouts and tuple classes): hot paths build their argument bundles once and keep them.
    """
    if not _progress["checked"]:  # here, not at `import envs`: that may be `import gymnasium`
        _progress["checked"] = True
        announce_compilation()
    signature = tuple(kernel.typeof_pyval(arg) for arg in args)
    if not _progress["on"] or signature in kernel.overloads:
        return _remember(kernel, signature, kernel.compile(signature))
    import time

    _progress["done"] += 1
    name = f"{kernel.py_func.__module__}.{kernel.__name__}"
    line = compiling_line(_progress["done"], _progress["total"], name)
    print(line, file=sys.stderr, end="", flush=True)
    start = time.perf_counter()
    entry = kernel.compile(signature)
    print(f" {time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)
    return _remember(kernel, signature, entry)


def _remember(kernel: Any, signature: tuple[Any, ...], entry: Any) -> Any:
    """Record how ``entry`` was made, so ``KernelEntries`` can pickle it (below)."""
    _ENTRIES[id(entry)] = (kernel.py_func.__module__, kernel.py_func.__qualname__, signature)
    return entry


# Every compiled entry handed out, by id: (module, qualified name, signature) of its kernel, enough
# to compile it again in another process. Numba keeps compiled overloads alive for the life of
# the dispatcher, so an id here never belongs to another object.
_ENTRIES: dict[int, tuple[str, str, tuple[Any, ...]]] = {}


@dataclass(frozen=True)
class _Recompile:
    """A compiled entry in a pickle: the kernel's import path and signature."""

    module: str
    qualname: str
    signature: tuple[Any, ...]

    def entry(self) -> Callable[..., Any]:
        kernel: Any = importlib.import_module(self.module)
        for part in self.qualname.split("."):
            kernel = getattr(kernel, part)
        return kernel.compile(self.signature)


class KernelEntries:
    """Mixin for objects that hold ``entry_point``s: ``pickle`` and ``copy.deepcopy`` store each
    entry as its kernel's name and signature and compile it again on load (a compiled entry is a
    C function numba cannot pickle), so a copy continues bit for bit. Attributes named in
    ``_TRANSIENT`` (e.g. a pygame renderer) are dropped and set to ``None``: rebuilt on demand."""

    _TRANSIENT: ClassVar[tuple[str, ...]] = ()

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        for name, value in state.items():
            known = _ENTRIES.get(id(value))
            if known is not None:
                state[name] = _Recompile(*known)
        for name in self._TRANSIENT:
            if name in state:
                state[name] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        for name, value in state.items():
            if isinstance(value, _Recompile):
                state[name] = value.entry()
        self.__dict__.update(state)
