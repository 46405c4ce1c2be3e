"""Where numba caches the project's kernels, and how those caches stay honest across edits.

**Where.** The kernels are cached in a user cache folder, not beside the sources, so that an
install leaves nothing behind in site-packages (``pip uninstall`` removes all it installed):
``cache_folder(root)`` is ``<base>/forcetrack-<hash of root>/`` with one subfolder per package
(``envs/``, ``policies/``, ``policies/residual/``), one such folder per install or checkout.
``<base>`` is ``NUMBA_CACHE_DIR`` when set, else the user cache folder (``$XDG_CACHE_HOME`` or
``~/.cache`` on Linux, ``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on Windows) plus
``forcetrack/numba``. ``envs.jit`` installs the numba cache locator that puts them there; delete
``<base>`` to free the space.

**Honest.** Numba keys a cached function (``@njit(cache=True)``) on its *own* source file only,
but our kernels compile in functions from other files: ``step_arm`` inlines the arm model, the
controller kernel inlines the outer and inner loops. After an edit of ``envs/arm.py`` a cached
``step_arm`` would silently keep the old physics. So at import of ``envs`` (which every other
package of the project imports first) a digest of all ``*.py`` files of ``envs/`` and
``policies/``, subpackages included, is compared with the one stamped in the cache folder; on a
mismatch every cache file of that folder is removed, and the kernels recompile on first use.
This module imports no numba (``import forcetrack.envs`` stays cheap).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import inspect
import os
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


def package_root() -> Path:
    """The folder holding this install's ``envs/`` and ``policies/``: the checkout, or
    ``site-packages/forcetrack``."""
    return Path(__file__).resolve().parent.parent


def cache_base() -> Path:
    """``NUMBA_CACHE_DIR`` if set, else the user cache folder's ``forcetrack/numba``."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    if sys.platform == "win32":
        user = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        user = Path.home() / "Library" / "Caches"
    else:
        user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return user / "forcetrack" / "numba"


def cache_folder(root: Path | None = None) -> Path:
    """Where the kernels of the install at ``root`` are cached (one folder per install, so that
    two checkouts never drop each other's caches)."""
    root = (root or package_root()).resolve()
    return cache_base() / f"forcetrack-{hashlib.sha1(str(root).encode()).hexdigest()[:16]}"


def cache_path(source: Path, root: Path | None = None) -> Path | None:
    """The cache folder of the kernels defined in ``source``, or ``None`` if ``source`` is not a
    file of the packages (numba then caches it as it would)."""
    root = (root or package_root()).resolve()
    try:
        relative = source.resolve().parent.relative_to(root)
    except ValueError:
        return None
    if not relative.parts or relative.parts[0] not in PACKAGES:
        return None
    return cache_folder(root).joinpath(*relative.parts)


def _cache_files(root: Path, pattern: str) -> list[Path]:
    folder = cache_folder(root)
    return [p for package in PACKAGES for p in (folder / package).rglob(pattern)]


def invalidate_stale_caches(root: Path | None = None) -> bool:
    """Remove the packages' numba cache files if the sources changed; True if it removed any."""
    root = root or package_root()
    fingerprint = source_digest(root)
    stamp = cache_folder(root) / STAMP
    with contextlib.suppress(OSError):
        if stamp.read_text() == fingerprint:
            return False
    removed = False
    # Also the caches an older version wrote beside the sources (numba's in-tree default).
    legacy = [p for package in PACKAGES for p in (root / package).rglob("__pycache__/*.nb[ic]")]
    for cache_file in [*_cache_files(root, "*.nb[ic]"), *legacy]:
        with contextlib.suppress(OSError):
            cache_file.unlink()
            removed = True
    with contextlib.suppress(OSError):  # no writable cache folder: numba then caches nothing
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(fingerprint)
    return removed


COMPILING_MESSAGE = "forcetrack: compiling kernels (first run only)…"


def caches_missing(root: Path | None = None) -> bool:
    """True if the packages hold no numba cache yet: the first kernel calls will compile."""
    return not _cache_files(root or package_root(), "*.nbi")


# A call of `entry_point` on a kernel in the packages' sources (its first argument): the kernels
# a run may compile.
_ENTRY_CALL = re.compile(r"(?<!def )\bentry_point\(\s*([A-Za-z_]\w*)")


def entry_kernels(root: Path | None = None) -> set[str]:
    """The names of the kernels the packages compile through ``entry_point`` (read from the
    sources, not imported: ``envs`` may not import ``policies``)."""
    root = root or package_root()
    names: set[str] = set()
    for package in PACKAGES:
        for path in (root / package).rglob("*.py"):
            names.update(_ENTRY_CALL.findall(path.read_text(encoding="utf-8")))
    return names


def kernels_to_compile(root: Path | None = None) -> int:
    """How many entry kernels have no numba cache index (``<module>.<name>-<line>.py*.nbi``)
    yet: at most this many compile in this run (fewer if the run uses only some)."""
    root = root or package_root()
    indexes = [p.name for p in _cache_files(root, "*.nbi")]
    return sum(
        not any(re.search(rf"\.{re.escape(name)}-\d+\.py", index) for index in indexes)
        for name in entry_kernels(root)
    )


# Each entry kernel that compiles (rather than loading its cache) says so, n of (up to)
# ``total``: the entry kernels without a cache index when the first one compiled.
_progress = {"announced": False, "done": 0, "total": 0}


def announce_compilation(root: Path | None = None) -> bool:
    """Say on stderr, once per process, that kernels are about to compile (10 s to minutes: a
    first run, or the first after an edit or another kernel's first use); True if it did now."""
    if _progress["announced"]:
        return False
    print(COMPILING_MESSAGE, file=sys.stderr, flush=True)
    _progress.update(announced=True, total=kernels_to_compile(root))
    return True


def compiling_line(done: int, total: int, name: str) -> str:
    """``compiling kernel n of up to m (name)…``; ``n`` alone once past the estimate (a kernel
    compiled for a second signature), never a wrong count."""
    count = f"{done} of up to {total}" if done <= total else f"{done}"
    return f"forcetrack: compiling kernel {count} ({name})…"


def has_cache_index(kernel: Any, root: Path | None = None) -> bool:
    """True if ``kernel`` (a numba dispatcher) has a cache index in the packages' cache folder:
    its next ``compile`` loads rather than compiles (an edit removes the index, above)."""
    func = kernel.py_func
    folder = cache_path(Path(inspect.getfile(func)), root)
    if folder is None:
        return False
    module = func.__module__.rsplit(".", 1)[-1]
    return any(folder.glob(f"{module}.{func.__qualname__}-{func.__code__.co_firstlineno}.py*.nbi"))


def entry_point(kernel: Any, *args: Any) -> Callable[..., Any]:
    """``kernel``'s compiled entry for the numba types of ``args`` (compiled or loaded if needed).

    Calling a dispatcher types every argument on each call; for a NamedTuple numba does that in
    Python (~1.5 µs per call), more than a whole ``env.step`` may take. The entry point skips the
    dispatch, so every later call must pass arguments of exactly these types (same dtypes, ranks,
    layouts and tuple classes): hot paths build their argument bundles once and keep them.

    A kernel that compiles here (no cache yet) says so on stderr, whether the caller is a CLI job
    or plain Python (``gym.make_vec``): the first line, then one per kernel with its time.
    """
    signature = tuple(kernel.typeof_pyval(arg) for arg in args)
    if signature in kernel.overloads or has_cache_index(kernel):
        return _remember(kernel, signature, kernel.compile(signature))
    import time

    announce_compilation()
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
