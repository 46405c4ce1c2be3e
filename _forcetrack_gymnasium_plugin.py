"""Gymnasium's env-plugin loader for forcetrack: ``import gymnasium`` registers the bare ids.

Gymnasium 0.26–0.29 called every installed ``gymnasium.envs`` entry point at ``import
gymnasium``; Gymnasium 1.x dropped that loader, so a fresh ``gym.make("TwoLinkWall-v0")`` (or
rl-zoo's ``train`` / ``enjoy`` / ``record_video`` with the bare id) found nothing. This module
brings the loader back for *this distribution's* entry points only (other packages' entry
points are theirs to load): forcetrack's installation puts ``forcetrack-gymnasium-plugin.pth``
into site-packages (``setup.py``), whose one line calls :func:`install` at interpreter start.

What happens when:

- **interpreter start** (``site`` reads the ``.pth``): this module loads (it imports only
  ``sys``) and :func:`install` puts a finder in front of ``sys.meta_path``. Nothing of the project
  is imported, nothing is read from disk.
- **the first** ``import gymnasium``: the finder wraps the loader of the top-level ``gymnasium``
  module; once Gymnasium's ``exec_module`` has finished, the wrapper puts the real loader back,
  removes the finder (one shot) and calls the ``gymnasium.envs`` entry points of the ``forcetrack``
  distribution (``importlib.metadata``; the ids are defined only in ``envs/registration.py`` and
  ``policies/residual/__init__.py``), in Gymnasium 0.29's way: ``__root__`` and ``__internal__``
  register bare ids, any other name registers in the namespace of that name.

What the entry points cost ``import gymnasium`` (``bench/bench_import_gymnasium.py``; ~30 ms of
CPU time on ~245 ms, README): they import ``envs.registration`` and ``policies.residual``, i.e.
the packages' ``__init__`` modules, which are lazy (no numba, no env module); ~18 ms of it is
``importlib.metadata``, which numba, torch and stable-baselines3 import anyway. ``import envs``
has one side effect that now comes with ``import gymnasium`` wherever forcetrack is installed,
cheap and acceptable there: ``envs.jit_cache.invalidate_stale_caches`` hashes the project's
sources (~3 ms) to drop stale numba caches (it deletes files only when the sources changed, as at
any ``import envs``). ``OMP_WAIT_POLICY`` is not touched (``envs.openmp``: only the modules with
parallel kernels set it). Nothing is printed: the compile notice waits for the first kernel.

Guarantees: a plugin that raises never breaks ``import gymnasium``: it warns (``RuntimeWarning``
naming the entry point) and the next plugin runs. Registration is idempotent, so an explicit
``import envs`` or ``import policies.residual`` before or after changes nothing.

Turning it off: ``FORCETRACK_NO_GYMNASIUM_PLUGIN=1`` (read at ``import gymnasium``) skips the
entry points; ``python -S`` (no ``site``, so no ``.pth``) never installs the finder. Then
``import envs`` / ``import policies.residual``, or the ``envs:`` / ``policies.residual:`` id
prefixes, register the ids as before.
"""

from __future__ import annotations

import sys

TYPE_CHECKING = False  # typing itself is not loaded at interpreter start: keep it that way
if TYPE_CHECKING:
    from collections.abc import Iterable
    from importlib.machinery import ModuleSpec
    from importlib.metadata import EntryPoint
    from types import ModuleType
    from typing import Any

DISTRIBUTION = "forcetrack"
GROUP = "gymnasium.envs"
OPT_OUT = "FORCETRACK_NO_GYMNASIUM_PLUGIN"
# Entry-point names that register bare ids (Gymnasium 0.29's load_plugin_envs).
ROOT_NAMES = ("__root__", "__internal__")


def install() -> None:
    """Call the entry points when ``gymnasium`` is first imported (now, if it already is)."""
    if "gymnasium" in sys.modules:
        call_plugins()
    elif not any(isinstance(finder, _GymnasiumFinder) for finder in sys.meta_path):
        sys.meta_path.insert(0, _GymnasiumFinder())


def call_plugins(entry_points: Iterable[EntryPoint] | None = None) -> None:
    """Call each entry point's function (default: this distribution's ``gymnasium.envs``
    group); one that fails to load or raises is reported by a warning and skipped."""
    import os

    if os.environ.get(OPT_OUT, "") not in ("", "0"):
        return
    if entry_points is None:
        entry_points = _own_entry_points()
    for entry_point in entry_points:
        try:
            _call(entry_point)
        except Exception as error:
            _warn(
                f"forcetrack: the Gymnasium plugin {entry_point.name} = {entry_point.value} "
                f"failed ({type(error).__name__}: {error}); its envs are not registered"
            )


def _own_entry_points() -> Iterable[EntryPoint]:
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        return distribution(DISTRIBUTION).entry_points.select(group=GROUP)
    except PackageNotFoundError:  # the module found without its distribution (a bare checkout)
        return ()


def _call(entry_point: EntryPoint) -> None:
    import contextlib

    register = entry_point.load()
    if entry_point.name in ROOT_NAMES:
        context: Any = contextlib.nullcontext()
    else:
        from gymnasium.envs.registration import namespace

        context = namespace(entry_point.name)
    with context:
        register()


def _warn(message: str) -> None:
    import warnings

    try:
        warnings.warn(message, RuntimeWarning, stacklevel=2)
    except Exception:  # warnings turned into errors (-W error): still never break the import
        print(message, file=sys.stderr)


class _GymnasiumFinder:
    """Finds nothing itself: wraps the loader that the other finders give ``gymnasium``."""

    def find_spec(
        self, fullname: str, path: Any = None, target: ModuleType | None = None
    ) -> ModuleSpec | None:
        if fullname != "gymnasium":
            return None
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(fullname, path, target)
            if spec is not None:
                break
        else:
            return None
        if spec.loader is not None and hasattr(spec.loader, "exec_module"):
            spec.loader = _RegisteringLoader(spec.loader, self)
        return spec


class _RegisteringLoader:
    """The real loader, plus the entry points after ``exec_module``. Every other attribute
    (``get_resource_reader``, ``get_code``, …) is the real loader's."""

    def __init__(self, loader: Any, finder: _GymnasiumFinder) -> None:
        self._loader = loader
        self._finder = finder

    def __getattr__(self, name: str) -> Any:
        return getattr(self._loader, name)

    def create_module(self, spec: ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._loader.exec_module(module)
        module.__loader__ = module.__spec__.loader = self._loader  # nothing later sees us
        # One shot, and only now: a mere importlib.util.find_spec("gymnasium") loads nothing.
        if self._finder in sys.meta_path:
            sys.meta_path.remove(self._finder)
        call_plugins()
